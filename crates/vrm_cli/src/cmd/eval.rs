//! `vrm eval`: measures the method against the simulator's ground truth.
//!
//! `vrm eval plan SCENARIO` builds a roadmap from simulated images (the same pipeline as
//! `vrm simulate` + `vrm build`, in memory), places the scenario's obstacles, draws
//! random free start and goal poses, renders them, and plans between their images with
//! each local planner. It reports, per local planner: the success rate on the pairs a
//! joint-space reference planner on the true geometry can join ([`vrm_sim::JointGrid`]),
//! and the fraction of returned paths that are collision-free by the gold standard
//! (every edge, attachment edges from the true start and to the true goal included,
//! interpolated in joint space at 1°).

use std::collections::BTreeMap;
use std::time::Instant;

use anyhow::Context as _;
use rayon::prelude::*;
use vrm_core::dimension::{estimate_dof, DofRule, Scree};
use vrm_core::features::Metric;
use vrm_core::plan::{
    check_node, edge_is_safe, masks_collide, safest_validator_name, swept_buffers, validator_by_name, EdgeCache,
    MotionValidator, ObstacleSet, PlanError, PlanStatus, Planner, PoseImage, SweepOptions, Validation, AUTO_VALIDATOR,
    VALIDATOR_NAMES,
};
use vrm_core::preprocess::ProcessedFrameSet;
use vrm_core::roadmap::{BuildOptions, Roadmap};
use vrm_core::{BitMask, FrameSet};
use vrm_pipeline::{elapsed_ms, PlanState, ServiceOptions};
use vrm_sim::{JointGrid, JointKind, RenderedView, Scenario, Scene, SimFrame, Simulator};

use crate::cmd::plan::SweepArgs;
use crate::cmd::{simulated, Context};
use crate::output::{print_json, print_line};

mod density;
mod edges;
mod masks;
mod ompl;
mod plot;
mod table3;
mod torus;

/// Arguments of `vrm eval`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub what: What,
}

/// What to evaluate.
#[derive(Debug, clap::Subcommand)]
pub enum What {
    /// Plans between random start and goal images on a simulated scenario with obstacles,
    /// judged by a joint-space planner and the gold-standard edge check on the true geometry.
    Plan(Box<PlanArgs>),
    /// The paper's Table III: bad edges left by each local planner under each metric
    /// (planar 3-link arm, gold standard at 1°), beside the paper's values.
    Table3(table3::Table3Args),
    /// The unsafe-edge fraction against the number of samples, per metric and local
    /// planner (the paper's empirical-analysis figure): CSV and PNG plots.
    Density(density::DensityArgs),
    /// The 2-link arm's torus (the paper's Fig. 1): graph vs torus geodesics (Spearman),
    /// the DOF and scree plot, a 3-D Isomap embedding (CSV, PLY, PNG, .rrd).
    Torus(torus::TorusArgs),
}

/// Arguments of `vrm eval plan`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// A built-in scenario (planar2, planar3, scara, mobile, crs_a465) or a scenario file.
    pub scenario: String,
    /// Roadmap nodes (simulated frame sets).
    #[arg(long, default_value_t = 5000)]
    pub samples: usize,
    /// Random start/goal pairs.
    #[arg(long, default_value_t = 50)]
    pub pairs: usize,
    /// Seed of the roadmap's frames; the pairs use a stream derived from it.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The roadmap's metric.
    #[arg(long, default_value = "rp-l2")]
    pub metric: Metric,
    /// Neighbours per node, and nodes the start and goal are attached to.
    #[arg(long, default_value_t = 10)]
    pub k: usize,
    /// Local planners to compare: none, lts, itp, jnst, vitp, jseg, auto (the one `vrm
    /// plan` picks, reported with its pick), and gold (the simulator's
    /// gold standard on the nodes' recorded joints: the best the roadmap allows).
    #[arg(long, value_delimiter = ',', default_value = "none,lts,itp,jnst,vitp,gold")]
    pub local_planners: Vec<String>,
    /// The scene's look (as `vrm simulate --look`); default: the scenario's own.
    #[arg(long, value_enum)]
    pub look: Option<crate::cmd::simulate::LookArg>,
    #[command(flatten)]
    pub motion: crate::cmd::simulate::MotionArgs,
    /// Foreground without the shadow test (pixels of the background's colour, darker, stay
    /// foreground): the comparison for the shadow test's effect.
    #[arg(long)]
    pub no_shadow_test: bool,
    /// Cell size of the reference planner's joint-space grid, degrees.
    #[arg(long, default_value_t = 3.0)]
    pub grid_deg: f64,
    #[command(flatten)]
    pub sweep: SweepArgs,
    /// Do not tell the image local planners which joints have limits (by default they
    /// are told, as a URDF's limit tags would: see `vrm plan --limited-joints`).
    #[arg(long)]
    pub no_joint_limits: bool,
    /// Validate every edge before searching instead of lazily.
    #[arg(long)]
    pub eager: bool,
    /// The cameras as a user's recording has them: every image (frames, background,
    /// obstacles, queries) through a JPEG encode at this quality and the decode `vrm build`
    /// does, as for `vrm simulate --image-format jpeg --jpeg-quality Q`. Default: the
    /// scenario's look's JPEG quality when it declares one, else the rendered pixels (what PNG
    /// and raw recordings carry).
    #[arg(long, value_name = "Q", value_parser = clap::value_parser!(u8).range(1..=100))]
    pub jpeg_quality: Option<u8>,
    /// Override the scenario's pixel noise (standard deviation, in 8-bit levels).
    #[arg(long, value_name = "SIGMA")]
    pub noise: Option<f64>,
    /// Override every camera's resolution, WIDTHxHEIGHT (e.g. 128x96 for 4:3, or 640x480,
    /// which the default preprocessing works at 128x96).
    #[arg(long, value_parser = crate::cmd::simulate::parse_resolution)]
    pub resolution: Option<(u32, u32)>,
    /// Run the evaluation once per camera format and print one matrix: a comma-separated
    /// list of `rendered` (the scenario's own cameras, as PNG), `jpegQ` (JPEG at quality
    /// Q), `WxH` (every camera at that size), `noiseS` (pixel noise σ = S), `random` or
    /// `video` / `videoD` (the recording's motion, D degrees a frame), joined by `+` (e.g.
    /// `rendered,jpeg75+128x96,jpeg90+640x480,noise3,video4`); each row on top of the
    /// options above.
    #[arg(long, value_delimiter = ',', value_parser = parse_format)]
    pub formats: Vec<Format>,
    /// Nearest nodes of each query pose for the visual IK figures (as `vrm ik --k`).
    #[arg(long, default_value_t = 6)]
    pub ik_k: usize,
    /// The blurs the DOF estimate reads the scree at (σ as fractions of each view's longer
    /// side; the report lists every one's scree). Default: the build's.
    #[arg(long, value_delimiter = ',')]
    pub dimension_blurs: Option<Vec<f64>>,
    /// A blur counts in the DOF estimate up to this many neighbour shifts (0: every blur
    /// counts), to recalibrate the rule on the reported screes. Default: the build's.
    #[arg(long, value_name = "SHIFTS")]
    pub dimension_blur_cap: Option<f64>,
    /// The DOF estimate's neighbourhoods on a video (as `vrm build --dimension-window`).
    #[arg(long, default_value = "auto", value_parser = crate::cmd::build::parse_dimension_window)]
    pub dimension_window: vrm_core::roadmap::DimensionWindow,
    /// Print the report as one JSON object (with every pair's outcome).
    #[arg(long)]
    pub json: bool,
    /// Also write the runs as an OMPL benchmark log (one planner per local planner, one
    /// run per pair), for `ompl_benchmark_statistics` and Planner Arena.
    #[arg(long, value_name = "FILE")]
    pub ompl_log: Option<std::path::PathBuf>,
    /// Also write PNG pictures of the masks into this directory: the first query poses'
    /// renders beside vrm's foreground against the true robot mask and its cast shadow,
    /// and the obstacle images beside the obstacle masks against the true obstacles.
    #[arg(long, value_name = "DIR")]
    pub mask_pictures: Option<std::path::PathBuf>,
    #[command(flatten)]
    pub rerun: vrm_rerun::RerunOutput,
}

