//! `vrm plan`: a collision-free motion between a start image and a goal image on the
//! roadmap, around obstacles seen by the cameras.
//!
//! Obstacle images become masks by background subtraction against the roadmap's own
//! background models; a node collides only if it overlaps the obstacle in every view;
//! start and goal are checked, attached to their k nearest free nodes through the local
//! planner, and a shortest path is searched with lazy edge validation (LazyPRM).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;
use vrm_core::plan::{PlanStatus, Validation};
use vrm_core::preprocess::Preprocessor;
use vrm_core::roadmap::Roadmap;
use vrm_core::{FrameSet, JointState, RgbImage, View};
use vrm_mcap::writer::{RecordingWriter, WriterOptions};
use vrm_pipeline::{
    elapsed_ms, McapSource, Observers, PlanQuery, PlanService, PlanState, Pose, ServiceOptions, SweepSettings,
};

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
    #[arg(
        long,
        default_value = "auto",
        help = local_planner_help("The local planner that checks edges", &[AUTO]),
        long_help = local_planner_long_help("The local planner that checks edges", &[AUTO])
    )]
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
    /// Print the result as one JSON object (docs/wire.md).
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub query: crate::cmd::source::QueryArgs,
    #[command(flatten)]
    pub rerun: vrm_rerun::RerunOutput,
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
    /// jseg: the neighbourhood of each point of an edge's joint-space segment, as a
    /// multiple of the roadmap's joint spacing (smaller: a tighter sweep, more edges
    /// refused where the recording is sparse).
    #[arg(long, default_value_t = 1.0)]
    pub jseg_radius: f64,
    /// jseg: near an end whose image is known (a node, a start or goal with recorded
    /// joints), the neighbourhood as a multiple of the distance to that end rather than
    /// the radius (0: the radius everywhere, which refuses more starts beside obstacles).
    #[arg(long, default_value_t = vrm_core::plan::JointSegment::END_FACTOR)]
    pub jseg_end_factor: f64,
}

impl SweepArgs {
    /// The pipeline's sweep settings (ITP's radius defaults to the robot's half-thickness
    /// in the roadmap's images).
    pub fn settings(&self) -> anyhow::Result<SweepSettings> {
        if let Some(r) = self.sweep_radius {
            anyhow::ensure!(r.is_finite() && r >= 0.0, "--sweep-radius must be a non-negative number of pixels");
        }
        anyhow::ensure!(
            self.max_turn_deg.is_finite() && self.max_turn_deg >= 0.0,
            "--max-turn-deg must be a non-negative number of degrees"
        );
        Ok(SweepSettings {
            margin_px: self.margin_px,
            radius_px: self.sweep_radius,
            max_turn_deg: self.max_turn_deg,
            jseg_radius: self.jseg_radius,
            jseg_end_factor: self.jseg_end_factor,
        })
    }
}

/// `auto` as the `--local-planner` options describe it.
pub const AUTO: (&str, &str) = (
    vrm_core::plan::AUTO_VALIDATOR,
    "the safest the roadmap supports (jseg when every node has joint states, else itp with tracked points, else \
     vitp with two or more link colours, else lts); the output says which ran and why",
);

/// The short help of a `--local-planner(s)` option: `lead`, then the names of the
/// local-planner registry and of `extra`.
pub fn local_planner_help(lead: &str, extra: &[(&str, &str)]) -> String {
    let names: Vec<&str> =
        vrm_core::plan::VALIDATOR_NAMES.iter().copied().chain(extra.iter().map(|(name, _)| *name)).collect();
    format!("{lead}: {}", names.join(", "))
}

