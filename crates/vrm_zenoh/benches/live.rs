//! Speed of the live service on loopback, with real zenoh sessions (prints the figures):
//! - plan round trip: a client's plan query (start and goal as images, base64 rgb8 in the
//!   JSON) to its reply, on a roadmap of `VRM_BENCH_NODES` (default 20,000) planar2 nodes;
//! - ingest: frame sets published as ROS 2 Image + JointState CDR until inserted (decode, sync,
//!   journal, preprocess, insert) into that roadmap, in learn mode.
//!
//! `cargo bench -p vrm_zenoh --bench live` (the roadmap is cached in the target directory).
//!
//! The figures, with the profile and the machine's load of each run, are in
//! docs/performance.md ("Live service on loopback").
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use common::*;
use vrm_pipeline::{PlanRequest, PoseSpec, WireImage};
use vrm_zenoh::VrmService;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let n: usize = std::env::var("VRM_BENCH_NODES").ok().and_then(|s| s.parse().ok()).unwrap_or(20_000);
    let plans: usize = std::env::var("VRM_BENCH_PLANS").ok().and_then(|s| s.parse().ok()).unwrap_or(50);
    let ingest: usize = std::env::var("VRM_BENCH_INGEST").ok().and_then(|s| s.parse().ok()).unwrap_or(2000);
    let sim = sim();
    let cache = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("vrm-zenoh-bench-planar2-{n}.vrm"));
    if !cache.exists() {
        let t = Instant::now();
        roadmap(&sim, frame_sets(&sim, n, 11, 1_000_000_000_000)).save(&cache).unwrap();
        eprintln!("built the {n}-node roadmap in {:.1} s", t.elapsed().as_secs_f64());
    }
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build().unwrap();
    rt.block_on(async {
        // Plan round trip.
        let dir = tempfile::tempdir().unwrap();
        let port = common::port();
        let service = VrmService::start(serve_config(port, &cache, false)).await.unwrap();
        let session = client(port, &[]).await.unwrap();
        let querier = session.declare_querier(format!("vrm/{ROBOT}/plan")).await.unwrap();
        let listener = querier.matching_listener().await.unwrap();
        if !querier.matching_status().await.unwrap().matching() {
            while !listener.recv_async().await.unwrap().matching() {}
        }
        let queries = sim.queries(2 * plans, 12).unwrap();
        let names = sim.joint_names();
        let pose = |k: usize| {
            let fs = queries[k].to_frame_set(0, &names);
            PoseSpec::Images { images: fs.views.iter().map(|v| WireImage::rgb8(&v.camera, 0, &v.image)).collect() }
        };
        let mut ms = Vec::new();
        let mut found = 0;
        let mut stages: std::collections::BTreeMap<String, Vec<f64>> = Default::default();
        for i in 0..plans {
            let r = PlanRequest {
                start: pose(2 * i),
                goal: pose(2 * i + 1),
                local_planner: None,
                timeout_ms: None,
                id: None,
            };
            let payload = serde_json::to_vec(&r).unwrap();
            let t = Instant::now();
            let replies = querier.get().payload(payload).await.unwrap();
            let reply = replies.recv_async().await.unwrap();
            let elapsed = t.elapsed().as_secs_f64() * 1e3;
            let sample = reply.result().expect("a plan reply");
            let v: serde_json::Value = serde_json::from_slice(&sample.payload().to_bytes()).unwrap();
            if v["status"] == "found" {
                found += 1;
            }
            for (stage, t) in v["timings_ms"].as_object().unwrap() {
                stages.entry(stage.clone()).or_default().push(t.as_f64().unwrap());
            }
            ms.push(elapsed);
        }
        let p90 = {
            let mut s = ms.clone();
            s.sort_by(f64::total_cmp);
            s[(s.len() * 9) / 10]
        };
        println!(
            "plan round trip, n = {n}: median {:.1} ms, p90 {p90:.1} ms over {plans} requests ({found} found)",
            median(&mut ms)
        );
        let service_side: Vec<String> =
            stages.iter_mut().map(|(stage, t)| format!("{stage} {:.1}", median(t))).collect();
        println!("  in the service (median ms): {}", service_side.join(", "));
        session.close().await.unwrap();
        service.close().await.unwrap();

        // Ingest.
        let file = dir.path().join("learn.vrm");
        std::fs::copy(&cache, &file).unwrap();
        let port = common::port();
        let mut config = serve_config(port, &file, true);
        config.roadmap.checkpoint_every_sets = u64::MAX;
        config.roadmap.insert_batch = vrm_zenoh::config::DEFAULT_INSERT_BATCH;
        let service = VrmService::start(config).await.unwrap();
        let robot = client(port, &[]).await.unwrap();
        let sets = frame_sets(&sim, ingest, 13, 5_000_000_000_000);
        let t = Instant::now();
        publish_sets(&robot, &sets).await;
        let published = t.elapsed().as_secs_f64();
        // Until every frame set is in, or nothing has moved for 2 s (samples dropped under
        // backpressure are counted, and their frame sets never come): the rate is up to the
        // last insertion.
        let (mut last, mut last_at) = (0, t.elapsed().as_secs_f64());
        loop {
            let inserted = service.status().count("frame_sets_inserted");
            let now = t.elapsed().as_secs_f64();
            if inserted != last {
                (last, last_at) = (inserted, now);
            }
            if inserted >= ingest as u64 || now - last_at > 2.0 {
                break;
            }
            tokio::time::sleep(std::time::Duration::from_millis(5)).await;
        }
        let total = last_at;
        let status = service.status();
        let inserted = status.count("frame_sets_inserted");
        println!(
            "ingest into n = {n}: {inserted} of {ingest} frame sets inserted in {total:.2} s = {:.0} frame sets/s \
             (published in {published:.2} s, {} journaled; dropped {})",
            inserted as f64 / total,
            status.count("frame_sets_journaled"),
            status.dropped_total()
        );
        robot.close().await.unwrap();
        // The final checkpoint of 20,000+ nodes is not part of the ingest figure.
        let t = Instant::now();
        service.close().await.unwrap();
        println!("final checkpoint and stop: {:.2} s", t.elapsed().as_secs_f64());
    });
}