/// The gold-standard step, radians (the paper's 1°).
const GOLD_STEP: f64 = 0.017_453_292_519_943_295;

#[derive(Debug, serde::Serialize)]
struct PairOutcome {
    pair: usize,
    solvable: bool,
    status: PlanStatus,
    path_nodes: usize,
    cost: f64,
    /// Edges of the path (attachment edges included) the gold standard rejects.
    unsafe_edges: usize,
    /// Their places along the path: 0 = the start's attachment edge, `path_nodes` = the goal's.
    unsafe_edges_at: Vec<usize>,
    /// Length of the path in joint space, radians (true start, nodes, true goal; each
    /// step the shortest way round): 0 unless found.
    joint_length: f64,
    /// Path nodes that collide in truth.
    colliding_nodes: usize,
    /// The joints along a found path (empty otherwise): the start pose, each path node's
    /// recorded joints, the goal pose; so a reader can check the path on its own.
    path_joints: Vec<Vec<f64>>,
    /// Roadmap edges validated, rejected, and graph searches run.
    edges_validated: usize,
    edges_rejected: usize,
    searches: usize,
    plan_ms: f64,
}

#[derive(Debug, serde::Serialize)]
struct PlannerReport {
    local_planner: String,
    /// The local planner `auto` picked (`None` for a named one).
    resolved: Option<String>,
    /// Found paths among the solvable pairs.
    found_solvable: usize,
    /// `found_solvable / solvable`.
    success_rate: f64,
    /// Paths returned for pairs the reference planner cannot join.
    found_unsolvable: usize,
    /// Returned paths (all pairs).
    found: usize,
    /// Returned paths whose every node and edge is collision-free in truth.
    collision_free: usize,
    /// `collision_free / found` (1 when nothing was found).
    collision_free_rate: f64,
    statuses: BTreeMap<PlanStatus, usize>,
    mean_plan_ms: f64,
    pairs: Vec<PairOutcome>,
}

/// One camera format of `--formats`: overrides of the codec, the resolution and the noise.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Format {
    /// As given.
    pub name: String,
    /// JPEG quality.
    pub jpeg_quality: Option<u8>,
    /// Every camera's resolution.
    pub resolution: Option<(u32, u32)>,
    /// Pixel noise.
    pub noise: Option<f64>,
    /// Independent poses or a video.
    pub motion: Option<crate::cmd::simulate::MotionArg>,
    /// A video's largest joint change between frames, degrees.
    pub joint_step_deg: Option<f64>,
}

/// Parses one `--formats` item (see [`PlanArgs::formats`]).
fn parse_format(text: &str) -> Result<Format, String> {
    let mut f = Format { name: text.to_string(), ..Format::default() };
    for part in text.split('+') {
        if part == "rendered" || part == "png" {
        } else if let Some(q) = part.strip_prefix("jpeg") {
            let q: u8 = q.parse().map_err(|_| format!("{part:?}: jpeg needs a quality 1-100, e.g. jpeg75"))?;
            if !(1..=100).contains(&q) {
                return Err(format!("{part:?}: JPEG quality must be 1-100"));
            }
            f.jpeg_quality = Some(q);
        } else if let Some(sigma) = part.strip_prefix("noise") {
            let sigma: f64 = sigma.parse().map_err(|_| format!("{part:?}: noise needs a σ, e.g. noise3"))?;
            if !(sigma.is_finite() && sigma >= 0.0) {
                return Err(format!("{part:?}: noise σ must be finite and >= 0"));
            }
            f.noise = Some(sigma);
        } else if part == "random" {
            f.motion = Some(crate::cmd::simulate::MotionArg::Random);
        } else if let Some(step) = part.strip_prefix("video") {
            f.motion = Some(crate::cmd::simulate::MotionArg::Video);
            if !step.is_empty() {
                let step: f64 = step
                    .parse()
                    .map_err(|_| format!("{part:?}: video takes degrees a frame, e.g. video4 (or video alone)"))?;
                if !(step.is_finite() && step > 0.0) {
                    return Err(format!("{part:?}: a video's degrees a frame must be positive"));
                }
                f.joint_step_deg = Some(step);
            }
        } else if part.contains('x') {
            f.resolution = Some(crate::cmd::simulate::parse_resolution(part)?);
        } else {
            return Err(format!(
                "{part:?}: not a format (rendered, jpegQ, WxH, noiseS, random, video or videoD, joined by +)"
            ));
        }
    }
    Ok(f)
}

