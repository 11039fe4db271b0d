//! `vrm view` and `vrm serve --rerun-save`, read back by Rerun's own reader (the pinned
//! rerun-sdk, python/rrd_check.py): the manifold laid out by the roadmap's geodesics keeps its
//! neighbourhoods better than the principal components (measured in Python from the logged
//! points and edges), nodes carry their details, and the live service's recording holds the
//! roadmap growing on the wall clock, the inserted frame sets' images and the plans' paths.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use vrm_mcap::cdr;
use vrm_sim::{Scenario, Simulator};

use crate::common::{arg, python_json, repo, vrm_ok};

fn rrd(path: &Path) -> Value {
    let out = python_json(&[repo().join("python/rrd_check.py"), path.to_path_buf()]);
    assert_eq!(out["verify"]["ok"], true, "rerun rrd verify: {}", out["verify"]["output"]);
    out
}

fn info_text(out: &Value) -> String {
    out["entities"]["/roadmap/info"]["values"]["TextDocument:text"].as_str().unwrap_or_default().to_owned()
}

/// The CRS A465 recording (three joints, two cameras): Isomap keeps clearly more of each
/// node's graph neighbours among its nearest points in the view than PCA (0.34 against 0.24
/// when measured), both far above a random layout (k / n = 0.005).
#[test]
fn view_lays_out_the_manifold_by_its_geodesics() {
    let dir = tempfile::tempdir().unwrap();
    let recording = repo().join("recordings/crs_a465/roadmap.mcap");
    let mut kept = Vec::new();
    for method in ["isomap", "pca"] {
        let file = dir.path().join(format!("{method}.rrd"));
        vrm_ok(&["view", arg(&recording), "--embedding", method, "--save", arg(&file)]);
        let out = rrd(&file);
        let nodes = &out["entities"]["/roadmap/nodes"];
        for column in
            ["Points3D:positions", "Points3D:colors", "node", "time_s", "joint waist (deg)", "joint elbow (deg)"]
        {
            assert_eq!(nodes["last"][column], 2000, "{column}: {nodes}");
        }
        let text = info_text(&out);
        assert!(text.contains(&format!("| embedding | {method}:")), "{text}");
        assert!(text.contains("joint waist (hue wheel"), "colour by the first joint: {text}");
        // The recording's frames are logged with their source images, and the layout shows them.
        assert!(out["entities"]["/sources/front"]["rows"].as_u64().unwrap_or(0) > 0, "{}", out["entities"]);
        let origins: Vec<&str> = out["views"].as_array().unwrap().iter().filter_map(|v| v["origin"].as_str()).collect();
        assert!(origins.contains(&"/sources/front") && origins.contains(&"/cameras/front"), "{origins:?}");
        kept.push(nodes["preservation"].as_f64().expect("every edge drawn: preservation measured"));
    }
    let (isomap, pca) = (kept[0], kept[1]);
    assert!(isomap > 0.25 && pca > 0.1, "isomap {isomap}, pca {pca}");
    assert!(isomap > pca + 0.05, "geodesics keep neighbourhoods better: isomap {isomap}, pca {pca}");
}

/// A roadmap file (no recording frames): node images on the `node` timeline with the node
/// marked on the manifold; `--color-by time` is said; a joint the roadmap lacks is refused.
#[test]
fn view_of_a_roadmap_file_marks_the_shown_node() {
    let dir = tempfile::tempdir().unwrap();
    let roadmap = dir.path().join("planar2.vrm");
    vrm_ok(&["-q", "build", arg(&repo().join("recordings/planar2/roadmap.mcap")), "--out", arg(&roadmap)]);
    let file = dir.path().join("view.rrd");
    vrm_ok(&["view", arg(&roadmap), "--color-by", "time", "--max-images", "20", "--save", arg(&file)]);
    let out = rrd(&file);
    let cursor = &out["entities"]["/roadmap/node_cursor"];
    assert_eq!(cursor["rows"], 20, "{cursor}");
    assert!(cursor["timelines"].as_array().unwrap().iter().any(|t| t == "node"), "{cursor}");
    assert!(info_text(&out).contains("| node colours | recording time"), "{}", info_text(&out));
    let err = crate::common::vrm_err(&["view", arg(&roadmap), "--color-by", "joint:wrist", "--save", arg(&file)]);
    assert!(err.contains("joint wrist") && err.contains("j1"), "{err}");
}

