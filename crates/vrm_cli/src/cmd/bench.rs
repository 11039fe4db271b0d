//! `vrm bench`: throughput of the pipeline's stages on this machine, measured, not asserted.
//!
//! - `render`: the simulator (images, masks and tracked points of every camera).
//! - `ingest`: a two-camera 100×100 PNG recording (the CRS A465 sample's format) read from
//!   memory: decode + sync + foreground masks, end to end.
//! - `plan`: on a simulated CRS A465 roadmap of `--nodes` nodes (two 100×100 views, rp-l2),
//!   or the one `--roadmap` names: the obstacle check of every node (full, and the
//!   incremental update after the obstacle moves); plan queries (featurise start and goal
//!   images, attach them, lazy validation, search) with the local planner `auto` picks and
//!   with each other one it could pick that the roadmap supports; locating the query
//!   images among the free nodes by the graph search against the scan; loading that
//!   roadmap from a file (`Roadmap::load`, which checks every checksum, and
//!   `Roadmap::open`, which leaves the colours to first use) and making the plan state of
//!   it, as a cold `vrm plan` does (file in the page cache); and, without `--roadmap`, ITP
//!   queries on a simulated planar3 roadmap of `--nodes` nodes (lazy validation with the
//!   incremental search).
//! - `insert`: live insertion through the plan service into the same CRS A465 roadmap
//!   (`--nodes`, or `--roadmap`), with its obstacles set: `--insert-frames` new rendered
//!   frame sets in batches of `--batch` (preprocess, features, the graph's growth beside
//!   the roadmap, then the write-locked commit and the new nodes' obstacle check), with a
//!   second thread planning between old nodes throughout (a plan every 50 ms); frame sets per second, each
//!   batch's time and how long plans were held, and the plans' latency meanwhile.
//! - `build`: `vrm build --metric rp-l2` end to end (median background, link colours from
//!   the recording's metadata, as the command's defaults) on a simulated recording of
//!   three 96×96 ROS 2 `sensor_msgs/msg/Image` rgb8 cameras (the CRS A465 with a third,
//!   oblique camera), `--build-frames` frame sets written to a temporary file first.

use std::io::Cursor;
use std::time::Instant;

use anyhow::Context as _;
use rayon::prelude::*;
use vrm_core::features::Metric;
use vrm_core::plan::{check_nodes, roadmap_supports, ObstacleSet, PlanStatus, PoseImage, ValidityChecker};
use vrm_core::preprocess::{BackgroundSet, PreprocessConfig, Preprocessor};
use vrm_core::roadmap::BuildOptions;
use vrm_core::{BitMask, FrameSet};
use vrm_mcap::writer::{ImageFormat, RecordingWriter, WriterOptions, RECORDING_METADATA};
use vrm_mcap::{FrameSetReader, IngestOptions};
use vrm_pipeline::{
    build_roadmap, elapsed_ms, Background, BuildConfig, FrameSetSource as _, InsertReport, McapSource, NoObserver,
    PlanQuery, PlanResponse, PlanService, PlanState, Pose, ServiceOptions,
};
use vrm_sim::{CameraSpec, Scenario, Simulator};

use vrm_eval::source as simulated;

use crate::cmd::Context;
use crate::output::{print_json, print_line};
use crate::progress::EvalProgress;

/// Arguments of `vrm bench`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Which stage to measure.
    #[arg(value_enum, default_value_t = Stage::All)]
    pub stage: Stage,
    /// Frame sets per measurement.
    #[arg(long, default_value_t = 4000)]
    pub frames: usize,
    /// Roadmap nodes for the `plan` stage.
    #[arg(long, default_value_t = 20_000)]
    pub nodes: usize,
    /// The `plan` stage's CRS A465 roadmap from a file (as `vrm simulate crs_a465` and
    /// `vrm build` make it) instead of one built for the run; only that roadmap is then
    /// measured (not the planar3 ITP queries).
    #[arg(long, value_name = "FILE")]
    pub roadmap: Option<std::path::PathBuf>,
    /// Frame sets inserted by the `insert` stage.
    #[arg(long, default_value_t = 640)]
    pub insert_frames: usize,
    /// Frame sets per insertion of the `insert` stage.
    #[arg(long, default_value_t = 64)]
    pub batch: usize,
    /// Frame sets of the `build` stage's recording.
    #[arg(long, default_value_t = 3000)]
    pub build_frames: usize,
    /// Plan queries (random free start/goal pairs) for the `plan` stage.
    #[arg(long, default_value_t = 20)]
    pub queries: usize,
    /// Local planners the `plan` stage times, in order (`auto`: the one `auto` picks on the
    /// roadmap); those the roadmap does not support are left out.
    #[arg(long, value_delimiter = ',', default_value = "auto,itp,vitp,lts")]
    pub local_planners: Vec<String>,
    /// Repetitions; the best is reported (least disturbed by other work on the machine).
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Print the results as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// A stage of the pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Stage {
    /// Every stage below.
    All,
    /// Simulated rendering (planar2, crs_a465).
    Render,
    /// Decode + sync + foreground masks of a two-camera PNG recording.
    Ingest,
    /// Obstacle checks and plan queries on a simulated CRS A465 roadmap.
    Plan,
    /// Live insertion into a simulated CRS A465 roadmap, with plans meanwhile.
    Insert,
    /// `vrm build --metric rp-l2` of a three-camera 96x96 ROS 2 rgb8 recording.
    Build,
}

