//! Plans between random start and goal images on a simulated scenario with obstacles
//! (`vrm eval plan`): a roadmap built from simulated images (the same pipeline as
//! `vrm simulate` + `vrm build`, in memory), the scenario's obstacles placed, random free
//! start and goal poses drawn, rendered, and planned between as images with each local
//! planner. Per local planner: the success rate on the pairs a joint-space reference
//! planner on the true geometry can join ([`vrm_sim::JointGrid`]), and the fraction of
//! returned paths that are collision-free by the gold standard (every edge, attachment
//! edges from the true start and to the true goal included, interpolated in joint space at
//! 1°). Beside them: the masks against the true ones, false collisions against the
//! silhouette test's own limit, the DOF estimate and visual IK.

use std::collections::BTreeMap;
use std::time::Instant;

use rayon::prelude::*;
use vrm_core::dimension::{estimate_dof, DofRule, Scree};
use vrm_core::features::Metric;
use vrm_core::plan::{
    masks_collide, safest_validator_name, validator_by_name, EdgeCache, ObstacleSet, PlanStatus, Planner, PoseImage,
    SweepOptions, Validation, AUTO_VALIDATOR, VALIDATOR_NAMES,
};
use vrm_core::preprocess::ProcessedFrameSet;
use vrm_core::roadmap::{BuildOptions, DimensionWindow, Roadmap};
use vrm_core::{BitMask, FrameSet, RgbImage};
use vrm_pipeline::{elapsed_ms, PlanState, ServiceOptions, SweepSettings};
use vrm_sim::{JointGrid, RenderedView, Scenario, Scene, SimFrame, Simulator};

use crate::error::ensure;
use crate::gold::{fraction, free_poses, joint_step, limited_joints, Gold, GOLD, GOLD_STEP, GOLD_SUMMARY};
use crate::{masks, source, Codec, EvalError, Progress};

/// The names [`Options::local_planners`] takes beyond the registry's
/// ([`LOCAL_PLANNERS`](vrm_core::plan::LOCAL_PLANNERS)), with what each is.
pub const EXTRA: [(&str, &str); 2] =
    [(AUTO_VALIDATOR, "the one `vrm plan` picks on the roadmap, reported with its pick"), (GOLD, GOLD_SUMMARY)];

/// What [`evaluate`] runs.
#[derive(Clone, Debug)]
pub struct Options {
    /// The scenario, with any change of look, motion, noise or resolution already made.
    pub scenario: Scenario,
    /// What the scenario was given as (a built-in name or a file), for the OMPL log's pairs.
    pub scenario_given: String,
    /// The camera format's name when the report is a row of a matrix.
    pub format: Option<String>,
    /// Roadmap nodes (simulated frame sets).
    pub samples: usize,
    /// Random start/goal pairs.
    pub pairs: usize,
    /// Seed of the roadmap's frames; the pairs use a stream derived from it.
    pub seed: u64,
    /// The roadmap's metric.
    pub metric: Metric,
    /// Neighbours per node, and nodes the start and goal are attached to.
    pub k: usize,
    /// The local planners to compare: the names of [`validator_by_name`], `auto` (the one
    /// `vrm plan` picks, reported with its pick) and `gold` (the gold standard on the
    /// nodes' recorded joints: the best the roadmap allows).
    pub local_planners: Vec<String>,
    /// Every image through a JPEG encode at this quality and the decode `vrm build` does;
    /// `None`: the scenario's look's quality when it declares one, else the rendered pixels.
    pub jpeg_quality: Option<u8>,
    /// The foreground's cast-shadow test (off: pixels of the background's colour, darker,
    /// stay foreground).
    pub shadow_test: bool,
    /// Cell size of the reference planner's joint-space grid, degrees.
    pub grid_deg: f64,
    /// The local planners' sweep.
    pub sweep: SweepSettings,
    /// Tell the image local planners which joints have limits, as a URDF's limit tags would.
    pub joint_limits: bool,
    /// Lazy or eager edge validation.
    pub validation: Validation,
    /// Nearest nodes of each query pose for visual IK.
    pub ik_k: usize,
    /// The blurs the DOF estimate reads the scree at; `None`: the build's.
    pub dimension_blurs: Option<Vec<f64>>,
    /// A blur counts in the DOF estimate up to this many neighbour shifts; `None`: the build's.
    pub dimension_blur_cap: Option<f64>,
    /// The DOF estimate's neighbourhoods on a video.
    pub dimension_window: DimensionWindow,
    /// Mask pictures of this many query poses (0: none; see [`masks::pictures`]).
    pub mask_pictures: usize,
}

