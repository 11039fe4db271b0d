//! The locked-down configuration of the README (crates/vrm_zenoh/config/locked-down.json5),
//! passed through to the service's session: user/password authentication and an ACL that lets
//! only `controller` query the plan.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::time::Duration;

use crate::common::*;
use vrm_pipeline::{PlanRequest, PoseSpec};
use vrm_zenoh::{Status, VrmService};

const USERS: &str = "controller:controller-secret\nrobot:robot-secret\nviewer:viewer-secret\n";

/// The README's file with this test's port and users file.
fn locked_down(dir: &std::path::Path, port: u16) -> std::path::PathBuf {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/config/locked-down.json5")).unwrap();
    let users = dir.join("users.txt");
    std::fs::write(&users, USERS).unwrap();
    assert!(text.contains("tcp/127.0.0.1:7447") && text.contains("/etc/vrm/zenoh-users.txt"));
    let text = text
        .replace("tcp/127.0.0.1:7447", &endpoint(port))
        .replace("/etc/vrm/zenoh-users.txt", &users.display().to_string());
    let path = dir.join("zenoh.json5");
    std::fs::write(&path, text).unwrap();
    path
}

fn credentials(user: &str, password: &str) -> String {
    format!("{{ user: \"{user}\", password: \"{password}\" }}")
}

/// A 40-node planar2 roadmap saved as `<dir>/arm1.vrm`.
fn saved_roadmap(dir: &std::path::Path) -> std::path::PathBuf {
    let sim = sim();
    let file = dir.join("arm1.vrm");
    roadmap(&sim, frame_sets(&sim, 40, 7, 1_000_000_000_000)).save(&file).unwrap();
    file
}

async fn start(dir: &std::path::Path) -> (VrmService, u16) {
    let file = saved_roadmap(dir);
    let port = port();
    let mut config = serve_config(port, &file, false);
    config.zenoh_config = Some(locked_down(dir, port));
    (VrmService::start(config).await.unwrap(), port)
}

fn request() -> Vec<u8> {
    let r = PlanRequest {
        start: PoseSpec::Node { node: 0 },
        goal: PoseSpec::Node { node: 1 },
        local_planner: None,
        timeout_ms: None,
        id: None,
    };
    serde_json::to_vec(&r).unwrap()
}

