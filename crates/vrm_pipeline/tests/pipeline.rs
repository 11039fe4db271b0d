//! The pipeline end to end on simulated recordings: one pass over the source, the
//! observers' events, the plan service under concurrent obstacle updates, deadlines.
#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions: a failure is a panic

use std::sync::{Arc, Mutex};
use std::time::Instant;

use vrm_core::plan::PlanStatus;
use vrm_core::preprocess::{BackgroundModel, BackgroundSet, PreprocessConfig};
use vrm_core::roadmap::{BuildOptions, Roadmap};
use vrm_core::{FrameSet, View};
use vrm_mcap::writer::{RecordingWriter, WriterOptions};
use vrm_pipeline::{
    build_roadmap, link_colors, median_background, Background, BuildConfig, FrameSetSource, FrameSetsPreprocessed,
    McapSource, NoObserver, Observer, ObstaclesApplied, PlanAnswered, PlanQuery, PlanService, PlanState, Pose,
    RoadmapBuilt, ServiceOptions, Stage, VecSource,
};
use vrm_sim::Simulator;

fn frames(sim: &Simulator, n: usize, seed: u64) -> Vec<FrameSet> {
    let names = sim.joint_names();
    sim.frames(n, seed).map(|f| f.to_frame_set(sim.frame_time_ns(0, f.index), &names)).collect()
}

/// A recording of `sets` declaring `robot_colors` in its metadata, as `vrm simulate` does.
fn write_recording(path: &std::path::Path, sets: &[FrameSet], robot_colors: &[[u8; 3]]) {
    let file = std::fs::File::create(path).unwrap();
    let mut w = RecordingWriter::new(std::io::BufWriter::new(file), WriterOptions::default()).unwrap();
    let colors = serde_json::to_string(robot_colors).unwrap();
    w.write_metadata(vrm_mcap::writer::RECORDING_METADATA, [("robot_colors".to_string(), colors)].into()).unwrap();
    w.write_frame_sets(sets).unwrap();
    w.finish().unwrap();
}

fn backgrounds(sim: &Simulator) -> BackgroundSet {
    let mut set = BackgroundSet::new();
    for v in sim.render_background() {
        set.insert(v.camera, BackgroundModel::from_image(v.image));
    }
    set
}

fn scene(views: Vec<vrm_sim::RenderedView>) -> FrameSet {
    let views = views.into_iter().map(|v| View { camera: v.camera, stamp_ns: 0, image: v.image, tracked_points: None });
    FrameSet { time_ns: 0, views: views.collect(), joints: None }
}

fn planar2_roadmap(n: usize) -> (Simulator, Roadmap) {
    let sim = Simulator::builtin("planar2").unwrap();
    let config = BuildConfig {
        options: BuildOptions { k: 10, ..BuildOptions::default() },
        preprocess: PreprocessConfig { links: link_colors(sim.robot_colors()), ..PreprocessConfig::default() },
    };
    let mut source = VecSource::new("simulated planar2", frames(&sim, n, 3));
    let background = Background::Models { models: backgrounds(&sim), description: "simulated empty scene".into() };
    let built = build_roadmap(&mut source, background, &config, &NoObserver).unwrap();
    (sim, built.roadmap)
}

/// Records every event, in order.
#[derive(Default)]
struct Recorder(Mutex<Vec<String>>);

impl Recorder {
    fn push(&self, s: String) {
        self.0.lock().unwrap().push(s);
    }
    fn events(&self) -> Vec<String> {
        self.0.lock().unwrap().clone()
    }
}

impl Observer for Recorder {
    fn source_opened(&self, info: &vrm_pipeline::SourceInfo) {
        self.push(format!("source {}", info.name));
    }
    fn stage_started(&self, stage: Stage) {
        self.push(format!("start {stage:?}"));
    }
    fn stage_finished(&self, stage: Stage) {
        self.push(format!("end {stage:?}"));
    }
    fn background_ready(&self, b: &BackgroundSet) {
        self.push(format!("background {}", b.len()));
    }
    fn frame_sets_preprocessed(&self, e: &FrameSetsPreprocessed<'_>) {
        assert_eq!(e.raw.len(), e.processed.len());
        self.push(format!("batch {} {}", e.first_index, e.processed.len()));
    }
    fn roadmap_built(&self, e: &RoadmapBuilt<'_>) {
        self.push(format!("built {} {} {:?}", e.roadmap.len(), e.summary.edges, e.summary.estimated_dof));
    }
    fn obstacles_applied(&self, e: &ObstaclesApplied<'_>) {
        let colliding = e.statuses.iter().filter(|s| !s.is_free()).count();
        self.push(format!("obstacles v{} {} colliding", e.version, colliding));
    }
    fn plan_answered(&self, e: &PlanAnswered<'_>) {
        self.push(format!("plan {} {}", e.response.status.as_str(), e.response.path.len()));
    }
}

