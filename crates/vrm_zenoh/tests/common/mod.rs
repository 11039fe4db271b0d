//! Shared helpers of the live-service tests: simulated frame sets (the simulator's ground truth
//! is the reference), roadmaps built in memory, real zenoh sessions on loopback.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use vrm_core::preprocess::{BackgroundModel, BackgroundSet, PreprocessConfig};
use vrm_core::roadmap::{BuildOptions, Roadmap};
use vrm_core::FrameSet;
use vrm_mcap::cdr;
use vrm_pipeline::{build_roadmap, link_colors, Background, BuildConfig, NoObserver, VecSource};
use vrm_pipeline::{PlanRequest, PlanResponse, PoseSpec};
use vrm_sim::{Scenario, Simulator};
use vrm_zenoh::keys::ImagePayloadFormat;
use vrm_zenoh::{CameraConfig, JointsConfig, RoadmapConfig, ServeConfig};
use zenoh::pubsub::Publisher;
use zenoh::query::QueryTarget;
use zenoh::Session;

/// Generous bound on waiting for the service (a slow shared machine); never a sleep.
pub const TIMEOUT: Duration = Duration::from_secs(120);

pub const ROBOT: &str = "arm1";

pub fn sim() -> Simulator {
    Simulator::new(Scenario::resolve("planar2").unwrap()).unwrap()
}

/// `n` simulated frame sets of stream `seed`, timed from `start_ns`, without tracked points
/// (the live streams carry images and joint states only).
pub fn frame_sets(sim: &Simulator, n: usize, seed: u64, start_ns: i64) -> Vec<FrameSet> {
    let names = sim.joint_names();
    sim.frames(n, seed)
        .map(|f| {
            let mut fs = f.to_frame_set(sim.frame_time_ns(start_ns, f.index), &names);
            for v in &mut fs.views {
                v.tracked_points = None;
            }
            fs
        })
        .collect()
}

pub fn backgrounds(sim: &Simulator) -> BackgroundSet {
    let mut set = BackgroundSet::new();
    for view in sim.render_background() {
        set.insert(view.camera, BackgroundModel::from_image(view.image));
    }
    set
}

/// The roadmap of `sets`, with the simulator's empty scene as the background.
pub fn roadmap(sim: &Simulator, sets: Vec<FrameSet>) -> Roadmap {
    let config = BuildConfig {
        options: BuildOptions::default(),
        preprocess: PreprocessConfig { links: link_colors(sim.robot_colors()), ..PreprocessConfig::default() },
    };
    let background = Background::Models { models: backgrounds(sim), description: "simulated empty scene".into() };
    let mut source = VecSource::new("simulated planar2", sets);
    build_roadmap(&mut source, background, &config, &NoObserver).unwrap().roadmap
}

/// A free loopback port (each test takes its own).
pub fn port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

pub fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// The service's configuration: planar2's camera `top` as ROS 2 Image CDR on `top/image`,
/// joint states on `joint_states`, listening on `port`.
pub fn serve_config(port: u16, roadmap_file: &Path, learn: bool) -> ServeConfig {
    ServeConfig {
        robot: ROBOT.into(),
        zenoh_config: None,
        listen: vec![endpoint(port)],
        ros_namespace: None,
        ros: Default::default(),
        roadmap: RoadmapConfig {
            file: roadmap_file.to_path_buf(),
            learn,
            journal_dir: None,
            checkpoint_every_sets: 1000,
            checkpoint_every_s: 3600.0,
            initial_frame_sets: 30,
            background: "median".into(),
            metric: "rp-l2".into(),
            k: 10,
            insert_batch: 64,
        },
        cameras: vec![CameraConfig {
            name: "top".into(),
            topic: Some("/top/image".into()),
            key: None,
            format: ImagePayloadFormat::Ros2Image,
        }],
        joints: Some(JointsConfig { topic: Some("/joint_states".into()), key: None }),
        sync: Default::default(),
        queues: Default::default(),
        status_period_ms: 100,
        trajectory: Default::default(),
    }
}