/// Replies to a query on `key` (ok payloads; errors as Err), within `timeout`.
async fn get(session: &zenoh::Session, key: &str, payload: Vec<u8>, timeout: Duration) -> Vec<Result<Vec<u8>, String>> {
    let replies = session.get(key).payload(payload).timeout(timeout).await.unwrap();
    let mut out = Vec::new();
    while let Ok(reply) = replies.recv_async().await {
        out.push(match reply.result() {
            Ok(s) => Ok(s.payload().to_bytes().into_owned()),
            Err(e) => Err(e.payload().try_to_string().unwrap().into_owned()),
        });
    }
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn wrong_credentials_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (service, port) = start(dir.path()).await;
    let wrong = credentials("controller", "not-the-secret");
    assert!(client(port, &[("transport/auth/usrpwd", &wrong)]).await.is_err(), "a wrong password opened a session");
    let unknown = credentials("mallory", "controller-secret");
    assert!(client(port, &[("transport/auth/usrpwd", &unknown)]).await.is_err(), "an unknown user opened a session");
    assert!(client(port, &[]).await.is_err(), "a session without credentials was opened");
    // The right ones work (the refusals above are the credentials, not the setup).
    let good = credentials("controller", "controller-secret");
    let s = client(port, &[("transport/auth/usrpwd", &good)]).await.unwrap();
    s.close().await.unwrap();
    service.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn the_acl_lets_only_the_controller_query_the_plan() {
    let dir = tempfile::tempdir().unwrap();
    let (service, port) = start(dir.path()).await;
    let controller =
        client(port, &[("transport/auth/usrpwd", &credentials("controller", "controller-secret"))]).await.unwrap();
    let viewer = client(port, &[("transport/auth/usrpwd", &credentials("viewer", "viewer-secret"))]).await.unwrap();
    let plan_key = format!("vrm/{ROBOT}/plan");
    let status_key = format!("vrm/{ROBOT}/status");

    let answers = get(&controller, &plan_key, request(), Duration::from_secs(60)).await;
    assert_eq!(answers.len(), 1, "{answers:?}");
    assert!(answers[0].is_ok(), "{answers:?}");

    // The viewer is connected and may read the status ...
    let status = get(&viewer, &status_key, vec![], Duration::from_secs(60)).await;
    assert_eq!(status.len(), 1, "{status:?}");
    let status: Status = serde_json::from_slice(status[0].as_ref().unwrap()).unwrap();
    assert_eq!(status.nodes, 40);
    // ... but its plan query is denied: no answer, and the service never saw it.
    let answers = get(&viewer, &plan_key, request(), Duration::from_secs(3)).await;
    assert!(answers.iter().all(Result::is_err) && answers.is_empty(), "{answers:?}");
    assert_eq!(service.status().count("plans_received"), 1);
    controller.close().await.unwrap();
    viewer.close().await.unwrap();
    service.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn the_robot_user_cannot_query_the_plan() {
    let dir = tempfile::tempdir().unwrap();
    let (service, port) = start(dir.path()).await;
    let robot = client(port, &[("transport/auth/usrpwd", &credentials("robot", "robot-secret"))]).await.unwrap();
    let answers = get(&robot, &format!("vrm/{ROBOT}/plan"), request(), Duration::from_secs(3)).await;
    assert!(answers.is_empty(), "{answers:?}");
    assert_eq!(service.status().count("plans_received"), 0);
    // The controller's, on the same service, is answered: the refusal is the ACL's.
    let controller =
        client(port, &[("transport/auth/usrpwd", &credentials("controller", "controller-secret"))]).await.unwrap();
    let answers = get(&controller, &format!("vrm/{ROBOT}/plan"), request(), Duration::from_secs(60)).await;
    assert!(answers.len() == 1 && answers[0].is_ok(), "{answers:?}");
    robot.close().await.unwrap();
    controller.close().await.unwrap();
    service.close().await.unwrap();
}

/// The viewer's status query, retried until answered: once it is, the session has the
/// service's declarations, and every put sent before it on the link has reached the service.
async fn status_answered(session: &zenoh::Session) {
    let start = std::time::Instant::now();
    while get(session, &format!("vrm/{ROBOT}/status"), vec![], Duration::from_secs(10)).await.len() != 1 {
        assert!(start.elapsed() < TIMEOUT, "the status query was never answered");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_viewer_cannot_put_on_the_camera_joint_or_obstacle_keys() {
    let dir = tempfile::tempdir().unwrap();
    let sim = sim();
    let file = saved_roadmap(dir.path());
    let port = port();
    // Learning, so that the camera and joint keys are subscribed.
    let mut config = serve_config(port, &file, true);
    config.zenoh_config = Some(locked_down(dir.path(), port));
    let service = VrmService::start(config).await.unwrap();
    let viewer = client(port, &[("transport/auth/usrpwd", &credentials("viewer", "viewer-secret"))]).await.unwrap();
    let robot = client(port, &[("transport/auth/usrpwd", &credentials("robot", "robot-secret"))]).await.unwrap();
    let fs = &frame_sets(&sim, 1, 8, 2_000_000_000_000)[0];
    let (images, joints) = ros2_messages(fs);
    let joints = joints.unwrap();
    let obstacle_key = format!("vrm/{ROBOT}/obstacles/top");
    let obstacle = ros2_messages(&vrm_core::FrameSet {
        time_ns: 0,
        views: sim
            .render_obstacles()
            .into_iter()
            .map(|v| vrm_core::View { camera: v.camera, stamp_ns: 0, image: v.image, tracked_points: None })
            .collect(),
        joints: None,
    })
    .0;
    let received = |s: &Status| {
        (
            s.count("images_received"),
            s.count("joint_states_received"),
            s.count("obstacles_received"),
            s.obstacles_version,
        )
    };

    status_answered(&viewer).await;
    for _ in 0..5 {
        viewer.put("top/image", images[0].clone()).await.unwrap();
        viewer.put("joint_states", joints.clone()).await.unwrap();
        viewer.put(&obstacle_key, obstacle[0].clone()).await.unwrap();
    }
    status_answered(&viewer).await;
    let after_viewer = service.status();
    assert_eq!(received(&after_viewer), (0, 0, 0, 0), "{after_viewer:?}");
    assert_eq!(after_viewer.nodes, 40);

    // The same puts from the robot user are taken: what refused the viewer's is the ACL.
    for (key, payload) in [("top/image", &images[0]), ("joint_states", &joints), (obstacle_key.as_str(), &obstacle[0])]
    {
        let publisher = robot.declare_publisher(key.to_owned()).await.unwrap();
        wait_matching(&publisher).await;
        for _ in 0..5 {
            publisher.put(payload.clone()).await.unwrap();
        }
    }
    wait_for("the robot's puts received", || {
        let r = received(&service.status());
        r.0 == 5 && r.1 == 5 && r.2 == 5 && r.3 >= 1
    })
    .await;
    viewer.close().await.unwrap();
    robot.close().await.unwrap();
    service.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn without_a_configuration_the_service_listens_on_loopback_only_and_does_not_scout() {
    let dir = tempfile::tempdir().unwrap();
    let file = saved_roadmap(dir.path());
    // The defaults, as `vrm serve` reads a configuration that sets no zenoh configuration or listener.
    let config: vrm_zenoh::ServeConfig = serde_json::from_value(serde_json::json!({
        "robot": ROBOT,
        "roadmap": { "file": file },
        "cameras": [{ "name": "top", "topic": "/top/image", "format": "ros2_image" }],
    }))
    .unwrap();
    assert!(config.zenoh_config.is_none());
    let z = config.zenoh_config().unwrap();
    assert_eq!(z.get_json("listen/endpoints").unwrap().replace(' ', ""), r#"["tcp/127.0.0.1:7447"]"#);
    assert_eq!(z.get_json("scouting/multicast/enabled").unwrap(), "false");
    assert_eq!(z.get_json("scouting/gossip/enabled").unwrap(), "false");

    // Live, on a free port: reachable on loopback, refused on the machine's other address.
    let port = port();
    let mut config = config;
    config.listen = vec![endpoint(port)];
    let service = VrmService::start(config).await.unwrap();
    let s = client(port, &[]).await.unwrap();
    s.close().await.unwrap();
    match outward_address() {
        Some(ip) => {
            let refused = std::net::TcpStream::connect_timeout(&(ip, port).into(), Duration::from_secs(2));
            assert!(refused.is_err(), "the service accepted a connection on {ip}:{port}");
        }
        None => eprintln!("no address but loopback on this machine: only the loopback side was checked"),
    }
    service.close().await.unwrap();
}

/// The address this machine would send from to the outside (no packet is sent), if it has one
/// other than loopback.
fn outward_address() -> Option<std::net::IpAddr> {
    let socket = std::net::UdpSocket::bind("0.0.0.0:0").ok()?;
    socket.connect("10.255.255.255:9").ok()?;
    let ip = socket.local_addr().ok()?.ip();
    (!ip.is_loopback() && !ip.is_unspecified()).then_some(ip)
}

#[test]
fn the_readme_shows_the_tested_configuration() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let start = readme.find("```json5\n").expect("a json5 block in the README") + "```json5\n".len();
    let end = start + readme[start..].find("```").unwrap();
    let shown: serde_json::Value = json5::from_str(&readme[start..end]).unwrap();
    let file = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/config/locked-down.json5")).unwrap();
    let tested: serde_json::Value = json5::from_str(&file).unwrap();
    assert_eq!(shown, tested);
}
