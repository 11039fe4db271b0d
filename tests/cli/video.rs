//! A recording of continuous motion (the paper's protocol for its real robots: frames of a
//! video), judged by the simulator: the DOF, visual IK against the recorded joints, and
//! plans whose every node and edge (start and goal attachments included) the simulator's
//! geometry calls free.

use vrm_core::roadmap::Roadmap;
use vrm_mcap::{FrameSetReader, IngestOptions};
use vrm_sim::Simulator;

use crate::common::{arg, vrm_ok};

/// The recorded joints of every frame set of `path`.
fn joints_of(path: &std::path::Path) -> Vec<Vec<f64>> {
    let mut options = IngestOptions::default();
    options.sync.require_joints = false;
    FrameSetReader::open(path, options)
        .unwrap()
        .map(|fs| fs.unwrap().joints.expect("simulated frame sets carry their joints").positions)
        .collect()
}

/// The largest joint error of a pose, degrees.
fn largest_error(est: &[f64], truth: &[f64]) -> f64 {
    assert_eq!(est.len(), truth.len(), "an estimate per joint");
    est.iter().zip(truth).map(|(e, t)| vrm_core::features::circular_distance(*e, *t).to_degrees()).fold(0.0, f64::max)
}

/// planar2 recorded as 2,000 frames of a motion at 4° a joint a frame (two PNG views of
/// 96×96, the scenario's own): the build reads 2 DOF and says the graph follows the
/// recording; visual IK of 60 new poses has a median largest joint error within 5°; and
/// `vrm plan` at its defaults finds paths between collision-free start and goal images
/// around the scenario's obstacles, every node and edge of which is free in truth (1°
/// steps). Measured: see docs/results.md, "Recordings of continuous motion".
#[test]
fn a_video_recording_reads_its_dof_locates_new_poses_and_plans_free_paths() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name);
    let (rec, bg, obstacles, queries, poses) =
        (path("video.mcap"), path("bg.mcap"), path("obs.mcap"), path("queries.mcap"), path("poses.mcap"));
    vrm_ok(&[
        "-q",
        "simulate",
        "planar2",
        "--motion",
        "video",
        "--joint-step-deg",
        "4",
        "--samples",
        "2000",
        "--seed",
        "3",
        "--out",
        arg(&rec),
        "--background",
        arg(&bg),
        "--obstacles",
        arg(&obstacles),
        "--queries",
        arg(&queries),
        "--query-count",
        "12",
    ]);
    vrm_ok(&["-q", "simulate", "planar2", "--samples", "60", "--seed", "77", "--out", arg(&poses)]);
    let roadmap_path = path("video.vrm");
    let summary = vrm_ok(&["-q", "build", arg(&rec), "--background", arg(&bg), "--out", arg(&roadmap_path), "--json"]);
    let summary: serde_json::Value = serde_json::from_str(summary.trim()).unwrap();
    eprintln!(
        "video: DOF {}, residuals {}, temporal_neighbours {}, coverage {}",
        summary["estimated_dof"], summary["residual_variance"], summary["temporal_neighbours"], summary["coverage"]
    );
    assert_eq!(summary["estimated_dof"], 2, "{summary}");
    // The recording's own frames are most of each node's neighbours: the build says so.
    assert!(summary["temporal_neighbours"].as_f64().unwrap() > 0.3, "{summary}");
    let coverage = &summary["coverage"];
    assert!(coverage["radius_median"].as_f64().unwrap() <= coverage["radius_p90"].as_f64().unwrap(), "{coverage}");

    // Visual IK against the simulator's joints.
    let truth = joints_of(&poses);
    let out = vrm_ok(&["-q", "ik", arg(&roadmap_path), arg(&poses), "--json"]);
    let mut errors: Vec<f64> = out
        .lines()
        .zip(&truth)
        .map(|(line, q)| {
            let v: serde_json::Value = serde_json::from_str(line).unwrap();
            let est: Vec<f64> =
                v["joints"]["positions"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
            largest_error(&est, q)
        })
        .collect();
    assert_eq!(errors.len(), truth.len(), "one IK result per pose");
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    eprintln!("video: IK median largest joint error {median:.2} deg, 90 % {:.2} deg", errors[errors.len() * 9 / 10]);
    assert!(median <= 5.0, "IK median largest joint error {median:.2} deg");

    // Plans between the queries, judged by the simulator's geometry.
    let sim = Simulator::builtin("planar2").unwrap();
    let roadmap = Roadmap::load(&roadmap_path).unwrap();
    // The defaults (`auto`: the recorded joints' segments, jseg) and the visual planner
    // of the tracked points (ITP), which needs no joints.
    for planner in ["auto", "itp"] {
        let mut found = 0;
        for pair in 0..6 {
            found += usize::from(plan_is_free(&roadmap_path, &obstacles, &queries, planner, pair, &sim, &roadmap));
        }
        assert!(found >= 4, "{planner}: {found} of 6 pairs found");
    }
}

/// Plans between queries `2 pair` and `2 pair + 1` with `planner`; when a path is found,
/// asserts that every pose of it and every edge, from the start pose to the goal pose, is
/// free in truth at 1° steps, and returns true.
fn plan_is_free(
    roadmap_path: &std::path::Path,
    obstacles: &std::path::Path,
    queries: &std::path::Path,
    planner: &str,
    pair: usize,
    sim: &Simulator,
    roadmap: &Roadmap,
) -> bool {
    let query_joints = joints_of(queries);
    let (s, g) = ((2 * pair).to_string(), (2 * pair + 1).to_string());
    let out = vrm_ok(&[
        "-q",
        "plan",
        arg(roadmap_path),
        "--obstacles",
        arg(obstacles),
        "--start",
        arg(queries),
        "--start-index",
        &s,
        "--goal",
        arg(queries),
        "--goal-index",
        &g,
        "--local-planner",
        planner,
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    eprintln!("video: {planner}: pair {pair} {} by {}", v["status"], v["local_planner"]);
    if v["status"] != "found" {
        return false;
    }
    let mut joints = vec![query_joints[2 * pair].clone()];
    joints.extend(
        v["path"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| roadmap.nodes()[p["node"].as_u64().unwrap() as usize].joints.clone().unwrap()),
    );
    joints.push(query_joints[2 * pair + 1].clone());
    let step = 1f64.to_radians();
    for (e, q) in joints.windows(2).enumerate() {
        assert!(!sim.collides(&q[0]), "{planner}: pair {pair}: pose {e} of the path collides");
        assert!(sim.edge_is_safe(&q[0], &q[1], step), "{planner}: pair {pair}: edge {e} of the path collides: {v}");
    }
    true
}
