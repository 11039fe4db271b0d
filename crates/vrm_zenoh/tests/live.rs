//! The service with real zenoh sessions on loopback, in-process: learning from frames a
//! simulated robot publishes, obstacles, plans, the published path, malformed payloads.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use crate::common::*;
use vrm_core::plan::PlanStatus;
use vrm_pipeline::PlanResponse;
use vrm_zenoh::trajectory::JointTrajectory;
use vrm_zenoh::VrmService;

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn frames_published_by_a_robot_grow_the_roadmap() {
    let sim = sim();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("arm1.vrm");
    roadmap(&sim, frame_sets(&sim, 60, 1, 1_000_000_000_000)).save(&file).unwrap();
    let port = port();
    let service = VrmService::start(serve_config(port, &file, true)).await.unwrap();
    assert_eq!(service.status().nodes, 60);

    // A later stream of the same robot (another seed, later times).
    let live = frame_sets(&sim, 40, 2, 2_000_000_000_000);
    let robot = client(port, &[]).await.unwrap();
    publish_sets(&robot, &live).await;
    wait_for("40 inserted frame sets", || service.status().count("frame_sets_inserted") == 40).await;

    let status = service.status();
    assert_eq!(status.nodes, 100);
    assert_eq!(status.count("frame_sets_journaled"), 40);
    assert_eq!(status.count("images_received"), 40);
    assert_eq!(status.count("joint_states_received"), 40);
    assert_eq!(status.dropped_total(), 0, "{status:?}");
    assert!(status.malformed.is_empty(), "{status:?}");
    // The new nodes are the published frame sets: their times and joints (the simulator's).
    let plan = service.plan_service().unwrap();
    plan.with_state(|s| {
        let nodes = &s.roadmap().nodes()[60..];
        for (node, fs) in nodes.iter().zip(&live) {
            assert_eq!(node.time_ns, fs.time_ns);
            assert_eq!(node.joints.as_ref(), Some(&fs.joints.as_ref().unwrap().positions));
        }
    });
    let closed = service.close().await.unwrap();
    // The final checkpoint holds them all.
    assert_eq!(closed.count("checkpoints"), 1);
    assert_eq!(vrm_core::roadmap::Roadmap::load(&file).unwrap().len(), 100);
    robot.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn an_obstacle_makes_the_next_plan_avoid_it_and_paths_are_published_in_both_forms() {
    let sim = sim();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("arm1.vrm");
    let sets = frame_sets(&sim, 400, 3, 1_000_000_000_000);
    let rm = roadmap(&sim, sets.clone());
    rm.save(&file).unwrap();
    let port = port();
    let service = VrmService::start(serve_config(port, &file, false)).await.unwrap();
    let controller = client(port, &[]).await.unwrap();

    // The obstacle image, as a camera would publish it.
    let obstacle = sim.render_obstacles();
    let scene = vrm_core::FrameSet {
        time_ns: 0,
        views: obstacle
            .iter()
            .map(|v| vrm_core::View {
                camera: v.camera.clone(),
                stamp_ns: 0,
                image: v.image.clone(),
                tracked_points: None,
            })
            .collect(),
        joints: None,
    };
    let (images, _) = ros2_messages(&scene);
    let publisher = controller.declare_publisher(format!("vrm/{ROBOT}/obstacles/top")).await.unwrap();
    wait_matching(&publisher).await;
    publisher.put(images[0].clone()).await.unwrap();
    wait_for("the obstacle applied", || service.status().count("obstacles_applied") == 1).await;

    // Ground truth: which nodes the scenario's obstacles hit.
    let collides: Vec<bool> = sets.iter().map(|fs| sim.collides(&fs.joints.as_ref().unwrap().positions)).collect();
    let free: Vec<bool> =
        service.plan_service().unwrap().with_state(|s| (0..sets.len()).map(|i| s.checker().is_free(i)).collect());
    assert!(collides.iter().zip(&free).all(|(c, f)| !(*c && *f)), "a node that truly collides was judged free");
    // Two nodes joined around the obstacle whose shortest path without it goes through it
    // (found with in-test plan services on the same roadmap, not the live one).
    let unobstructed = vrm_pipeline::PlanService::new(rm.clone(), Default::default()).unwrap();
    let obstructed = vrm_pipeline::PlanService::new(rm, Default::default()).unwrap();
    obstructed.set_obstacles(&scene, "test obstacle").unwrap();
    let mut chosen = None;
    'search: for a in (0..sets.len()).filter(|&i| free[i]) {
        for b in (a + 1..sets.len()).rev().filter(|&i| free[i]) {
            let request = || serde_json::from_slice(&node_request(a, b)).unwrap();
            let r = unobstructed.plan_request(request()).unwrap();
            if r.status == PlanStatus::Found
                && r.path.iter().any(|n| collides[n.node])
                && obstructed.plan_request(request()).unwrap().status == PlanStatus::Found
            {
                chosen = Some((a, b));
                break 'search;
            }
        }
    }
    let (a, b) = chosen.expect("some shortest path crosses the obstacle");

    let paths = controller.declare_subscriber(format!("vrm/{ROBOT}/path")).await.unwrap();
    let trajectories = controller.declare_subscriber(format!("vrm/{ROBOT}/path/joint_trajectory")).await.unwrap();
    let replies = plan(&controller, node_request(a, b)).await;
    assert_eq!(replies.len(), 1);
    let response = replies[0].clone().unwrap();
    assert_eq!(response.status, PlanStatus::Found, "{response:?}");
    assert_eq!(response.obstacles_version, 1);
    assert!(response.colliding_nodes > 0);
    for n in &response.path {
        assert!(!collides[n.node], "node {} on the path collides with the obstacle (ground truth)", n.node);
    }

    // Published: the same JSON, and the JointTrajectory with the path's joints.
    let sample = tokio::time::timeout(TIMEOUT, paths.recv_async()).await.unwrap().unwrap();
    let published: PlanResponse = serde_json::from_slice(&sample.payload().to_bytes()).unwrap();
    assert_eq!(published, response);
    let sample = tokio::time::timeout(TIMEOUT, trajectories.recv_async()).await.unwrap().unwrap();
    let t = JointTrajectory::decode(&sample.payload().to_bytes()).unwrap();
    assert_eq!(t.joint_names, sim.joint_names());
    assert_eq!(t.points.len(), response.path.len());
    for (p, n) in t.points.iter().zip(&response.path) {
        assert_eq!(p.positions, sets[n.node].joints.as_ref().unwrap().positions);
    }
    assert!(t.points.windows(2).all(|w| w[1].time_from_start_ns > w[0].time_from_start_ns));
    let status = service.status();
    assert_eq!(status.count("paths_published"), 1);
    assert_eq!(status.count("trajectories_published"), 1);
    service.close().await.unwrap();
    controller.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn malformed_payloads_are_counted_and_answered_and_the_service_keeps_serving() {
    let sim = sim();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("arm1.vrm");
    roadmap(&sim, frame_sets(&sim, 60, 4, 1_000_000_000_000)).save(&file).unwrap();
    let port = port();
    let service = VrmService::start(serve_config(port, &file, true)).await.unwrap();
    let controller = client(port, &[]).await.unwrap();

    // A plan query that is not JSON, one that is JSON but not a request, one naming a node
    // that does not exist: each an error reply naming the fault.
    let r = plan(&controller, b"\x00\x01garbage".to_vec()).await;
    assert_eq!(r.len(), 1);
    let msg = r[0].clone().unwrap_err();
    assert!(msg.contains("not a PlanRequest JSON"), "{msg}");
    let r = plan(&controller, br#"{"start": {"kind": "pose"}}"#.to_vec()).await;
    assert!(r[0].clone().unwrap_err().contains("not a PlanRequest JSON"));
    let r = plan(&controller, node_request(0, 999)).await;
    let msg = r[0].clone().unwrap_err();
    assert!(msg.contains("999"), "{msg}");

    // Garbage on the camera key and the joint-state key: counted, nothing inserted.
    let image = controller.declare_publisher("top/image").await.unwrap();
    let joints = controller.declare_publisher("joint_states").await.unwrap();
    wait_matching(&image).await;
    wait_matching(&joints).await;
    image.put(vec![0u8, 1, 0, 0, 9, 9]).await.unwrap();
    joints.put(b"not cdr".to_vec()).await.unwrap();
    wait_for("the malformed image and joint state", || {
        let s = service.status();
        s.malformed.contains_key("top/image") && s.malformed.contains_key("joint_states")
    })
    .await;
    let status = service.status();
    assert_eq!(status.malformed.get("top/image"), Some(&1), "{status:?}");
    assert_eq!(status.malformed.get("joint_states"), Some(&1));
    // An obstacle image that does not decode: counted too.
    let obstacle = controller.declare_publisher(format!("vrm/{ROBOT}/obstacles/top")).await.unwrap();
    wait_matching(&obstacle).await;
    obstacle.put(vec![1u8, 2, 3]).await.unwrap();
    wait_for("the malformed obstacle", || {
        service.status().malformed.contains_key(&format!("vrm/{ROBOT}/obstacles/top"))
    })
    .await;

    // Still serving: a good request is answered, good frame sets are inserted.
    let r = plan(&controller, node_request(0, 1)).await;
    assert!(r[0].is_ok(), "{r:?}");
    publish_sets(&controller, &frame_sets(&sim, 5, 5, 2_000_000_000_000)).await;
    wait_for("5 inserted", || service.status().count("frame_sets_inserted") == 5).await;
    let status = service.status();
    assert_eq!(status.nodes, 65);
    assert_eq!(status.count("plans_failed"), 3);
    assert_eq!(status.count("plans_answered"), 1);
    service.close().await.unwrap();
    controller.close().await.unwrap();
}

/// Thousands of malformed payloads on each subscribed key (camera, joint states, an obstacle
/// camera) and hundreds on the plan queryable: every one counted by its key or answered with
/// an error, none inserted, and the service answers a valid plan and learns good frame sets
/// afterwards.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn thousands_of_malformed_payloads_on_every_key_are_counted_by_key() {
    use zenoh::qos::CongestionControl;
    const PER_KEY: u64 = 2000;
    const BURST: u64 = 200;
    const QUERIES: usize = 300;
    let sim = sim();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("arm1.vrm");
    roadmap(&sim, frame_sets(&sim, 60, 4, 1_000_000_000_000)).save(&file).unwrap();
    let port = port();
    let service = VrmService::start(serve_config(port, &file, true)).await.unwrap();
    let controller = client(port, &[]).await.unwrap();

    // Malformed versions of real messages: every strict prefix (cut in the header, the
    // strings or the pixels) and random bytes after a bad encapsulation header.
    let good = frame_sets(&sim, 1, 9, 3_000_000_000_000);
    let (images, joints) = ros2_messages(&good[0]);
    let (image, joint) = (images[0].clone(), joints.unwrap());
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let mut malformed = |valid: &[u8], k: u64| -> Vec<u8> {
        if k.is_multiple_of(2) {
            valid[..(next() % valid.len() as u64) as usize].to_vec()
        } else {
            let mut bytes: Vec<u8> = (0..next() % 300).map(|_| next() as u8).collect();
            bytes.splice(0..0, [0x7f, 0x7f, 0x00, 0x00]);
            bytes
        }
    };
    let keys = ["top/image".to_string(), "joint_states".to_string(), format!("vrm/{ROBOT}/obstacles/top")];
    for key in &keys {
        let publisher =
            controller.declare_publisher(key.clone()).congestion_control(CongestionControl::Block).await.unwrap();
        wait_matching(&publisher).await;
        let valid: &[u8] = if key == "joint_states" { &joint } else { &image };
        for k in 0..PER_KEY {
            publisher.put(malformed(valid, k)).await.unwrap();
            // In bursts, each counted before the next: the queues never fill, so every
            // payload is decoded and counted rather than dropped.
            if (k + 1).is_multiple_of(BURST) {
                wait_for(&format!("{} malformed on {key}", k + 1), || {
                    service.status().malformed.get(key).copied().unwrap_or(0) > k
                })
                .await;
            }
        }
    }
    let status = service.status();
    for key in &keys {
        assert_eq!(status.malformed.get(key), Some(&PER_KEY), "{key}: {status:?}");
    }
    let dropped = status.count("samples_dropped_queue_full") + status.count("obstacles_dropped_queue_full");
    assert_eq!(dropped, 0, "{status:?}");
    assert_eq!(status.count("frame_sets_inserted"), 0, "nothing malformed inserted");
    assert_eq!(status.nodes, 60);

    // The plan queryable: truncated and corrupted requests, each answered with an error.
    let request = node_request(0, 1);
    for k in 0..QUERIES {
        let payload = malformed(&request, k as u64);
        let r = plan(&controller, payload).await;
        assert_eq!(r.len(), 1, "query {k}: one reply");
        assert!(r[0].is_err(), "query {k}: a malformed request is an error reply: {r:?}");
    }
    assert_eq!(service.status().count("plans_failed"), QUERIES as u64);

    // Still serving.
    let r = plan(&controller, node_request(0, 1)).await;
    assert!(r[0].is_ok(), "{r:?}");
    publish_sets(&controller, &frame_sets(&sim, 5, 5, 2_000_000_000_000)).await;
    wait_for("5 inserted", || service.status().count("frame_sets_inserted") == 5).await;
    assert_eq!(service.status().nodes, 65);
    service.close().await.unwrap();
    controller.close().await.unwrap();
}