#[derive(Debug, serde::Serialize)]
struct Measurement {
    name: String,
    frames: usize,
    threads: usize,
    best_per_s: f64,
    median_per_s: f64,
}

/// Runs `vrm bench`.
pub fn run(ctx: &Context, args: &Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.frames > 0, "--frames must be at least 1");
    anyhow::ensure!(args.repeat > 0, "--repeat must be at least 1");
    let mut results = Vec::new();
    if matches!(args.stage, Stage::All | Stage::Render) {
        for scenario in ["planar2", "crs_a465"] {
            let sim = Simulator::builtin(scenario)?;
            for parallel in [false, true] {
                let rates: Vec<f64> =
                    (0..args.repeat).map(|_| vrm_sim::render_throughput(&sim, args.frames, parallel)).collect();
                results.push(measurement(
                    format!("render {scenario} ({} views)", sim.camera_names().len()),
                    args.frames,
                    if parallel { rayon::current_num_threads() } else { 1 },
                    rates,
                ));
            }
        }
    }
    if matches!(args.stage, Stage::All | Stage::Ingest) {
        let (bytes, backgrounds) = crs_recording(args.frames)?;
        let rates = (0..args.repeat)
            .map(|_| ingest_rate(&bytes, &backgrounds, args.frames))
            .collect::<anyhow::Result<Vec<f64>>>()?;
        results.push(measurement(
            "ingest crs_a465 png 2x100x100 (decode+sync+masks)".into(),
            args.frames,
            rayon::current_num_threads(),
            rates,
        ));
    }
    let mut timings =
        if matches!(args.stage, Stage::All | Stage::Plan) { plan_timings(ctx, args)? } else { Vec::new() };
    if matches!(args.stage, Stage::All | Stage::Insert) {
        let (rate, latencies) = insert_timings(ctx, args)?;
        results.push(rate);
        timings.extend(latencies);
    }
    if matches!(args.stage, Stage::All | Stage::Build) {
        timings.extend(build_timings(args)?);
    }
    if args.json {
        return print_json(&serde_json::json!({ "throughput": results, "latency": timings }));
    }
    if cfg!(debug_assertions) {
        print_line("(a debug build: `cargo run --release -p vrm_cli -- bench` measures the real speed)")?;
    }
    for m in &results {
        print_line(&format!(
            "{:<52} {:>10.0} frame sets/s (best of {}, median {:.0}; {} frames, {} threads)",
            m.name, m.best_per_s, args.repeat, m.median_per_s, m.frames, m.threads
        ))?;
    }
    for t in &timings {
        print_line(&format!(
            "{:<52} {:>10.2} ms (median of {}, best {:.2}, worst {:.2}; {} threads)",
            t.name, t.median_ms, t.runs, t.best_ms, t.worst_ms, t.threads
        ))?;
    }
    Ok(())
}

#[derive(Debug, serde::Serialize)]
struct Latency {
    name: String,
    runs: usize,
    threads: usize,
    best_ms: f64,
    median_ms: f64,
    worst_ms: f64,
}

fn latency(name: String, mut ms: Vec<f64>) -> Latency {
    ms.sort_by(f64::total_cmp);
    Latency {
        name,
        runs: ms.len(),
        threads: rayon::current_num_threads(),
        best_ms: ms.first().copied().unwrap_or(0.0),
        median_ms: ms.get(ms.len() / 2).copied().unwrap_or(0.0),
        worst_ms: ms.last().copied().unwrap_or(0.0),
    }
}

