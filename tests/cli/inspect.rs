//! `vrm inspect` on the bundled recordings and on damaged files.

use crate::common::{arg, repo, vrm, vrm_err, vrm_ok};

fn inspect_json(path: &str) -> serde_json::Value {
    let out = vrm_ok(&["-q", "inspect", path, "--json"]);
    serde_json::from_str(out.trim()).expect("inspect --json prints one JSON object")
}

#[test]
fn describes_the_bundled_crs_recording() {
    let v = inspect_json("recordings/crs_a465/roadmap.mcap");
    let cameras: Vec<(String, u64, u64, String, u64)> = v["cameras"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["name"].as_str().unwrap().to_string(),
                c["width"].as_u64().unwrap(),
                c["height"].as_u64().unwrap(),
                c["encoding"].as_str().unwrap().to_string(),
                c["frames"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        cameras,
        [("front", 100, 100, "png", 2000), ("side", 100, 100, "png", 2000)].map(|(n, w, h, e, f)| (
            n.to_string(),
            w,
            h,
            e.to_string(),
            f
        ))
    );
    assert_eq!(v["sync"]["complete_sets"], 2000);
    assert_eq!(v["sync"]["dropped_sets"], 0);
    assert_eq!(v["joint_names"], serde_json::json!(["waist", "shoulder", "elbow"]));
    assert_eq!(v["mode"], "indexed");
    // 2,000 frames at 100 ms: 199.9 s from the first to the last.
    assert!((v["time_span"]["duration_s"].as_f64().unwrap() - 199.9).abs() < 1e-6);
    let schemas: Vec<(&str, &str)> = v["topics"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| (t["topic"].as_str().unwrap(), t["schema_name"].as_str().unwrap()))
        .collect();
    assert_eq!(
        schemas,
        [
            ("/front/image", "foxglove.CompressedImage"),
            ("/front/tracked_points", "vrm.TrackedPoints"),
            ("/joint_states", "sensor_msgs/msg/JointState"),
            ("/side/image", "foxglove.CompressedImage"),
            ("/side/tracked_points", "vrm.TrackedPoints"),
        ]
    );
    let meta = &v["metadata"][0];
    assert_eq!(meta["name"], "vrm.recording");
    assert_eq!(meta["metadata"]["scenario"], "crs_a465");
    assert_eq!(meta["metadata"]["seed"], "1");
}

#[test]
fn the_text_report_names_cameras_and_sync() {
    let out = vrm_ok(&["-q", "inspect", "recordings/planar2/roadmap.mcap"]);
    assert!(out.contains("/top/image"), "{out}");
    assert!(out.contains("2000 complete, 0 dropped"), "{out}");
    assert!(out.contains("j1, j2"), "{out}");
}

#[test]
fn a_truncated_recording_is_read_up_to_the_cut_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let full = std::fs::read(repo().join("recordings/planar2/roadmap.mcap")).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &full[..full.len() / 2]).unwrap();
    let out = vrm(&["-q", "inspect", arg(&cut), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let complete = v["sync"]["complete_sets"].as_u64().unwrap();
    assert!(complete > 500 && complete < 1100, "about half the frame sets survive: {complete}");
    let diagnostics = v["diagnostics"].as_array().unwrap();
    assert_eq!(diagnostics.len(), 1, "one warning: {diagnostics:?}");
    assert_eq!(diagnostics[0]["code"], "truncated");
    assert!(diagnostics[0]["offset"].as_u64().is_some());
    assert!(diagnostics[0]["message"].as_str().unwrap().contains("cut.mcap"));
}

#[test]
fn files_that_are_not_recordings_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let err = vrm_err(&["-q", "inspect", arg(&empty)]);
    assert!(err.contains("empty.mcap"), "{err}");
    let text = dir.path().join("notes.mcap");
    std::fs::write(&text, b"these are not the bytes of an MCAP file at all").unwrap();
    let err = vrm_err(&["-q", "inspect", arg(&text)]);
    assert!(err.contains("notes.mcap"), "{err}");
    let err = vrm_err(&["-q", "inspect", arg(&dir.path().join("missing.mcap"))]);
    assert!(err.contains("missing.mcap"), "{err}");
}