/// An image as ROS 2 `sensor_msgs/msg/Image` (rgb8) CDR.
fn ros2_image(camera: &str, stamp_ns: i64, image: &vrm_core::RgbImage) -> Vec<u8> {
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

/// Simulated planar2 frame sets as a ROS 2 robot behind zenoh-bridge-ros2dds sends them.
fn messages(sim: &Simulator, n: usize) -> impl Iterator<Item = (Vec<u8>, Vec<u8>)> + '_ {
    let names = sim.joint_names();
    sim.frames(n, 5).map(move |f| {
        let fs = f.to_frame_set(sim.frame_time_ns(1_700_000_000_000_000_000, f.index), &names);
        let v = &fs.views[0];
        let image = ros2_image(&v.camera, v.stamp_ns, &v.image);
        let j = fs.joints.as_ref().unwrap();
        let joints = cdr::JointState {
            header: cdr::Header { stamp: cdr::Time::from_ns(fs.time_ns).unwrap(), frame_id: "" },
            name: j.names.iter().map(String::as_str).collect(),
            position: j.positions.clone(),
            velocity: vec![],
            effort: vec![],
        }
        .encode();
        (image, joints)
    })
}

struct Service(Child);

impl Drop for Service {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

async fn status(session: &zenoh::Session) -> Option<Value> {
    let replies = session.get("vrm/arm1/status").timeout(Duration::from_secs(2)).await.ok()?;
    let reply = replies.recv_async().await.ok()?;
    serde_json::from_slice(&reply.result().ok()?.payload().to_bytes()).ok()
}

/// A live run: `vrm serve --rerun-save` in learn mode over real zenoh, `sets` frame sets
/// published at `rate_hz`, one plan asked (node 0 to the last), then SIGTERM. Returns the
/// .rrd read back, the plan's answer, and the node count the status reported before the plan.
async fn live_run(
    dir: &Path,
    sets: usize,
    rate_hz: f64,
    image_interval: &str,
    batch: usize,
) -> (Value, Value, u64, u64) {
    let port = free_port();
    // The empty scene, as a user records it before the robot moves in (a median over the
    // first frame sets keeps the robot's base, which every obstacle image then differs from).
    let background = dir.join("background.mcap");
    vrm_ok(
        &["-q", "simulate", "planar2", "--samples", "1", "--seed", "5", "--out", arg(&dir.join("one.mcap"))]
            .into_iter()
            .chain(["--background", arg(&background)])
            .collect::<Vec<_>>(),
    );
    let config = dir.join("vrm.toml");
    let mut f = std::fs::File::create(&config).unwrap();
    write!(
        f,
        r#"robot = "arm1"
listen = ["tcp/127.0.0.1:{port}"]
status_period_ms = 100

[roadmap]
file = "arm1.vrm"
learn = true
initial_frame_sets = 30
background = "background.mcap"
insert_batch = {batch}
checkpoint_every_sets = 1000000000
checkpoint_every_s = 1e9

[[cameras]]
name = "top"
topic = "/top/image"
format = "ros2_image"

[joints]
topic = "/joint_states"
"#
    )
    .unwrap();
    drop(f);
    let rrd_file: PathBuf = dir.join("live.rrd");
    let child = Command::new(env!("CARGO_BIN_EXE_vrm"))
        .args(["--quiet", "serve", "--config", arg(&config), "--rerun-save", arg(&rrd_file)])
        .args(["--rerun-image-interval", image_interval])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut service = Service(child);

    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"client\"").unwrap();
    c.insert_json5("connect/endpoints", &format!("[\"tcp/127.0.0.1:{port}\"]")).unwrap();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    let started = Instant::now();
    let session = loop {
        match zenoh::open(c.clone()).await {
            Ok(s) => break s,
            Err(e) => {
                assert!(started.elapsed() < Duration::from_secs(120), "no service on port {port}: {e}");
                tokio::time::sleep(Duration::from_millis(200)).await;
            }
        }
    };
    use zenoh::qos::CongestionControl;
    let image = session.declare_publisher("top/image").congestion_control(CongestionControl::Block).await.unwrap();
    let joints = session.declare_publisher("joint_states").congestion_control(CongestionControl::Block).await.unwrap();
    while !image.matching_status().await.unwrap().matching() || !joints.matching_status().await.unwrap().matching() {
        assert!(started.elapsed() < Duration::from_secs(120), "the service never subscribed");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let publish_start = Instant::now();
    let sim = Simulator::new(Scenario::resolve("planar2").unwrap()).unwrap();
    for (i, (img, js)) in messages(&sim, sets).enumerate() {
        joints.put(js).await.unwrap();
        image.put(img).await.unwrap();
        // Paced as a camera streams, not a burst.
        let due = publish_start + period * (i as u32 + 1);
        tokio::time::sleep(due.saturating_duration_since(Instant::now())).await;
    }
    // Until (nearly) every set is in, or nothing has moved for 10 s (a service that dropped
    // some under load says so in its status; the small test asserts the counts).
    let (mut seen, mut since) = (0u64, Instant::now());
    let nodes = loop {
        let s = status(&session).await;
        let inserted = s.as_ref().and_then(|s| s["counts"]["frame_sets_inserted"].as_u64()).unwrap_or(0);
        if inserted != seen {
            (seen, since) = (inserted, Instant::now());
        }
        if inserted as usize >= sets - 2 || (inserted > 0 && since.elapsed() > Duration::from_secs(10)) {
            break s.and_then(|s| s["nodes"].as_u64()).unwrap_or(0);
        }
        assert!(publish_start.elapsed() < Duration::from_secs_f64(240.0 + sets as f64 / rate_hz), "status {s:?}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    let request = vrm_pipeline::PlanRequest {
        start: vrm_pipeline::PoseSpec::Node { node: 0 },
        goal: vrm_pipeline::PoseSpec::Node { node: nodes as usize - 1 },
        local_planner: Some("none".into()),
        timeout_ms: None,
        id: Some("rr".into()),
    };
    let payload = serde_json::to_string(&request).unwrap();
    let replies = session.get("vrm/arm1/plan").payload(payload).timeout(Duration::from_secs(60)).await.unwrap();
    let reply = replies.recv_async().await.unwrap();
    let answer: Value = serde_json::from_slice(&reply.result().unwrap().payload().to_bytes()).unwrap();
    assert_eq!(answer["status"], "found", "{answer}");

    // Then an obstacle, as the camera sees the scene with it.
    let obstacle = sim.render_obstacles().remove(0);
    let payload = ros2_image(&obstacle.camera, 0, &obstacle.image);
    let publisher = session.declare_publisher("vrm/arm1/obstacles/top").await.unwrap();
    while !publisher.matching_status().await.unwrap().matching() {
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    publisher.put(payload).await.unwrap();
    loop {
        let s = status(&session).await;
        if s.as_ref().and_then(|s| s["counts"]["obstacles_applied"].as_u64()).unwrap_or(0) >= 1 {
            break;
        }
        assert!(publish_start.elapsed() < Duration::from_secs_f64(300.0 + sets as f64 / rate_hz), "status {s:?}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    session.close().await.unwrap();

    let pid = service.0.id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    let exit = tokio::task::spawn_blocking(move || {
        let status = service.0.wait().unwrap();
        let mut stderr = String::new();
        std::io::Read::read_to_string(service.0.stderr.as_mut().unwrap(), &mut stderr).unwrap();
        (status, stderr)
    })
    .await
    .unwrap();
    assert!(exit.0.success(), "vrm serve: {}\n{}", exit.0, exit.1);

    let bytes = std::fs::metadata(&rrd_file).unwrap().len();
    (rrd(&rrd_file), answer, nodes, bytes)
}

/// 150 frame sets at 100 sets/s: the .rrd holds the roadmap on `wall_time` (laid out again as
/// it grew), the node-count series rising to the final count, the inserted frame sets' source
/// images, and the plan's path.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serve_rerun_save_logs_the_live_service() {
    const SETS: usize = 150;
    let dir = tempfile::tempdir().unwrap();
    let (out, answer, nodes, _) = live_run(dir.path(), SETS, 100.0, "0", 16).await;
    if let Some(keep) = std::env::var_os("VRM_KEEP_RRD") {
        std::fs::copy(dir.path().join("live.rrd"), keep).unwrap();
    }
    let e = &out["entities"];
    // The roadmap on the wall clock, laid out more than once as it grew (30 → 150 nodes).
    let roadmap = &e["/roadmap/nodes"];
    assert_eq!(roadmap["static"], false, "{roadmap}");
    assert!(roadmap["timelines"].as_array().unwrap().iter().any(|t| t == "wall_time"), "{roadmap}");

    let info_rows = e["/roadmap/info"]["rows"].as_u64().unwrap_or(0);
    assert!(info_rows >= 3, "30 → 45 → 68 → 102 → 150: laid out at least thrice, got {info_rows}");
    // The node count as a time series, rising to the final count.
    let series: Vec<f64> = e["/live/nodes"]["series"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(series.windows(2).all(|w| w[1] >= w[0]), "{series:?}");
    // The last frame sets may be inserted after the status the plan read.
    let last = series.last().copied().unwrap_or(0.0);
    assert!(last >= nodes as f64 && last >= (SETS - 2) as f64, "{series:?}, status {nodes}");
    // The node cloud is logged again each time it has grown by 5 % (bytes bounded by a
    // constant times the final cloud); the newest nodes are on `roadmap/inserted` meanwhile.
    let cloud = roadmap["last"]["Points3D:positions"].as_f64().unwrap_or(0.0);
    assert!(cloud <= last && cloud * vrm_rerun::logger::LIVE_RELOG_GROWTH >= last, "{roadmap}");
    assert_eq!(roadmap["last"]["node"].as_f64(), Some(cloud), "hover details for every node drawn: {roadmap}");
    // Inserted frame sets' images: working size with the mask, and the source as JPEG.
    for entity in ["/cameras/top/image", "/cameras/top/foreground", "/sources/top"] {
        assert!(e[entity]["rows"].as_u64().unwrap_or(0) >= 3, "{entity}: {}", e[entity]);
    }
    assert!(e["/roadmap/inserted"]["rows"].as_u64().unwrap_or(0) >= 1, "{}", e["/roadmap/inserted"]);
    // The plan: its path on the manifold and its table.
    let path = &e["/roadmap/path"];
    let steps = answer["path"].as_array().unwrap().len() as u64;
    assert_eq!(path["values"]["LineStrips3D:strips"][0].as_u64(), Some(steps), "{path}");
    assert!(e["/stats/plan"]["values"]["TextDocument:text"].as_str().unwrap().contains("| request id | rr |"));
    assert!(e["/stats/live"]["rows"].as_u64().unwrap_or(0) >= 1);
    // The obstacle: its mask on the wall clock, the colliding nodes black in the last cloud, and
    // their count as a series.
    let mask = &e["/cameras/top/obstacle"];
    assert!(mask["timelines"].as_array().unwrap().iter().any(|t| t == "wall_time"), "{mask}");
    let colliding = e["/live/colliding"]["series"][0].as_f64().unwrap_or(0.0);
    assert!(colliding > 0.0 && colliding < last, "{}", e["/live/colliding"]);
    let classes = &roadmap["values"]["Points3D:class_ids"];
    // (A node of the earlier path keeps the path's colour.)
    let black = classes["2"].as_f64().unwrap_or(0.0);
    assert!(black <= colliding && black + steps as f64 >= colliding, "colliding nodes drawn black: {classes}");
    let kinds: Vec<&str> = out["views"].as_array().unwrap().iter().filter_map(|v| v["class"].as_str()).collect();
    assert!(kinds.contains(&"TimeSeries"), "{kinds:?}");
}

/// The size of the live service's recording: `VRM_LIVE_SETS` frame sets (default 3,600: two
/// minutes; 108,000 is an hour) at 30 Hz with the default image interval (1 s); prints the
/// bytes, the chunks and what was logged. Run by hand:
/// `cargo test -p vrm_cli --test cli serve_rerun_save_size -- --ignored --nocapture`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "two minutes of a 30 Hz stream; measures the .rrd size, run by hand"]
async fn serve_rerun_save_size_per_hour() {
    let dir = tempfile::tempdir().unwrap();
    let sets = std::env::var("VRM_LIVE_SETS").ok().and_then(|v| v.parse().ok()).unwrap_or(3600);
    let (out, _, nodes, bytes) = live_run(dir.path(), sets, 30.0, "1", 1024).await;
    let e = out["entities"].as_object().unwrap();
    let chunks: u64 = e.values().map(|v| v["chunks"].as_u64().unwrap_or(0)).sum();
    println!(
        "{sets} sets at 30 Hz: {nodes} nodes, {bytes} bytes, {} entities, {chunks} chunks; layouts {}, images {}, \
         node clouds {}",
        e.len(),
        e["/roadmap/info"]["rows"],
        e["/cameras/top/image"]["rows"],
        e["/roadmap/nodes"]["rows"]
    );
    if let Some(keep) = std::env::var_os("VRM_KEEP_RRD") {
        std::fs::copy(dir.path().join("live.rrd"), keep).unwrap();
    }
    assert!(bytes > 0);
}