/// Obstacle checks and plan queries on a simulated CRS A465 roadmap of `args.nodes` nodes
/// (or the one of `args.roadmap`).
fn plan_timings(ctx: &Context, args: &Args) -> anyhow::Result<Vec<Latency>> {
    anyhow::ensure!(args.nodes >= 2, "--nodes must be at least 2");
    anyhow::ensure!(args.queries > 0, "--queries must be at least 1");
    for name in &args.local_planners {
        anyhow::ensure!(
            name == "auto" || vrm_core::plan::LOCAL_PLANNERS.iter().any(|p| p.name == name),
            "--local-planners: no local planner is called {name:?}"
        );
    }
    let (sim, roadmap) = crs_roadmap(ctx, args)?;
    let options = ServiceOptions { k: roadmap.params().k, ..ServiceOptions::default() };
    let mut state = PlanState::new(roadmap, options)?;
    let masks = state.obstacle_masks(&simulated::obstacle_scene(&sim), "the CRS A465 obstacle images")?;
    let roadmap = state.roadmap();
    let n = roadmap.len();
    let views = roadmap.views().len();
    let obstacles = ObstacleSet::for_roadmap(roadmap, masks.clone())?;
    // The same obstacles moved one pixel to the right in every view.
    let moved = ObstacleSet::for_roadmap(
        roadmap,
        masks.iter().map(|m| BitMask::from_fn(m.width(), m.height(), |x, y| x > 0 && m.get(x - 1, y))).collect(),
    )?;
    let runs = args.repeat.max(5);
    let mut full = Vec::new();
    let mut fresh = Vec::new();
    let mut update = Vec::new();
    for _ in 0..runs {
        let t = Instant::now();
        let statuses = check_nodes(roadmap, &obstacles)?;
        full.push(elapsed_ms(t));
        anyhow::ensure!(statuses.len() == n, "checked {} of {n} nodes", statuses.len());
        let t = Instant::now();
        let mut checker = ValidityChecker::new(roadmap, obstacles.clone())?;
        fresh.push(elapsed_ms(t));
        let t = Instant::now();
        checker.update(roadmap, moved.clone())?;
        update.push(elapsed_ms(t));
    }
    state.set_obstacle_masks(masks)?;
    let mut out = vec![
        latency(format!("obstacle check, full ({n} nodes x {views} views)"), full),
        latency(format!("obstacle check, new checker ({n} x {views})"), fresh),
        latency(format!("obstacle update after a 1 px move ({n} x {views})"), update),
    ];

    // Plan queries between rendered images of random poses that are free in the images
    // (a query whose start collides is answered before any search), with each planner
    // asked for that the roadmap supports (`auto`: the one it picks).
    let frames = free_pose_frames(&sim, &state, 2 * args.queries, 0x000b_e9c4)?;
    let auto = state.options().local_planner.clone();
    let mut planners: Vec<String> = Vec::new();
    for name in &args.local_planners {
        let name = if name == "auto" { auto.clone() } else { name.clone() };
        if !planners.contains(&name) && (name == auto || roadmap_supports(state.roadmap(), &name)) {
            planners.push(name);
        }
    }
    let mut plain = Vec::new();
    for (i, planner) in planners.iter().enumerate() {
        // Warm, as `vrm serve` warms its default planner: the queries are then warm ones.
        let t = Instant::now();
        anyhow::ensure!(state.warm_planner(planner), "no local planner is called {planner:?}");
        out.push(latency(format!("warm {planner} (what it indexes on first use)"), vec![elapsed_ms(t)]));
        if i == 0 {
            // The first planner's queries with the plain search too, before the landmarks
            // `vrm serve` computes when it warms.
            plain = timed_plans(&state, &frames, planner)?;
            out.push(plan_latency(&format!("plan query without landmarks, lazy {planner}"), n, &plain, args.queries));
            out.push(latency("  of which: search".into(), plain.iter().map(|p| part(&p.1, "search")).collect()));
            let t = Instant::now();
            let landmarks = state.warm_search().nodes().len();
            out.push(latency(format!("warm search ({landmarks} landmarks' distances)"), vec![elapsed_ms(t)]));
        }
        let plans = timed_plans(&state, &frames, planner)?;
        // Every query that got as far as a search (its start and goal attached).
        let searched = |p: &PlanResponse| matches!(p.status, PlanStatus::Found | PlanStatus::NoPath);
        anyhow::ensure!(
            plans.iter().all(|p| !searched(&p.1) || p.1.search_guided),
            "a plan of {planner} searched without the landmarks"
        );
        // The landmarks change the order nodes are settled in, not the cost of the path.
        if i == 0 {
            for (a, b) in plain.iter().zip(&plans) {
                anyhow::ensure!(
                    a.1.status == b.1.status && (a.1.cost - b.1.cost).abs() <= 1e-6 * a.1.cost.max(1.0),
                    "{planner} with landmarks: {:?} cost {}, without: {:?} cost {}",
                    b.1.status,
                    b.1.cost,
                    a.1.status,
                    a.1.cost
                );
            }
        }
        let picked = if *planner == auto { ", auto's pick" } else { "" };
        out.push(plan_latency(&format!("plan query, lazy {planner}{picked}"), n, &plans, args.queries));
        if *planner == auto {
            let featurise_ms = plans.iter().map(|p| part(&p.1, "featurise")).collect();
            let attach_ms = plans.iter().map(|p| part(&p.1, "attach")).collect();
            out.extend([
                latency("  of which: preprocess, featurise, k nearest free nodes, pose images".into(), featurise_ms),
                latency("  of which: attachment checks".into(), attach_ms),
            ]);
        }
        let search_ms = plans.iter().map(|p| part(&p.1, "search")).collect();
        let validate_ms = plans.iter().map(|p| part(&p.1, "validate")).collect();
        out.extend([
            latency("  of which: search".into(), search_ms),
            latency(format!("  of which: {planner} validation"), validate_ms),
        ]);
    }
    out.extend(nearest_timings(&state, &frames)?);
    out.extend(load_timings(state.roadmap(), args.roadmap.as_deref(), runs)?);
    if args.roadmap.is_none() {
        out.extend(itp_timings(ctx, args)?);
    }
    Ok(out)
}