#[test]
fn build_reads_the_recording_once_and_equals_the_two_pass_build() {
    let sim = Simulator::builtin("crs_a465").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("crs.mcap");
    let sets = frames(&sim, 300, 5);
    write_recording(&path, &sets, &sim.robot_colors());
    let size = std::fs::metadata(&path).unwrap().len();
    let config = BuildConfig {
        options: BuildOptions { k: 8, ..BuildOptions::default() },
        preprocess: PreprocessConfig { links: link_colors(sim.robot_colors()), ..PreprocessConfig::default() },
    };

    // One pass: the median is estimated from the frames buffered on the way.
    let mut source = McapSource::open(&path, Default::default()).unwrap();
    assert_eq!(source.info().link_colors, link_colors(sim.robot_colors()), "metadata read from the same open");
    let recorder = Recorder::default();
    let one = build_roadmap(&mut source, Background::median(), &config, &recorder).unwrap();
    let read = source.progress().bytes_read;
    assert!(read <= size, "read {read} bytes of a {size}-byte file: more than one pass");
    assert!(read * 10 >= size * 9, "read only {read} of {size} bytes");
    assert_eq!(one.summary.background_frame_sets, Some(300));
    assert!(!one.roadmap.backgrounds().is_empty(), "the roadmap comes back with its backgrounds");

    // Two passes, as before: the median of a first full read, then the build.
    let mut estimator = config.preprocess.background_estimator();
    for fs in &sets {
        estimator.push(fs).unwrap();
    }
    let models = estimator.finish();
    let mut again = McapSource::open(&path, Default::default()).unwrap();
    let two =
        build_roadmap(&mut again, Background::Models { models, description: "median".into() }, &config, &NoObserver)
            .unwrap();
    assert_eq!(one.roadmap, two.roadmap, "one pass builds what two passes built");

    // The observer saw the stages in order, with the counts the summary reports.
    let events = recorder.events();
    let expected_head = [
        format!("source {}", path.display()),
        "start Background".to_string(),
        "end Background".to_string(),
        "background 2".to_string(),
        "start Reading".to_string(),
        "batch 0 256".to_string(),
        "batch 256 44".to_string(),
        "end Reading".to_string(),
        "start Graph".to_string(),
        "end Graph".to_string(),
        format!("built 300 {} {:?}", one.summary.edges, one.summary.estimated_dof),
    ];
    assert_eq!(events, expected_head);
    assert_eq!(one.summary.nodes, 300);
    assert_eq!(one.summary.edges, one.roadmap.graph().edge_count());
}

#[test]
fn a_small_median_buffer_takes_the_background_from_the_first_frames() {
    let sim = Simulator::builtin("planar2").unwrap();
    let sets = frames(&sim, 120, 9);
    let config = BuildConfig::default();
    let frame_bytes: usize = sets[0].views.iter().map(|v| v.image.as_raw().len()).sum();
    let mut source = VecSource::new("planar2", sets.clone());
    let built = build_roadmap(&mut source, Background::Median { buffer_bytes: 40 * frame_bytes }, &config, &NoObserver)
        .unwrap();
    assert_eq!(built.summary.background_frame_sets, Some(40));
    assert_eq!(built.roadmap.len(), 120, "every frame set is still a node");
    let mut estimator = config.preprocess.background_estimator();
    for fs in &sets[..40] {
        estimator.push(fs).unwrap();
    }
    assert_eq!(built.roadmap.backgrounds(), &estimator.finish());
}

#[test]
fn a_background_recording_without_images_is_an_error_naming_it() {
    let mut empty = VecSource::new("empty.mcap", Vec::new());
    let err = median_background(&mut empty).unwrap_err().to_string();
    assert!(err.contains("empty.mcap") && err.contains("no images"), "{err}");
}

fn obstacle_scene(sim: &Simulator) -> FrameSet {
    scene(sim.render_obstacles())
}

/// Rendered images of poses that are free in truth.
fn free_pose_images(sim: &Simulator, count: usize, seed: u64) -> Vec<FrameSet> {
    let names = sim.joint_names();
    sim.sample_configurations(50 * count, seed)
        .into_iter()
        .filter(|q| !sim.collides(q))
        .take(count)
        .enumerate()
        .map(|(i, q)| sim.render_frame(i, q, seed).to_frame_set(0, &names))
        .collect()
}