/// Visual IK on the query poses (whose true joints are known).
#[derive(Debug, serde::Serialize)]
struct IkReport {
    /// Nodes on each pose's local chart.
    k: usize,
    poses: usize,
    /// The largest joint error of each pose's estimate, degrees: median, 90th percentile
    /// and largest over the poses.
    median_max_error_deg: f64,
    p90_max_error_deg: f64,
    max_error_deg: f64,
}

#[derive(Debug, serde::Serialize)]
struct Report {
    /// The `--formats` row, when run as a matrix.
    format: Option<String>,
    scenario: String,
    samples: usize,
    seed: u64,
    metric: String,
    k: usize,
    cameras: Vec<String>,
    /// How the images reached the pipeline (`rendered`, `jpeg q75`).
    images: String,
    /// Pixel noise of the rendering (standard deviation, 8-bit levels).
    noise_sigma: f64,
    /// Per camera: `[width, height]` of its images and of its working resolution.
    camera_sizes: Vec<[u32; 2]>,
    working_sizes: Vec<[u32; 2]>,
    /// Per camera: its foreground threshold (raised above a JPEG's error at the quality
    /// the build estimated from the images).
    foreground_thresholds: Vec<u16>,
    /// The roadmap's estimated number of degrees of freedom (local-PCA scree) and the
    /// scenario's.
    estimated_dof: Option<usize>,
    dof: usize,
    /// The scree behind `estimated_dof` (local-PCA residual variance for d = 1, 2, ...; the
    /// rule is the smallest d below 0.11), the scree's elbow, and Levina–Bickel's
    /// maximum-likelihood dimension: the three estimators compared in docs/results.md
    /// ("The DOF estimate across robots, camera formats and densities").
    residual_variance: Vec<f64>,
    dof_elbow: Option<usize>,
    dof_mle: Option<f64>,
    /// The blur (σ as a fraction of each view's longer side) the estimate was read at, and
    /// every blur's scree: the margins of the estimate.
    dimension_blur: Option<f64>,
    dimension_scales: Vec<vrm_core::roadmap::DimensionScale>,
    /// How far the outline moves between a node and its neighbours (fraction of the views'
    /// longer side): what the blur is matched to.
    dimension_neighbour_shift: Option<f64>,
    /// The frames the estimate's neighbourhoods left out on average (a video: each point's
    /// own pass of the motion), and the share of the graph's k-NN entries that are a node's
    /// own `k` frames before or after it.
    dimension_left_out_frames: Option<f64>,
    temporal_neighbours: Option<f64>,
    sweep_radius_px: f32,
    margin_px: u32,
    /// Whether the image local planners were told which joints have limits.
    joint_limits_declared: bool,
    /// Roadmap nodes whose images overlap the obstacles in every view.
    colliding_nodes: usize,
    /// Nodes called free that collide in truth (the Visual Collision Theorem says 0).
    missed_collisions: usize,
    /// Truly free nodes called colliding, as a fraction of the truly free nodes.
    false_collision_rate: f64,
    /// Truly free nodes whose true silhouettes overlap the true obstacles in every view, as
    /// a fraction of the truly free nodes: the silhouette test's own limit.
    silhouette_false_collision_rate: f64,
    /// Start and goal poses (all free in truth), those vrm calls colliding (a plan refuses
    /// them as `start_in_collision` / `goal_in_collision`) and those whose true silhouettes
    /// overlap the true obstacles in every view.
    query_poses: usize,
    query_false_collisions: usize,
    query_silhouette_collisions: usize,
    /// The query poses called colliding by the overlap test at the cameras' resolution
    /// with one side's masks taken from the truth: vrm's foregrounds against the true
    /// obstacles, and the true robot against vrm's obstacle masks (neither grown by the
    /// margin), to tell which masks make the false collisions.
    query_collisions_true_obstacles: usize,
    query_collisions_true_robot: usize,
    /// Per camera, the query poses' foreground masks against the true robot masks.
    camera_masks: Vec<masks::CameraMasks>,
    /// Per camera, the obstacle mask's IoU with the true obstacle mask (at the camera's
    /// resolution; the obstacle mask is grown by the sweep margin later, not here).
    obstacle_iou: Vec<f64>,
    /// Per camera, the fraction of the true obstacle's pixels the obstacle mask covers, and
    /// the mask's pixels outside the true obstacle as a fraction of the true obstacle's.
    obstacle_recall: Vec<f64>,
    obstacle_excess: Vec<f64>,
    grid_cells: Vec<usize>,
    grid_components: usize,
    pairs: usize,
    /// Pairs the reference planner joins.
    solvable: usize,
    planners: Vec<PlannerReport>,
    /// Visual IK on the start and goal poses.
    ik: Option<IkReport>,
    timings_ms: BTreeMap<&'static str, f64>,
}

/// Runs `vrm eval`.
pub fn run(ctx: &Context, args: &Args) -> anyhow::Result<()> {
    match &args.what {
        What::Plan(a) => run_plan(ctx, a),
        What::Table3(a) => table3::run(ctx, a),
        What::Density(a) => density::run(ctx, a),
        What::Torus(a) => torus::run(ctx, a),
    }
}

