//! The live service under load, over real zenoh sessions on loopback (prints the figures):
//! `VRM_LOAD_CLIENTS` (8) plan clients, each its own session, query node-to-node plans
//! back to back while a robot streams frame sets of three cameras at `VRM_LOAD_RES`
//! (640x480) and `VRM_LOAD_RATE` (100) sets/s into the learning service, and the obstacles
//! change at `VRM_LOAD_OBSTACLE_HZ` (2), for `VRM_LOAD_SECONDS` (20).
//!
//! Reported: the plans' round trips (p50 / p99), their outcomes (answered, refused as busy
//! with the reason, failed), the frame sets learned and the samples dropped, the bytes each
//! queue held at its peak against its bound (`queues.*_mb`), and the process's peak RSS.
//! Every answer is then checked against a single-threaded plan service brought to the state
//! the answer names (its `nodes` and `obstacles_version`): the starting roadmap, the
//! journal's frame sets up to that node count, the obstacle images of that version.
//!
//! `cargo bench -p vrm_zenoh --bench load` (the starting roadmap is cached in the target
//! directory); the queues' bounds from `VRM_LOAD_SAMPLES_MB` (64), `VRM_LOAD_FRAME_SETS_MB`
//! (128), `VRM_LOAD_PLANS` (16 requests) and `VRM_LOAD_PLANS_MB` (1). The figures are in docs/performance.md ("The live service under load").
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::*;
use rand::{Rng, SeedableRng};
use vrm_core::plan::PlanStatus;
use vrm_core::{FrameSet, View};
use vrm_mcap::cdr;
use vrm_pipeline::PlanResponse;
use vrm_sim::{Scenario, Simulator};
use vrm_zenoh::{CameraConfig, VrmService};

fn env<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name).ok().and_then(|s| s.parse().ok()).unwrap_or(default)
}