#[test]
fn plans_avoid_the_obstacles_and_report_them_to_observers() {
    let (sim, roadmap) = planar2_roadmap(1500);
    let recorder = Arc::new(Recorder::default());
    let service = PlanService::new(roadmap, ServiceOptions::default())
        .unwrap()
        .with_observers(vrm_pipeline::Observers::new().with(recorder.clone()));
    let update = service.set_obstacles(&obstacle_scene(&sim), "obstacles").unwrap();
    assert!(update.colliding_nodes > 0 && update.free_nodes > 0, "{update:?}");
    let poses = free_pose_images(&sim, 6, 11);
    let mut found = 0;
    for pair in poses.chunks_exact(2) {
        let r = service.plan(&PlanQuery::new(Pose::Images(pair[0].clone()), Pose::Images(pair[1].clone()))).unwrap();
        assert_eq!(r.obstacles_version, 1);
        if r.status == PlanStatus::Found {
            found += 1;
            for p in &r.path {
                let q = p.joints.as_ref().unwrap();
                assert!(!sim.collides(&q.positions), "path node {} collides in truth", p.node);
            }
        }
    }
    assert!(found >= 2, "found {found} of 3");
    let events = recorder.events();
    assert_eq!(events[0], format!("obstacles v1 {} colliding", update.colliding_nodes));
    assert_eq!(events.len(), 4, "{events:?}");
    assert!(events[1..].iter().all(|e| e.starts_with("plan ")), "{events:?}");
    assert_eq!(service.status().plans_answered, 3);
}

#[test]
fn a_deadline_shorter_than_the_search_is_a_timeout_not_an_error() {
    let (sim, roadmap) = planar2_roadmap(800);
    let service = PlanService::new(roadmap, ServiceOptions::default()).unwrap();
    service.set_obstacles(&obstacle_scene(&sim), "obstacles").unwrap();
    let (start, goal) = (Pose::Node(0), Pose::Node(400));
    let free = |i: usize| service.with_state(|s| s.checker().is_free(i));
    assert!(free(0) && free(400), "the test's nodes must be free");
    let unbounded = service.plan(&PlanQuery::new(start.clone(), goal.clone())).unwrap();
    assert_ne!(unbounded.status, PlanStatus::Timeout);
    let query = PlanQuery { deadline: Some(Instant::now()), ..PlanQuery::new(start, goal) };
    let timed = service.plan(&query).unwrap();
    assert_eq!(timed.status, PlanStatus::Timeout);
    assert!(timed.path.is_empty());
    assert_eq!(serde_json::to_value(&timed).unwrap()["status"], "timeout");
}

