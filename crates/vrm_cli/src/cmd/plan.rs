//! `vrm plan`: a collision-free motion between a start image and a goal image on the
//! roadmap, around obstacles seen by the cameras.
//!
//! Obstacle images become masks by background subtraction against the roadmap's own
//! background models; a node collides only if it overlaps the obstacle in every view;
//! start and goal are checked, attached to their k nearest free nodes through the local
//! planner, and a shortest path is searched with lazy edge validation (LazyPRM).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;
use vrm_core::plan::{
    robot_half_width, validator_by_name, EdgeCache, JointLimitGuard, MotionValidator, ObstacleSet, PlanStatus, Planner,
    PoseImage, SweepOptions, Validation, ValidityChecker,
};
use vrm_core::preprocess::{Preprocessor, ProcessedFrameSet};
use vrm_core::roadmap::Roadmap;
use vrm_core::{BitMask, FrameSet, JointState, RgbImage, View};
use vrm_mcap::writer::{RecordingWriter, WriterOptions};
use vrm_mcap::{FrameSetReader, IngestOptions};

use crate::cmd::Context;
use crate::output::{print_json, print_line, AtomicFile};

/// Arguments of `vrm plan`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The roadmap file (from `vrm build`).
    pub roadmap: PathBuf,
    /// A recording of the scene with the obstacles and without the robot (first frame set).
    #[arg(long)]
    pub obstacles: PathBuf,
    /// The start image: a recording whose frame set `--start-index` is the start pose.
    #[arg(long)]
    pub start: PathBuf,
    /// Which frame set of `--start` (0 = the first).
    #[arg(long, default_value_t = 0)]
    pub start_index: usize,
    /// The goal image: a recording whose frame set `--goal-index` is the goal pose.
    #[arg(long)]
    pub goal: PathBuf,
    /// Which frame set of `--goal`.
    #[arg(long, default_value_t = 0)]
    pub goal_index: usize,
    /// The local planner that checks edges: none, lts, itp or jnst.
    #[arg(long, default_value = "lts")]
    pub local_planner: String,
    /// Validate every edge first instead of only those on candidate paths.
    #[arg(long)]
    pub eager: bool,
    #[command(flatten)]
    pub sweep: SweepArgs,
    /// Joints with limits (comma-separated names, as in the roadmap's joint states): an
    /// edge along which such a joint would turn more than half a turn is rejected, since
    /// the robot goes the long way round inside its limits, not the way the images show.
    /// Needs joint states in the roadmap.
    #[arg(long, value_delimiter = ',')]
    pub limited_joints: Vec<String>,
    /// Roadmap nodes the start and the goal are attached to.
    #[arg(long, default_value_t = 10)]
    pub k: usize,
    /// Write the path's images (roadmap foregrounds over the background) as an MCAP file.
    #[arg(long)]
    pub out_path: Option<PathBuf>,
    /// Print the result as one JSON object (DESIGN.md §4).
    #[arg(long)]
    pub json: bool,
}

/// How obstacles are grown and edges swept (shared by `vrm plan` and `vrm eval plan`).
#[derive(Debug, Clone, clap::Args)]
pub struct SweepArgs {
    /// Grow the obstacle masks by this many pixels, so that contact finer than the pixel
    /// grid still shows as overlap (the Visual Collision Theorem at pixel resolution).
    #[arg(long, default_value_t = 1)]
    pub margin_px: u32,
    /// ITP: half-thickness in pixels of the link bodies around their tracked points
    /// (default: the robot's half-thickness in the roadmap's images).
    #[arg(long)]
    pub sweep_radius: Option<f32>,
    /// ITP: the largest turn of a link in the image, degrees, that its straight-line
    /// sweep is trusted for; in a view where a link turns more, that view cannot prove
    /// the edge safe.
    #[arg(long, default_value_t = 30.0)]
    pub max_turn_deg: f64,
}

impl SweepArgs {
    /// The local planners' sweep options for `roadmap` (ITP's radius defaults to the
    /// robot's half-thickness in its images).
    pub fn options(&self, roadmap: &Roadmap) -> anyhow::Result<SweepOptions> {
        if let Some(r) = self.sweep_radius {
            anyhow::ensure!(r.is_finite() && r >= 0.0, "--sweep-radius must be a non-negative number of pixels");
        }
        Ok(SweepOptions {
            radius: self.sweep_radius.unwrap_or_else(|| robot_half_width(roadmap, 200)),
            max_turn: (self.max_turn_deg as f32).to_radians(),
            ..SweepOptions::default()
        })
    }
}