/// A client session connected to the service on `port` (no scouting), with extra JSON5
/// settings `extra` (key, value).
pub async fn client(port: u16, extra: &[(&str, &str)]) -> zenoh::Result<Session> {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"client\"").unwrap();
    c.insert_json5("connect/endpoints", &format!("[\"{}\"]", endpoint(port))).unwrap();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    c.insert_json5("scouting/gossip/enabled", "false").unwrap();
    for (k, v) in extra {
        c.insert_json5(k, v).unwrap();
    }
    zenoh::open(c).await
}

/// Waits until `p` has a matching subscriber.
pub async fn wait_matching(p: &Publisher<'_>) {
    let listener = p.matching_listener().await.unwrap();
    let now = p.matching_status().await.unwrap().matching();
    until_matched(now, &listener, "no subscriber matched").await;
}

/// Returns when `matched_now`, or else when `listener` reports a match; panics with `what`
/// after [`TIMEOUT`].
async fn until_matched(
    matched_now: bool,
    listener: &zenoh::handlers::FifoChannelHandler<zenoh::matching::MatchingStatus>,
    what: &str,
) {
    if matched_now {
        return;
    }
    tokio::time::timeout(TIMEOUT, async {
        while let Ok(s) = listener.recv_async().await {
            if s.matching() {
                return;
            }
        }
    })
    .await
    .expect(what);
}