#[test]
fn concurrent_plans_each_answer_one_consistent_obstacle_state() {
    let (sim, roadmap) = planar2_roadmap(1200);
    // Obstacle states: none, the scenario's, and the scenario's shifted by a few pixels.
    let base = obstacle_scene(&sim);
    let shifted = |dx: u32| {
        let mut s = base.clone();
        for v in &mut s.views {
            let src = v.image.clone();
            for y in 0..src.height() {
                for x in 0..src.width() {
                    let from = x.saturating_sub(dx);
                    if let Some(rgb) = src.get(from, y) {
                        v.image.put(x, y, rgb);
                    }
                }
            }
        }
        s
    };
    let scenes = [base.clone(), shifted(6), shifted(12), base];
    let poses = free_pose_images(&sim, 8, 23);
    let queries: Vec<PlanQuery> =
        poses.chunks_exact(2).map(|p| PlanQuery::new(Pose::Images(p[0].clone()), Pose::Images(p[1].clone()))).collect();

    // The single-threaded answers in every obstacle state (version v = after v updates).
    let mut reference = PlanState::new(roadmap.clone(), ServiceOptions::default()).unwrap();
    let mut expected = vec![queries.iter().map(|q| reference.plan(q).unwrap()).collect::<Vec<_>>()];
    for s in &scenes {
        let masks = reference.obstacle_masks(s, "scene").unwrap();
        reference.set_obstacle_masks(masks).unwrap();
        expected.push(queries.iter().map(|q| reference.plan(q).unwrap()).collect());
    }

    let service = Arc::new(PlanService::new(roadmap, ServiceOptions::default()).unwrap());
    let answers: Vec<(usize, vrm_pipeline::PlanResponse)> = std::thread::scope(|scope| {
        let writer = {
            let service = service.clone();
            let scenes = &scenes;
            scope.spawn(move || {
                for s in scenes {
                    service.set_obstacles(s, "scene").unwrap();
                }
            })
        };
        let planners: Vec<_> = (0..3)
            .map(|t| {
                let service = service.clone();
                let queries = &queries;
                scope.spawn(move || {
                    let mut out = Vec::new();
                    for round in 0..4 {
                        let qi = (t + round) % queries.len();
                        out.push((qi, service.plan(&queries[qi]).unwrap()));
                    }
                    out
                })
            })
            .collect();
        writer.join().unwrap();
        planners.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(answers.len(), 12);
    for (qi, answer) in &answers {
        let v = answer.obstacles_version as usize;
        let want = &expected[v][*qi];
        assert_eq!(answer.status, want.status, "query {qi} in obstacle state {v}");
        assert_eq!(answer.path, want.path, "query {qi} in obstacle state {v}");
        assert_eq!(answer.colliding_nodes, want.colliding_nodes, "query {qi} in obstacle state {v}");
    }
    // The states differ, so the test can tell them apart.
    assert!(expected.windows(2).any(|w| w[0][0].colliding_nodes != w[1][0].colliding_nodes));
    assert_eq!(service.status().obstacles_version, 4);
}

#[test]
fn inserted_frame_sets_grow_the_roadmap_as_a_rebuild_would() {
    let sim = Simulator::builtin("planar2").unwrap();
    let all = frames(&sim, 500, 31);
    let config = BuildConfig {
        options: BuildOptions { k: 8, ..BuildOptions::default() },
        preprocess: PreprocessConfig::default(),
    };
    let models = backgrounds(&sim);
    let build = |sets: Vec<FrameSet>| {
        let mut source = VecSource::new("planar2", sets);
        let bg = Background::Models { models: models.clone(), description: "empty".into() };
        build_roadmap(&mut source, bg, &config, &NoObserver).unwrap().roadmap
    };
    let service = PlanService::new(build(all[..400].to_vec()), ServiceOptions::default()).unwrap();
    let report = service.insert(&all[400..], "live").unwrap();
    assert_eq!((report.first_node, report.count, report.nodes), (400, 100, 500));
    let full = build(all);
    service.with_state(|s| {
        assert_eq!(s.roadmap().graph(), full.graph(), "insertion equals a rebuild");
        assert_eq!(s.checker().statuses().len(), 500);
    });
}

#[test]
fn a_plan_is_answered_while_an_insertion_is_held() {
    let (sim, roadmap) = planar2_roadmap(300);
    let service = PlanService::new(roadmap, ServiceOptions::default()).unwrap();
    let more = frames(&sim, 40, 59);
    let query = PlanQuery::new(Pose::Node(0), Pose::Node(299));
    let before = service.plan(&query).unwrap();
    assert_eq!(before.status, PlanStatus::Found);
    // The insertion is prepared (its graph growth computed) and held uncommitted while
    // another thread plans: the plan is answered on the roadmap as it was.
    let pending = service.prepare_insert(&more, "live").unwrap();
    assert_eq!(pending.len(), 40);
    let (during, nodes_during) = std::thread::scope(|scope| {
        scope.spawn(|| (service.plan(&query).unwrap(), service.status().nodes)).join().unwrap()
    });
    assert_eq!(nodes_during, 300);
    assert_eq!((during.status, &during.path), (before.status, &before.path));
    let report = pending.commit().unwrap();
    assert_eq!((report.first_node, report.count, report.nodes), (300, 40, 340));
    assert!(report.prepare_ms > 0.0 && report.apply_ms >= 0.0, "{report:?}");
    assert_eq!(service.status().nodes, 340);
    assert_eq!(service.plan(&PlanQuery::new(Pose::Node(0), Pose::Node(339))).unwrap().status, PlanStatus::Found);
}

/// A service warmed before its first query has made its default planner (and built
/// jseg's index, see the jseg tests); one that is not makes it on first use.
#[test]
fn a_warmed_service_has_made_its_default_planner() {
    let (_, roadmap) = planar2_roadmap(120);
    let made = |service: &PlanService| service.with_state(|s| format!("{s:?}"));
    let service = PlanService::new(roadmap.clone(), ServiceOptions::default()).unwrap();
    assert!(made(&service).contains("Validators { made: [] }"), "{}", made(&service));
    service.warm_default_planner();
    assert!(made(&service).contains(r#"Validators { made: ["jseg"] }"#), "{}", made(&service));
    let options = ServiceOptions { local_planner: "lts".into(), ..ServiceOptions::default() };
    let service = PlanService::new(roadmap, options).unwrap();
    service.warm_default_planner();
    assert!(made(&service).contains(r#"Validators { made: ["lts"] }"#), "{}", made(&service));
}

/// A warmed service searches as A* on its landmark distances: between the same rendered
/// poses, around the same obstacles, each plan has the cost of the plain search's (the
/// same status, a path free in truth) and settles fewer nodes in all; an insertion drops
/// the landmarks (the next plans search plainly) until the next warm.
#[test]
fn a_warmed_service_searches_towards_the_goal_for_the_same_cost() {
    let (sim, roadmap) = planar2_roadmap(1500);
    let plain = PlanService::new(roadmap.clone(), ServiceOptions::default()).unwrap();
    let guided = PlanService::new(roadmap, ServiceOptions::default()).unwrap();
    guided.warm_default_planner();
    for service in [&plain, &guided] {
        service.set_obstacles(&obstacle_scene(&sim), "obstacles").unwrap();
    }
    let poses = free_pose_images(&sim, 16, 23);
    let (mut settled_plain, mut settled_guided, mut found) = (0, 0, 0);
    for pair in poses.chunks_exact(2) {
        let query = PlanQuery::new(Pose::Images(pair[0].clone()), Pose::Images(pair[1].clone()));
        let (a, b) = (plain.plan(&query).unwrap(), guided.plan(&query).unwrap());
        assert_eq!(a.status, b.status);
        if a.status != PlanStatus::Found {
            continue;
        }
        found += 1;
        assert!(!a.search_guided && b.search_guided);
        assert!((a.cost - b.cost).abs() <= 1e-9 * a.cost, "{} vs {}", a.cost, b.cost);
        for p in &b.path {
            assert!(!sim.collides(&p.joints.as_ref().unwrap().positions), "path node {} collides", p.node);
        }
        settled_plain += a.nodes_settled;
        settled_guided += b.nodes_settled;
    }
    assert!(found >= 4, "found {found} of 8");
    assert!(settled_guided < settled_plain, "settled {settled_guided} guided, {settled_plain} plain");
    guided.insert(&frames(&sim, 8, 71), "live").unwrap();
    assert!(guided.with_state(|s| s.landmarks().is_none()));
    let after = guided.plan(&PlanQuery::new(Pose::Node(0), Pose::Node(1507))).unwrap();
    assert!(!after.search_guided || after.status != PlanStatus::Found);
    guided.warm_default_planner();
    assert_eq!(guided.with_state(|s| s.landmarks().map(|l| l.nodes().len())), Some(16));
}

/// A small insertion keeps the service's jseg validator and adds the new nodes to its
/// joint index (its radius kept): it judges every edge of the grown roadmap as a jseg
/// made anew on it with that radius does.
#[test]
fn a_kept_jseg_validator_takes_in_the_inserted_nodes() {
    use vrm_core::plan::{JointSegment, MotionValidator, ValidityChecker};
    let (sim, roadmap) = planar2_roadmap(300);
    let radius = JointSegment::new(JointSegment::RADIUS_FACTOR, JointSegment::STEP).radius(&roadmap).unwrap();
    let service = PlanService::new(roadmap, ServiceOptions::default()).unwrap();
    service.set_obstacles(&obstacle_scene(&sim), "obstacles").unwrap();
    let sweep = service.with_state(|s| {
        s.with_validator(None, |v| {
            let (u, w, _) = s.roadmap().graph().edges().next().unwrap();
            v.is_safe(s.roadmap(), s.checker().obstacles(), u as usize, w as usize).unwrap();
            assert_eq!(v.name(), "jseg");
        })
        .unwrap();
        s.sweep()
    });
    let more = frames(&sim, 40, 61);
    for batch in more.chunks(8) {
        service.insert(batch, "live").unwrap();
    }
    service.with_state(|s| {
        assert_eq!(s.roadmap().len(), 340);
        let made = JointSegment::new(sweep.jseg_radius, JointSegment::STEP)
            .with_end_factor(sweep.jseg_end_factor)
            .with_radius(radius);
        let fresh = ValidityChecker::new(s.roadmap(), s.checker().obstacles().clone()).unwrap();
        let verdicts = |v: &dyn MotionValidator| -> Vec<bool> {
            s.roadmap()
                .graph()
                .edges()
                .filter(|&(u, w, _)| u >= 300 || w >= 300)
                .map(|(u, w, _)| v.is_safe(s.roadmap(), fresh.obstacles(), u as usize, w as usize).unwrap())
                .collect()
        };
        let ours = s.with_validator(None, |v| verdicts(v)).unwrap();
        let theirs = verdicts(&made);
        assert_eq!(ours, theirs);
        assert!(ours.iter().any(|&ok| ok) && ours.iter().any(|&ok| !ok), "{} edges", ours.len());
    });
}

/// Insertion into an approximate (`--approximate`) roadmap finds the new nodes' neighbours
/// by searching its graph: the grown graph keeps the recall of the exact graph of all the
/// frame sets, and the adjacency is the symmetrisation of its lists.
#[test]
fn frame_sets_inserted_into_an_approximate_roadmap_keep_its_recall() {
    use vrm_core::features::Metric;
    use vrm_core::knn::{recall, KnnGraph};
    let sim = Simulator::builtin("planar2").unwrap();
    let all = frames(&sim, 900, 37);
    let models = backgrounds(&sim);
    let build = |sets: Vec<FrameSet>, approximate: bool| {
        let config = BuildConfig {
            options: BuildOptions { k: 8, metric: Metric::RpL2, approximate, ..BuildOptions::default() },
            preprocess: PreprocessConfig::default(),
        };
        let mut source = VecSource::new("planar2", sets);
        let bg = Background::Models { models: models.clone(), description: "empty".into() };
        build_roadmap(&mut source, bg, &config, &NoObserver).unwrap().roadmap
    };
    let service = PlanService::new(build(all[..700].to_vec(), true), ServiceOptions::default()).unwrap();
    for batch in all[700..].chunks(50) {
        service.insert(batch, "live").unwrap();
    }
    let exact = build(all, false);
    service.with_state(|s| {
        let graph = s.roadmap().graph();
        assert_eq!(graph.len(), 900);
        let r = recall(graph, exact.graph());
        let (mut hit, mut total) = (0, 0);
        for i in 700..900 {
            total += exact.graph().knn_ids(i).len();
            hit += exact.graph().knn_ids(i).iter().filter(|j| graph.knn_ids(i).contains(j)).count();
        }
        let inserted = hit as f64 / total as f64;
        assert!(r >= 0.95 && inserted >= 0.9, "recall {r:.3}, {inserted:.3} of the inserted nodes' lists");
        let (keys, ids, dist) = graph.directed_parts();
        let again =
            KnnGraph::from_directed(900, graph.k(), graph.key_kind(), keys.to_vec(), ids.to_vec(), dist.to_vec())
                .unwrap();
        assert_eq!(graph, &again);
    });
}

/// A service on a mapped roadmap file copies the mapped stores into memory when it first
/// inserts: the grown roadmap is the one a service on the loaded file grows.
#[test]
fn insertion_into_a_mapped_roadmap_equals_insertion_into_a_loaded_one() {
    let (sim, roadmap) = planar2_roadmap(300);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("planar2.vrm");
    roadmap.save(&path).unwrap();
    let mapped = PlanService::open(&path, ServiceOptions::default()).unwrap();
    let loaded = PlanService::new(Roadmap::load(&path).unwrap(), ServiceOptions::default()).unwrap();
    assert!(mapped.with_state(|s| s.roadmap().views().iter().all(|v| v.is_mapped())));
    let more = frames(&sim, 30, 67);
    for batch in more.chunks(10) {
        mapped.insert(batch, "live").unwrap();
        loaded.insert(batch, "live").unwrap();
    }
    mapped.with_state(|m| {
        loaded.with_state(|l| {
            assert!(m.roadmap().views().iter().all(|v| !v.is_mapped()));
            assert_eq!(m.roadmap(), l.roadmap());
            assert_eq!(m.roadmap().len(), 330);
            assert_eq!(m.roadmap().views()[0].foreground(329), l.roadmap().views()[0].foreground(329));
        })
    });
}

#[test]
fn a_scene_without_a_roadmap_camera_is_an_error_naming_it() {
    let (_sim, roadmap) = planar2_roadmap(200);
    let service = PlanService::new(roadmap, ServiceOptions::default()).unwrap();
    let empty = FrameSet { time_ns: 0, views: Vec::new(), joints: None };
    let err = service.set_obstacles(&empty, "obs.mcap").unwrap_err().to_string();
    assert!(err.contains("obs.mcap") && err.contains("top"), "{err}");
    let err = PlanService::new(
        service.with_state(|s| s.roadmap().clone()),
        ServiceOptions { local_planner: "rrt".into(), ..ServiceOptions::default() },
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("rrt"), "{err}");
}

#[test]
fn inserted_nodes_are_checked_as_a_fresh_checker_would() {
    use vrm_core::plan::ValidityChecker;
    let (sim, roadmap) = planar2_roadmap(300);
    let models = backgrounds(&sim);
    let config = BuildConfig {
        options: BuildOptions { k: 10, ..BuildOptions::default() },
        preprocess: PreprocessConfig { links: link_colors(sim.robot_colors()), ..PreprocessConfig::default() },
    };
    let service = PlanService::new(roadmap, ServiceOptions::default()).unwrap();
    service.set_obstacles(&obstacle_scene(&sim), "obstacles").unwrap();
    // The service's validator used before the insertions (jseg indexes the roadmap it first
    // sees): after them it must judge as one made for the grown roadmap.
    let before = service.with_state(|s| {
        s.with_validator(None, |v| {
            let (u, w, _) = s.roadmap().graph().edges().next().unwrap();
            v.is_safe(s.roadmap(), s.checker().obstacles(), u as usize, w as usize).unwrap();
            v.name().to_owned()
        })
        .unwrap()
    });
    assert_eq!(before, "jseg", "the planar2 roadmap has joints: auto picks jseg");
    // Batches of 3 and 1 (the direct path) and 60, 36 (the blocked one): 400 nodes.
    let more = frames(&sim, 100, 47);
    for (a, b) in [(0, 3), (3, 4), (4, 64), (64, 100)] {
        let report = service.insert(&more[a..b], "live").unwrap();
        assert_eq!((report.first_node, report.count), (300 + a, b - a));
    }
    // The independent truth: a checker made anew on the grown roadmap, and a rebuild.
    let mut all = frames(&sim, 300, 3);
    all.extend(more);
    let mut source = VecSource::new("simulated planar2", all);
    let bg = Background::Models { models, description: "simulated empty scene".into() };
    let rebuilt = build_roadmap(&mut source, bg, &config, &NoObserver).unwrap().roadmap;
    let verdicts = |s: &PlanState, checker: &ValidityChecker, v: &dyn vrm_core::plan::MotionValidator| -> Vec<bool> {
        s.roadmap()
            .graph()
            .edges()
            .filter(|&(u, w, _)| u >= 300 || w >= 300)
            .map(|(u, w, _)| {
                let (u, w) = (u as usize, w as usize);
                checker.is_free(u) && checker.is_free(w) && v.is_safe(s.roadmap(), checker.obstacles(), u, w).unwrap()
            })
            .collect()
    };
    let check = |what: &str| {
        service.with_state(|s| {
            assert_eq!(s.roadmap().graph(), rebuilt.graph(), "{what}: insertion equals a rebuild");
            let fresh = ValidityChecker::new(s.roadmap(), s.checker().obstacles().clone()).unwrap();
            assert_eq!(s.checker().statuses(), fresh.statuses(), "{what}: node statuses");
            assert_eq!(s.checker().boxes(), fresh.boxes(), "{what}: node boxes");
            let new = &fresh.statuses()[300..];
            assert!(new.iter().any(|st| st.is_free()) && new.iter().any(|st| !st.is_free()), "{what}: {new:?}");
            let ours = s.with_validator(None, |v| verdicts(s, s.checker(), v)).unwrap();
            let made = vrm_core::plan::validator_by_name(s.local_planner_name(None), s.sweep()).unwrap();
            let theirs = verdicts(s, &fresh, made.as_ref());
            assert_eq!(ours, theirs, "{what}: edge verdicts");
            assert!(ours.iter().any(|&ok| ok) && ours.iter().any(|&ok| !ok), "{what}: {} edges", ours.len());
        });
    };
    check("after insertion");
    // An obstacle update after the insertion rechecks through the extended boxes.
    let masks: Vec<_> = service.with_state(|s| s.checker().obstacles().masks().iter().map(|m| m.dilated(6)).collect());
    service.set_obstacle_masks(masks).unwrap();
    check("after a later obstacle update");
}

/// `PlanService::open` maps the file and leaves the views' colours to first use: a
/// roadmap file whose colours are damaged still answers plans that read none (the
/// default local planner), and JNST, which reads them, fails with the error naming the
/// file and section — never with black images.
#[test]
fn a_service_on_a_file_with_damaged_colours_plans_and_names_the_damage_where_they_are_read() {
    let (sim, roadmap) = planar2_roadmap(400);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("planar2.vrm");
    roadmap.save(&path).unwrap();
    let good = std::fs::read(&path).unwrap();
    // A colour byte: one whose damage `load` refuses and `open` accepts (the colours are
    // most of the file for an image roadmap, so a few tries find one).
    let damaged = dir.path().join("damaged.vrm");
    let at = (1..40)
        .map(|i| good.len() * i / 40)
        .find(|&at| {
            let mut bytes = good.clone();
            bytes[at] ^= 0x20;
            std::fs::write(&damaged, &bytes).unwrap();
            Roadmap::load(&damaged).is_err() && Roadmap::open(&damaged).is_ok()
        })
        .expect("no colour byte found");
    let msg = Roadmap::load(&damaged).unwrap_err().to_string();
    assert!(msg.contains("damaged.vrm") && msg.contains("section VIEW"), "byte {at}: {msg}");

    let service = PlanService::open(&damaged, ServiceOptions::default()).unwrap();
    service.set_obstacles(&obstacle_scene(&sim), "obstacles").unwrap();
    let free: Vec<usize> = (0..400).filter(|&i| service.with_state(|s| s.checker().is_free(i))).collect();
    assert!(free.len() > 100, "{} free nodes", free.len());
    let (start, goal) = (Pose::Node(free[0]), Pose::Node(free[free.len() / 2]));
    let plain = service.plan(&PlanQuery::new(start.clone(), goal.clone())).unwrap();
    assert_ne!(plain.status, PlanStatus::Timeout);
    let healthy = PlanService::open(&path, ServiceOptions::default()).unwrap();
    healthy.set_obstacles(&obstacle_scene(&sim), "obstacles").unwrap();
    let reference = healthy.plan(&PlanQuery::new(start.clone(), goal.clone())).unwrap();
    assert_eq!(
        (plain.status, plain.path.iter().map(|p| p.node).collect::<Vec<_>>()),
        (reference.status, reference.path.iter().map(|p| p.node).collect::<Vec<_>>()),
        "the damaged file's service plans as the healthy one's"
    );
    let jnst = PlanQuery { local_planner: Some("jnst".into()), ..PlanQuery::new(start.clone(), goal.clone()) };
    assert!(healthy.plan(&jnst).is_ok());
    let err = service.plan(&jnst).unwrap_err();
    let msg = std::iter::successors(Some(&err as &dyn std::error::Error), |e| e.source())
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join(": ");
    assert!(msg.contains("damaged.vrm") && msg.contains("section VIEW") && msg.contains("corrupted"), "{msg}");
}

/// ITP's screen — edges proved unsafe from their tracked points alone, which the lazy search
/// refuses without drawing their sweeps — refuses only edges ITP's validation refuses, most
/// of them; and the lazy planner with it returns the eager planner's answers (every edge
/// validated, nothing screened) on planar3.
#[test]
fn itp_screens_only_edges_it_refuses_and_plans_as_the_eager_planner() {
    let sim = Simulator::builtin("planar3").unwrap();
    let config = BuildConfig {
        options: BuildOptions { k: 10, ..BuildOptions::default() },
        preprocess: PreprocessConfig { links: link_colors(sim.robot_colors()), ..PreprocessConfig::default() },
    };
    let mut source = VecSource::new("simulated planar3", frames(&sim, 6000, 3));
    let background = Background::Models { models: backgrounds(&sim), description: "simulated empty scene".into() };
    let roadmap = build_roadmap(&mut source, background, &config, &NoObserver).unwrap().roadmap;
    let itp = |validation| ServiceOptions { local_planner: "itp".into(), validation, ..ServiceOptions::default() };
    let lazy = PlanService::new(roadmap.clone(), itp(vrm_core::plan::Validation::Lazy)).unwrap();
    let eager = PlanService::new(roadmap, itp(vrm_core::plan::Validation::Eager)).unwrap();
    for service in [&lazy, &eager] {
        service.set_obstacles(&obstacle_scene(&sim), "obstacles").unwrap();
    }
    let (edges, screened, refused) = lazy
        .with_state(|s| {
            s.with_validator(Some("itp"), |v| {
                let (r, checker) = (s.roadmap(), s.checker());
                let (mut edges, mut screened, mut refused) = (0, 0, 0);
                for u in (0..r.len()).filter(|&u| checker.is_free(u)) {
                    for (w, _) in r.graph().edges_of(u) {
                        let w = w as usize;
                        if !checker.is_free(w) {
                            continue;
                        }
                        let cheap = v.refuses_cheaply(r, checker.obstacles(), u, w);
                        let safe = v.is_safe(r, checker.obstacles(), u, w).unwrap();
                        assert!(!(cheap && safe), "edge {u} → {w}: screened out, but ITP passes it");
                        edges += 1;
                        screened += usize::from(cheap);
                        refused += usize::from(!safe);
                    }
                }
                (edges, screened, refused)
            })
        })
        .unwrap();
    eprintln!(
        "planar3 6,000 nodes: {edges} directed edges between free nodes, ITP refuses {refused}, screens {screened}"
    );
    assert!(screened * 2 > refused, "the screen finds most refusals: {screened} of {refused}");
    let poses = free_pose_images(&sim, 32, 17);
    let mut found = 0;
    for pair in poses.chunks_exact(2) {
        let query = PlanQuery::new(Pose::Images(pair[0].clone()), Pose::Images(pair[1].clone()));
        let (a, b) = (lazy.plan(&query).unwrap(), eager.plan(&query).unwrap());
        assert_eq!(a.status, b.status);
        let nodes = |r: &vrm_pipeline::PlanResponse| r.path.iter().map(|p| p.node).collect::<Vec<_>>();
        assert_eq!(nodes(&a), nodes(&b));
        assert!((a.cost - b.cost).abs() <= 1e-9 * b.cost.max(1.0), "{} vs {}", a.cost, b.cost);
        assert!(a.edges_validated <= b.edges_validated, "{} > {}", a.edges_validated, b.edges_validated);
        found += usize::from(a.status == PlanStatus::Found);
    }
    // Measured: 2 of 16 (at 6,000 nodes most planar3 pairs are not joined by ITP).
    assert!(found >= 2, "ITP found {found} of 16 paths at 6,000 nodes: too few to compare paths");
}
