//! `vrm plan` and the validity checker, judged by the simulator's exact geometry. On the
//! bundled 2,000-node roadmap the gold-standard check of the planned edges is asserted
//! for the three bundled query pairs; `tests/cli/eval.rs` asserts it over random pairs
//! (`vrm eval plan`).

use vrm_core::plan::{ObstacleSet, ValidityChecker};
use vrm_core::preprocess::Preprocessor;
use vrm_core::roadmap::Roadmap;
use vrm_mcap::{FrameSetReader, IngestOptions};
use vrm_sim::Simulator;

use crate::common::{arg, repo, rewrite_recording, vrm_err, vrm_ok};

fn build(scenario: &str, out: &std::path::Path) {
    vrm_ok(&[
        "-q",
        "build",
        &format!("recordings/{scenario}/roadmap.mcap"),
        "--metric",
        "rp-l2",
        "--background",
        &format!("recordings/{scenario}/background.mcap"),
        "--out",
        arg(out),
    ]);
}

/// (nodes the images call free that collide in truth, colliding nodes called free as a
/// fraction of the free ones in truth = false-collision rate)
fn node_truth(scenario: &str, roadmap: &Roadmap) -> (usize, f64) {
    node_truth_with(scenario, roadmap, None)
}

/// Like [`node_truth`]; with `only_view`, the other views' obstacles are made to cover the
/// whole image, so a node collides iff it overlaps the obstacle in that one view.
fn node_truth_with(scenario: &str, roadmap: &Roadmap, only_view: Option<usize>) -> (usize, f64) {
    let sim = Simulator::builtin(scenario).unwrap();
    let pre = Preprocessor::new(roadmap.params().preprocess.clone(), roadmap.backgrounds().clone()).unwrap();
    let mut options = IngestOptions::default();
    options.sync.require_joints = false;
    let scene = FrameSetReader::open(repo().join(format!("recordings/{scenario}/obstacles.mcap")), options)
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    let masks = roadmap
        .params()
        .cameras
        .iter()
        // The margin of `vrm plan` (1 px).
        .enumerate()
        .map(|(v, c)| {
            let mask = pre.obstacle_mask(&c.name, &scene.view(&c.name).unwrap().image).unwrap().dilated(1);
            match only_view {
                Some(keep) if keep != v => vrm_core::BitMask::from_fn(c.width, c.height, |_, _| true),
                _ => mask,
            }
        })
        .collect();
    let checker = ValidityChecker::new(roadmap, ObstacleSet::for_roadmap(roadmap, masks).unwrap()).unwrap();
    let (mut missed, mut false_collisions, mut truly_free) = (0, 0, 0);
    for (i, node) in roadmap.nodes().iter().enumerate() {
        let collides = sim.collides(node.joints.as_ref().unwrap());
        if checker.is_free(i) && collides {
            missed += 1;
        }
        if !collides {
            truly_free += 1;
            if !checker.is_free(i) {
                false_collisions += 1;
            }
        }
    }
    (missed, f64::from(false_collisions) / f64::from(truly_free))
}

#[test]
fn no_node_the_images_call_free_collides() {
    let dir = tempfile::tempdir().unwrap();
    for scenario in ["planar2", "crs_a465"] {
        let out = dir.path().join(format!("{scenario}.vrm"));
        build(scenario, &out);
        let roadmap = Roadmap::load(&out).unwrap();
        let (missed, false_rate) = node_truth(scenario, &roadmap);
        eprintln!(
            "{scenario}: {missed} free-looking nodes collide; false-collision rate {:.1} % (every view)",
            100.0 * false_rate
        );
        assert_eq!(missed, 0, "{scenario}: the Visual Collision Theorem says free images are free poses");
        // A checker that called every node colliding would pass the line above: the
        // false collisions are bounded too (measured: planar2 1.5 %, crs_a465 29.8 %, where
        // the bundled cylinder stands between the side camera and the column).
        let ceiling = if scenario == "planar2" { 0.05 } else { 0.35 };
        assert!(false_rate < ceiling, "{scenario}: false-collision rate {false_rate} above {ceiling}");
        if roadmap.params().cameras.len() > 1 {
            for (v, camera) in roadmap.params().cameras.iter().enumerate() {
                let (missed, rate) = node_truth_with(scenario, &roadmap, Some(v));
                eprintln!(
                    "{scenario}: with the {} view alone: {missed} missed, false-collision rate {:.1} %",
                    camera.name,
                    100.0 * rate
                );
                assert_eq!(missed, 0, "{scenario}: one view is enough for the theorem");
                // Colliding in every view implies colliding in this one: the multi-view
                // rule never calls more nodes colliding than a single view does.
                assert!(false_rate <= rate, "{scenario}: every view {false_rate} > {} alone {rate}", camera.name);
            }
        }
    }
}

