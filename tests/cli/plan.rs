//! `vrm plan` and the validity checker, judged by the simulator's exact geometry. On the
//! bundled 2,000-node roadmap the gold-standard check of the path edges is reported;
//! `tests/cli/eval.rs` asserts it over random pairs (`vrm eval plan`).

use vrm_core::plan::{ObstacleSet, ValidityChecker};
use vrm_core::preprocess::Preprocessor;
use vrm_core::roadmap::Roadmap;
use vrm_mcap::{FrameSetReader, IngestOptions};
use vrm_sim::Simulator;

use crate::common::{arg, repo, vrm_err, vrm_ok};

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
    let pre = Preprocessor::new(roadmap.params.preprocess.clone(), roadmap.backgrounds.clone()).unwrap();
    let mut options = IngestOptions::default();
    options.sync.require_joints = false;
    let scene = FrameSetReader::open(repo().join(format!("recordings/{scenario}/obstacles.mcap")), options)
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    let masks = roadmap
        .params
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
    for (i, node) in roadmap.nodes.iter().enumerate() {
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
        if roadmap.params.cameras.len() > 1 {
            for (v, camera) in roadmap.params.cameras.iter().enumerate() {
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

#[test]
fn plans_between_the_bundled_queries_pass_only_free_nodes() {
    let dir = tempfile::tempdir().unwrap();
    let roadmap_path = dir.path().join("crs.vrm");
    build("crs_a465", &roadmap_path);
    let roadmap = Roadmap::load(&roadmap_path).unwrap();
    let sim = Simulator::builtin("crs_a465").unwrap();
    let queries = "recordings/crs_a465/queries.mcap";
    let mut found = 0;
    for (s, g) in [(0, 1), (2, 3), (4, 5)] {
        for planner in ["lts", "itp"] {
            let out = vrm_ok(&[
                "-q",
                "plan",
                arg(&roadmap_path),
                "--obstacles",
                "recordings/crs_a465/obstacles.mcap",
                "--start",
                queries,
                "--start-index",
                &s.to_string(),
                "--goal",
                queries,
                "--goal-index",
                &g.to_string(),
                "--local-planner",
                planner,
                "--json",
            ]);
            let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
            for key in ["status", "local_planner", "cost", "path", "timings_ms"] {
                assert!(!v[key].is_null(), "{key} missing: {v}");
            }
            if v["status"] != "found" {
                eprintln!("queries ({s}, {g}) with {planner}: {}", v["status"]);
                continue;
            }
            found += 1;
            let nodes: Vec<usize> =
                v["path"].as_array().unwrap().iter().map(|p| p["node"].as_u64().unwrap() as usize).collect();
            let joints: Vec<Vec<f64>> = nodes.iter().map(|&n| roadmap.nodes[n].joints.clone().unwrap()).collect();
            for q in &joints {
                assert!(!sim.collides(q), "({s}, {g}) {planner}: a path node collides");
            }
            let unsafe_edges = joints.windows(2).filter(|w| !sim.edge_is_safe(&w[0], &w[1], 1f64.to_radians())).count();
            eprintln!(
                "queries ({s}, {g}) with {planner}: {} nodes, {unsafe_edges} of {} edges unsafe by the gold standard",
                nodes.len(),
                nodes.len().saturating_sub(1)
            );
        }
    }
    assert!(found >= 3, "at least half of the plans are found ({found} of 6)");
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
        .find(|&i| sim.collides(roadmap.nodes[i].joints.as_ref().unwrap()))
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
