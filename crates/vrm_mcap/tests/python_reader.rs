//! An independent reader: the official Python `mcap` package with `mcap-ros2-support` and
//! `mcap-protobuf-support` (+ `foxglove-schemas-protobuf` for the official descriptors) reads
//! files we wrote; topics, schemas, images (pixels), joint states and tracked points must be
//! what we wrote.
//!
//! The interpreter is `$VRM_PYTHON`, else `<repo>/.venv/bin/python`. Without either the test
//! fails and says how to create the venv.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;
use std::process::Command;

use crate::common::*;
use serde_json::Value;
use vrm_mcap::ImageFormat;

pub(crate) fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

pub(crate) fn python() -> PathBuf {
    let hint = format!(
        "create the venv with\n  python3 -m venv {0}/.venv && {0}/.venv/bin/pip install -r {0}/python/requirements.txt",
        repo().display()
    );
    if let Some(p) = std::env::var_os("VRM_PYTHON") {
        let p = PathBuf::from(p);
        assert!(
            p.exists(),
            "VRM_PYTHON={} does not exist; set it to a Python with python/requirements.txt, or {hint}",
            p.display()
        );
        return p;
    }
    let p = repo().join(".venv/bin/python");
    assert!(
        p.exists(),
        "no Python for the independent-reader test (VRM_PYTHON unset, {} missing): {hint}",
        p.display()
    );
    p
}