/// The latency line `what` of a planner's timed plans: found, edges validated and nodes
/// settled.
fn plan_latency(what: &str, n: usize, plans: &[(f64, PlanResponse)], queries: usize) -> Latency {
    let found = plans.iter().filter(|p| p.1.status == PlanStatus::Found).count();
    let median = |mut v: Vec<usize>| {
        v.sort_unstable();
        (v.get(v.len() / 2).copied().unwrap_or(0), v.last().copied().unwrap_or(0))
    };
    let validated = median(plans.iter().map(|p| p.1.edges_validated).collect());
    let settled = median(plans.iter().map(|p| p.1.nodes_settled).collect());
    latency(
        format!(
            "{what} ({n} nodes, {found}/{queries} found, edges validated median {} max {}, \
             nodes settled median {} max {})",
            validated.0, validated.1, settled.0, settled.1
        ),
        plans.iter().map(|p| p.0).collect(),
    )
}

/// The CRS A465 scenario and the bench's roadmap of it: `args.roadmap`, or one simulated
/// and built of `args.nodes` nodes.
fn crs_roadmap(ctx: &Context, args: &Args) -> anyhow::Result<(Simulator, vrm_core::roadmap::Roadmap)> {
    let sim = Simulator::builtin("crs_a465")?;
    let roadmap = match &args.roadmap {
        Some(path) => vrm_core::roadmap::Roadmap::open(path)
            .with_context(|| format!("opening the bench's roadmap {}", path.display()))?,
        None => simulated::roadmap(&EvalProgress::new(ctx.quiet), &sim, args.nodes, 1, BuildOptions::default())?,
    };
    let cameras: Vec<String> = roadmap.params().cameras.iter().map(|c| c.name.clone()).collect();
    anyhow::ensure!(
        cameras == sim.camera_names(),
        "the bench's roadmap has cameras {cameras:?}; the crs_a465 scenario's are {:?}",
        sim.camera_names()
    );
    Ok((sim, roadmap))
}

/// The pause between the `insert` stage's plans, ms.
const PLAN_INTERVAL_MS: u64 = 50;