/// The long help of a `--local-planner(s)` option: `lead`, then each local planner of the
/// registry with what it checks and what the roadmap must hold for it, then `extra`.
pub fn local_planner_long_help(lead: &str, extra: &[(&str, &str)]) -> String {
    let mut text = format!("{lead}:");
    for p in &vrm_core::plan::LOCAL_PLANNERS {
        text.push_str(&format!("\n  {:<15} {}", p.name, p.summary));
        if let Some(needs) = p.needs {
            text.push_str(&format!("; needs {needs}"));
        }
    }
    for (name, summary) in extra {
        text.push_str(&format!("\n  {name:<15} {summary}"));
    }
    text
}
/// Runs `vrm plan`.
pub fn run(_ctx: &Context, args: &Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.k > 0, "--k must be at least 1");
    let options = ServiceOptions {
        local_planner: args.local_planner.clone(),
        sweep: args.sweep.settings()?,
        limited_joints: args.limited_joints.clone(),
        k: args.k,
        validation: if args.eager { Validation::Eager } else { Validation::Lazy },
    };
    let mut observers = Observers::new();
    let rerun = vrm_rerun::RerunObserver::attach(&args.rerun, "vrm plan", true, &mut observers)?;
    let service = PlanService::open(&args.roadmap, options)
        .with_context(|| format!("{}: the roadmap cannot answer this plan", args.roadmap.display()))?
        .with_observers(observers);

    let ingest = service.with_state(|s| args.query.ingest_options(s.roadmap()))?;
    let started = Instant::now();
    let scene = McapSource::read_nth(&args.obstacles, 0, ingest.clone())?;
    let update = service.set_obstacles(&scene, &args.obstacles.display().to_string())?;
    let obstacles_ms = elapsed_ms(started);

    let start = McapSource::read_nth(&args.start, args.start_index, ingest.clone())?;
    let goal = McapSource::read_nth(&args.goal, args.goal_index, ingest)?;
    let query = PlanQuery::new(Pose::Images(start), Pose::Images(goal));
    let mut response = service.plan(&query).with_context(|| {
        format!(
            "planning from {} (frame set {}) to {} (frame set {})",
            args.start.display(),
            args.start_index,
            args.goal.display(),
            args.goal_index
        )
    })?;
    response.timings_ms.insert("obstacles".into(), obstacles_ms);

    if let Some(out) = &args.out_path {
        if response.status == PlanStatus::Found {
            let path: Vec<usize> = response.path.iter().map(|p| p.node).collect();
            service.with_state(|s| write_path(s.roadmap(), s.preprocessor(), &path, out))?;
        }
    }
    if let Some(rerun) = rerun {
        rerun.finish()?;
    }
    if args.json {
        return print_json(&response);
    }
    let reason = service.with_state(PlanState::local_planner_reason);
    let chosen = if args.local_planner == vrm_core::plan::AUTO_VALIDATOR {
        format!(": the safest this roadmap supports, as {reason}")
    } else {
        String::new()
    };
    print_line(&format!(
        "{}: {} ({} local planner{chosen}), {} of {} nodes collide, {} edges validated ({} rejected)",
        args.roadmap.display(),
        response.status.as_str(),
        response.local_planner,
        update.colliding_nodes,
        update.colliding_nodes + update.free_nodes,
        response.edges_validated,
        response.edges_rejected
    ))?;
    if response.status == PlanStatus::Found {
        print_line(&format!("path of {} nodes, cost {:.3}:", response.path.len(), response.cost))?;
        for p in &response.path {
            let joints = p.joints.as_ref().map_or_else(String::new, |j| {
                let deg: Vec<String> = j.positions.iter().map(|v| format!("{:.1}°", v.to_degrees())).collect();
                format!("  [{}]", deg.join(", "))
            });
            print_line(&format!("  node {:>6} at {} ns{joints}", p.node, p.time_ns))?;
        }
    }
    Ok(())
}

/// The path's images: each node's foreground over its camera's background.
fn write_path(roadmap: &Roadmap, pre: &Preprocessor, path: &[usize], out: &Path) -> anyhow::Result<()> {
    let mut file = AtomicFile::create(out)?;
    {
        let mut writer = RecordingWriter::new(file.writer(), WriterOptions::default())?;
        let start = roadmap.nodes().first().map_or(0, |n| n.time_ns);
        for (step, &node) in path.iter().enumerate() {
            let time_ns = start + step as i64 * 100_000_000;
            let views = roadmap
                .params()
                .cameras
                .iter()
                .zip(roadmap.views())
                .map(|(c, store)| {
                    let fg = store.try_foreground(node)?;
                    let mask = store.mask(node).with_context(|| format!("path node {node} is not in the roadmap"))?;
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
                    Ok(View { camera: c.name.clone(), stamp_ns: time_ns, image, tracked_points: None })
                })
                .collect::<anyhow::Result<_>>()?;
            let joints = roadmap.nodes()[node]
                .joints
                .clone()
                .map(|positions| JointState { names: roadmap.joint_names().to_vec(), positions });
            writer.write_frame_set(&FrameSet { time_ns, views, joints })?;
        }
        writer.finish()?;
    }
    file.commit()
}