fn read_check(path: &std::path::Path) -> Value {
    let out = Command::new(python())
        .arg(repo().join("python/read_check.py"))
        .arg(path)
        .arg("3")
        .output()
        .expect("running python");
    assert!(out.status.success(), "read_check.py failed:\n{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("read_check.py output is JSON")
}

#[test]
fn python_mcap_reads_what_we_write() {
    let dir = tempfile::tempdir().unwrap();
    let sets = frame_sets(5, &["left", "right"], 6, 4, true, true);
    for format in [ImageFormat::FoxgloveCompressedPng, ImageFormat::FoxgloveRaw, ImageFormat::Ros2Image] {
        let path = dir.path().join(format!("{format:?}.mcap"));
        std::fs::write(&path, write_format(&sets, format)).unwrap();
        let v = read_check(&path);
        let ctx = format!("{format:?}: {}", serde_json::to_string(&v["channels"]).unwrap());

        assert_eq!(v["header"]["library"], vrm_mcap::writer::LIBRARY, "{ctx}");
        let (schema, schema_enc, msg_enc) = match format {
            ImageFormat::FoxgloveCompressedPng => ("foxglove.CompressedImage", "protobuf", "protobuf"),
            ImageFormat::FoxgloveRaw => ("foxglove.RawImage", "protobuf", "protobuf"),
            ImageFormat::Ros2Image => ("sensor_msgs/msg/Image", "ros2msg", "cdr"),
            // Lossy: not in this pixel-exact check.
            ImageFormat::FoxgloveCompressedJpeg(_) | ImageFormat::Ros2CompressedJpeg(_) => continue,
        };
        let chans = v["channels"].as_array().unwrap();
        let find = |topic: &str| {
            chans.iter().find(|c| c["topic"] == topic).unwrap_or_else(|| panic!("{topic} missing: {ctx}"))
        };
        for cam in ["left", "right"] {
            let c = find(&format!("/{cam}/image"));
            assert_eq!(c["schema_name"], schema, "{ctx}");
            assert_eq!(c["schema_encoding"], schema_enc, "{ctx}");
            assert_eq!(c["message_encoding"], msg_enc, "{ctx}");
            // Counted by the Python reader's own iteration; the statistics our writer
            // stored agree with it.
            assert_eq!(c["count"], 5, "{ctx}");
            assert_eq!(c["stats_count"], c["count"], "{ctx}");
            let t = find(&format!("/{cam}/tracked_points"));
            assert_eq!(t["schema_name"], "vrm.TrackedPoints");
            assert_eq!(t["schema_encoding"], "jsonschema");
            assert_eq!(t["message_encoding"], "json");
            assert_eq!((&t["count"], &t["stats_count"]), (&Value::from(5), &Value::from(5)), "{ctx}");
        }
        let j = find("/joint_states");
        assert_eq!(j["schema_name"], "sensor_msgs/msg/JointState");
        assert_eq!(j["schema_encoding"], "ros2msg");
        assert_eq!(j["message_encoding"], "cdr");
        assert_eq!((&j["count"], &j["stats_count"]), (&Value::from(5), &Value::from(5)), "{ctx}");
        assert_eq!(chans.len(), 5, "{ctx}");

        // Images: pixels, size, stamps, frame_id.
        for (c, cam) in ["left", "right"].iter().enumerate() {
            let imgs = v["images"][format!("/{cam}/image")].as_array().unwrap();
            assert_eq!(imgs.len(), 3);
            for (k, img) in imgs.iter().enumerate() {
                let want = pattern(6, 4, k as i64, c);
                let px: Vec<u8> = img["pixels"].as_array().unwrap().iter().map(|p| p.as_u64().unwrap() as u8).collect();
                assert_eq!(px, want.as_raw(), "{format:?} {cam} frame {k} pixels");
                assert_eq!(img["width"], 6);
                assert_eq!(img["height"], 4);
                assert_eq!(img["frame_id"], *cam);
                let t = T0 + k as i64 * DT;
                assert_eq!(img["stamp_ns"].as_i64(), Some(t));
                assert_eq!(img["log_time"].as_i64(), Some(t));
                assert_eq!(img["publish_time"].as_i64(), Some(t));
                if format == ImageFormat::FoxgloveCompressedPng {
                    assert_eq!(img["pil_format"], "PNG");
                    assert_eq!(img["encoding"], "png");
                }
            }
        }
        if format != ImageFormat::Ros2Image {
            let pf = &v["proto_fields"][schema];
            assert_eq!(pf["full_name"], schema);
            assert_eq!(pf["matches_official"], true, "{pf}");
        }

        // Joint states.
        let js = v["joint_states"].as_array().unwrap();
        assert_eq!(js.len(), 3);
        for (k, j) in js.iter().enumerate() {
            let want = sets[k].joints.as_ref().unwrap();
            let names: Vec<&str> = j["name"].as_array().unwrap().iter().map(|n| n.as_str().unwrap()).collect();
            assert_eq!(names, want.names);
            let pos: Vec<f64> = j["position"].as_array().unwrap().iter().map(|p| p.as_f64().unwrap()).collect();
            assert_eq!(pos, want.positions);
            assert_eq!(j["velocity"].as_array().unwrap().len(), 0);
            assert_eq!(j["effort"].as_array().unwrap().len(), 0);
            assert_eq!(j["stamp_ns"].as_i64(), Some(sets[k].time_ns));
        }

        // Tracked points (JSON with a JSON Schema).
        let tp = v["tracked_points"]["/right/tracked_points"].as_array().unwrap();
        assert_eq!(tp[0]["schema"]["title"], "vrm.TrackedPoints");
        let m = &tp[1]["message"];
        assert_eq!(m["camera"], "right");
        let t = T0 + DT;
        assert_eq!(m["timestamp"]["sec"].as_i64(), Some(t / 1_000_000_000));
        assert_eq!(m["timestamp"]["nsec"].as_i64(), Some(t % 1_000_000_000));
        let want = sets[1].views[1].tracked_points.as_ref().unwrap();
        let pts = m["points"].as_array().unwrap();
        assert_eq!(pts.len(), want.len());
        for (p, w) in pts.iter().zip(want) {
            assert_eq!(p["link"].as_u64(), Some(u64::from(w.link)));
            assert_eq!(p["u"].as_f64().map(|x| x as f32), Some(w.u));
            assert_eq!(p["v"].as_f64().map(|x| x as f32), Some(w.v));
            assert_eq!(p["visible"].as_bool(), Some(w.visible));
        }

        // Metadata.
        let md = v["metadata"].as_array().unwrap();
        assert_eq!(md.len(), 1);
        assert_eq!(md[0]["name"], "vrm.recording");
        assert_eq!(md[0]["metadata"]["scenario"], "planar3");
    }
}

/// The committed fixtures are what `python/make_fixtures.py` writes now (same expected pixels).
#[test]
fn committed_fixtures_match_the_script() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(python())
        .arg(repo().join("python/make_fixtures.py"))
        .arg(dir.path())
        .output()
        .expect("running python");
    assert!(out.status.success(), "make_fixtures.py failed:\n{}", String::from_utf8_lossy(&out.stderr));
    let fixtures = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    for name in ["expected.json", "ros2.mcap", "foxglove.mcap"] {
        let a = std::fs::read(dir.path().join(name)).unwrap();
        let b = std::fs::read(fixtures.join(name)).unwrap();
        assert!(a == b, "tests/fixtures/{name} differs from what python/make_fixtures.py writes: regenerate it");
    }
}
