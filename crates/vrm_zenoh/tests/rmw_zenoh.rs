//! `ros.middleware = "rmw_zenoh"`: a ROS 2 node as rmw_zenoh puts it on the wire reaches the
//! service without a bridge. No rmw_zenoh can be installed here (no wheel of it), so the node
//! is `tests/python/rmw_zenoh_node.py`, written from rmw_zenoh's design and source with
//! independent tools: rclpy serializes and deserializes every message, the type hashes are
//! the ones rosidl wrote in the Python environment, eclipse-zenoh's serializer makes and reads
//! the attachments, the xxhash package computes the GIDs. The last tests: the same ROS 2
//! topics behind zenoh-bridge-ros2dds (`ros.middleware = "bridge"`), on the bridge's keys.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;
use std::time::Duration;

use base64::Engine as _;
use serde_json::Value;
use vrm_zenoh::config::{RosConfig, RosMiddleware};
use vrm_zenoh::keys::{self, ros_types, RosEntity, RMW_ZENOH_DEFAULT_QOS};
use vrm_zenoh::VrmService;

use crate::common::*;

#[test]
fn the_type_hashes_are_the_ones_rosidl_computed() {
    let out = Command::new(python()).arg(python_script("rmw_zenoh_node.py")).arg("hashes").output().unwrap();
    assert!(out.status.success(), "rmw_zenoh_node.py hashes:\n{}", String::from_utf8_lossy(&out.stderr));
    let rosidl: Value = serde_json::from_slice(&out.stdout).unwrap();
    for ty in ros_types::ALL {
        assert_eq!(rosidl[ty.name].as_str(), Some(ty.hash), "{}", ty.name);
        let (pkg, name) = ty.name.split_once("/msg/").unwrap();
        assert_eq!(ty.dds_name, format!("{pkg}::msg::dds_::{name}_"));
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_ros2_node_on_rmw_zenoh_feeds_the_service_and_plans_over_ros_topics() {
    let sim = sim();
    let dir = tempfile::tempdir().unwrap();
    let port = port();
    let mut config = serve_config(port, &dir.path().join("arm1.vrm"), true);
    config.ros = RosConfig { middleware: RosMiddleware::RmwZenoh, domain_id: 0 };
    config.roadmap.initial_frame_sets = 40;
    let service = VrmService::start(config).await.unwrap();

    let sets = frame_sets(&sim, 60, 41, 1_000_000_000_000);
    let (w, h) = (sets[0].views[0].image.width(), sets[0].views[0].image.height());
    let frames: Vec<Value> = sets
        .iter()
        .map(|fs| {
            let j = fs.joints.as_ref().unwrap();
            serde_json::json!({
                "t_ns": fs.time_ns,
                "rgb_b64": base64::engine::general_purpose::STANDARD.encode(fs.views[0].image.as_raw()),
                "names": j.names,
                "positions": j.positions,
            })
        })
        .collect();
    let goals: Vec<usize> = vec![7, 19, 33, 52];
    let spec = serde_json::json!({
        "robot": ROBOT, "domain": 0, "camera_topic": "/top/image", "joint_topic": "/joint_states",
        "width": w, "height": h, "frames": frames, "goals": goals,
    });
    let file = dir.path().join("frames.json");
    std::fs::write(&file, serde_json::to_vec(&spec).unwrap()).unwrap();
    let out = tokio::task::spawn_blocking(move || {
        Command::new(python())
            .arg(python_script("rmw_zenoh_node.py"))
            .arg("run")
            .arg(endpoint(port))
            .arg(&file)
            .output()
    })
    .await
    .unwrap()
    .unwrap();
    assert!(out.status.success(), "rmw_zenoh_node.py run:\n{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();

    // The node and its entities, as a ROS 2 tool lists them.
    let zid = service.session().zid().to_string();
    let node = "vrm_arm1";
    let entity = |id, kind, topic: &str, ty| {
        keys::rmw_zenoh_liveliness_key(0, &zid, 0, id, kind, node, Some((topic, ty, RMW_ZENOH_DEFAULT_QOS)))
            .unwrap()
            .to_string()
    };
    let mut want = vec![
        keys::rmw_zenoh_liveliness_key(0, &zid, 0, 0, RosEntity::Node, node, None).unwrap().to_string(),
        entity(1, RosEntity::Publisher, "/vrm/arm1/joint_trajectory", &ros_types::JOINT_TRAJECTORY),
        entity(2, RosEntity::Publisher, "/vrm/arm1/plan_response", &ros_types::STRING),
        entity(3, RosEntity::Subscription, "/vrm/arm1/plan_request", &ros_types::STRING),
        entity(4, RosEntity::Subscription, "/top/image", &ros_types::IMAGE),
        entity(5, RosEntity::Subscription, "/joint_states", &ros_types::JOINT_STATE),
    ];
    let mut got: Vec<String> = v["tokens"].as_array().unwrap().iter().map(|t| t.as_str().unwrap().to_owned()).collect();
    want.sort();
    got.sort();
    assert_eq!(got, want);
    assert!(want[0].starts_with(&format!("@ros2_lv/0/{zid}/0/")));
    assert!(got
        .iter()
        .any(|t| t.contains("/MS/%/%/vrm_arm1/%top%image/sensor_msgs::msg::dds_::Image_/RIHS01_d31d41a9")));

    // Every frame reached the roadmap through the rmw_zenoh keys.
    let status = service.status();
    assert_eq!(status.count("images_received"), 60, "{status:?}");
    assert_eq!(status.count("joint_states_received"), 60, "{status:?}");
    assert_eq!(status.nodes, 60, "{status:?}");
    // The node numbered its 11th image 14: three lost on the way, counted from the attachments.
    assert_eq!(status.count("samples_lost_upstream"), 3, "{status:?}");
    // Malformed: only the request that is not JSON, sent on purpose below.
    let request_key = keys::rmw_zenoh_topic_key(0, "/vrm/arm1/plan_request", &ros_types::STRING, false).unwrap();
    assert_eq!(status.malformed, [(request_key.to_string(), 1)].into_iter().collect(), "{status:?}");

    // One answer per request on the response topic, its id echoed.
    let answers = v["responses"].as_array().unwrap();
    assert_eq!(answers.len(), goals.len() + 2, "{answers:?}");
    let by_id =
        |id: &str| answers.iter().find(|a| a["id"] == id).unwrap_or_else(|| panic!("no answer {id}: {answers:?}"));
    let mut found = Vec::new();
    for g in &goals {
        let a = by_id(&format!("ros-{g}"));
        assert!(a.get("status").is_some(), "{a}");
        if a["status"] == "found" {
            found.push(a.clone());
        }
    }
    assert!(!found.is_empty(), "no path found: {answers:?}");
    assert!(by_id("ros-bad")["error"].as_str().unwrap().contains("999999"), "{answers:?}");
    let unparsable = answers.iter().find(|a| a["id"].is_null()).unwrap();
    assert!(unparsable["error"].as_str().unwrap().contains("not a PlanRequest JSON"), "{unparsable}");

    // Each found path's JointTrajectory, as rclpy deserializes it: the path's joints.
    let trajectories = v["trajectories"].as_array().unwrap();
    assert_eq!(trajectories.len(), found.len());
    for (t, a) in trajectories.iter().zip(&found) {
        let path: Vec<&Value> = a["path"].as_array().unwrap().iter().map(|n| &n["joints"]["positions"]).collect();
        let points = t["points"].as_array().unwrap();
        assert_eq!(points.len(), path.len());
        for (p, q) in points.iter().zip(path) {
            assert_eq!(p, q);
        }
        assert_eq!(t["joint_names"], a["path"][0]["joints"]["names"]);
    }
    // The attachments: sequence numbers from 1, and the GID the xxhash package computes from
    // the publisher's liveliness token.
    for (k, t) in trajectories.iter().enumerate() {
        let a = t["attachment"].as_array().unwrap();
        assert_eq!(a[0], k as u64 + 1);
        assert!(a[1].as_i64().unwrap() > 1_700_000_000_000_000_000);
        assert_eq!(a[2], v["trajectory_gid"]);
    }
    let seqs: Vec<u64> = v["response_attachments"].as_array().unwrap().iter().map(|a| a[0].as_u64().unwrap()).collect();
    assert_eq!(seqs, (1..=seqs.len() as u64).collect::<Vec<_>>());
    service.close().await.unwrap();
}

/// `std_msgs/msg/String` CDR by hand: the little-endian encapsulation header, the length
/// with the terminating NUL, the bytes, the NUL.
fn string_cdr(text: &str) -> Vec<u8> {
    let mut out = vec![0, 1, 0, 0];
    out.extend_from_slice(&(text.len() as u32 + 1).to_le_bytes());
    out.extend_from_slice(text.as_bytes());
    out.push(0);
    out
}

fn string_of_cdr(cdr: &[u8]) -> String {
    assert_eq!(&cdr[..4], &[0, 1, 0, 0]);
    let len = u32::from_le_bytes(cdr[4..8].try_into().unwrap()) as usize;
    assert_eq!(cdr[8 + len - 1], 0, "NUL-terminated");
    String::from_utf8(cdr[8..8 + len - 1].to_vec()).unwrap()
}

/// Behind zenoh-bridge-ros2dds (the default middleware) the plan topic pair is on the keys the
/// bridge routes `/vrm/<robot>/plan_request` and `/plan_response` on, bare CDR both ways (the
/// real bridge: `scripts/ros2-e2e.sh`).
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn behind_the_bridge_the_plan_topic_pair_answers_on_the_bridges_keys() {
    plan_over_bridge_keys(None).await;
}

/// A bridge configured with a namespace routes every ROS 2 topic under it: the pair and the
/// trajectory too.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn behind_a_namespaced_bridge_the_pair_and_the_trajectory_are_under_the_namespace() {
    plan_over_bridge_keys(Some("bot1")).await;
}

async fn plan_over_bridge_keys(namespace: Option<&str>) {
    let sim = sim();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("arm1.vrm");
    roadmap(&sim, frame_sets(&sim, 40, 7, 1_000_000_000_000)).save(&file).unwrap();
    let port = port();
    let mut config = serve_config(port, &file, false);
    assert_eq!(config.ros.middleware, RosMiddleware::Bridge);
    config.ros_namespace = namespace.map(str::to_owned);
    let prefix = namespace.map_or(String::new(), |n| format!("{n}/"));
    let service = VrmService::start(config).await.unwrap();
    let session = client(port, &[]).await.unwrap();
    let answers = session.declare_subscriber(format!("{prefix}vrm/arm1/plan_response")).await.unwrap();
    let trajectories = session.declare_subscriber(format!("{prefix}vrm/arm1/path/joint_trajectory")).await.unwrap();
    let requests = session.declare_publisher(format!("{prefix}vrm/arm1/plan_request")).await.unwrap();
    wait_matching(&requests).await;
    let mut got = Vec::new();
    for (id, request) in [
        ("ok", r#"{"start": {"kind": "node", "node": 3}, "goal": {"kind": "node", "node": 30}, "id": "ok"}"#),
        ("bad", r#"{"start": {"kind": "node", "node": 3}, "goal": {"kind": "node", "node": 999999}, "id": "bad"}"#),
    ] {
        // The service's subscriber may match a moment after the publisher sees it: resend
        // until the answer comes.
        let answer = tokio::time::timeout(TIMEOUT, async {
            loop {
                requests.put(string_cdr(request)).await.unwrap();
                if let Ok(Ok(sample)) = tokio::time::timeout(Duration::from_secs(2), answers.recv_async()).await {
                    return sample;
                }
            }
        })
        .await
        .expect("an answer on the plan response key");
        assert!(answer.attachment().is_none(), "the bridge's samples carry no attachment");
        let json: Value = serde_json::from_str(&string_of_cdr(&answer.payload().to_bytes())).unwrap();
        assert_eq!(json["id"], id, "{json}");
        got.push(json);
    }
    assert_eq!(got[0]["status"], "found", "{}", got[0]);
    assert!(got[1]["error"].as_str().unwrap().contains("999999"), "{}", got[1]);
    // The found path's trajectory, on the ROS 2 topic's key: each path node's joints, as
    // little-endian doubles, in the path's order (XCDR1 points, after header and names).
    let sample = tokio::time::timeout(TIMEOUT, trajectories.recv_async()).await.unwrap().unwrap();
    let cdr = sample.payload().to_bytes();
    let mut at = 0;
    for node in got[0]["path"].as_array().unwrap() {
        let bytes: Vec<u8> = node["joints"]["positions"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|v| v.as_f64().unwrap().to_le_bytes())
            .collect();
        let found = cdr[at..].windows(bytes.len()).position(|w| w == bytes.as_slice());
        at += found.unwrap_or_else(|| panic!("node {} not in the trajectory after byte {at}", node["node"]))
            + bytes.len();
    }
    assert!(service.status().count("plans_received") >= 2);
    session.close().await.unwrap();
    service.close().await.unwrap();
}
