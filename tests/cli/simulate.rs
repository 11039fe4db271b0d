//! `vrm simulate`: determinism, the outputs it writes, and its errors.

use crate::common::{arg, repo, vrm_err, vrm_ok};

#[test]
fn same_seed_gives_byte_identical_recordings() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.mcap");
    let b = dir.path().join("b.mcap");
    let c = dir.path().join("c.mcap");
    for (path, seed) in [(&a, "7"), (&b, "7"), (&c, "8")] {
        vrm_ok(&["-q", "simulate", "planar2", "--samples", "40", "--seed", seed, "--out", arg(path)]);
    }
    let (a, b, c) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap(), std::fs::read(c).unwrap());
    assert!(a.len() > 1000, "recording is suspiciously small: {} bytes", a.len());
    assert_eq!(a, b, "same scenario and seed must give the same bytes");
    assert_ne!(a, c, "another seed must give other poses");
}

#[test]
fn crs_recording_with_every_output_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let run = |tag: &str| {
        let p = |name: &str| dir.path().join(format!("{tag}-{name}.mcap"));
        let out = vrm_ok(&[
            "-q",
            "simulate",
            "crs_a465",
            "--samples",
            "12",
            "--seed",
            "3",
            "--json",
            "--out",
            arg(&p("rec")),
            "--background",
            arg(&p("bg")),
            "--obstacles",
            arg(&p("obs")),
            "--queries",
            arg(&p("q")),
            "--query-count",
            "2",
        ]);
        let summary: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        let files: Vec<Vec<u8>> = ["rec", "bg", "obs", "q"].iter().map(|n| std::fs::read(p(n)).unwrap()).collect();
        (summary, files)
    };
    let (summary, first) = run("x");
    let (_, second) = run("y");
    assert_eq!(first, second);
    assert_eq!(summary["cameras"], serde_json::json!(["front", "side"]));
    let counts: Vec<(String, u64)> = summary["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| (f["role"].as_str().unwrap().to_string(), f["frame_sets"].as_u64().unwrap()))
        .collect();
    assert_eq!(
        counts,
        [("roadmap", 12), ("background", 1), ("obstacles", 1), ("queries", 2)].map(|(r, n)| (r.to_string(), n))
    );
}

#[test]
fn unknown_scenario_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.mcap");
    let err = vrm_err(&["simulate", "planar9", "--out", arg(&out)]);
    assert!(err.contains("planar9"), "{err}");
    assert!(err.contains("planar2") && err.contains("crs_a465"), "should list the known ones: {err}");
    assert!(!out.exists(), "no output on error");
}

#[test]
fn invalid_toml_names_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.toml");
    std::fs::write(&bad, "name = \"x\"\n[robot\nkind = \"planar\"\n").unwrap();
    let err = vrm_err(&["simulate", arg(&bad), "--out", arg(&dir.path().join("x.mcap"))]);
    assert!(err.contains("broken.toml"), "{err}");
    assert!(err.contains("line 2"), "{err}");
}

#[test]
fn a_camera_that_sees_nothing_of_the_robot_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo().join("recordings/scenarios/planar2.toml")).unwrap();
    // Move the camera's view 50 m away from the arm.
    let moved = text.replace("center = [0.0, 0.0]\nview_width_m", "center = [50.0, 50.0]\nview_width_m");
    assert_ne!(moved, text, "the test must actually move the camera");
    let path = dir.path().join("blind.toml");
    std::fs::write(&path, moved).unwrap();
    let err = vrm_err(&["simulate", arg(&path), "--out", arg(&dir.path().join("x.mcap"))]);
    assert!(err.contains("top"), "the camera's name: {err}");
}

#[test]
fn zero_samples_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let err = vrm_err(&["simulate", "planar2", "--samples", "0", "--out", arg(&dir.path().join("x.mcap"))]);
    assert!(err.contains("--samples"), "{err}");
}