/// Waits until `cond` holds, re-checking when the service has had time to move on.
pub async fn wait_for(what: &str, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        assert!(start.elapsed() < TIMEOUT, "timed out waiting for {what}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// A frame set's messages as a ROS 2 robot behind zenoh-bridge-ros2dds publishes them:
/// `sensor_msgs/msg/Image` (rgb8) per view, `sensor_msgs/msg/JointState`.
pub fn ros2_messages(fs: &FrameSet) -> (Vec<Vec<u8>>, Option<Vec<u8>>) {
    let images = fs.views.iter().map(|v| ros2_image(&v.camera, v.stamp_ns, &v.image)).collect();
    let joints = fs.joints.as_ref().map(|j| {
        cdr::JointState {
            header: cdr::Header { stamp: cdr::Time::from_ns(fs.time_ns).unwrap(), frame_id: "" },
            name: j.names.iter().map(String::as_str).collect(),
            position: j.positions.clone(),
            velocity: vec![],
            effort: vec![],
        }
        .encode()
    });
    (images, joints)
}

/// An image as ROS 2 `sensor_msgs/msg/Image` (rgb8) CDR, stamped `stamp_ns`.
pub fn ros2_image(camera: &str, stamp_ns: i64, image: &vrm_core::RgbImage) -> Vec<u8> {
    cdr::Image {
        header: cdr::Header { stamp: cdr::Time::from_ns(stamp_ns).unwrap(), frame_id: camera },
        height: image.height(),
        width: image.width(),
        encoding: "rgb8",
        is_bigendian: 0,
        step: image.width() * 3,
        data: image.as_raw(),
    }
    .encode()
}

/// Publishes frame sets as the robot would (images on `top/image`, joints on `joint_states`),
/// after the service's subscribers have matched. Reliable, blocking congestion control: the
/// service's backpressure slows the publisher instead of losing samples.
pub async fn publish_sets(session: &Session, sets: &[FrameSet]) {
    use zenoh::qos::CongestionControl;
    let image = session.declare_publisher("top/image").congestion_control(CongestionControl::Block).await.unwrap();
    let joints = session.declare_publisher("joint_states").congestion_control(CongestionControl::Block).await.unwrap();
    wait_matching(&image).await;
    wait_matching(&joints).await;
    for fs in sets {
        let (images, js) = ros2_messages(fs);
        // Joints first: the sync attaches the nearest joint state to the set it decides.
        if let Some(js) = js {
            joints.put(js).await.unwrap();
        }
        for img in images {
            image.put(img).await.unwrap();
        }
    }
}

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The Python of the interop checks: `$VRM_PYTHON`, else `<repo>/.venv/bin/python`.
pub fn python() -> PathBuf {
    let hint = format!(
        "create the venv with scripts/python-env.sh (or python3 -m venv {0}/.venv && {0}/.venv/bin/pip install -r {0}/python/requirements.txt)",
        repo().display()
    );
    if let Some(p) = std::env::var_os("VRM_PYTHON") {
        let p = PathBuf::from(p);
        assert!(p.exists(), "VRM_PYTHON={} does not exist; {hint}", p.display());
        return p;
    }
    let p = repo().join(".venv/bin/python");
    assert!(p.exists(), "no Python for the interop test (VRM_PYTHON unset, {} missing): {hint}", p.display());
    p
}

pub fn python_script(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/python").join(name)
}

/// Sends a plan request (raw payload) and returns the replies: Ok(JSON) or Err(message).
pub async fn plan(session: &zenoh::Session, payload: Vec<u8>) -> Vec<Result<PlanResponse, String>> {
    plan_robot(session, ROBOT, payload).await
}

/// [`plan`] on the robot `robot`'s plan key.
pub async fn plan_robot(session: &zenoh::Session, robot: &str, payload: Vec<u8>) -> Vec<Result<PlanResponse, String>> {
    let querier = session.declare_querier(format!("vrm/{robot}/plan")).target(QueryTarget::All).await.unwrap();
    let listener = querier.matching_listener().await.unwrap();
    let now = querier.matching_status().await.unwrap().matching();
    until_matched(now, &listener, "the plan queryable never matched").await;
    let replies = querier.get().payload(payload).await.unwrap();
    let mut out = Vec::new();
    while let Ok(reply) = replies.recv_async().await {
        out.push(match reply.result() {
            Ok(sample) => Ok(serde_json::from_slice(&sample.payload().to_bytes()).unwrap()),
            Err(err) => Err(err.payload().try_to_string().unwrap().into_owned()),
        });
    }
    out
}

pub fn node_request(start: usize, goal: usize) -> Vec<u8> {
    let r = PlanRequest {
        start: PoseSpec::Node { node: start },
        goal: PoseSpec::Node { node: goal },
        local_planner: None,
        timeout_ms: None,
        id: Some("t".into()),
    };
    serde_json::to_vec(&r).unwrap()
}

/// The zenoh router of the fleet tests: `$VRM_ZENOHD`, else `<repo>/.tools/zenohd/bin/zenohd`
/// (what `scripts/zenohd.sh` installs), else `zenohd` on the PATH.
pub fn zenohd() -> PathBuf {
    let hint = "install zenohd 1.10.2 with `bash scripts/zenohd.sh` (cargo install zenohd --version 1.10.2 --locked --root .tools/zenohd) or set VRM_ZENOHD";
    if let Some(p) = std::env::var_os("VRM_ZENOHD").filter(|p| !p.is_empty()) {
        let p = PathBuf::from(p);
        assert!(p.exists(), "VRM_ZENOHD={} does not exist; {hint}", p.display());
        return p;
    }
    let local = repo().join(".tools/zenohd/bin/zenohd");
    if local.exists() {
        return local;
    }
    let on_path = std::env::var_os("PATH")
        .and_then(|paths| std::env::split_paths(&paths).map(|d| d.join("zenohd")).find(|p| p.exists()));
    on_path.unwrap_or_else(|| panic!("no zenohd for the fleet test: {hint}"))
}

/// Says on the terminal that a test was skipped and why. Written to the stderr handle itself,
/// which the test harness does not capture (it captures `eprintln!`), so the line shows in a
/// passing run's log.
pub fn say_skipped(why: &str) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stderr(), "SKIPPED {why}");
}
