//! `vrm view`: a recording or a roadmap in the Rerun viewer — what only vrm knows about it:
//! each camera's foreground and obstacle masks, the roadmap as a 3-D manifold with the nodes
//! the obstacles remove in black, a planned path on the manifold and as each camera's image
//! sequence, the scree plot behind the DOF estimate (entity paths: `vrm_rerun`'s crate docs).
//!
//! A recording is built into a roadmap in memory first (the same pipeline as `vrm build`);
//! a roadmap file is shown as it is. Output: Rerun's own flags (`--save out.rrd`, `--spawn`
//! (the default), `--connect [URL]`, `--stdout`).

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context as _;
use vrm_core::features::Metric;
use vrm_core::preprocess::PreprocessConfig;
use vrm_core::roadmap::{BuildOptions, Roadmap};
use vrm_pipeline::{
    build_roadmap, BuildConfig, FrameSetSource as _, McapSource, Observers, PlanQuery, PlanResponse, PlanService, Pose,
    ServiceOptions,
};
use vrm_rerun::{paths, LogOptions, RerunObserver};

use crate::cmd::pipeline::BackgroundSource;
use crate::cmd::source::RecordingArgs;
use crate::cmd::Context;
use crate::output::print_line;
use crate::progress::ProgressObserver;

/// What `--local-planner` is for.
const LEAD: &str = "The local planner that checks the edges of a planned path";

/// Arguments of `vrm view`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A recording (MCAP; its roadmap is built in memory) or a roadmap file (from `vrm build`).
    pub input: PathBuf,
    /// A recording of the scene with the obstacles and without the robot (first frame set):
    /// the obstacle masks, and the nodes they remove in black.
    #[arg(long)]
    pub obstacles: Option<PathBuf>,
    /// The start image (a recording, frame set `--start-index`); with `--goal` the path
    /// is planned and shown.
    #[arg(long, requires = "goal")]
    pub start: Option<PathBuf>,
    /// Which frame set of `--start`.
    #[arg(long, default_value_t = 0)]
    pub start_index: usize,
    /// The goal image (a recording, frame set `--goal-index`).
    #[arg(long, requires = "start")]
    pub goal: Option<PathBuf>,
    /// Which frame set of `--goal`.
    #[arg(long, default_value_t = 0)]
    pub goal_index: usize,
    /// A plan to show (the JSON `vrm plan --json` prints) instead of planning one.
    #[arg(long, conflicts_with_all = ["start", "goal"])]
    pub plan: Option<PathBuf>,
    #[arg(
        long,
        default_value = "auto",
        help = crate::cmd::plan::local_planner_help(LEAD, &[crate::cmd::plan::AUTO]),
        long_help = crate::cmd::plan::local_planner_long_help(LEAD, &[crate::cmd::plan::AUTO])
    )]
    pub local_planner: String,
    /// Joints with limits (comma-separated, the roadmap's names): edges along which such a
    /// joint would turn more than half a turn are refused, as in `vrm plan`.
    #[arg(long, value_delimiter = ',')]
    pub limited_joints: Vec<String>,
    /// Building a recording's roadmap: the metric.
    #[arg(long, default_value = "rp-l2")]
    pub metric: Metric,
    /// Building a recording's roadmap: neighbours per node.
    #[arg(long, default_value_t = 10)]
    pub k: usize,
    /// Building a recording's roadmap: a recording of the empty scene, or `median`.
    #[arg(long, default_value = "median")]
    pub background: BackgroundSource,
    /// Images are logged for at most about this many frame sets or nodes (an even stride).
    #[arg(long, default_value_t = 300)]
    pub max_images: usize,
    #[command(flatten)]
    pub source: RecordingArgs,
    #[command(flatten)]
    pub style: vrm_rerun::RerunStyle,
    #[command(flatten)]
    pub rerun: vrm_rerun::rerun::clap::RerunArgs,
}

/// True when the file starts with the roadmap file magic (as `vrm inspect` tells them apart).
fn is_roadmap(path: &std::path::Path) -> bool {
    use std::io::Read as _;
    let mut magic = [0u8; 8];
    std::fs::File::open(path).and_then(|mut f| f.read_exact(&mut magic)).is_ok_and(|()| &magic == b"VRMROADM")
}

