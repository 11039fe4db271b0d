//! `vrm ik`: visual inverse kinematics judged by the simulator's joints.

use crate::common::{arg, vrm_err, vrm_ok};

/// The CRS A465 with its wrist fixed has a kinematic symmetry: waist + 180°, shoulder and
/// elbow negated give the same arm in space (the paper's visual-distinguishability
/// caveat). The scenario's marker on the upper arm breaks it; the error modulo the
/// symmetry is reported beside the error against the recorded pose, to show how much of
/// the error is left of it.
fn crs_mirror(q: &[f64]) -> Vec<f64> {
    vec![q[0] + std::f64::consts::PI, -q[1], -q[2]]
}

/// Maps a pose to the pose the cameras cannot tell from it.
type Mirror = fn(&[f64]) -> Vec<f64>;

/// Median over queries and joints of the absolute joint error, degrees; with `mirror`,
/// each query's error is the smaller of that to its pose and to the mirrored pose.
fn median_error(
    roadmap: &std::path::Path,
    queries: &std::path::Path,
    truth: &[Vec<f64>],
    mirror: Option<Mirror>,
) -> f64 {
    ik_errors(roadmap, queries, truth, mirror).0
}

/// The medians of [`median_error`]: of the IK estimate, and of the nearest node's joints
/// (the estimate without interpolation: the roadmap's own resolution).
fn ik_errors(
    roadmap: &std::path::Path,
    queries: &std::path::Path,
    truth: &[Vec<f64>],
    mirror: Option<Mirror>,
) -> (f64, f64) {
    let nodes = vrm_core::roadmap::Roadmap::load(roadmap).unwrap().into_parts().nodes;
    let lines = ik_results(roadmap, queries, truth.len(), "ik_errors");
    let error = |est: &[f64], q: &[f64]| -> Vec<f64> {
        let err = |t: &[f64]| -> Vec<f64> {
            est.iter().zip(t).map(|(e, t)| vrm_core::features::circular_distance(*e, *t).to_degrees()).collect()
        };
        assert_eq!(est.len(), q.len(), "an estimate per joint");
        let direct = err(q);
        match mirror {
            Some(m) => {
                let other = err(&m(q));
                if other.iter().sum::<f64>() < direct.iter().sum::<f64>() {
                    other
                } else {
                    direct
                }
            }
            None => direct,
        }
    };
    let (mut errors, mut nearest) = (Vec::new(), Vec::new());
    for (line, q) in lines.iter().zip(truth) {
        let neighbors = line["neighbors"].as_array().unwrap();
        let weights: f64 = neighbors.iter().map(|n| n["weight"].as_f64().unwrap()).sum();
        assert!((weights - 1.0).abs() < 1e-9, "weights sum to 1: {line}");
        errors.extend(error(&estimated_joints(line), q));
        let first = neighbors[0]["node"].as_u64().unwrap() as usize;
        nearest.extend(error(nodes[first].joints.as_ref().unwrap(), q));
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    (median(errors), median(nearest))
}

/// `vrm ik --json`'s results on `queries`: one JSON object per line, `count` of them.
fn ik_results(
    roadmap: &std::path::Path,
    queries: &std::path::Path,
    count: usize,
    what: &str,
) -> Vec<serde_json::Value> {
    let out = vrm_ok(&["-q", "ik", arg(roadmap), arg(queries), "--json"]);
    let lines: Vec<serde_json::Value> = out.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), count, "{what}: one JSON object per query");
    lines
}

