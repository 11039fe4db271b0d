//! The learning service killed with SIGKILL and restarted recovers every frame set it had
//! received: the journal is replayed past the last checkpoint.
//!
//! The service runs in a child process: this test binary re-run with `VRM_ZENOH_CHILD` set,
//! which makes `child_service` serve until killed.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::{Child, Command, Stdio};

use crate::common::*;
use vrm_zenoh::{ServeConfig, Status, VrmService};

const CHILD: &str = "VRM_ZENOH_CHILD";

/// Not a test of its own: the child process's body (returns at once in a normal run).
#[test]
fn child_service() {
    let Ok(config) = std::env::var(CHILD) else { return };
    let config: ServeConfig = serde_json::from_str(&config).unwrap();
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().unwrap();
    rt.block_on(async move {
        let _service = VrmService::start(config).await.unwrap();
        std::future::pending::<()>().await;
    });
}

fn spawn_child(config: &ServeConfig) -> Child {
    Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "crash::child_service", "--nocapture", "--test-threads", "1"])
        .env(CHILD, serde_json::to_string(config).unwrap())
        .stdout(Stdio::null())
        .spawn()
        .unwrap()
}

/// The child's status, by querying `vrm/<robot>/status` (None until it answers).
async fn status(session: &zenoh::Session) -> Option<Status> {
    let replies = session.get(format!("vrm/{ROBOT}/status")).await.unwrap();
    let reply = replies.recv_async().await.ok()?;
    let sample = reply.result().ok()?;
    serde_json::from_slice(&sample.payload().to_bytes()).ok()
}

async fn wait_status(session: &zenoh::Session, what: &str, cond: impl Fn(&Status) -> bool) -> Status {
    let start = std::time::Instant::now();
    loop {
        if let Some(s) = status(session).await {
            if cond(&s) {
                return s;
            }
        }
        assert!(start.elapsed() < TIMEOUT, "timed out waiting for {what}");
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn sigkill_while_learning_then_restart_recovers_every_frame_set() {
    let sim = sim();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("arm1.vrm");
    let port = port();
    // Learning from nothing: the first build (and its checkpoint) after at least 30 frame
    // sets (taken 10 at a time, so at most 39), no other checkpoint: the rest is only in
    // the journal when the process is killed.
    let mut config = serve_config(port, &file, true);
    config.roadmap.initial_frame_sets = 30;
    config.roadmap.insert_batch = 10;
    config.roadmap.checkpoint_every_sets = 1000;
    let sets = frame_sets(&sim, 70, 6, 1_000_000_000_000);

    let mut child = spawn_child(&config);
    let robot = client_retrying(port).await;
    publish_sets(&robot, &sets).await;
    // Killed once every frame set is journaled and the first build is checkpointed: the
    // frame sets after it are in the journal only.
    let before = wait_status(&robot, "70 journaled frame sets and the first checkpoint", |s| {
        s.count("frame_sets_journaled") == 70 && s.count("checkpoints") == 1
    })
    .await;
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    robot.close().await.unwrap();
    assert_eq!(before.count("checkpoints"), 1, "{before:?}");

    let mut child = spawn_child(&config);
    let watcher = client_retrying(port).await;
    let after = wait_status(&watcher, "the roadmap holding all 70", |s| s.nodes == 70).await;
    child.kill().unwrap();
    child.wait().unwrap();
    watcher.close().await.unwrap();

    // Replayed exactly the frame sets past the last checkpoint, none twice.
    let replayed = after.count("frame_sets_replayed");
    assert!((31..=40).contains(&replayed), "replayed {replayed}: {after:?}");
    assert_eq!(after.count("frame_sets_inserted"), replayed);
    // The journal held them byte for byte: the roadmap's nodes are the published frame sets.
    let rm = vrm_core::roadmap::Roadmap::load(&file).unwrap();
    let checkpointed = rm.len();
    assert_eq!(checkpointed as u64 + replayed, 70, "checkpoint {checkpointed} + replayed {replayed}");
    for (node, fs) in rm.nodes().iter().zip(&sets) {
        assert_eq!(node.time_ns, fs.time_ns);
        assert_eq!(node.joints.as_ref(), Some(&fs.joints.as_ref().unwrap().positions));
    }
}

/// A client of the child service: `zenoh::open` in client mode fails until the child listens.
async fn client_retrying(port: u16) -> zenoh::Session {
    let start = std::time::Instant::now();
    loop {
        match client(port, &[]).await {
            Ok(s) => return s,
            Err(e) => assert!(start.elapsed() < TIMEOUT, "the child never listened: {e}"),
        }
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
    }
}