/// Runs `vrm view`.
pub fn run(ctx: &Context, args: &Args) -> anyhow::Result<()> {
    let plans = args.start.is_some() || args.plan.is_some();
    let (rec, _serve_guard) = args.rerun.init(vrm_rerun::APPLICATION_ID).context("opening the Rerun output")?;
    rec.send_recording_name(format!("vrm view {}", args.input.display())).context("naming the Rerun recording")?;
    let options = args.style.options(LogOptions { max_images: args.max_images, ..LogOptions::default() });
    let rerun = Arc::new(RerunObserver::new(rec, options, plans));
    let result = view(ctx, args, &rerun);
    // The stream is flushed and the .rrd completed even when the view failed half way.
    let finished = rerun.finish().context("writing the Rerun output");
    result.and(finished)
}

fn view(ctx: &Context, args: &Args, rerun: &Arc<RerunObserver>) -> anyhow::Result<()> {
    let roadmap = if is_roadmap(&args.input) {
        let roadmap = Roadmap::load(&args.input)?;
        rerun.log_roadmap(&roadmap, true)?;
        roadmap
    } else {
        let working = PreprocessConfig::default();
        let ingest = args.source.ingest_options()?.for_preprocess(&working);
        let mut source = McapSource::open(&args.input, ingest.clone())?;
        let preprocess = PreprocessConfig { links: source.info().link_colors.clone(), ..working };
        let config = BuildConfig {
            options: BuildOptions { metric: args.metric, k: args.k, ..BuildOptions::default() },
            preprocess,
        };
        let background = args.background.resolve(&ingest)?;
        let progress = ProgressObserver::new(ctx.quiet, source.progress().total_bytes, None);
        let observers = Observers::new().with(Arc::new(progress)).with(rerun.clone());
        build_roadmap(&mut source, background, &config, &observers)?.roadmap
    };
    let nodes = roadmap.len();
    let options = ServiceOptions {
        local_planner: args.local_planner.clone(),
        limited_joints: args.limited_joints.clone(),
        ..ServiceOptions::default()
    };
    let service = PlanService::new(roadmap, options)
        .with_context(|| format!("{}: the roadmap cannot answer plans", args.input.display()))?
        .with_observers(Observers::new().with(rerun.clone()));
    let planner = service.status();
    print_line(&format!("local planner {} ({})", planner.local_planner, planner.local_planner_reason))?;

    // One-shot query captures: the same tolerance, decoded at the roadmap's working size.
    let query_args =
        crate::cmd::source::QueryArgs { tolerance_ms: args.source.tolerance_ms, full_decode: args.source.full_decode };
    let queries = service.with_state(|s| query_args.ingest_options(s.roadmap()))?;
    if let Some(obstacles) = &args.obstacles {
        let scene = McapSource::read_nth(obstacles, 0, queries.clone())?;
        let update = service.set_obstacles(&scene, &obstacles.display().to_string())?;
        print_line(&format!("obstacles: {} of {nodes} nodes collide", update.colliding_nodes))?;
    }
    if let (Some(start), Some(goal)) = (&args.start, &args.goal) {
        let start_fs = McapSource::read_nth(start, args.start_index, queries.clone())?;
        let goal_fs = McapSource::read_nth(goal, args.goal_index, queries.clone())?;
        let response = service
            .plan(&PlanQuery::new(Pose::Images(start_fs), Pose::Images(goal_fs)))
            .with_context(|| format!("planning from {} to {}", start.display(), goal.display()))?;
        print_line(&format!("plan: {}, path of {} nodes", response.status.as_str(), response.path.len()))?;
    }
    if let Some(plan) = &args.plan {
        let text = std::fs::read_to_string(plan).with_context(|| format!("reading the plan {}", plan.display()))?;
        let response: PlanResponse = serde_json::from_str(&text)
            .with_context(|| format!("{}: not the JSON of `vrm plan --json`", plan.display()))?;
        let path: Vec<usize> = response.path.iter().map(|p| p.node).collect();
        service.with_state(|s| rerun.logger().log_path(s.roadmap(), &path)).with_context(|| {
            format!("{}: the plan does not fit the roadmap {}", plan.display(), args.input.display())
        })?;
        let rows = vec![
            ("plan".to_owned(), plan.display().to_string()),
            ("status".to_owned(), response.status.as_str().to_owned()),
            ("local planner".to_owned(), response.local_planner.clone()),
            ("cost".to_owned(), format!("{:.4}", response.cost)),
            ("path".to_owned(), format!("{} nodes", path.len())),
        ];
        rerun.logger().log_table(paths::STATS_PLAN, "Plan (from file)", &rows)?;
        print_line(&format!("plan {}: path of {} nodes", plan.display(), path.len()))?;
    }
    Ok(())
}