/// Live insertion through the plan service (see the module docs): the frame sets per
/// second, and the latencies of the batches and of the plans answered meanwhile.
fn insert_timings(ctx: &Context, args: &Args) -> anyhow::Result<(Measurement, Vec<Latency>)> {
    anyhow::ensure!(args.batch > 0 && args.insert_frames > 0, "--batch and --insert-frames must be at least 1");
    let (sim, roadmap) = crs_roadmap(ctx, args)?;
    let n = roadmap.len();
    anyhow::ensure!(n >= 2, "the bench's roadmap has {n} nodes");
    let options = ServiceOptions { k: roadmap.params().k, ..ServiceOptions::default() };
    let service = PlanService::new(roadmap, options)?;
    service.set_obstacles(&simulated::obstacle_scene(&sim), "the CRS A465 obstacle images")?;
    let names = sim.joint_names();
    let frames: Vec<FrameSet> = sim
        .sample_configurations(args.insert_frames, 0x1a5e_77ed)
        .into_iter()
        .enumerate()
        .map(|(i, q)| sim.render_frame(i, q, 11).to_frame_set(sim.frame_time_ns(0, n + i), &names))
        .collect();
    let query = PlanQuery::new(Pose::Node(0), Pose::Node(n - 1));
    // The first batch alone (it makes the feature norms and copies mapped stores), then
    // half of the rest alone, then the other half with plans meanwhile.
    let b = args.batch;
    let (first, rest) = frames.split_at(b.min(frames.len()));
    let (alone, planned) = rest.split_at((rest.len() / 2).div_ceil(b) * b);
    let insert = |batches: &[FrameSet]| -> anyhow::Result<Vec<(f64, InsertReport)>> {
        batches
            .chunks(b)
            .enumerate()
            .map(|(i, batch)| {
                let t = Instant::now();
                let report = service.insert(batch, &format!("bench batch {i}"))?;
                Ok((elapsed_ms(t), report))
            })
            .collect()
    };
    let first = insert(first)?;
    let alone = insert(alone)?;
    let done = std::sync::atomic::AtomicBool::new(false);
    let (planned, plan_ms) = std::thread::scope(|scope| {
        let planner = scope.spawn(|| {
            let mut ms = Vec::new();
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                let t = Instant::now();
                service.plan(&query)?;
                ms.push(elapsed_ms(t));
                // A steady stream of plans, not a second core's worth of them.
                std::thread::sleep(std::time::Duration::from_millis(PLAN_INTERVAL_MS));
            }
            anyhow::Ok(ms)
        });
        let reports = insert(planned);
        done.store(true, std::sync::atomic::Ordering::Relaxed);
        let plan_ms = planner.join().map_err(|_| anyhow::anyhow!("the planning thread panicked"))?;
        anyhow::Ok((reports?, plan_ms?))
    })?;
    let inserted: usize = [&first, &alone, &planned].iter().flat_map(|r| r.iter()).map(|r| r.1.count).sum();
    anyhow::ensure!(inserted == frames.len(), "inserted {inserted} of {} frame sets", frames.len());
    let rate = |reports: &[(f64, InsertReport)]| {
        let ms: f64 = reports.iter().map(|r| r.0).sum();
        reports.iter().map(|r| r.1.count).sum::<usize>() as f64 / (ms / 1e3).max(1e-9)
    };
    let mut out = vec![latency(
        format!(
            "insert a batch of {b} into {n} nodes, the first (mapped stores copied; commit {:.1} ms)",
            first[0].1.apply_ms
        ),
        vec![first[0].0],
    )];
    for (what, reports) in [("alone", &alone), ("with plans meanwhile", &planned)] {
        if reports.is_empty() {
            continue;
        }
        out.extend([
            latency(
                format!("insert a batch of {b}, {what} ({:.0} frame sets/s)", rate(reports)),
                reports.iter().map(|r| r.0).collect(),
            ),
            latency(
                "  of which: preprocess, features, graph growth (plans go on)".into(),
                reports.iter().map(|r| r.1.prepare_ms).collect(),
            ),
            latency("  of which: commit (plans wait)".into(), reports.iter().map(|r| r.1.apply_ms).collect()),
        ]);
    }
    out.push(latency(
        format!("plan query between two old nodes during the insertions ({} answered)", plan_ms.len()),
        plan_ms,
    ));
    let measured = if alone.is_empty() { &first } else { &alone };
    Ok((
        measurement(
            format!("insert into {n} nodes, batches of {b}"),
            measured.iter().map(|r| r.1.count).sum(),
            rayon::current_num_threads(),
            vec![rate(measured)],
        ),
        out,
    ))
}