impl Options {
    /// The defaults of `vrm eval plan` on `scenario`: 5,000 nodes, 50 pairs, seed 1, RP L2
    /// with k = 10, the paper's four local planners, visual ITP and the gold standard.
    pub fn new(scenario: Scenario) -> Self {
        Self {
            scenario_given: scenario.name.clone(),
            scenario,
            format: None,
            samples: 5000,
            pairs: 50,
            seed: 1,
            metric: Metric::RpL2,
            k: 10,
            local_planners: ["none", "lts", "itp", "jnst", "vitp", GOLD].map(String::from).to_vec(),
            jpeg_quality: None,
            shadow_test: true,
            grid_deg: 3.0,
            sweep: SweepSettings::default(),
            joint_limits: true,
            validation: Validation::Lazy,
            ik_k: 6,
            dimension_blurs: None,
            dimension_blur_cap: None,
            dimension_window: DimensionWindow::default(),
            mask_pictures: 0,
        }
    }
}

/// What [`evaluate`] returns: the report, and what it was made of for a caller that shows
/// or logs more of it.
pub struct Evaluation {
    /// The report.
    pub report: Report,
    /// The roadmap with the obstacles applied.
    pub state: PlanState,
    /// The simulator of the scenario.
    pub sim: Simulator,
    /// The query poses: pair `p` plans from pose `2p` to pose `2p + 1`.
    pub poses: Vec<Vec<f64>>,
    /// The mask pictures asked for ([`Options::mask_pictures`]), by file name.
    pub pictures: Vec<(String, RgbImage)>,
}

/// One start/goal pair planned with one local planner, judged by the ground truth.
#[derive(Debug, serde::Serialize)]
pub struct PairOutcome {
    /// The pair (its start is query pose `2·pair`, its goal `2·pair + 1`).
    pub pair: usize,
    /// Whether the reference planner joins the pair.
    pub solvable: bool,
    /// How the plan ended.
    pub status: PlanStatus,
    /// Roadmap nodes on the path.
    pub path_nodes: usize,
    /// The path's cost under the roadmap's metric.
    pub cost: f64,
    /// Edges of the path (attachment edges included) the gold standard rejects.
    pub unsafe_edges: usize,
    /// Their places along the path: 0 = the start's attachment edge, `path_nodes` = the goal's.
    pub unsafe_edges_at: Vec<usize>,
    /// Length of the path in joint space, radians (true start, nodes, true goal; each
    /// step the shortest way round): 0 unless found.
    pub joint_length: f64,
    /// Path nodes that collide in truth.
    pub colliding_nodes: usize,
    /// The joints along a found path (empty otherwise): the start pose, each path node's
    /// recorded joints, the goal pose; so a reader can check the path on its own.
    pub path_joints: Vec<Vec<f64>>,
    /// Roadmap edges validated.
    pub edges_validated: usize,
    /// Roadmap edges the local planner refused.
    pub edges_rejected: usize,
    /// Graph searches run.
    pub searches: usize,
    /// Planning time, milliseconds.
    pub plan_ms: f64,
}

/// One local planner over every pair.
#[derive(Debug, serde::Serialize)]
pub struct PlannerReport {
    /// The local planner as named (`auto` and `gold` included).
    pub local_planner: String,
    /// The local planner `auto` picked (`None` for a named one).
    pub resolved: Option<String>,
    /// Found paths among the solvable pairs.
    pub found_solvable: usize,
    /// `found_solvable / solvable`.
    pub success_rate: f64,
    /// Paths returned for pairs the reference planner cannot join.
    pub found_unsolvable: usize,
    /// Returned paths (all pairs).
    pub found: usize,
    /// Returned paths whose every node and edge is collision-free in truth.
    pub collision_free: usize,
    /// `collision_free / found` (1 when nothing was found).
    pub collision_free_rate: f64,
    /// Pairs by how their plan ended.
    pub statuses: BTreeMap<PlanStatus, usize>,
    /// Mean planning time per pair, milliseconds.
    pub mean_plan_ms: f64,
    /// Every pair's outcome.
    pub pairs: Vec<PairOutcome>,
}