fn run_plan(ctx: &Context, args: &PlanArgs) -> anyhow::Result<()> {
    if args.formats.is_empty() {
        let report = plan_report(ctx, args, None)?;
        if args.json {
            return print_json(&report);
        }
        return print_text(&report);
    }
    anyhow::ensure!(
        args.ompl_log.is_none() && !args.rerun.is_enabled(),
        "--ompl-log and the Rerun outputs log one run: give them without --formats"
    );
    let mut reports = Vec::with_capacity(args.formats.len());
    for f in &args.formats {
        let row = PlanArgs {
            jpeg_quality: f.jpeg_quality.or(args.jpeg_quality),
            resolution: f.resolution.or(args.resolution),
            noise: f.noise.or(args.noise),
            formats: Vec::new(),
            local_planners: args.local_planners.clone(),
            scenario: args.scenario.clone(),
            ompl_log: None,
            mask_pictures: args.mask_pictures.as_ref().map(|d| d.join(&f.name)),
            rerun: vrm_rerun::RerunOutput::default(),
            sweep: args.sweep.clone(),
            dimension_blurs: args.dimension_blurs.clone(),
            motion: match f.motion {
                Some(motion) => crate::cmd::simulate::MotionArgs {
                    motion: Some(motion),
                    joint_step_deg: f.joint_step_deg.or(args.motion.joint_step_deg),
                    ..args.motion.clone()
                },
                None => args.motion.clone(),
            },
            ..*args
        };
        let report = plan_report(ctx, &row, Some(&f.name))?;
        if !args.json {
            print_line(&format!("== format {} ==", f.name))?;
            print_text(&report)?;
        }
        reports.push(report);
    }
    if args.json {
        return print_json(&reports);
    }
    print_matrix(&reports)
}

