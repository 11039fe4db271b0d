//! Interop with independent implementations: a controller written with Python
//! `eclipse-zenoh==1.10.2` asks for a plan and takes the published path; the JointTrajectory
//! CDR decodes with Python `mcap-ros2-support` (from the standard ROS 2 definition) and with
//! ROS 2's own `rclpy.serialization.deserialize_message` (`python/ros2_check.py`) to the same
//! joints. The interpreter is `$VRM_PYTHON`, else `<repo>/.venv/bin/python`; without it the test
//! fails and says how to make it.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

use crate::common::*;
use serde_json::Value;
use vrm_pipeline::{PlanRequest, PoseSpec};
use vrm_zenoh::trajectory::{JointTrajectory, TrajectoryPoint, TrajectoryTiming};
use vrm_zenoh::VrmService;

#[test]
fn python_mcap_ros2_reads_the_joint_trajectory() {
    let t = JointTrajectory {
        stamp_ns: 1_700_000_000_123_456_789,
        frame_id: "base".into(),
        joint_names: vec!["j1".into(), "j2".into(), "elbow".into()],
        points: vec![
            TrajectoryPoint { positions: vec![0.1, -1.25, 3.0], time_from_start_ns: 0 },
            TrajectoryPoint { positions: vec![0.2, -1.0, 2.5], time_from_start_ns: 1_500_000_001 },
        ],
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.cdr");
    std::fs::write(&path, t.encode().unwrap()).unwrap();
    let out = Command::new(python()).arg(python_script("decode_trajectory.py")).arg(&path).output().unwrap();
    assert!(out.status.success(), "decode_trajectory.py failed:\n{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["stamp"], serde_json::json!([1_700_000_000, 123_456_789]));
    assert_eq!(v["frame_id"], "base");
    assert_eq!(v["joint_names"], serde_json::json!(["j1", "j2", "elbow"]));
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 2);
    assert_eq!(points[0]["positions"], serde_json::json!([0.1, -1.25, 3.0]));
    assert_eq!(points[1]["positions"], serde_json::json!([0.2, -1.0, 2.5]));
    assert_eq!(points[1]["time_from_start"], serde_json::json!([1, 500_000_001]));
    for p in points {
        for empty in ["velocities", "accelerations", "effort"] {
            assert_eq!(p[empty], serde_json::json!([]));
        }
    }
}

/// ROS 2's own deserializer (rclpy) reads the trajectories vrm times and encodes: names,
/// every position bit for bit, and the times from the start, past a second and past int32
/// nanoseconds' range.
#[test]
fn rclpy_deserializes_the_joint_trajectory() {
    let names: Vec<String> = (1..=7).map(|i| format!("joint_{i}")).collect();
    let waypoints: Vec<Vec<f64>> =
        (0..5).map(|k| (0..7).map(|j| (f64::from(k) * 0.7 - f64::from(j) * 0.31).sin() * 2.9).collect()).collect();
    let timing = TrajectoryTiming { max_joint_speed: 0.25, min_segment_s: 0.05 };
    let mut t = JointTrajectory::timed(names.clone(), waypoints.clone(), timing).unwrap();
    t.stamp_ns = 1_700_000_000_987_654_321;
    t.frame_id = "world".into();
    assert!(t.points.last().unwrap().time_from_start_ns > 3_000_000_000, "some waypoint past int32 ns");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.cdr");
    std::fs::write(&path, t.encode().unwrap()).unwrap();
    let out =
        Command::new(python()).arg(repo().join("python/ros2_check.py")).arg("trajectory").arg(&path).output().unwrap();
    assert!(out.status.success(), "ros2_check.py trajectory failed:\n{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["stamp"], serde_json::json!([1_700_000_000, 987_654_321]));
    assert_eq!(v["frame_id"], "world");
    assert_eq!(v["joint_names"], serde_json::json!(names));
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), waypoints.len());
    for ((p, q), ours) in points.iter().zip(&waypoints).zip(&t.points) {
        assert_eq!(p["positions"], serde_json::json!(q), "positions bit for bit");
        let ns = ours.time_from_start_ns;
        assert_eq!(p["time_from_start"], serde_json::json!([ns / 1_000_000_000, ns % 1_000_000_000]));
        for empty in ["velocities", "accelerations", "effort"] {
            assert_eq!(p[empty], serde_json::json!([]));
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_python_zenoh_client_plans_and_receives_the_path() {
    let sim = sim();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("arm1.vrm");
    let sets = frame_sets(&sim, 200, 8, 1_000_000_000_000);
    roadmap(&sim, sets.clone()).save(&file).unwrap();
    let port = port();
    let service = VrmService::start(serve_config(port, &file, false)).await.unwrap();

    // Start and goal as images (base64 rgb8 in the JSON), as a controller with cameras sends.
    let q = sim.queries(2, 99).unwrap();
    let pose = |k: usize| {
        let fs = q[k].to_frame_set(0, &sim.joint_names());
        PoseSpec::Images {
            images: fs.views.iter().map(|v| vrm_pipeline::WireImage::rgb8(&v.camera, 0, &v.image)).collect(),
        }
    };
    let request =
        PlanRequest { start: pose(0), goal: pose(1), local_planner: None, timeout_ms: None, id: Some("py".into()) };
    let request_path = dir.path().join("request.json");
    std::fs::write(&request_path, serde_json::to_vec(&request).unwrap()).unwrap();

    let python = python();
    let out = tokio::task::spawn_blocking(move || {
        Command::new(python)
            .arg(python_script("plan_client.py"))
            .arg(endpoint(port))
            .arg(ROBOT)
            .arg(&request_path)
            .output()
            .unwrap()
    })
    .await
    .unwrap();
    assert!(out.status.success(), "plan_client.py failed:\n{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let replies = v["replies"].as_array().unwrap();
    assert_eq!(replies.len(), 1, "{v}");
    let reply = &replies[0]["ok"];
    assert_eq!(reply["status"], "found", "{v}");
    assert_eq!(reply["id"], "py");
    // The published path is the reply; the trajectory carries the path's joints in order.
    assert_eq!(v["path"], *reply);
    let path = reply["path"].as_array().unwrap();
    assert!(!path.is_empty());
    let traj = &v["trajectory"];
    assert_eq!(v["trajectory_rclpy"], *traj, "rclpy reads the published trajectory as mcap_ros2 does");
    assert_eq!(traj["joint_names"], serde_json::json!(sim.joint_names()));
    let points = traj["points"].as_array().unwrap();
    assert_eq!(points.len(), path.len());
    for (p, n) in points.iter().zip(path) {
        let node = n["node"].as_u64().unwrap() as usize;
        assert_eq!(p["positions"], serde_json::json!(sets[node].joints.as_ref().unwrap().positions));
        assert_eq!(n["joints"]["positions"], p["positions"]);
    }
    assert_eq!(service.status().count("paths_published"), 1);
    service.close().await.unwrap();
}