/// Visual IK on the query poses (whose true joints are known).
#[derive(Debug, serde::Serialize)]
pub struct IkReport {
    /// Nodes on each pose's local chart.
    pub k: usize,
    /// Query poses located.
    pub poses: usize,
    /// The largest joint error of each pose's estimate, degrees: median, 90th percentile
    /// and largest over the poses.
    pub median_max_error_deg: f64,
    /// The 90th percentile of the poses' largest joint errors, degrees.
    pub p90_max_error_deg: f64,
    /// The largest joint error over the poses, degrees.
    pub max_error_deg: f64,
}

/// The evaluation of one scenario at one camera format: the roadmap, its masks against the
/// truth, and every local planner's plans.
#[derive(Debug, serde::Serialize)]
pub struct Report {
    /// The camera format's name, when the report is a row of a matrix ([`Options::format`]).
    pub format: Option<String>,
    /// The scenario's name.
    pub scenario: String,
    /// Roadmap nodes asked for (simulated frame sets).
    pub samples: usize,
    /// Seed of the roadmap's frames; the pairs use a stream derived from it.
    pub seed: u64,
    /// The roadmap's metric.
    pub metric: String,
    /// Neighbours per node, and nodes the start and goal are attached to.
    pub k: usize,
    /// The cameras, in view order.
    pub cameras: Vec<String>,
    /// How the images reached the pipeline (`rendered`, `jpeg q75`).
    pub images: String,
    /// Pixel noise of the rendering (standard deviation, 8-bit levels).
    pub noise_sigma: f64,
    /// Per camera: `[width, height]` of its images and of its working resolution.
    pub camera_sizes: Vec<[u32; 2]>,
    /// Per camera: `[width, height]` of its working resolution.
    pub working_sizes: Vec<[u32; 2]>,
    /// Per camera: its foreground threshold (raised above a JPEG's error at the quality
    /// the build estimated from the images).
    pub foreground_thresholds: Vec<u16>,
    /// The roadmap's estimated number of degrees of freedom (local-PCA scree) and the
    /// scenario's.
    pub estimated_dof: Option<usize>,
    /// The scenario's number of degrees of freedom.
    pub dof: usize,
    /// The scree behind `estimated_dof` (local-PCA residual variance for d = 1, 2, ...; the
    /// rule is the smallest d below 0.11), the scree's elbow, and Levina–Bickel's
    /// maximum-likelihood dimension: the three estimators compared in docs/results.md
    /// ("The DOF estimate across robots, camera formats and densities").
    pub residual_variance: Vec<f64>,
    /// The DOF at the scree's elbow.
    pub dof_elbow: Option<usize>,
    /// Levina–Bickel's maximum-likelihood dimension.
    pub dof_mle: Option<f64>,
    /// The blur (σ as a fraction of each view's longer side) the estimate was read at, and
    /// every blur's scree: the margins of the estimate.
    pub dimension_blur: Option<f64>,
    /// Every blur's scree.
    pub dimension_scales: Vec<vrm_core::roadmap::DimensionScale>,
    /// How far the outline moves between a node and its neighbours (fraction of the views'
    /// longer side): what the blur is matched to.
    pub dimension_neighbour_shift: Option<f64>,
    /// The frames the estimate's neighbourhoods left out on average (a video: each point's
    /// own pass of the motion), and the share of the graph's k-NN entries that are a node's
    /// own `k` frames before or after it.
    pub dimension_left_out_frames: Option<f64>,
    /// The share of the graph's k-NN entries that are a node's own `k` frames before or after it.
    pub temporal_neighbours: Option<f64>,
    /// The stroke radius of the swept images, pixels.
    pub sweep_radius_px: f32,
    /// Pixels the obstacle masks are grown by.
    pub margin_px: u32,
    /// Whether the image local planners were told which joints have limits.
    pub joint_limits_declared: bool,
    /// Roadmap nodes whose images overlap the obstacles in every view.
    pub colliding_nodes: usize,
    /// Nodes called free that collide in truth (the Visual Collision Theorem says 0).
    pub missed_collisions: usize,
    /// Truly free nodes called colliding, as a fraction of the truly free nodes.
    pub false_collision_rate: f64,
    /// Truly free nodes whose true silhouettes overlap the true obstacles in every view, as
    /// a fraction of the truly free nodes: the silhouette test's own limit.
    pub silhouette_false_collision_rate: f64,
    /// Start and goal poses (all free in truth), those vrm calls colliding (a plan refuses
    /// them as `start_in_collision` / `goal_in_collision`) and those whose true silhouettes
    /// overlap the true obstacles in every view.
    pub query_poses: usize,
    /// Query poses vrm calls colliding.
    pub query_false_collisions: usize,
    /// Query poses whose true silhouettes overlap the true obstacles in every view.
    pub query_silhouette_collisions: usize,
    /// The query poses called colliding by the overlap test at the cameras' resolution
    /// with one side's masks taken from the truth: vrm's foregrounds against the true
    /// obstacles, and the true robot against vrm's obstacle masks (neither grown by the
    /// margin), to tell which masks make the false collisions.
    pub query_collisions_true_obstacles: usize,
    /// The true robot against vrm's obstacle masks.
    pub query_collisions_true_robot: usize,
    /// Per camera, the query poses' foreground masks against the true robot masks.
    pub camera_masks: Vec<masks::CameraMasks>,
    /// Per camera, the obstacle mask's IoU with the true obstacle mask (at the camera's
    /// resolution; the obstacle mask is grown by the sweep margin later, not here).
    pub obstacle_iou: Vec<f64>,
    /// Per camera, the fraction of the true obstacle's pixels the obstacle mask covers, and
    /// the mask's pixels outside the true obstacle as a fraction of the true obstacle's.
    pub obstacle_recall: Vec<f64>,
    /// Per camera, the obstacle mask's pixels outside the true obstacle, as a fraction of the true obstacle's.
    pub obstacle_excess: Vec<f64>,
    /// Cells per joint of the reference planner's grid.
    pub grid_cells: Vec<usize>,
    /// Connected components of the reference grid's free cells.
    pub grid_components: usize,
    /// Random start/goal pairs.
    pub pairs: usize,
    /// Pairs the reference planner joins.
    pub solvable: usize,
    /// Per local planner, in the order asked for.
    pub planners: Vec<PlannerReport>,
    /// Visual IK on the start and goal poses.
    pub ik: Option<IkReport>,
    /// Time per stage, milliseconds.
    pub timings_ms: BTreeMap<&'static str, f64>,
}