#[test]
fn recordings_regenerate_byte_for_byte() {
    // The commands of recordings/README.md (and recordings/regenerate.sh).
    let dir = tempfile::tempdir().unwrap();
    for scenario in ["planar2", "crs_a465"] {
        let p = |name: &str| dir.path().join(format!("{scenario}-{name}.mcap"));
        vrm_ok(&[
            "-q",
            "simulate",
            scenario,
            "--samples",
            "2000",
            "--seed",
            "1",
            "--out",
            arg(&p("roadmap")),
            "--background",
            arg(&p("background")),
            "--obstacles",
            arg(&p("obstacles")),
            "--queries",
            arg(&p("queries")),
            "--query-count",
            "6",
        ]);
        for name in ["roadmap", "background", "obstacles", "queries"] {
            let committed = repo().join(format!("recordings/{scenario}/{name}.mcap"));
            let committed = std::fs::read(&committed).unwrap_or_else(|e| panic!("{}: {e}", committed.display()));
            let fresh = std::fs::read(p(name)).unwrap();
            assert!(
                committed == fresh,
                "recordings/{scenario}/{name}.mcap differs from what its command writes now \
                 ({} vs {} bytes): run recordings/regenerate.sh and commit",
                committed.len(),
                fresh.len()
            );
        }
    }
}

#[test]
fn every_image_format_carries_the_same_pixels() {
    use vrm_mcap::{FrameSetReader, IngestOptions};
    let dir = tempfile::tempdir().unwrap();
    let mut decoded = Vec::new();
    for (format, schema) in
        [("png", "foxglove.CompressedImage"), ("raw", "foxglove.RawImage"), ("ros2", "sensor_msgs/msg/Image")]
    {
        let path = dir.path().join(format!("{format}.mcap"));
        vrm_ok(&[
            "-q",
            "simulate",
            "crs_a465",
            "--samples",
            "5",
            "--seed",
            "2",
            "--image-format",
            format,
            "--out",
            arg(&path),
        ]);
        let out = vrm_ok(&["-q", "inspect", arg(&path), "--json"]);
        let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        let image_topic =
            v["topics"].as_array().unwrap().iter().find(|t| t["topic"] == "/front/image").unwrap().clone();
        assert_eq!(image_topic["schema_name"], schema, "{format}");
        let frames: Vec<_> =
            FrameSetReader::open(&path, IngestOptions::default()).unwrap().collect::<Result<_, _>>().unwrap();
        assert_eq!(frames.len(), 5);
        decoded.push(frames);
    }
    assert_eq!(decoded[0], decoded[1], "png and raw decode to the same frame sets");
    assert_eq!(decoded[0], decoded[2], "png and ROS 2 Image decode to the same frame sets");
}

#[test]
fn a_video_recording_moves_a_few_degrees_a_frame_at_its_frame_rate() {
    use vrm_mcap::{FrameSetReader, IngestOptions};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("video.mcap");
    vrm_ok(&[
        "-q",
        "simulate",
        "planar2",
        "--motion",
        "video",
        "--joint-step-deg",
        "3",
        "--fps",
        "25",
        "--samples",
        "300",
        "--image-format",
        "ros2-jpeg",
        "--out",
        arg(&path),
    ]);
    // Read back as a user's recording: ROS 2 CompressedImage and JointState, synchronised.
    let frames: Vec<_> =
        FrameSetReader::open(&path, IngestOptions::default()).unwrap().collect::<Result<_, _>>().unwrap();
    assert_eq!(frames.len(), 300);
    let joints: Vec<Vec<f64>> = frames.iter().map(|f| f.joints.as_ref().unwrap().positions.clone()).collect();
    let mut largest = 0.0f64;
    for (w, t) in joints.windows(2).zip(frames.windows(2)) {
        assert_eq!(t[1].time_ns - t[0].time_ns, 40_000_000, "25 fps");
        for (a, b) in w[0].iter().zip(&w[1]) {
            // planar2's joints rotate fully: the short way round.
            let d = ((b - a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI).abs();
            assert!(d <= 3f64.to_radians() + 1e-6, "a joint moved {}° between frames", d.to_degrees());
            largest = largest.max(d);
        }
    }
    assert!(largest > 2.9f64.to_radians(), "the largest step is {}°", largest.to_degrees());
    // Video options without a video, and a frame rate that is not one, are refused.
    let err = vrm_err(&["-q", "simulate", "planar2", "--joint-step-deg", "2", "--out", arg(&path)]);
    assert!(err.contains("--motion video"), "{err}");
    let err = vrm_err(&["-q", "simulate", "planar2", "--motion", "video", "--fps", "0", "--out", arg(&path)]);
    assert!(err.contains("--fps"), "{err}");
}