/// The estimated joints of one `vrm ik --json` result.
fn estimated_joints(line: &serde_json::Value) -> Vec<f64> {
    line["joints"]["positions"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect()
}

/// Each query's largest joint error (degrees, sorted) of `vrm ik` on `queries`, from the
/// estimate and the recorded truth (the binary's own `max_error_deg` must agree), and how
/// many queries were located on the local chart.
fn largest_errors(
    roadmap: &std::path::Path,
    queries: &std::path::Path,
    truth: &[Vec<f64>],
    what: &str,
) -> (Vec<f64>, usize) {
    let lines = ik_results(roadmap, queries, truth.len(), what);
    let mut errors: Vec<f64> = lines
        .iter()
        .zip(truth)
        .map(|(line, q)| {
            let est = estimated_joints(line);
            assert_eq!(est.len(), q.len(), "{what}: an estimate per joint");
            let own = est
                .iter()
                .zip(q)
                .map(|(e, t)| vrm_core::features::circular_distance(*e, *t).to_degrees())
                .fold(0.0, f64::max);
            let reported = line["max_error_deg"].as_f64().unwrap();
            assert!((own - reported).abs() < 1e-6, "{what}: reported {reported} against {own}");
            own
        })
        .collect();
    errors.sort_by(f64::total_cmp);
    (errors, lines.iter().filter(|l| l["joints_from"] == "chart").count())
}

/// Simulates `scenario` with `samples` poses and `seed` and builds its roadmap with the
/// defaults (rp-l2), in `dir`: the roadmap and `vrm build --json`'s summary.
fn simulated_roadmap(
    scenario: &str,
    samples: usize,
    seed: u64,
    dir: &std::path::Path,
) -> (std::path::PathBuf, serde_json::Value) {
    let rec = dir.join(format!("{scenario}-{samples}.mcap"));
    let bg = dir.join(format!("{scenario}-bg.mcap"));
    let (n, seed) = (samples.to_string(), seed.to_string());
    vrm_ok(&[
        "-q",
        "simulate",
        scenario,
        "--samples",
        &n,
        "--seed",
        &seed,
        "--out",
        arg(&rec),
        "--background",
        arg(&bg),
    ]);
    let roadmap = dir.join(format!("{scenario}-{samples}.vrm"));
    let summary = vrm_ok(&["-q", "build", arg(&rec), "--background", arg(&bg), "--out", arg(&roadmap), "--json"]);
    (roadmap, serde_json::from_str(summary.trim()).unwrap())
}

fn simulate_queries(scenario: &str, dir: &std::path::Path, n: usize) -> (std::path::PathBuf, Vec<Vec<f64>>) {
    let path = dir.join(format!("{scenario}-{n}-queries.mcap"));
    vrm_ok(&["-q", "simulate", scenario, "--samples", &n.to_string(), "--seed", "77", "--out", arg(&path)]);
    let truth = vrm_mcap::FrameSetReader::open(&path, vrm_mcap::IngestOptions::default())
        .unwrap()
        .map(|fs| fs.unwrap().joints.unwrap().positions)
        .collect::<Vec<_>>();
    assert_eq!(truth.len(), n, "{scenario}: every query pose read back");
    (path, truth)
}

#[test]
fn visual_ik_recovers_the_joints_of_new_images() {
    let dir = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    // (scenario, metric, bound on the median error in degrees at 2,000 nodes against the
    // recorded pose, bound on it as a fraction of the nearest node's median error, queries).
    // planar2's 2° is the target of the 20,000-node test (`ik_at_20000_nodes_is_within_two_degrees`)
    // at a tenth of its nodes, where the nearest node alone is 2.4° off: only the
    // interpolation between nodes brings it under 2°. Measured on the local chart: rp-l2
    // 0.47° against 2.43°, img-l2 0.50° against 2.46°; crs_a465 1.17° against 7.16° (the
    // weighted mean of the nearest nodes' joints, before the chart: 0.87°, 0.90°, 5.22°).
    for (scenario, metric, bound, gain, n) in [
        ("planar2", "rp-l2", 1.0, 0.35, 200),
        ("planar2", "img-l2", 1.0, 0.35, 40),
        ("crs_a465", "rp-l2", 2.5, 0.35, 200),
    ] {
        let roadmap = dir.path().join(format!("{scenario}-{metric}.vrm"));
        vrm_ok(&[
            "-q",
            "build",
            &format!("recordings/{scenario}/roadmap.mcap"),
            "--metric",
            metric,
            "--background",
            &format!("recordings/{scenario}/background.mcap"),
            "--out",
            arg(&roadmap),
        ]);
        let (queries, truth) = simulate_queries(scenario, dir.path(), n);
        let (median, nearest) = ik_errors(&roadmap, &queries, &truth, None);
        eprintln!("{scenario} {metric}: median joint error of the nearest node {nearest:.2} deg");
        if scenario == "crs_a465" {
            let modulo = median_error(&roadmap, &queries, &truth, Some(crs_mirror as Mirror));
            eprintln!("{scenario} {metric}: median joint error {modulo:.2} deg modulo the mirror symmetry");
        }
        eprintln!("{scenario} {metric}: median joint error {median:.2} deg over {n} new poses (2,000 nodes)");
        if median > bound {
            failures.push(format!("{scenario} {metric}: median error {median:.2} > {bound} deg"));
        }
        if median > gain * nearest {
            failures.push(format!(
                "{scenario} {metric}: median error {median:.2} deg, more than {gain} of the nearest node's {nearest:.2} deg"
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// On 3-D arms at 3,000 nodes (about 14° between samples on crs_a465): the
/// estimated DOF is 3, and visual IK's median over new poses of each pose's largest joint
/// error is at most 4°, on crs_a465 and on elbow_3cam (three cameras: 640×480 worked at
/// 128×96, 128×96, 96×96). Measured on 200 poses: crs_a465 2.2°, elbow_3cam 2.4° (the nearest nodes'
/// weighted mean, before the local chart: 8.2° and 10.7°).
#[test]
fn three_dof_and_visual_ik_within_four_degrees_on_3d_arms_at_3000_nodes() {
    let dir = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for scenario in ["crs_a465", "elbow_3cam"] {
        let (roadmap, summary) = simulated_roadmap(scenario, 3000, 1, dir.path());
        // The DOF claim on these arms at 3,000 nodes (elbow_3cam reads 4 on a scree of 5x5
        // area averages: r(3) = 0.105; blurred, 0.081).
        let residual = &summary["residual_variance"];
        eprintln!(
            "{scenario}: estimated DOF {} (r(2) {}, r(3) {})",
            summary["estimated_dof"], residual[1], residual[2]
        );
        if summary["estimated_dof"] != 3 {
            failures.push(format!(
                "{scenario}: estimated DOF {} at 3,000 nodes, not 3: {summary}",
                summary["estimated_dof"]
            ));
        }
        let (queries, truth) = simulate_queries(scenario, dir.path(), 100);
        let (errors, charted) = largest_errors(&roadmap, &queries, &truth, scenario);
        let median = errors[errors.len() / 2];
        eprintln!(
            "{scenario}: median largest joint error {median:.2} deg over {} poses ({charted} on the chart), 90 % {:.1} deg",
            errors.len(),
            errors[errors.len() * 9 / 10]
        );
        if median > 4.0 {
            failures.push(format!("{scenario}: median largest joint error {median:.2} > 4 deg"));
        }
        if charted < errors.len() * 9 / 10 {
            failures.push(format!("{scenario}: only {charted} of {} poses located on the chart", errors.len()));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn queries_from_other_cameras_are_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let roadmap = dir.path().join("p2.vrm");
    vrm_ok(&["-q", "build", "recordings/planar2/roadmap.mcap", "--out", arg(&roadmap)]);
    let err = vrm_err(&["-q", "ik", arg(&roadmap), "recordings/crs_a465/queries.mcap"]);
    assert!(err.contains("crs_a465/queries.mcap"), "{err}");
    assert!(err.contains("front") || err.contains("camera"), "{err}");
}

/// Visual IK's target at the paper's size: n = 20,000 planar2 nodes, median error ≤ 2°.
/// Slow in a debug build: `cargo test --release -p vrm_cli --test cli ik_at_20000 -- --ignored`.
#[test]
#[ignore]
fn ik_at_20000_nodes_is_within_two_degrees() {
    let dir = tempfile::tempdir().unwrap();
    let (roadmap, _) = simulated_roadmap("planar2", 20000, 3, dir.path());
    let (queries, truth) = simulate_queries("planar2", dir.path(), 200);
    let median = median_error(&roadmap, &queries, &truth, None);
    eprintln!("planar2 rp-l2 n=20000: median joint error {median:.3} deg");
    assert!(median <= 2.0, "median error {median:.3} > 2 deg");
}

/// Visual IK's target at 20,000 nodes on the 3-D arms: the median of each new pose's
/// largest joint error at most 2°. Minutes (elbow_3cam's 640×480 camera):
/// `cargo test --release -p vrm_cli --test cli ik_on_3d_arms_at_20000 -- --ignored --nocapture`.
#[test]
#[ignore = "minutes: 20,000-node roadmaps of two 3-D arms"]
fn ik_on_3d_arms_at_20000_nodes_is_within_two_degrees() {
    let dir = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for scenario in ["crs_a465", "elbow_3cam"] {
        let (roadmap, _) = simulated_roadmap(scenario, 20000, 1, dir.path());
        let (queries, truth) = simulate_queries(scenario, dir.path(), 200);
        let (errors, charted) = largest_errors(&roadmap, &queries, &truth, scenario);
        let median = errors[errors.len() / 2];
        eprintln!("{scenario} n=20000: median largest joint error {median:.2} deg ({charted} of 200 on the chart)");
        if median > 2.0 {
            failures.push(format!("{scenario}: median largest joint error {median:.2} > 2 deg"));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