fn plan_report(ctx: &Context, args: &PlanArgs, format: Option<&str>) -> anyhow::Result<Report> {
    anyhow::ensure!(args.k > 0, "--k must be at least 1");
    anyhow::ensure!(args.pairs > 0, "--pairs must be at least 1");
    anyhow::ensure!(args.samples >= 2, "--samples must be at least 2");
    for name in &args.local_planners {
        anyhow::ensure!(
            name == "gold" || name == AUTO_VALIDATOR || validator_by_name(name, SweepOptions::default()).is_some(),
            "unknown local planner {name:?} ({}, auto, gold)",
            VALIDATOR_NAMES.join(", ")
        );
    }
    let mut scenario = Scenario::resolve(&args.scenario)?;
    if let Some(sigma) = args.noise {
        anyhow::ensure!(
            sigma.is_finite() && sigma >= 0.0,
            "--noise must be a finite standard deviation >= 0, got {sigma}"
        );
        scenario.noise_sigma = sigma;
    }
    if let Some((w, h)) = args.resolution {
        scenario.set_resolution(w, h);
    }
    if let Some(look) = args.look {
        look.apply(&mut scenario);
    }
    args.motion.apply(&mut scenario)?;
    let codec = args
        .jpeg_quality
        .or(scenario.jpeg_quality())
        .map_or(simulated::Codec::Rendered, |quality| simulated::Codec::Jpeg { quality });
    let sim = Simulator::new(scenario)?;
    anyhow::ensure!(!sim.obstacles().is_empty(), "scenario {}: has no obstacles to plan around", sim.scenario().name);
    let mut timings = BTreeMap::new();

    // The roadmap, as `vrm simulate --background` + `vrm build --background`.
    let started = Instant::now();
    // Every blur's scree is reported (docs/results.md, "The DOF estimate", reads them all).
    let mut options = BuildOptions {
        metric: args.metric,
        k: args.k,
        dimension_uncounted: true,
        dimension_window: args.dimension_window,
        ..BuildOptions::default()
    };
    if let Some(blurs) = &args.dimension_blurs {
        options.dimension_blurs.clone_from(blurs);
    }
    if let Some(cap) = args.dimension_blur_cap {
        anyhow::ensure!(cap.is_finite() && cap >= 0.0, "--dimension-blur-cap {cap}: must be a number of shifts ≥ 0");
        options.dimension_blur_cap = cap;
    }
    let shadow = vrm_core::preprocess::ShadowParams { enabled: !args.no_shadow_test, ..Default::default() };
    let roadmap = simulated::roadmap_through(ctx.quiet, &sim, args.samples, args.seed, options, codec, shadow)?;
    timings.insert("roadmap", elapsed_ms(started));
    let estimated_dof = roadmap.dimension().map(|d| d.estimated_dof);
    let residual_variance = roadmap.dimension().map(|d| d.residual.clone()).unwrap_or_default();
    let dof_elbow = roadmap.dimension().map(|d| {
        // Neighbourhoods of the point and its k neighbours (the roadmap's graph).
        let scree =
            Scree { residual: d.residual.clone(), used: d.neighborhoods, neighborhood: roadmap.graph().k() + 1 };
        estimate_dof(&scree, DofRule::Elbow)
    });
    let dof_mle = roadmap.dimension().and_then(|d| d.mle);
    let camera_sizes: Vec<[u32; 2]> =
        sim.render_background().iter().map(|v| [v.image.width(), v.image.height()]).collect();
    let working_sizes: Vec<[u32; 2]> = roadmap.params().cameras.iter().map(|c| [c.width, c.height]).collect();

    // The obstacles, as `vrm simulate --obstacles` + `vrm plan --obstacles`. The image
    // local planners are told which joints have limits, as a URDF's limit tags would.
    let started = Instant::now();
    let limited_joints = if args.no_joint_limits {
        Vec::new()
    } else {
        sim.joints().iter().filter(|j| !matches!(j.kind, JointKind::Continuous)).map(|j| j.name.clone()).collect()
    };
    let service_options = ServiceOptions {
        local_planner: "lts".into(),
        sweep: args.sweep.settings()?,
        limited_joints,
        k: args.k,
        validation: if args.eager { Validation::Eager } else { Validation::Lazy },
    };
    let mut state = PlanState::new(roadmap, service_options)?;
    let obstacle_scene = codec.frame_set(simulated::obstacle_scene(&sim))?;
    let masks = state.obstacle_masks(&obstacle_scene, "the scenario's obstacle images")?;
    let true_obstacles = sim.render_obstacles();
    let obstacles_at_camera: Vec<BitMask> = masks
        .iter()
        .zip(&true_obstacles)
        .map(|(m, t)| masks::resample(m, t.obstacle_mask.width(), t.obstacle_mask.height()))
        .collect();
    let obstacle_iou: Vec<f64> =
        obstacles_at_camera.iter().zip(&true_obstacles).map(|(m, t)| t.obstacle_mask.iou(m)).collect();
    let (obstacle_recall, obstacle_excess): (Vec<f64>, Vec<f64>) = obstacles_at_camera
        .iter()
        .zip(&true_obstacles)
        .map(|(m, t)| {
            let truth = t.obstacle_mask.count().max(1) as f64;
            let inside = t.obstacle_mask.intersection_count(m) as f64;
            (inside / truth, (m.count() as f64 - inside) / truth)
        })
        .unzip();
    state.set_obstacle_masks(masks)?;
    timings.insert("obstacles", elapsed_ms(started));
    let roadmap = state.roadmap();
    let checker = state.checker();
    if let Some(rerun) = vrm_rerun::RerunObserver::from_output(&args.rerun, "vrm eval plan", false)? {
        rerun.log_roadmap(roadmap, true)?;
        rerun.logger().log_obstacles(checker.obstacles().masks())?;
        rerun.logger().log_statuses(checker.statuses())?;
        rerun.finish()?;
    }
    let truth: Vec<bool> =
        roadmap.nodes().par_iter().map(|n| n.joints.as_ref().is_some_and(|q| sim.collides(q))).collect();
    let missed = (0..roadmap.len()).filter(|&i| checker.is_free(i) && truth[i]).count();
    let truly_free = truth.iter().filter(|&&c| !c).count();
    let false_collisions = (0..roadmap.len()).filter(|&i| !checker.is_free(i) && !truth[i]).count();
    // What a silhouette test with the true masks calls colliding among the truly free nodes.
    let started = Instant::now();
    let silhouette_false_collisions = roadmap
        .nodes()
        .par_iter()
        .zip(&truth)
        .filter(|&(_, &collides)| !collides)
        .filter_map(|(n, _)| n.joints.as_deref())
        .filter(|q| masks::silhouettes_collide(&sim.render(q, Scene::Robot, 0), &true_obstacles))
        .count();
    timings.insert("silhouettes", elapsed_ms(started));

    // The reference planner on the true geometry.
    let started = Instant::now();
    let spinner = crate::progress::spinner(ctx.quiet, "reference grid");
    let grid = JointGrid::new(&sim, args.grid_deg.to_radians())?;
    spinner.finish_and_clear();
    timings.insert("reference_grid", elapsed_ms(started));

    // Start and goal poses: free in truth, rendered and preprocessed like any query.
    let started = Instant::now();
    let poses = free_poses(&sim, 2 * args.pairs, args.seed)?;
    let joint_names = sim.joint_names();
    let pre = state.preprocessor();
    let foreground_thresholds: Vec<u16> =
        roadmap.params().cameras.iter().filter_map(|c| pre.foreground_threshold(&c.name)).collect();
    let rendered: Vec<SimFrame> = poses
        .par_iter()
        .enumerate()
        .map(|(i, q)| sim.render_frame(i, q.clone(), args.seed ^ 0x05ee_d0f9_a125))
        .collect();
    let frames: Vec<FrameSet> = rendered
        .par_iter()
        .map(|frame| codec.frame_set(frame.to_frame_set(sim.frame_time_ns(0, frame.index), &joint_names)))
        .collect::<anyhow::Result<_>>()?;
    let processed: Vec<ProcessedFrameSet> = frames
        .par_iter()
        .enumerate()
        .map(|(i, fs)| pre.process(fs).with_context(|| format!("query pose {i}")))
        .collect::<anyhow::Result<_>>()?;
    let names: Vec<String> = (0..processed.len()).map(|i| format!("query pose {i}")).collect();
    let images = state.pose_images(&processed, &names, args.k)?;
    let rendered_views: Vec<Vec<RenderedView>> = rendered.into_iter().map(|f| f.views).collect();
    let camera_masks = masks::compare(&processed, &rendered_views);
    if let Some(dir) = &args.mask_pictures {
        masks::write_pictures(dir, 4, &processed, &rendered_views, checker.obstacles().masks(), &true_obstacles)?;
    }
    // Query poses are free in truth: those called colliding are refused as starts or goals.
    let query_false_collisions = images.iter().filter(|im| im.collides(checker.obstacles())).count();
    let query_silhouette_collisions =
        rendered_views.iter().filter(|views| masks::silhouettes_collide(views, &true_obstacles)).count();
    // The planner's own overlap test, with one side's masks from the truth.
    let true_obstacle_set = ObstacleSet::from_masks(true_obstacles.iter().map(|t| t.obstacle_mask.clone()).collect());
    let vrm_obstacle_set = ObstacleSet::from_masks(obstacles_at_camera);
    let query_collisions_true_obstacles = processed
        .iter()
        .zip(&rendered_views)
        .filter(|(p, views)| {
            let fg: Vec<BitMask> = p
                .views
                .iter()
                .zip(views.iter())
                .map(|(v, r)| masks::resample(&v.mask, r.robot_mask.width(), r.robot_mask.height()))
                .collect();
            masks_collide(&fg, &true_obstacle_set)
        })
        .count();
    let query_collisions_true_robot = rendered_views
        .iter()
        .filter(|views| {
            let robot: Vec<BitMask> = views.iter().map(|r| r.robot_mask.clone()).collect();
            masks_collide(&robot, &vrm_obstacle_set)
        })
        .count();
    let solvable: Vec<bool> =
        (0..args.pairs).into_par_iter().map(|p| grid.connected(&poses[2 * p], &poses[2 * p + 1])).collect();
    timings.insert("queries", elapsed_ms(started));
    let started = Instant::now();
    let ik = ik_report(&state, &frames, args.ik_k)?;
    timings.insert("ik", elapsed_ms(started));

    let mode = state.options().validation;
    let judge = Judge { sim: &sim, roadmap, poses: &poses, solvable: &solvable, quiet: ctx.quiet };
    let started = Instant::now();
    let mut planners = Vec::new();
    for name in &args.local_planners {
        let resolved = if name == AUTO_VALIDATOR { safest_validator_name(roadmap) } else { name.as_str() };
        let outcomes = if name == "gold" {
            let gold = Gold { sim: &sim };
            judge.pairs(name, &state.planner(&gold, mode), &images)?
        } else {
            state.with_validator(Some(resolved), |validator| {
                judge.pairs(name, &state.planner(validator, mode), &images)
            })??
        };
        let mut report = planner_report(name, outcomes);
        if name == AUTO_VALIDATOR {
            report.resolved = Some(resolved.to_string());
        }
        planners.push(report);
    }
    timings.insert("plans", elapsed_ms(started));
    if let Some(path) = &args.ompl_log {
        ompl::write_plan_log(path, args, &sim, roadmap.len(), &poses, &planners)?;
    }

    Ok(Report {
        format: format.map(str::to_string),
        scenario: sim.scenario().name.clone(),
        samples: args.samples,
        seed: args.seed,
        metric: args.metric.to_string(),
        k: args.k,
        cameras: sim.camera_names(),
        images: codec.describe(),
        noise_sigma: sim.scenario().noise_sigma,
        camera_sizes,
        working_sizes,
        foreground_thresholds,
        estimated_dof,
        dof: sim.dof(),
        residual_variance,
        dof_elbow,
        dof_mle,
        dimension_blur: roadmap.dimension().and_then(|d| d.blur),
        dimension_scales: roadmap.dimension().map(|d| d.scales.clone()).unwrap_or_default(),
        dimension_neighbour_shift: roadmap.dimension().and_then(|d| d.neighbour_shift),
        dimension_left_out_frames: roadmap.dimension().and_then(|d| d.left_out_frames),
        temporal_neighbours: roadmap.graph().index_window_share(args.k),
        sweep_radius_px: state.sweep().radius,
        margin_px: args.sweep.margin_px,
        joint_limits_declared: !args.no_joint_limits,
        colliding_nodes: roadmap.len() - checker.free_count(),
        missed_collisions: missed,
        false_collision_rate: if truly_free == 0 { 0.0 } else { false_collisions as f64 / truly_free as f64 },
        silhouette_false_collision_rate: if truly_free == 0 {
            0.0
        } else {
            silhouette_false_collisions as f64 / truly_free as f64
        },
        query_poses: poses.len(),
        query_false_collisions,
        query_silhouette_collisions,
        query_collisions_true_obstacles,
        query_collisions_true_robot,
        camera_masks,
        obstacle_iou,
        obstacle_recall,
        obstacle_excess,
        grid_cells: grid.dims().to_vec(),
        grid_components: grid.components(),
        pairs: args.pairs,
        solvable: solvable.iter().filter(|&&s| s).count(),
        planners,
        ik,
        timings_ms: timings,
    })
}

