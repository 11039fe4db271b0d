//! Recordings made the way real camera rigs make them: JPEG frames, and one-shot
//! captures (obstacles, start, goal) whose cameras are stamped a few milliseconds apart.

use std::path::Path;

use vrm_mcap::writer::ImageFormat;

use crate::common::{arg, rewrite_recording, vrm_err, vrm_ok};

/// Rewrites the one-shot recording `src` into `dst` with camera `v`'s stamps moved by
/// `offset_ns[v]`, as JPEG.
fn jitter(src: &Path, dst: &Path, offset_ns: &[i64]) -> usize {
    rewrite_recording(src, dst, ImageFormat::Ros2CompressedJpeg(90), |fs| {
        for (view, off) in fs.views.iter_mut().zip(offset_ns) {
            view.stamp_ns += off;
        }
    })
}

#[test]
fn one_shot_jpeg_captures_with_jittered_stamps_plan_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name);
    vrm_ok(&[
        "-q",
        "simulate",
        "crs_a465",
        "--samples",
        "1200",
        "--seed",
        "4",
        "--image-format",
        "ros2-jpeg",
        "--out",
        arg(&p("rec.mcap")),
        "--background",
        arg(&p("bg.mcap")),
        "--obstacles",
        arg(&p("obs0.mcap")),
        "--queries",
        arg(&p("q0.mcap")),
        "--query-count",
        "2",
    ]);
    // The side camera 6 ms late on the obstacle capture, 3 ms early on the query captures.
    assert_eq!(jitter(&p("obs0.mcap"), &p("obs.mcap"), &[0, 6_000_000]), 1);
    assert_eq!(jitter(&p("q0.mcap"), &p("q.mcap"), &[0, -3_000_000]), 2);
    vrm_ok(&["-q", "build", arg(&p("rec.mcap")), "--background", arg(&p("bg.mcap")), "--out", arg(&p("crs.vrm"))]);
    let (roadmap, obstacles, queries) = (p("crs.vrm"), p("obs.mcap"), p("q.mcap"));
    let plan = |extra: &[&str]| {
        let mut a = vec![
            "-q",
            "plan",
            arg(&roadmap),
            "--obstacles",
            arg(&obstacles),
            "--start",
            arg(&queries),
            "--goal",
            arg(&queries),
            "--goal-index",
            "1",
            "--json",
        ];
        a.extend_from_slice(extra);
        a.into_iter().map(str::to_owned).collect::<Vec<_>>()
    };
    let args = plan(&[]);
    let out = vrm_ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let status = v["status"].as_str().unwrap();
    assert!(
        ["found", "no_path", "start_in_collision", "goal_in_collision", "start_not_attached", "goal_not_attached"]
            .contains(&status),
        "{v}"
    );
    assert!(v["colliding_nodes"].as_u64().unwrap() > 0, "the obstacle capture was applied: {v}");
    // The same captures with a tolerance below their jitter are not one frame set each.
    let args = plan(&["--tolerance-ms", "1"]);
    let err = vrm_err(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(err.contains("obs.mcap"), "{err}");
}
