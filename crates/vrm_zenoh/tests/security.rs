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

async fn start(dir: &std::path::Path) -> (VrmService, u16) {
    let sim = sim();
    let file = dir.join("arm1.vrm");
    roadmap(&sim, frame_sets(&sim, 40, 7, 1_000_000_000_000)).save(&file).unwrap();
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