/// One plan client's record of one request.
struct Answer {
    start: usize,
    goal: usize,
    ms: f64,
    outcome: Result<PlanResponse, String>,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn peak_rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn main() {
    let seconds: f64 = env("VRM_LOAD_SECONDS", 20.0);
    let clients: usize = env("VRM_LOAD_CLIENTS", 8);
    let rate: f64 = env("VRM_LOAD_RATE", 100.0);
    let obstacle_hz: f64 = env("VRM_LOAD_OBSTACLE_HZ", 2.0);
    let nodes: usize = env("VRM_LOAD_NODES", 500);
    let pool: usize = env("VRM_LOAD_POOL", 200);
    let res: String = env("VRM_LOAD_RES", "640x480".to_owned());
    let (w, h) = res.split_once('x').and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?))).expect("WxH");

    let mut scenario = Scenario::resolve("elbow_3cam").unwrap();
    scenario.set_resolution(w, h);
    let sim = Simulator::new(scenario).unwrap();
    let cameras = sim.camera_names();
    let cache =
        std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("vrm-zenoh-load-elbow3-{res}-{nodes}.vrm"));
    if !cache.exists() {
        let t = Instant::now();
        roadmap(&sim, frame_sets(&sim, nodes, 31, 1_000_000_000_000)).save(&cache).unwrap();
        eprintln!("built the {nodes}-node roadmap in {:.1} s", t.elapsed().as_secs_f64());
    }
    let start_roadmap = vrm_core::roadmap::Roadmap::load(&cache).unwrap();
    // The stream: `pool` poses rendered once, published in turn with new stamps.
    let stream = frame_sets(&sim, pool, 32, 0);
    let obstacle_views = sim.render_obstacles();
    let empty_views = sim.render_background();

    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().unwrap();
    rt.block_on(async {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("arm1.vrm");
        std::fs::copy(&cache, &file).unwrap();
        let port = common::port();
        let mut config = serve_config(port, &file, true);
        config.cameras = cameras
            .iter()
            .map(|c| CameraConfig {
                name: c.clone(),
                topic: Some(format!("/{c}/image")),
                key: None,
                format: vrm_zenoh::keys::ImagePayloadFormat::Ros2Image,
            })
            .collect();
        // Nothing pruned: the journal keeps every learned frame set for the check.
        config.roadmap.checkpoint_every_sets = u64::MAX;
        config.roadmap.checkpoint_every_s = 1e9;
        config.queues.samples_mb = env("VRM_LOAD_SAMPLES_MB", 64.0);
        config.queues.frame_sets_mb = env("VRM_LOAD_FRAME_SETS_MB", 128.0);
        config.queues.plans_mb = env("VRM_LOAD_PLANS_MB", 1.0);
        config.queues.plans = env("VRM_LOAD_PLANS", 16);
        let service = VrmService::start(config.clone()).await.unwrap();
        let deadline = Instant::now() + Duration::from_secs_f64(seconds);

        // The obstacle camera's own session, blocking when congested: an obstacle change is
        // never dropped on its way (the robot's cameras, dropping, share a link of their own).
        let watcher = client(port, &[]).await.unwrap();
        // The robot: frame sets at `rate`, cameras dropping (not blocking) when congested.
        let robot = client(port, &[]).await.unwrap();
        let robot_task = {
            let robot = robot.clone();
            let cameras = cameras.clone();
            tokio::spawn(async move {
                use zenoh::qos::CongestionControl;
                let mut pubs = Vec::new();
                for c in &cameras {
                    let p = robot.declare_publisher(format!("{c}/image")).congestion_control(CongestionControl::Drop);
                    pubs.push(p.await.unwrap());
                }
                let joints = robot.declare_publisher("joint_states").await.unwrap();
                for p in &pubs {
                    wait_matching(p).await;
                }
                let period = Duration::from_secs_f64(1.0 / rate);
                let mut tick = tokio::time::interval(period);
                let mut k = 0usize;
                while Instant::now() < deadline {
                    tick.tick().await;
                    let fs = &stream[k % stream.len()];
                    let stamp = 10_000_000_000_000 + (k as i64) * period.as_nanos() as i64;
                    let j = fs.joints.as_ref().unwrap();
                    let js = cdr::JointState {
                        header: cdr::Header { stamp: cdr::Time::from_ns(stamp).unwrap(), frame_id: "" },
                        name: j.names.iter().map(String::as_str).collect(),
                        position: j.positions.clone(),
                        velocity: vec![],
                        effort: vec![],
                    }
                    .encode();
                    joints.put(js).await.unwrap();
                    for (p, v) in pubs.iter().zip(&fs.views) {
                        p.put(ros2_image(&v.camera, stamp, &v.image)).await.unwrap();
                    }
                    k += 1;
                }
                k
            })
        };

        // The obstacles: one camera's image changes at a time, between the scenario's
        // obstacles and the empty scene; each change waits until applied, so that every
        // version's images are known.
        let versions: Arc<Mutex<BTreeMap<u64, Vec<bool>>>> = Arc::default();
        let obstacle_task = {
            let robot = watcher.clone();
            let versions = Arc::clone(&versions);
            let plan = service.plan_service().expect("the roadmap is loaded");
            let cameras = cameras.clone();
            let (obstacle_views, empty_views) = (obstacle_views.clone(), empty_views.clone());
            tokio::spawn(async move {
                let mut pubs = Vec::new();
                for c in &cameras {
                    let p = robot
                        .declare_publisher(format!("vrm/{ROBOT}/obstacles/{c}"))
                        .congestion_control(zenoh::qos::CongestionControl::Block)
                        .await
                        .unwrap();
                    wait_matching(&p).await;
                    pubs.push(p);
                }
                let mut shown = vec![true; cameras.len()];
                for (i, p) in pubs.iter().enumerate() {
                    p.put(ros2_image(&cameras[i], 0, &obstacle_views[i].image)).await.unwrap();
                }
                let wait_version = |v: u64| {
                    let plan = Arc::clone(&plan);
                    async move {
                        let t = Instant::now();
                        while plan.status().obstacles_version < v {
                            assert!(t.elapsed() < TIMEOUT, "obstacle version {v} never applied");
                            tokio::time::sleep(Duration::from_millis(2)).await;
                        }
                    }
                };
                wait_version(1).await;
                versions.lock().unwrap().insert(1, shown.clone());
                let mut version = 1;
                let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / obstacle_hz));
                tick.tick().await;
                let mut c = 0;
                while Instant::now() < deadline {
                    tick.tick().await;
                    shown[c] = !shown[c];
                    let image = if shown[c] { &obstacle_views[c].image } else { &empty_views[c].image };
                    pubs[c].put(ros2_image(&cameras[c], 0, image)).await.unwrap();
                    version += 1;
                    wait_version(version).await;
                    versions.lock().unwrap().insert(version, shown.clone());
                    c = (c + 1) % cameras.len();
                }
            })
        };

        // The plan clients.
        let n0 = start_roadmap.len();
        let mut tasks = Vec::new();
        for i in 0..clients {
            tasks.push(tokio::spawn(async move {
                let session = client(port, &[]).await.unwrap();
                let querier = session.declare_querier(format!("vrm/{ROBOT}/plan")).await.unwrap();
                let listener = querier.matching_listener().await.unwrap();
                if !querier.matching_status().await.unwrap().matching() {
                    while !listener.recv_async().await.unwrap().matching() {}
                }
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(100 + i as u64);
                let mut answers = Vec::new();
                while Instant::now() < deadline {
                    let (start, goal) = (rng.random_range(0..n0), rng.random_range(0..n0));
                    let t = Instant::now();
                    let replies = querier.get().payload(node_request(start, goal)).await.unwrap();
                    let outcome = match replies.recv_async().await {
                        Ok(reply) => match reply.result() {
                            Ok(s) => Ok(serde_json::from_slice(&s.payload().to_bytes()).unwrap()),
                            Err(e) => Err(e.payload().try_to_string().unwrap().into_owned()),
                        },
                        Err(_) => Err("no reply".to_owned()),
                    };
                    answers.push(Answer { start, goal, ms: t.elapsed().as_secs_f64() * 1e3, outcome });
                }
                session.close().await.unwrap();
                answers
            }));
        }
        let mut answers = Vec::new();
        for t in tasks {
            answers.extend(t.await.unwrap());
        }
        let published = robot_task.await.unwrap();
        obstacle_task.await.unwrap();
        // Let the queues drain before the figures.
        tokio::time::sleep(Duration::from_secs(2)).await;
        let status = service.status();
        robot.close().await.unwrap();
        watcher.close().await.unwrap();
        service.close().await.unwrap();
        let rss = peak_rss_mb();

        let sorted_ms = |ok: bool| {
            let mut ms: Vec<f64> = answers.iter().filter(|a| a.outcome.is_ok() == ok).map(|a| a.ms).collect();
            ms.sort_by(f64::total_cmp);
            ms
        };
        let (ms, refused_ms) = (sorted_ms(true), sorted_ms(false));
        let answered: Vec<&Answer> = answers.iter().filter(|a| a.outcome.is_ok()).collect();
        let mut refusals: BTreeMap<String, usize> = BTreeMap::new();
        for a in &answers {
            if let Err(e) = &a.outcome {
                let reason = e.split(';').next().unwrap_or(e).split(':').take(2).collect::<Vec<_>>().join(":");
                *refusals.entry(reason).or_default() += 1;
            }
        }
        println!(
            "{clients} clients, {seconds:.0} s, three {res} cameras at {rate} sets/s ({published} published), obstacles at {obstacle_hz} Hz"
        );
        println!(
            "plans: {} requests, {} answered; their round trip p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms",
            answers.len(),
            answered.len(),
            percentile(&ms, 0.5),
            percentile(&ms, 0.99),
            ms.last().copied().unwrap_or(f64::NAN)
        );
        for (reason, n) in &refusals {
            println!("  error reply ×{n}: {reason}");
        }
        if !refused_ms.is_empty() {
            println!(
                "  error replies' round trip p50 {:.2} ms, p99 {:.2} ms",
                percentile(&refused_ms, 0.5),
                percentile(&refused_ms, 0.99)
            );
        }
        println!(
            "learning: {} images received, {} frame sets journaled, {} learned; samples dropped (queue full) {}, sync drops {}",
            status.count("images_received"),
            status.count("frame_sets_journaled"),
            status.count("frame_sets_inserted"),
            status.count("samples_dropped_queue_full"),
            status.sync.dropped_sets
        );
        for (name, q) in &status.queues {
            println!(
                "  queue {name}: peak {:.1} MB of {:.1} MB",
                q.peak_bytes as f64 / 1e6,
                q.limit_bytes as f64 / 1e6
            );
        }
        println!("obstacle versions: {}; peak RSS of the bench process: {rss:.0} MB", status.obstacles_version);

        // Every answer against the single-threaded service at the state it names.
        let journal = vrm_zenoh::journal::Journal::open(&config.journal_dir()).unwrap();
        let replay = journal.replay(0, &config.journal_read_options()).unwrap();
        let learned: Vec<FrameSet> = replay.sets.into_iter().map(|(_, fs)| fs).collect();
        // The journal holds what was learned: the saved roadmap's nodes past the start's.
        let saved = vrm_core::roadmap::Roadmap::load(&config.roadmap.file).unwrap();
        let same_as_learned = saved.nodes()[n0..]
            .iter()
            .zip(&learned)
            .filter(|(node, fs)| node.time_ns == fs.time_ns && node.joints.as_ref() == fs.joints.as_ref().map(|j| &j.positions))
            .count();
        println!(
            "journal replay: {} frame sets, {same_as_learned} equal (stamp, joints) to the {} nodes learned",
            learned.len(),
            saved.len() - n0
        );
        let reference = vrm_pipeline::PlanService::new(start_roadmap, Default::default()).unwrap();
        let versions = versions.lock().unwrap().clone();
        let scene = |shown: &[bool]| FrameSet {
            time_ns: 0,
            views: shown
                .iter()
                .enumerate()
                .map(|(i, &on)| View {
                    camera: cameras[i].clone(),
                    stamp_ns: 0,
                    image: if on { obstacle_views[i].image.clone() } else { empty_views[i].image.clone() },
                    tracked_points: None,
                })
                .collect(),
            joints: None,
        };
        let mut by_state: BTreeMap<(usize, u64), Vec<&Answer>> = BTreeMap::new();
        for a in &answered {
            let r = a.outcome.as_ref().unwrap();
            by_state.entry((r.nodes, r.obstacles_version)).or_default().push(a);
        }
        let (mut same, mut differ, mut timeouts) = (0, 0, 0);
        let mut inserted = n0;
        let mut applied: Option<u64> = None;
        for ((nodes, version), group) in by_state {
            if nodes > inserted {
                reference.insert(&learned[inserted - n0..nodes - n0], "journal").unwrap();
                inserted = nodes;
                applied = None;
            }
            if applied != Some(version) {
                if version > 0 {
                    reference.set_obstacles(&scene(&versions[&version]), "version").unwrap();
                }
                applied = Some(version);
            }
            for a in group {
                let got = a.outcome.as_ref().unwrap();
                if got.status == PlanStatus::Timeout {
                    timeouts += 1;
                    continue;
                }
                let want = reference.plan_request(serde_json::from_slice(&node_request(a.start, a.goal)).unwrap()).unwrap();
                let path = |r: &PlanResponse| r.path.iter().map(|n| n.node).collect::<Vec<_>>();
                if got.status == want.status && path(got) == path(&want) {
                    same += 1;
                } else {
                    differ += 1;
                    eprintln!("differs at {nodes} nodes, version {version}: {:?} {:?} vs {:?} {:?}", got.status, path(got), want.status, path(&want));
                }
            }
        }
        println!(
            "answers equal to the single-threaded service at their state: {same} of {} ({differ} differ, {timeouts} timed out)",
            answered.len()
        );
    });
}