/// Visual IK on `frames` (query poses with their true joints): the largest joint error of
/// each pose's estimate; `None` when the roadmap has no joints.
fn ik_report(state: &PlanState, frames: &[FrameSet], k: usize) -> anyhow::Result<Option<IkReport>> {
    anyhow::ensure!(k > 0, "--ik-k must be at least 1");
    let located = state.locate(frames, k, "query poses")?;
    let mut errors: Vec<f64> = located.iter().filter_map(|(_, r)| r.max_error_deg).collect();
    if errors.is_empty() {
        return Ok(None);
    }
    errors.sort_by(f64::total_cmp);
    let at = |p: f64| errors[((errors.len() - 1) as f64 * p).round() as usize];
    Ok(Some(IkReport {
        k,
        poses: errors.len(),
        median_max_error_deg: at(0.5),
        p90_max_error_deg: at(0.9),
        max_error_deg: errors[errors.len() - 1],
    }))
}

/// The `--formats` matrix: one row per format.
fn print_matrix(reports: &[Report]) -> anyhow::Result<()> {
    print_line("== matrix ==")?;
    let names: Vec<&str> =
        reports.first().map(|r| r.planners.iter().map(|p| p.local_planner.as_str()).collect()).unwrap_or_default();
    let mut header = format!(
        "{:<22} {:>5} {:>6} {:>8} {:>13} {:>9} {:>8} {:>8}",
        "format", "DOF", "MLE", "temporal", "false col/sil", "queries", "IK med", "solvable"
    );
    for n in &names {
        header.push_str(&format!(" {:>15}", format!("{n} found/free")));
    }
    print_line(&header)?;
    for r in reports {
        let dof = format!("{}/{}", r.estimated_dof.map_or("-".to_string(), |d| d.to_string()), r.dof);
        let ik = r.ik.as_ref().map_or("-".to_string(), |ik| format!("{:.1}°", ik.median_max_error_deg));
        let mle = r.dof_mle.map_or("-".to_string(), |m| format!("{m:.2}"));
        let temporal = r.temporal_neighbours.map_or("-".to_string(), |t| format!("{:.1}%", 100.0 * t));
        let mut line = format!(
            "{:<22} {:>5} {:>6} {:>8} {:>13} {:>9} {:>8} {:>8}",
            r.format.as_deref().unwrap_or(""),
            dof,
            mle,
            temporal,
            format!("{:.1}/{:.1}%", 100.0 * r.false_collision_rate, 100.0 * r.silhouette_false_collision_rate),
            format!("{}/{}", r.query_false_collisions, r.query_silhouette_collisions),
            ik,
            r.solvable
        );
        for p in &r.planners {
            line.push_str(&format!(" {:>15}", format!("{}/{}", p.found_solvable, p.collision_free)));
        }
        print_line(&line)?;
    }
    Ok(())
}