/// Locating the query images among the free nodes: the beam search on the graph against
/// the scan of every node (its recall, and each one's time per image).
fn nearest_timings(state: &PlanState, frames: &[FrameSet]) -> anyhow::Result<Vec<Latency>> {
    let roadmap = state.roadmap();
    let names: Vec<String> = (0..frames.len()).map(|i| format!("query image {i}")).collect();
    let processed = state.preprocess(frames, &names)?;
    let features = roadmap.query_features_all(&processed)?;
    let k = state.options().k;
    let free = |i: usize| state.checker().is_free(i);
    let (mut graph_ms, mut scan_ms) = (Vec::new(), Vec::new());
    let (mut hits, mut total) = (0usize, 0usize);
    for f in &features {
        let t = Instant::now();
        let got = roadmap.nearest_by_graph(f, k, vrm_core::roadmap::GRAPH_SEARCH_BEAM, &free);
        graph_ms.push(elapsed_ms(t));
        let t = Instant::now();
        let want = roadmap.nearest_by_scan(std::slice::from_ref(f), k, free).pop().unwrap_or_default();
        scan_ms.push(elapsed_ms(t));
        hits += got.iter().filter(|g| want.iter().any(|w| w.id == g.id)).count();
        total += want.len();
    }
    let recall = hits as f64 / total.max(1) as f64;
    let n = roadmap.len();
    Ok(vec![
        latency(
            format!(
                "k nearest free nodes, graph search (beam {}; recall {recall:.3} of the scan's, {} images)",
                vrm_core::roadmap::GRAPH_SEARCH_BEAM,
                features.len()
            ),
            graph_ms,
        ),
        latency(format!("k nearest free nodes, scan of all {n} nodes"), scan_ms),
    ])
}

/// Plans a query between each pair of `frames` (start, goal, start, ...) with the local
/// planner `planner`: the wall time of each, ms, and its answer.
fn timed_plans(state: &PlanState, frames: &[FrameSet], planner: &str) -> anyhow::Result<Vec<(f64, PlanResponse)>> {
    frames
        .chunks_exact(2)
        .map(|pair| {
            let t = Instant::now();
            let query = PlanQuery {
                local_planner: Some(planner.to_owned()),
                ..PlanQuery::new(Pose::Images(pair[0].clone()), Pose::Images(pair[1].clone()))
            };
            let response = state.plan(&query)?;
            Ok((elapsed_ms(t), response))
        })
        .collect()
}

/// Stage `key` of a plan answer's timings, ms (0 when absent).
fn part(response: &PlanResponse, key: &str) -> f64 {
    response.timings_ms.get(key).copied().unwrap_or(0.0)
}

/// `count` rendered images of random poses (sample stream `seed`) that are free in the
/// images of `state` (a query whose start collides is answered before any search).
fn free_pose_frames(sim: &Simulator, state: &PlanState, count: usize, seed: u64) -> anyhow::Result<Vec<FrameSet>> {
    let names = sim.joint_names();
    let frames: Vec<FrameSet> = sim
        .sample_configurations(100 * count, seed)
        .into_iter()
        .enumerate()
        .map(|(i, q)| sim.render_frame(i, q, 7).to_frame_set(sim.frame_time_ns(0, i), &names))
        .filter(|fs| {
            state
                .preprocessor()
                .process(fs)
                .ok()
                .and_then(|p| PoseImage::new(state.roadmap(), &p).ok())
                .is_some_and(|pose| !pose.collides(state.checker().obstacles()))
        })
        .take(count)
        .collect();
    anyhow::ensure!(frames.len() == count, "too few free {} poses for {count} query images", sim.scenario().name);
    Ok(frames)
}

/// Loading `roadmap` from a file (in the page cache) and making its plan state, as a cold
/// `vrm plan` does before its query.
/// Loading and opening the roadmap's file: `file` when the roadmap came from one (no copy
/// of a large roadmap is written), else a file saved for the purpose.
fn load_timings(
    roadmap: &vrm_core::roadmap::Roadmap,
    file: Option<&std::path::Path>,
    runs: usize,
) -> anyhow::Result<Vec<Latency>> {
    let dir = tempfile::tempdir()?;
    let path = match file {
        Some(file) => file.to_path_buf(),
        None => {
            let path = dir.path().join("bench.vrm");
            roadmap.save(&path)?;
            path
        }
    };
    let bytes = std::fs::metadata(&path)?.len();
    let (mut load, mut open, mut state_ms) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..runs {
        let t = Instant::now();
        let loaded = vrm_core::roadmap::Roadmap::load(&path)?;
        load.push(elapsed_ms(t));
        anyhow::ensure!(loaded.len() == roadmap.len(), "loaded {} of {} nodes", loaded.len(), roadmap.len());
        let t = Instant::now();
        let opened = vrm_core::roadmap::Roadmap::open(&path)?;
        open.push(elapsed_ms(t));
        let t = Instant::now();
        let options = ServiceOptions { k: opened.params().k, ..ServiceOptions::default() };
        let _state = PlanState::new(opened, options)?;
        state_ms.push(elapsed_ms(t));
    }
    let n = roadmap.len();
    let mb = bytes as f64 / 1e6;
    Ok(vec![
        latency(format!("load roadmap file, every checksum ({n} nodes, {mb:.0} MB)"), load),
        latency(format!("open roadmap file, colours on first use ({n} nodes)"), open),
        latency(format!("  then the plan state (node boxes, background models) ({n} nodes)"), state_ms),
    ])
}