#[derive(Debug, serde::Serialize)]
struct PathNode {
    node: usize,
    time_ns: i64,
    joints: Option<JointsOut>,
}

#[derive(Debug, serde::Serialize)]
struct JointsOut {
    names: Vec<String>,
    positions: Vec<f64>,
}

#[derive(Debug, serde::Serialize)]
struct Output {
    status: &'static str,
    local_planner: String,
    sweep_radius_px: f32,
    cost: f64,
    path: Vec<PathNode>,
    colliding_nodes: usize,
    edges_validated: usize,
    edges_rejected: usize,
    timings_ms: BTreeMap<&'static str, f64>,
}

/// Runs `vrm plan`.
pub fn run(_ctx: &Context, args: &Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.k > 0, "--k must be at least 1");
    let (roadmap, pre) = crate::cmd::pipeline::roadmap_for_queries(&args.roadmap)?;
    let sweep = args.sweep.options(&roadmap)?;
    let validator = validator_by_name(&args.local_planner, sweep)
        .with_context(|| format!("unknown local planner {:?} (none, lts, itp, jnst)", args.local_planner))?;

    let limited: Vec<bool> = roadmap.joint_names.iter().map(|n| args.limited_joints.contains(n)).collect();
    if let Some(unknown) = args.limited_joints.iter().find(|n| !roadmap.joint_names.contains(n)) {
        anyhow::bail!(
            "--limited-joints: {}: the roadmap has no joint {unknown:?} (its joints: {})",
            args.roadmap.display(),
            if roadmap.joint_names.is_empty() { "none".to_string() } else { roadmap.joint_names.join(", ") }
        );
    }
    let guarded = JointLimitGuard::new(validator.as_ref(), limited);
    let validator: &dyn MotionValidator = if args.limited_joints.is_empty() { validator.as_ref() } else { &guarded };

    let started = Instant::now();
    let scene = nth_frame_set(&args.obstacles, 0)?;
    let masks = obstacle_masks(&roadmap, &pre, &scene, &args.obstacles)?
        .into_iter()
        .map(|m| m.dilated(args.sweep.margin_px))
        .collect();
    let obstacles = ObstacleSet::for_roadmap(&roadmap, masks)
        .with_context(|| format!("{}: obstacle images do not fit the roadmap", args.obstacles.display()))?;
    let checker = ValidityChecker::new(&roadmap, obstacles.clone())?;
    let obstacles_ms = ms(started);

    let started = Instant::now();
    let start = processed(&pre, &nth_frame_set(&args.start, args.start_index)?, &args.start)?;
    let goal = processed(&pre, &nth_frame_set(&args.goal, args.goal_index)?, &args.goal)?;
    // Each image is checked against the roadmap's cameras first (the error names its
    // file), then both are featured and located in one pass.
    let fit = |path: &Path| format!("{}: the image does not fit the roadmap", path.display());
    let start_pose = PoseImage::new(&roadmap, &start).with_context(|| fit(&args.start))?;
    let goal_pose = PoseImage::new(&roadmap, &goal).with_context(|| fit(&args.goal))?;
    let features = roadmap
        .query_features_all(&[start, goal])
        .with_context(|| format!("{} and {}: featuring the images", args.start.display(), args.goal.display()))?;
    let mut near = roadmap
        .nearest_all(&features, args.k, |i| checker.is_free(i))
        .into_iter()
        .map(|n| n.iter().map(|x| (x.id as usize, x.dist)).collect::<Vec<_>>());
    let start = start_pose.attach_to(near.next().unwrap_or_default());
    let goal = goal_pose.attach_to(near.next().unwrap_or_default());
    let featurise_ms = ms(started);

    let planner = Planner {
        roadmap: &roadmap,
        statuses: checker.statuses(),
        obstacles: &obstacles,
        validator,
        mode: if args.eager { Validation::Eager } else { Validation::Lazy },
    };
    let plan = planner.plan_poses(&start, &goal, &mut EdgeCache::new())?;
    let colliding = roadmap.len() - checker.free_count();

    if let Some(out) = &args.out_path {
        if plan.status == PlanStatus::Found {
            write_path(&roadmap, &pre, &plan.path, out)?;
        }
    }
    let output = Output {
        status: plan.status.as_str(),
        local_planner: args.local_planner.clone(),
        sweep_radius_px: sweep.radius,
        cost: plan.cost,
        path: plan
            .path
            .iter()
            .map(|&node| PathNode {
                node,
                time_ns: roadmap.nodes[node].time_ns,
                joints: roadmap.nodes[node]
                    .joints
                    .clone()
                    .map(|positions| JointsOut { names: roadmap.joint_names.clone(), positions }),
            })
            .collect(),
        colliding_nodes: colliding,
        edges_validated: plan.edges_validated,
        edges_rejected: plan.edges_rejected,
        timings_ms: BTreeMap::from([
            ("obstacles", obstacles_ms),
            ("featurise", featurise_ms),
            ("attach", plan.timings.attach_us / 1e3),
            ("search", plan.timings.search_us / 1e3),
            ("validate", plan.timings.validate_us / 1e3),
        ]),
    };
    if args.json {
        return print_json(&output);
    }
    print_line(&format!(
        "{}: {} ({} local planner), {} of {} nodes collide, {} edges validated ({} rejected)",
        args.roadmap.display(),
        output.status,
        output.local_planner,
        output.colliding_nodes,
        roadmap.len(),
        output.edges_validated,
        output.edges_rejected
    ))?;
    if plan.status == PlanStatus::Found {
        print_line(&format!("path of {} nodes, cost {:.3}:", output.path.len(), output.cost))?;
        for p in &output.path {
            let joints = p.joints.as_ref().map_or_else(String::new, |j| {
                let deg: Vec<String> = j.positions.iter().map(|v| format!("{:.1}°", v.to_degrees())).collect();
                format!("  [{}]", deg.join(", "))
            });
            print_line(&format!("  node {:>6} at {} ns{joints}", p.node, p.time_ns))?;
        }
    }
    Ok(())
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