/// Plans every pair with one planner and judges the paths by the gold standard.
struct Judge<'a> {
    sim: &'a Simulator,
    roadmap: &'a Roadmap,
    poses: &'a [Vec<f64>],
    solvable: &'a [bool],
    quiet: bool,
}

impl Judge<'_> {
    fn pairs(&self, name: &str, planner: &Planner<'_>, images: &[PoseImage]) -> anyhow::Result<Vec<PairOutcome>> {
        let pairs = self.solvable.len();
        let bar = crate::progress::bar(self.quiet, pairs as u64, &format!("plans ({name})"));
        let mut cache = EdgeCache::new();
        let mut outcomes = Vec::with_capacity(pairs);
        for p in 0..pairs {
            let t = Instant::now();
            let plan = planner.plan_poses(&images[2 * p], &images[2 * p + 1], &mut cache)?;
            let plan_ms = elapsed_ms(t);
            let (mut unsafe_edges_at, mut colliding_nodes, mut joint_length, mut path_joints) =
                (Vec::new(), 0, 0.0, Vec::new());
            if plan.status == PlanStatus::Found {
                let mut chain: Vec<&[f64]> = vec![&self.poses[2 * p]];
                for &n in &plan.path {
                    let q = self.roadmap.nodes()[n].joints.as_deref().context("roadmap node without joints")?;
                    colliding_nodes += usize::from(self.sim.collides(q));
                    chain.push(q);
                }
                chain.push(&self.poses[2 * p + 1]);
                joint_length = chain.windows(2).map(|w| ompl::joint_step(self.sim, w[0], w[1])).sum();
                unsafe_edges_at = (0..chain.len() - 1)
                    .filter(|&e| !self.sim.edge_is_safe(chain[e], chain[e + 1], GOLD_STEP))
                    .collect();
                path_joints = chain.iter().map(|q| q.to_vec()).collect();
            }
            outcomes.push(PairOutcome {
                pair: p,
                solvable: self.solvable[p],
                status: plan.status,
                path_nodes: plan.path.len(),
                cost: plan.cost,
                unsafe_edges: unsafe_edges_at.len(),
                unsafe_edges_at,
                joint_length,
                colliding_nodes,
                path_joints,
                edges_validated: plan.edges_validated,
                edges_rejected: plan.edges_rejected,
                searches: plan.searches,
                plan_ms,
            });
            bar.inc(1);
        }
        bar.finish_and_clear();
        Ok(outcomes)
    }
}

fn planner_report(name: &str, pairs: Vec<PairOutcome>) -> PlannerReport {
    let solvable = pairs.iter().filter(|p| p.solvable).count();
    let found_of =
        |f: &dyn Fn(&PairOutcome) -> bool| pairs.iter().filter(|p| p.status == PlanStatus::Found && f(p)).count();
    let found_solvable = found_of(&|p| p.solvable);
    let found_unsolvable = found_of(&|p| !p.solvable);
    let found = found_of(&|_| true);
    let collision_free = found_of(&|p| p.unsafe_edges == 0 && p.colliding_nodes == 0);
    let mut statuses = BTreeMap::new();
    for p in &pairs {
        *statuses.entry(p.status).or_insert(0) += 1;
    }
    PlannerReport {
        local_planner: name.to_string(),
        resolved: None,
        found_solvable,
        success_rate: if solvable == 0 { 0.0 } else { found_solvable as f64 / solvable as f64 },
        found_unsolvable,
        found,
        collision_free,
        collision_free_rate: if found == 0 { 1.0 } else { collision_free as f64 / found as f64 },
        statuses,
        mean_plan_ms: pairs.iter().map(|p| p.plan_ms).sum::<f64>() / pairs.len().max(1) as f64,
        pairs,
    }
}