/// ITP queries on a simulated planar3 roadmap of `args.nodes` nodes around the scenario's
/// obstacles, between rendered images of random free poses.
fn itp_timings(ctx: &Context, args: &Args) -> anyhow::Result<Vec<Latency>> {
    let sim = Simulator::builtin("planar3")?;
    let roadmap = simulated::roadmap(&EvalProgress::new(ctx.quiet), &sim, args.nodes, 1, BuildOptions::default())?;
    let options = ServiceOptions { k: roadmap.params().k, local_planner: "itp".into(), ..ServiceOptions::default() };
    let mut state = PlanState::new(roadmap, options)?;
    let masks = state.obstacle_masks(&simulated::obstacle_scene(&sim), "the planar3 obstacle images")?;
    state.set_obstacle_masks(masks)?;
    let frames = free_pose_frames(&sim, &state, 2 * args.queries, 0x0017_e9c4)?;
    let plans = timed_plans(&state, &frames, "itp")?;
    let query_ms: Vec<f64> = plans.iter().map(|p| p.0).collect();
    let search_ms = plans.iter().map(|p| part(&p.1, "search")).collect();
    let validate_ms = plans.iter().map(|p| part(&p.1, "validate")).collect();
    let found = plans.iter().filter(|p| p.1.status == PlanStatus::Found).count();
    let rounds: usize = plans.iter().map(|p| p.1.edges_rejected).sum();
    let n = state.roadmap().len();
    Ok(vec![
        latency(
            format!(
                "plan query, lazy itp, planar3 ({n} nodes, {found}/{} found, {rounds} edges refused)",
                args.queries
            ),
            query_ms,
        ),
        latency("  of which: incremental search".into(), search_ms),
        latency("  of which: itp validation".into(), validate_ms),
    ])
}

/// The CRS A465 with a third camera (oblique, from behind the other two), every camera at
/// `side × side`.
fn three_camera_crs(side: u32) -> anyhow::Result<Simulator> {
    let mut scenario = Scenario::builtin("crs_a465")?;
    let third = scenario.cameras.first().cloned().map(|camera| match camera {
        CameraSpec::Perspective(mut p) => {
            p.name = "oblique".into();
            p.position = [-2.0, 2.0, 1.8];
            p.fov_y_deg = 40.0;
            CameraSpec::Perspective(p)
        }
        other => other,
    });
    scenario.cameras.extend(third);
    scenario.set_resolution(side, side);
    scenario.name = "crs3".into();
    scenario.set_origin("builtin:crs_a465 with an oblique third camera");
    Ok(Simulator::new(scenario)?)
}