/// True when a joint with limits moves more than half a turn from `a` to `b`: the images
/// show that joint the short way round, the robot moves it the long way.
fn long_way(sim: &Simulator, a: &[f64], b: &[f64]) -> bool {
    sim.joints()
        .iter()
        .zip(a.iter().zip(b))
        .any(|(j, (x, y))| !matches!(j.kind, vrm_sim::JointKind::Continuous) && (x - y).abs() > std::f64::consts::PI)
}

/// LTS and ITP between the bundled query pairs, judged by the simulator: every path node is
/// free, and every planned edge (node to node, the roadmap's joints) that the gold standard
/// (1° steps, limited joints moved linearly as the robot moves them) calls unsafe is one on
/// which a limited joint goes the long way round, the motion the joint-limit guard refuses.
/// With `--limited-joints` declared no such edge is left, so no planned edge is unsafe.
/// Measured at these 2,000 nodes: undeclared, ITP's path for (0, 1) crosses the waist's
/// ±175° stop twice (edges 6 and 7 between nodes, both unsafe), LTS's paths are safe;
/// declared, LTS finds (0, 1) and (2, 3) on 10 safe edges, ITP finds none of the three.
#[test]
fn plans_between_the_bundled_queries_pass_only_free_nodes() {
    let dir = tempfile::tempdir().unwrap();
    let roadmap_path = dir.path().join("crs.vrm");
    build("crs_a465", &roadmap_path);
    let roadmap = Roadmap::load(&roadmap_path).unwrap();
    let sim = Simulator::builtin("crs_a465").unwrap();
    let queries = "recordings/crs_a465/queries.mcap";
    let query_joints: Vec<Vec<f64>> = FrameSetReader::open(repo().join(queries), IngestOptions::default())
        .unwrap()
        .map(|fs| fs.unwrap().joints.expect("the bundled queries carry their joints").positions)
        .collect();
    assert_eq!(query_joints.len(), 6, "three start/goal pairs");
    let step = 1f64.to_radians();
    // (limits declared, paths found, unsafe planned edges, long-way planned edges)
    let mut tally = Vec::new();
    for limits in [false, true] {
        let (mut found, mut unsafe_edges, mut long_edges) = (0, 0, 0);
        for (s, g) in [(0usize, 1usize), (2, 3), (4, 5)] {
            for planner in ["lts", "itp"] {
                let (si, gi) = (s.to_string(), g.to_string());
                let mut args = vec![
                    "-q",
                    "plan",
                    arg(&roadmap_path),
                    "--obstacles",
                    "recordings/crs_a465/obstacles.mcap",
                    "--start",
                    queries,
                    "--start-index",
                    &si,
                    "--goal",
                    queries,
                    "--goal-index",
                    &gi,
                    "--local-planner",
                    planner,
                    "--json",
                ];
                if limits {
                    args.extend(["--limited-joints", "waist,shoulder,elbow"]);
                }
                let v: serde_json::Value = serde_json::from_str(vrm_ok(&args).trim()).unwrap();
                for key in ["status", "local_planner", "cost", "path", "timings_ms"] {
                    assert!(!v[key].is_null(), "{key} missing: {v}");
                }
                let what = format!("({s}, {g}) {planner}, limits declared: {limits}");
                if v["status"] != "found" {
                    eprintln!("{what}: {}", v["status"]);
                    continue;
                }
                found += 1;
                let nodes: Vec<usize> =
                    v["path"].as_array().unwrap().iter().map(|p| p["node"].as_u64().unwrap() as usize).collect();
                assert!(!nodes.is_empty(), "{what}: a found path has nodes: {v}");
                let joints: Vec<Vec<f64>> = nodes.iter().map(|&n| roadmap.nodes()[n].joints.clone().unwrap()).collect();
                for (q, n) in joints.iter().zip(&nodes) {
                    assert!(!sim.collides(q), "{what}: path node {n} collides");
                }
                let unsafe_at: Vec<usize> =
                    (0..joints.len() - 1).filter(|&e| !sim.edge_is_safe(&joints[e], &joints[e + 1], step)).collect();
                let long_at: Vec<usize> =
                    (0..joints.len() - 1).filter(|&e| long_way(&sim, &joints[e], &joints[e + 1])).collect();
                // The start and goal attachments are judged by the images alone; the
                // query's pose against the attached node's is reported, not asserted: the
                // cameras cannot always tell the CRS's mirrored branch. Measured:
                // (2, 3)'s start (150°, 57°, 50°) attaches to a node at (11°, -50°, -52°),
                // shoulder and elbow negated, and the straight joint motion between them
                // collides.
                let (start_edge, goal_edge) = (
                    sim.edge_is_safe(&query_joints[s], &joints[0], step),
                    sim.edge_is_safe(&joints[joints.len() - 1], &query_joints[g], step),
                );
                eprintln!(
                    "{what}: {} nodes, planned edges unsafe by the gold standard {unsafe_at:?} of {}, long way round {long_at:?}; start/goal attachments safe: {start_edge}/{goal_edge}",
                    nodes.len(),
                    nodes.len() - 1
                );
                assert!(
                    unsafe_at.iter().all(|e| long_at.contains(e)),
                    "{what}: planned edges {unsafe_at:?} are unsafe by the gold standard, only {long_at:?} go the long way round"
                );
                unsafe_edges += unsafe_at.len();
                long_edges += long_at.len();
            }
        }
        tally.push((limits, found, unsafe_edges, long_edges));
    }
    eprintln!("(limits declared, found, unsafe planned edges, long-way planned edges): {tally:?}");
    let [(_, found_free, unsafe_free, _), (_, found_limited, unsafe_limited, long_limited)] = tally[..] else {
        unreachable!()
    };
    assert!(found_free >= 3 && found_limited >= 2, "plans found: {tally:?}");
    assert_eq!((long_limited, unsafe_limited), (0, 0), "limits declared: no edge goes the long way round: {tally:?}");
    // Undeclared, the images' short way is taken for the robot's: the gold standard sees it.
    assert!(unsafe_free > 0, "undeclared limits: some planned edge crosses the waist's stop: {tally:?}");
}