fn print_text(r: &Report) -> anyhow::Result<()> {
    print_line(&format!(
        "{}: {} nodes ({} k={}, cameras [{}]), {} collide with the obstacles ({} missed in truth, false-collision rate {:.1} %)",
        r.scenario,
        r.samples,
        r.metric,
        r.k,
        r.cameras.join(", "),
        r.colliding_nodes,
        r.missed_collisions,
        100.0 * r.false_collision_rate
    ))?;
    print_line(&format!(
        "free poses called colliding: nodes {:.1} % (true silhouettes {:.1} %), starts and goals {} of {} (true silhouettes {})",
        100.0 * r.false_collision_rate,
        100.0 * r.silhouette_false_collision_rate,
        r.query_false_collisions,
        r.query_poses,
        r.query_silhouette_collisions
    ))?;
    print_line(&format!(
        "  of the starts and goals, colliding with the true obstacles {}, the true robot colliding with vrm's obstacles {}",
        r.query_collisions_true_obstacles, r.query_collisions_true_robot
    ))?;
    let list = |v: &[f64]| v.iter().map(|v| format!("{v:.3}")).collect::<Vec<_>>().join(", ");
    print_line(&format!(
        "obstacle masks: IoU with the true obstacle masks {}; true obstacle covered {}; pixels outside it {} of its area",
        list(&r.obstacle_iou),
        list(&r.obstacle_recall),
        list(&r.obstacle_excess)
    ))?;
    for c in &r.camera_masks {
        print_line(&format!(
            "foreground of {} on {} query images: IoU with the true robot mask mean {:.3}, min {:.3}; shadow pixels called robot {}",
            c.camera,
            c.images,
            c.iou_mean,
            c.iou_min,
            c.shadow_called_foreground.map_or("- (no shadow)".to_string(), |f| format!("{:.1} % of {}", 100.0 * f, c.shadow_pixels))
        ))?;
    }
    let sizes = |v: &[[u32; 2]]| v.iter().map(|[w, h]| format!("{w}x{h}")).collect::<Vec<_>>().join(", ");
    print_line(&format!(
        "images {} (noise σ {}), cameras {} worked at {} (foreground threshold {}); estimated DOF {} (the scenario has {})",
        r.images,
        r.noise_sigma,
        sizes(&r.camera_sizes),
        sizes(&r.working_sizes),
        r.foreground_thresholds.iter().map(u16::to_string).collect::<Vec<_>>().join(", "),
        r.estimated_dof.map_or("-".to_string(), |d| d.to_string()),
        r.dof
    ))?;
    let scree: Vec<String> = r.residual_variance.iter().take(6).map(|v| format!("{v:.3}")).collect();
    print_line(&format!(
        "DOF estimators: scree r(d) {} (threshold {}{}), elbow {}, maximum likelihood {}",
        scree.join(" "),
        vrm_core::dimension::DEFAULT_DOF_THRESHOLD,
        r.dimension_blur.map_or_else(String::new, |b| format!(", read at blur {b}")),
        r.dof_elbow.map_or("-".to_string(), |d| d.to_string()),
        r.dof_mle.map_or("-".to_string(), |m| format!("{m:.2}"))
    ))?;
    if let Some(share) = r.temporal_neighbours {
        print_line(&format!(
            "k-NN lists: {:.1} % of the entries are a node's {} frames before or after it{}",
            100.0 * share,
            r.k,
            r.dimension_left_out_frames.map_or_else(String::new, |f| format!(
                "; the DOF estimate's neighbourhoods left out {f:.0} frames around each node"
            ))
        ))?;
    }
    print_line(&format!(
        "reference grid {:?} cells, {} components; {} of {} random pairs solvable in truth; stroke radius {:.2} px",
        r.grid_cells, r.grid_components, r.solvable, r.pairs, r.sweep_radius_px
    ))?;
    if let Some(ik) = &r.ik {
        print_line(&format!(
            "visual IK (k={}) on {} query poses: largest joint error median {:.2}°, 90 % {:.2}°, max {:.2}°",
            ik.k, ik.poses, ik.median_max_error_deg, ik.p90_max_error_deg, ik.max_error_deg
        ))?;
    }
    print_line("local planner   success (solvable)   found unsolvable   collision-free paths   mean plan")?;
    for p in &r.planners {
        let name = match &p.resolved {
            Some(r) => format!("{} ({r})", p.local_planner),
            None => p.local_planner.clone(),
        };
        print_line(&format!(
            "{:<15} {:>3}/{:<3} = {:>5.1} %   {:>16}   {:>3}/{:<3} = {:>5.1} %   {:>7.1} ms",
            name,
            p.found_solvable,
            r.solvable,
            100.0 * p.success_rate,
            p.found_unsolvable,
            p.collision_free,
            p.found,
            100.0 * p.collision_free_rate,
            p.mean_plan_ms
        ))?;
    }
    Ok(())
}

/// `count` configurations that are free in truth, from a sample stream derived from
/// `seed` (so the pairs differ from the roadmap's frames).
fn free_poses(sim: &Simulator, count: usize, seed: u64) -> anyhow::Result<Vec<Vec<f64>>> {
    let draw = count.saturating_mul(200).max(1000);
    let poses: Vec<Vec<f64>> = sim
        .sample_configurations(draw, seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0x000e_7a19_a125)
        .into_iter()
        .filter(|q| !sim.collides(q) && sim.robot().above_floor(q))
        .take(count)
        .collect();
    anyhow::ensure!(
        poses.len() == count,
        "scenario {}: only {} free poses in {draw} samples",
        sim.scenario().name,
        poses.len()
    );
    Ok(poses)
}

/// The simulator's gold standard as a local planner: an edge is safe when every pose
/// interpolated in joint space at 1° between the two nodes' recorded joints is free
/// (attachment edges: from the pose's recorded joints).
struct Gold<'a> {
    sim: &'a Simulator,
}

impl MotionValidator for Gold<'_> {
    fn name(&self) -> &str {
        "gold"
    }

    fn swept(&self, _roadmap: &Roadmap, _u: usize, _v: usize, _out: &mut [BitMask]) -> Result<(), PlanError> {
        Err(PlanError::NoSweptImage { validator: "gold".into() })
    }

    fn is_safe(&self, roadmap: &Roadmap, _obstacles: &ObstacleSet, u: usize, v: usize) -> Result<bool, PlanError> {
        check_node(roadmap, u)?;
        check_node(roadmap, v)?;
        let missing = PlanError::Missing { validator: "gold", what: "joint states" };
        match (&roadmap.nodes()[u].joints, &roadmap.nodes()[v].joints) {
            (Some(a), Some(b)) => Ok(self.sim.edge_is_safe(a, b, GOLD_STEP)),
            _ => Err(missing),
        }
    }

    fn pose_edge_is_safe(
        &self,
        roadmap: &Roadmap,
        obstacles: &ObstacleSet,
        pose: &PoseImage,
        node: usize,
    ) -> Result<bool, PlanError> {
        check_node(roadmap, node)?;
        match (&pose.joints, &roadmap.nodes()[node].joints) {
            (Some(a), Some(b)) => Ok(self.sim.edge_is_safe(a, b, GOLD_STEP)),
            _ => {
                // Without joints, the superimposition of the two images.
                let mut out = swept_buffers(roadmap);
                self.swept_to_pose(roadmap, pose, node, &mut out)?;
                Ok(edge_is_safe(&out, obstacles))
            }
        }
    }
}