/// `vrm build --metric rp-l2` end to end (source opened, median background, preprocessing,
/// features, k-NN, dimension; not the save) on a three-camera 96x96 ROS 2 rgb8 recording.
fn build_timings(args: &Args) -> anyhow::Result<Vec<Latency>> {
    anyhow::ensure!(args.build_frames >= 2, "--build-frames must be at least 2");
    let sim = three_camera_crs(96)?;
    let names = sim.joint_names();
    let dir = tempfile::tempdir().context("a temporary directory for the build benchmark")?;
    let path = dir.path().join("crs3_96_ros2.mcap");
    {
        let file = std::io::BufWriter::new(
            std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?,
        );
        let options = WriterOptions { image_format: ImageFormat::Ros2Image, ..WriterOptions::default() };
        let mut writer = RecordingWriter::new(file, options)?;
        let colors = serde_json::to_string(&sim.robot_colors())?;
        writer.write_metadata(RECORDING_METADATA, [("robot_colors".to_string(), colors)].into())?;
        let mut frames = sim.frames(args.build_frames, 1);
        loop {
            let batch: Vec<_> = frames.by_ref().take(256).collect();
            if batch.is_empty() {
                break;
            }
            let sets: Vec<FrameSet> =
                batch.iter().map(|f| f.to_frame_set(sim.frame_time_ns(0, f.index), &names)).collect();
            writer.write_frame_sets(&sets)?;
        }
        writer.finish()?;
    }
    let n = args.build_frames;
    let (mut total, mut read, mut features, mut knn, mut dimension) = (vec![], vec![], vec![], vec![], vec![]);
    let mut dofs = Vec::new();
    for _ in 0..args.repeat {
        let t = Instant::now();
        let mut source = McapSource::open(&path, IngestOptions::default())?;
        let preprocess = PreprocessConfig { links: source.info().link_colors.clone(), ..PreprocessConfig::default() };
        let options = BuildOptions { metric: Metric::RpL2, ..BuildOptions::default() };
        let built =
            build_roadmap(&mut source, Background::median(), &BuildConfig { options, preprocess }, &NoObserver)?;
        total.push(elapsed_ms(t));
        anyhow::ensure!(built.summary.nodes == n, "built {} of {n} nodes", built.summary.nodes);
        let s = &built.summary.timings_ms;
        read.push(s.background + s.read_and_preprocess);
        features.push(s.features);
        knn.push(s.knn);
        dimension.push(s.dimension);
        dofs.extend(built.summary.estimated_dof);
    }
    dofs.dedup();
    let dof = dofs.iter().map(ToString::to_string).collect::<Vec<_>>().join(", ");
    Ok(vec![
        latency(format!("build rp-l2, {n} x 3 views 96x96 ros2 rgb8 (median bg; DOF {dof} of 3)"), total),
        latency("  of which: read, background, preprocess".into(), read),
        latency("  of which: features (projection)".into(), features),
        latency("  of which: k-NN graph".into(), knn),
        latency("  of which: dimension estimate".into(), dimension),
    ])
}

fn measurement(name: String, frames: usize, threads: usize, mut rates: Vec<f64>) -> Measurement {
    rates.sort_by(f64::total_cmp);
    Measurement {
        name,
        frames,
        threads,
        best_per_s: rates.last().copied().unwrap_or(0.0),
        median_per_s: rates.get(rates.len() / 2).copied().unwrap_or(0.0),
    }
}

/// A CRS A465 recording in memory (PNG, two views) and its backgrounds.
fn crs_recording(frames: usize) -> anyhow::Result<(Vec<u8>, BackgroundSet)> {
    let sim = Simulator::builtin("crs_a465")?;
    let names = sim.joint_names();
    let mut bytes = Vec::new();
    {
        let mut writer = RecordingWriter::new(Cursor::new(&mut bytes), WriterOptions::default())?;
        let all: Vec<_> = sim.frames(frames, 1).collect();
        for chunk in all.chunks(256) {
            let sets: Vec<FrameSet> =
                chunk.iter().map(|f| f.to_frame_set(sim.frame_time_ns(0, f.index), &names)).collect();
            writer.write_frame_sets(&sets)?;
        }
        writer.finish()?;
    }
    Ok((bytes, simulated::backgrounds(&sim, simulated::Codec::Rendered)?))
}

/// Frame sets per second through decode + sync + foreground masks.
fn ingest_rate(bytes: &[u8], backgrounds: &BackgroundSet, frames: usize) -> anyhow::Result<f64> {
    let pre = Preprocessor::new(PreprocessConfig::default(), backgrounds.clone())?;
    let start = Instant::now();
    let reader = FrameSetReader::new(Cursor::new(bytes), "bench.mcap", IngestOptions::default())?;
    let mut batch = Vec::with_capacity(256);
    let mut masked = 0usize;
    let mut flush = |batch: &mut Vec<FrameSet>| -> anyhow::Result<()> {
        let done = batch.par_iter().map(|fs| pre.process(fs).map(|p| p.views.len())).collect::<Result<Vec<_>, _>>()?;
        masked += done.len();
        batch.clear();
        Ok(())
    };
    for fs in reader {
        batch.push(fs.context("reading the benchmark recording")?);
        if batch.len() == 256 {
            flush(&mut batch)?;
        }
    }
    flush(&mut batch)?;
    anyhow::ensure!(masked == frames, "benchmark read {masked} of {frames} frame sets");
    Ok(frames as f64 / start.elapsed().as_secs_f64().max(1e-12))
}