#[test]
fn bad_plan_input_is_a_status_or_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let roadmap_path = dir.path().join("crs.vrm");
    build("crs_a465", &roadmap_path);
    let roadmap = Roadmap::load(&roadmap_path).unwrap();
    let sim = Simulator::builtin("crs_a465").unwrap();
    let q = "recordings/crs_a465/queries.mcap";
    // A start whose pose collides: a roadmap frame set that the exact geometry says
    // collides and that the images see overlapping the obstacle in both views.
    let colliding = (0..roadmap.len())
        .find(|&i| sim.collides(roadmap.nodes()[i].joints.as_ref().unwrap()))
        .expect("some sampled pose collides");
    let out = vrm_ok(&[
        "-q",
        "plan",
        arg(&roadmap_path),
        "--obstacles",
        "recordings/crs_a465/obstacles.mcap",
        "--start",
        "recordings/crs_a465/roadmap.mcap",
        "--start-index",
        &colliding.to_string(),
        "--goal",
        q,
        "--goal-index",
        "1",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["status"], "start_in_collision", "{v}");
    // Obstacle images of another robot's cameras.
    let err = vrm_err(&[
        "-q",
        "plan",
        arg(&roadmap_path),
        "--obstacles",
        "recordings/planar2/obstacles.mcap",
        "--start",
        q,
        "--goal",
        q,
        "--goal-index",
        "1",
    ]);
    assert!(err.contains("planar2/obstacles.mcap") && err.contains("front"), "{err}");
    // An unknown local planner, and a goal index past the end.
    let err = vrm_err(&[
        "-q",
        "plan",
        arg(&roadmap_path),
        "--obstacles",
        "recordings/crs_a465/obstacles.mcap",
        "--start",
        q,
        "--goal",
        q,
        "--local-planner",
        "rrt",
    ]);
    assert!(err.contains("rrt"), "{err}");
    let err = vrm_err(&[
        "-q",
        "plan",
        arg(&roadmap_path),
        "--obstacles",
        "recordings/crs_a465/obstacles.mcap",
        "--start",
        q,
        "--goal",
        q,
        "--goal-index",
        "99",
    ]);
    assert!(err.contains("99"), "{err}");
    // A limited joint the roadmap does not have: the error lists the roadmap's joints.
    let err = vrm_err(&[
        "-q",
        "plan",
        arg(&roadmap_path),
        "--obstacles",
        "recordings/crs_a465/obstacles.mcap",
        "--start",
        q,
        "--goal",
        q,
        "--limited-joints",
        "waist,wrist9",
    ]);
    assert!(err.contains("wrist9") && err.contains("waist, shoulder, elbow"), "{err}");
    // Declared limits and an ITP stroke radius are accepted and reported.
    let out = vrm_ok(&[
        "-q",
        "plan",
        arg(&roadmap_path),
        "--obstacles",
        "recordings/crs_a465/obstacles.mcap",
        "--start",
        q,
        "--goal",
        q,
        "--goal-index",
        "1",
        "--local-planner",
        "itp",
        "--limited-joints",
        "waist,shoulder,elbow",
        "--sweep-radius",
        "2.5",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["sweep_radius_px"], 2.5, "{v}");
    let err = vrm_err(&[
        "-q",
        "plan",
        arg(&roadmap_path),
        "--obstacles",
        "recordings/crs_a465/obstacles.mcap",
        "--start",
        q,
        "--goal",
        q,
        "--sweep-radius=-1",
    ]);
    assert!(err.contains("--sweep-radius"), "{err}");
}

#[test]
fn plan_without_a_local_planner_runs_the_safest_the_roadmap_supports_and_says_which() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name);
    vrm_ok(&[
        "-q",
        "simulate",
        "planar2",
        "--samples",
        "600",
        "--seed",
        "3",
        "--image-format",
        "jpeg",
        "--out",
        arg(&p("rec.mcap")),
        "--background",
        arg(&p("bg.mcap")),
        "--obstacles",
        arg(&p("obs.mcap")),
        "--queries",
        arg(&p("q.mcap")),
        "--query-count",
        "2",
    ]);
    // As a rig's recording: no tracked points, no joint states; and a recording with
    // tracked points but no joint states.
    let jpeg = vrm_mcap::writer::ImageFormat::FoxgloveCompressedJpeg(90);
    let n = rewrite_recording(&p("rec.mcap"), &p("rig.mcap"), jpeg, |fs| {
        fs.views.iter_mut().for_each(|v| v.tracked_points = None);
        fs.joints = None;
    });
    assert_eq!(rewrite_recording(&p("rec.mcap"), &p("points.mcap"), jpeg, |fs| fs.joints = None), n);
    assert_eq!(n, 600);
    let build = |rec: &str, out: &str, extra: &[&str]| {
        let (rec, bg, out) = (p(rec), p("bg.mcap"), p(out));
        let mut a = vec!["-q", "build", arg(&rec), "--background", arg(&bg), "--out", arg(&out)];
        a.extend_from_slice(extra);
        vrm_ok(&a);
    };
    build("rec.mcap", "jointed.vrm", &[]);
    build("points.mcap", "tracked.vrm", &[]);
    // The rewritten recording declares no link colours: the user gives them.
    build("rig.mcap", "rig.vrm", &["--link-colors", "220,50,50;40,90,220"]);
    build("rig.mcap", "plain.vrm", &["--link-colors", "none"]);
    // `vrm plan` from query 0 to query 1 on `roadmap`, run by `run` (vrm_ok or vrm_err).
    let plan_with = |run: fn(&[&str]) -> String, roadmap: &str, extra: &[&str]| {
        let (q, obs, r) = (p("q.mcap"), p("obs.mcap"), p(roadmap));
        let mut a = vec!["-q", "plan", arg(&r), "--obstacles", arg(&obs), "--start", arg(&q), "--goal", arg(&q)];
        a.extend_from_slice(&["--goal-index", "1"]);
        a.extend_from_slice(extra);
        run(&a)
    };
    let plan = |roadmap: &str, extra: &[&str]| plan_with(vrm_ok, roadmap, extra);
    let json = |out: String| -> serde_json::Value { serde_json::from_str(out.trim()).unwrap() };
    for (roadmap, safest, why) in [
        ("jointed.vrm", "jseg", "every node has joint states"),
        ("tracked.vrm", "itp", "every view has tracked points"),
        ("rig.vrm", "vitp", "the preprocessing knows link colours"),
        ("plain.vrm", "lts", "no link colours"),
    ] {
        assert_eq!(json(plan(roadmap, &["--json"]))["local_planner"], safest, "{roadmap}");
        let text = plan(roadmap, &[]);
        assert!(text.contains(&format!("({safest} local planner: the safest this roadmap supports, as ")), "{text}");
        assert!(text.contains(why), "{roadmap}: the reason is given: {text}");
    }
    // Named, it is the one named (and the text does not claim a choice).
    assert_eq!(json(plan("rig.vrm", &["--local-planner", "jnst", "--json"]))["local_planner"], "jnst");
    let text = plan("rig.vrm", &["--local-planner", "lts"]);
    assert!(text.contains("(lts local planner)"), "{text}");
    // visual ITP on a roadmap without link colours: the error says what it needs.
    let err = plan_with(vrm_err, "plain.vrm", &["--local-planner", "vitp"]);
    assert!(err.contains("vitp") && err.contains("link"), "{err}");
}