/// Frame set `index` of a recording (no joints or tracked points required).
fn nth_frame_set(path: &Path, index: usize) -> anyhow::Result<FrameSet> {
    let mut options = IngestOptions::default();
    options.sync.require_joints = false;
    options.sync.require_tracked_points = false;
    let reader = FrameSetReader::open(path, options)?;
    let mut count = 0;
    for fs in reader {
        let fs = fs.with_context(|| format!("reading {}", path.display()))?;
        if count == index {
            return Ok(fs);
        }
        count += 1;
    }
    anyhow::bail!("{}: has {count} frame sets, no frame set {index}", path.display())
}

fn processed(pre: &Preprocessor, fs: &FrameSet, path: &Path) -> anyhow::Result<ProcessedFrameSet> {
    pre.process(fs).with_context(|| format!("{}: frame set at {} ns", path.display(), fs.time_ns))
}

/// One obstacle mask per roadmap view, in the roadmap's camera order.
fn obstacle_masks(
    roadmap: &Roadmap,
    pre: &Preprocessor,
    scene: &FrameSet,
    path: &Path,
) -> anyhow::Result<Vec<BitMask>> {
    let have: Vec<&str> = scene.cameras().collect();
    roadmap
        .params
        .cameras
        .iter()
        .map(|c| {
            let view = scene.view(&c.name).with_context(|| {
                format!("{}: no image of camera {} (it has {})", path.display(), c.name, have.join(", "))
            })?;
            pre.obstacle_mask(&c.name, &view.image).with_context(|| format!("{}: camera {}", path.display(), c.name))
        })
        .collect()
}

/// The path's images: each node's foreground over its camera's background.
fn write_path(roadmap: &Roadmap, pre: &Preprocessor, path: &[usize], out: &Path) -> anyhow::Result<()> {
    let mut file = AtomicFile::create(out)?;
    {
        let mut writer = RecordingWriter::new(file.writer(), WriterOptions::default())?;
        let start = roadmap.nodes.first().map_or(0, |n| n.time_ns);
        for (step, &node) in path.iter().enumerate() {
            let time_ns = start + step as i64 * 100_000_000;
            let views = roadmap
                .params
                .cameras
                .iter()
                .zip(&roadmap.views)
                .map(|(c, store)| {
                    let fg = store.foreground(node);
                    let mask = store.mask(node);
                    let mut image =
                        pre.working_background(&c.name).cloned().unwrap_or_else(|| RgbImage::new(c.width, c.height));
                    for y in 0..c.height {
                        for x in 0..c.width {
                            if mask.get(x, y) {
                                if let Some(rgb) = fg.get(x, y) {
                                    image.put(x, y, rgb);
                                }
                            }
                        }
                    }
                    View { camera: c.name.clone(), stamp_ns: time_ns, image, tracked_points: None }
                })
                .collect();
            let joints = roadmap.nodes[node]
                .joints
                .clone()
                .map(|positions| JointState { names: roadmap.joint_names.clone(), positions });
            writer.write_frame_set(&FrameSet { time_ns, views, joints })?;
        }
        writer.finish()?;
    }
    file.commit()
}