/// Evaluates planning on `options.scenario` (see the [module docs](self)); the builds'
/// and the plans' progress to `progress`.
pub fn evaluate(options: &Options, progress: &dyn Progress) -> Result<Evaluation, EvalError> {
    ensure(options.k > 0, "k", "must be at least 1")?;
    ensure(options.pairs > 0, "pairs", "must be at least 1")?;
    ensure(options.samples >= 2, "samples", "must be at least 2")?;
    ensure(options.ik_k > 0, "ik_k", "must be at least 1")?;
    for name in &options.local_planners {
        if !(name == GOLD || name == AUTO_VALIDATOR || validator_by_name(name, SweepOptions::default()).is_some()) {
            let known = VALIDATOR_NAMES.iter().chain(EXTRA.iter().map(|(name, _)| name));
            return Err(EvalError::UnknownPlanner {
                name: name.clone(),
                known: known.copied().collect::<Vec<_>>().join(", "),
            });
        }
    }
    let codec = options
        .jpeg_quality
        .or(options.scenario.jpeg_quality())
        .map_or(Codec::Rendered, |quality| Codec::Jpeg { quality });
    let sim = Simulator::new(options.scenario.clone())?;
    if sim.obstacles().is_empty() {
        return Err(EvalError::NoObstacles { scenario: sim.scenario().name.clone() });
    }
    let mut timings = BTreeMap::new();

    // The roadmap, as `vrm simulate --background` + `vrm build --background`.
    let started = Instant::now();
    // Every blur's scree is reported (docs/results.md, "The DOF estimate", reads them all).
    let mut build = BuildOptions {
        metric: options.metric,
        k: options.k,
        dimension_uncounted: true,
        dimension_window: options.dimension_window,
        ..BuildOptions::default()
    };
    if let Some(blurs) = &options.dimension_blurs {
        build.dimension_blurs.clone_from(blurs);
    }
    if let Some(cap) = options.dimension_blur_cap {
        ensure(cap.is_finite() && cap >= 0.0, "dimension_blur_cap", "must be a number of shifts ≥ 0")?;
        build.dimension_blur_cap = cap;
    }
    let shadow = vrm_core::preprocess::ShadowParams { enabled: options.shadow_test, ..Default::default() };
    let roadmap = source::roadmap_through(progress, &sim, options.samples, options.seed, build, codec, shadow)?;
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
    let limited_joints = if options.joint_limits { limited_joints(&sim) } else { Vec::new() };
    let service_options = ServiceOptions {
        local_planner: "lts".into(),
        sweep: options.sweep,
        limited_joints,
        k: options.k,
        validation: options.validation,
    };
    let mut state = PlanState::new(roadmap, service_options)?;
    let obstacle_scene = codec.frame_set(source::obstacle_scene(&sim))?;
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
    let spinner = progress.task("reference grid", None);
    let grid = JointGrid::new(&sim, options.grid_deg.to_radians())?;
    drop(spinner);
    timings.insert("reference_grid", elapsed_ms(started));

    // Start and goal poses: free in truth, rendered and preprocessed like any query.
    let started = Instant::now();
    let poses = free_poses(&sim, 2 * options.pairs, options.seed)?;
    let joint_names = sim.joint_names();
    let pre = state.preprocessor();
    let foreground_thresholds: Vec<u16> =
        roadmap.params().cameras.iter().filter_map(|c| pre.foreground_threshold(&c.name)).collect();
    let rendered: Vec<SimFrame> = poses
        .par_iter()
        .enumerate()
        .map(|(i, q)| sim.render_frame(i, q.clone(), options.seed ^ 0x05ee_d0f9_a125))
        .collect();
    let frames: Vec<FrameSet> = rendered
        .par_iter()
        .map(|frame| codec.frame_set(frame.to_frame_set(sim.frame_time_ns(0, frame.index), &joint_names)))
        .collect::<Result<_, EvalError>>()?;
    let processed: Vec<ProcessedFrameSet> = frames
        .par_iter()
        .enumerate()
        .map(|(pose, fs)| pre.process(fs).map_err(|source| EvalError::Preprocess { pose, source }))
        .collect::<Result<_, EvalError>>()?;
    let names: Vec<String> = (0..processed.len()).map(|i| format!("query pose {i}")).collect();
    let images = state.pose_images(&processed, &names, options.k)?;
    let rendered_views: Vec<Vec<RenderedView>> = rendered.into_iter().map(|f| f.views).collect();
    let camera_masks = masks::compare(&processed, &rendered_views);
    let pictures = if options.mask_pictures > 0 {
        masks::pictures(
            options.mask_pictures,
            &processed,
            &rendered_views,
            checker.obstacles().masks(),
            &true_obstacles,
        )
    } else {
        Vec::new()
    };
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
        (0..options.pairs).into_par_iter().map(|p| grid.connected(&poses[2 * p], &poses[2 * p + 1])).collect();
    timings.insert("queries", elapsed_ms(started));
    let started = Instant::now();
    let ik = ik_report(&state, &frames, options.ik_k)?;
    timings.insert("ik", elapsed_ms(started));

    let mode = state.options().validation;
    let judge = Judge { sim: &sim, roadmap, poses: &poses, solvable: &solvable, progress };
    let started = Instant::now();
    let mut planners = Vec::new();
    for name in &options.local_planners {
        let resolved = if name == AUTO_VALIDATOR { safest_validator_name(roadmap) } else { name.as_str() };
        let outcomes = if name == GOLD {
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

    let report = Report {
        format: options.format.clone(),
        scenario: sim.scenario().name.clone(),
        samples: options.samples,
        seed: options.seed,
        metric: options.metric.to_string(),
        k: options.k,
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
        temporal_neighbours: roadmap.graph().index_window_share(options.k),
        sweep_radius_px: state.sweep().radius,
        margin_px: options.sweep.margin_px,
        joint_limits_declared: options.joint_limits,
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
        pairs: options.pairs,
        solvable: solvable.iter().filter(|&&s| s).count(),
        planners,
        ik,
        timings_ms: timings,
    };
    Ok(Evaluation { report, state, sim, poses, pictures })
}

/// Visual IK on `frames` (query poses with their true joints): the largest joint error of
/// each pose's estimate; `None` when the roadmap has no joints.
fn ik_report(state: &PlanState, frames: &[FrameSet], k: usize) -> Result<Option<IkReport>, EvalError> {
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

/// Plans every pair with one planner and judges the paths by the gold standard.
struct Judge<'a> {
    sim: &'a Simulator,
    roadmap: &'a Roadmap,
    poses: &'a [Vec<f64>],
    solvable: &'a [bool],
    progress: &'a dyn Progress,
}

impl Judge<'_> {
    fn pairs(&self, name: &str, planner: &Planner<'_>, images: &[PoseImage]) -> Result<Vec<PairOutcome>, EvalError> {
        let pairs = self.solvable.len();
        let bar = self.progress.task(&format!("plans ({name})"), Some(pairs as u64));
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
                    let q = self.roadmap.nodes()[n].joints.as_deref().ok_or(EvalError::MissingJoints { node: n })?;
                    colliding_nodes += usize::from(self.sim.collides(q));
                    chain.push(q);
                }
                chain.push(&self.poses[2 * p + 1]);
                joint_length = chain.windows(2).map(|w| joint_step(self.sim, w[0], w[1])).sum();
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
            bar.advance(1);
        }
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
        success_rate: fraction(found_solvable, solvable),
        found_unsolvable,
        found,
        collision_free,
        collision_free_rate: if found == 0 { 1.0 } else { collision_free as f64 / found as f64 },
        statuses,
        mean_plan_ms: pairs.iter().map(|p| p.plan_ms).sum::<f64>() / pairs.len().max(1) as f64,
        pairs,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(pair: usize, solvable: bool, status: PlanStatus, unsafe_edges: usize, plan_ms: f64) -> PairOutcome {
        PairOutcome {
            pair,
            solvable,
            status,
            path_nodes: 3,
            cost: 1.0,
            unsafe_edges,
            unsafe_edges_at: (0..unsafe_edges).collect(),
            joint_length: 0.5,
            colliding_nodes: 0,
            path_joints: Vec::new(),
            edges_validated: 4,
            edges_rejected: 1,
            searches: 2,
            plan_ms,
        }
    }

    #[test]
    fn a_planner_report_counts_success_on_solvable_pairs_and_safety_on_found_paths() {
        // Five pairs: four solvable. Found: pairs 0, 1 (solvable; pair 1 with an unsafe
        // edge) and 4 (unsolvable in truth, a path anyway). Pair 2 has no path, pair 3's
        // start is refused.
        let pairs = vec![
            outcome(0, true, PlanStatus::Found, 0, 1.0),
            outcome(1, true, PlanStatus::Found, 1, 2.0),
            outcome(2, true, PlanStatus::NoPath, 0, 3.0),
            outcome(3, true, PlanStatus::StartInCollision, 0, 4.0),
            outcome(4, false, PlanStatus::Found, 0, 5.0),
        ];
        let r = planner_report("lts", pairs);
        assert_eq!(r.local_planner, "lts");
        assert_eq!(r.resolved, None);
        assert_eq!((r.found_solvable, r.found_unsolvable, r.found), (2, 1, 3));
        // 2 of the 4 solvable pairs.
        assert_eq!(r.success_rate, 0.5);
        // Pairs 0 and 4 are clean, pair 1 is not: 2 of 3 found paths.
        assert_eq!(r.collision_free, 2);
        assert!((r.collision_free_rate - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(r.statuses[&PlanStatus::Found], 3);
        assert_eq!(r.statuses[&PlanStatus::NoPath], 1);
        assert_eq!(r.statuses[&PlanStatus::StartInCollision], 1);
        assert_eq!(r.mean_plan_ms, 3.0);
        assert_eq!(r.pairs.len(), 5);
    }

    #[test]
    fn a_planner_with_nothing_found_is_reported_safe_and_unsuccessful() {
        let r = planner_report("itp", vec![outcome(0, true, PlanStatus::NoPath, 0, 1.0)]);
        assert_eq!((r.found, r.success_rate, r.collision_free_rate), (0, 0.0, 1.0));
        let r = planner_report("itp", Vec::new());
        assert_eq!((r.success_rate, r.collision_free_rate, r.mean_plan_ms), (0.0, 1.0, 0.0));
    }

    #[test]
    fn unknown_planners_and_bad_options_are_refused_before_any_work() {
        let scenario = Scenario::builtin("planar2").unwrap();
        let mut options = Options::new(scenario.clone());
        options.local_planners = vec!["lts".into(), "rrt".into()];
        let err = evaluate(&options, &crate::Silent).err().unwrap();
        assert!(matches!(&err, EvalError::UnknownPlanner { name, .. } if name == "rrt"), "{err}");
        assert!(err.to_string().contains("auto, gold"), "{err}");
        let options = Options { pairs: 0, ..Options::new(scenario) };
        let err = evaluate(&options, &crate::Silent).err().unwrap();
        assert!(matches!(err, EvalError::Option { option: "pairs", .. }), "{err}");
    }
}
