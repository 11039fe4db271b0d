//! A fleet on a real zenoh router: two `vrm serve` services (robots `arm1` and `arm2`) and a
//! controller, all zenoh clients of one `zenohd` 1.10.2 on loopback. The controller plans on
//! each robot through the router and watches `vrm/*/status`; the router is killed and
//! started again, and everything reconnects with no state lost.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeMap;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::*;
use vrm_core::plan::PlanStatus;
use vrm_zenoh::{Status, VrmService};

/// A `zenohd` listening on `tcp/127.0.0.1:<port>`, killed when dropped.
struct Router {
    child: Child,
}

impl Router {
    fn start(port: u16) -> Self {
        let child = Command::new(zenohd())
            .args(["--listen", &endpoint(port), "--no-multicast-scouting"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("starting zenohd");
        Self { child }
    }

    fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Router {
    fn drop(&mut self) {
        self.kill();
    }
}

/// A zenoh configuration file for a client of the router (no listener, no scouting).
fn client_config_file(dir: &std::path::Path, port: u16) -> std::path::PathBuf {
    let path = dir.join("zenoh-client.json5");
    let text = format!(
        r#"{{
  mode: "client",
  connect: {{ endpoints: ["{}"] }},
  listen: {{ endpoints: [] }},
  scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }},
}}"#,
        endpoint(port)
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// `zenoh::open` of a client fails until the router listens.
async fn open_retrying(config_file: &std::path::Path) -> zenoh::Session {
    let start = Instant::now();
    loop {
        match zenoh::open(zenoh::Config::from_file(config_file).unwrap()).await {
            Ok(s) => return s,
            Err(e) => assert!(start.elapsed() < TIMEOUT, "the router never listened: {e}"),
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

async fn start_robot(
    robot: &str,
    seed: u64,
    port: u16,
    dir: &std::path::Path,
) -> (VrmService, vrm_core::roadmap::Roadmap) {
    let sim = sim();
    let rm = roadmap(&sim, frame_sets(&sim, 300, seed, 1_000_000_000_000));
    let file = dir.join(format!("{robot}.vrm"));
    rm.save(&file).unwrap();
    let mut config = serve_config(port, &file, false);
    config.robot = robot.into();
    config.listen = vec![];
    config.zenoh_config = Some(client_config_file(dir, port));
    let start = Instant::now();
    loop {
        match VrmService::start(config.clone()).await {
            Ok(s) => return (s, rm),
            Err(e) => assert!(start.elapsed() < TIMEOUT, "{robot} never reached the router: {e}"),
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Waits until the controller has a status of every robot newer than `after`.
async fn statuses_after(
    rx: &flume::Receiver<(String, Status, Instant)>,
    robots: &[&str],
    after: Instant,
) -> BTreeMap<String, Status> {
    let start = Instant::now();
    let mut seen = BTreeMap::new();
    while robots.iter().any(|r| !seen.contains_key(*r)) {
        let left = TIMEOUT.saturating_sub(start.elapsed());
        let (robot, status, at) = tokio::time::timeout(left, rx.recv_async())
            .await
            .unwrap_or_else(|_| panic!("no status of every robot after the mark: {:?}", seen.keys()))
            .unwrap();
        if at > after {
            seen.insert(robot, status);
        }
    }
    seen
}

/// A request between two nodes whose shortest path on the roadmap is found.
fn found_request(rm: &vrm_core::roadmap::Roadmap) -> (Vec<u8>, vrm_pipeline::PlanResponse) {
    let service = vrm_pipeline::PlanService::new(rm.clone(), Default::default()).unwrap();
    for goal in (1..rm.len()).rev() {
        let payload = node_request(0, goal);
        let r = service.plan_request(serde_json::from_slice(&payload).unwrap()).unwrap();
        if r.status == PlanStatus::Found && r.path.len() > 2 {
            return (payload, r);
        }
    }
    panic!("no path of three nodes or more from node 0");
}

async fn plan_through_router(
    controller: &zenoh::Session,
    robot: &str,
    payload: &[u8],
    expected: &vrm_pipeline::PlanResponse,
) {
    let replies = plan_robot(controller, robot, payload.to_vec()).await;
    assert_eq!(replies.len(), 1, "{robot}: {replies:?}");
    let got = replies[0].clone().unwrap();
    assert_eq!(got.status, PlanStatus::Found, "{robot}: {got:?}");
    let nodes = |r: &vrm_pipeline::PlanResponse| r.path.iter().map(|n| n.node).collect::<Vec<_>>();
    assert_eq!(nodes(&got), nodes(expected), "{robot}: the router's answer is the roadmap's own");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn two_robots_on_a_zenohd_router_answer_plans_and_survive_a_router_restart() {
    let dir = tempfile::tempdir().unwrap();
    let port = port();
    let mut router = Router::start(port);
    let (arm1, rm1) = start_robot("arm1", 21, port, dir.path()).await;
    let (arm2, rm2) = start_robot("arm2", 22, port, dir.path()).await;
    let controller = open_retrying(&client_config_file(dir.path(), port)).await;
    let (tx, rx) = flume::unbounded();
    let _statuses = controller
        .declare_subscriber("vrm/*/status")
        .callback(move |sample| {
            if let Ok(s) = serde_json::from_slice::<Status>(&sample.payload().to_bytes()) {
                let _ = tx.send((s.robot.clone(), s, Instant::now()));
            }
        })
        .await
        .unwrap();

    let before = statuses_after(&rx, &["arm1", "arm2"], Instant::now()).await;
    assert_eq!(before["arm1"].nodes, rm1.len());
    assert_eq!(before["arm2"].nodes, rm2.len());
    let (q1, want1) = found_request(&rm1);
    let (q2, want2) = found_request(&rm2);
    plan_through_router(&controller, "arm1", &q1, &want1).await;
    plan_through_router(&controller, "arm2", &q2, &want2).await;

    // The router goes away and comes back on the same endpoint.
    router.kill();
    tokio::time::sleep(Duration::from_millis(500)).await;
    let _router = Router::start(port);
    let restarted = Instant::now();
    let after = statuses_after(&rx, &["arm1", "arm2"], restarted).await;
    for (robot, rm) in [("arm1", &rm1), ("arm2", &rm2)] {
        assert_eq!(after[robot].nodes, rm.len(), "{robot} lost no state");
        assert_eq!(after[robot].count("plans_answered"), 1, "{robot}: {:?}", after[robot]);
    }
    plan_through_router(&controller, "arm1", &q1, &want1).await;
    plan_through_router(&controller, "arm2", &q2, &want2).await;
    assert_eq!(arm1.status().count("plans_answered"), 2);
    assert_eq!(arm2.status().count("plans_answered"), 2);
    controller.close().await.unwrap();
    arm1.close().await.unwrap();
    arm2.close().await.unwrap();
}
