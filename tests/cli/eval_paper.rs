//! `vrm eval table3 | density | torus` and `vrm eval plan --ompl-log`: the paper's
//! experiments at small n, checked for invariants that can fail, and the OMPL benchmark
//! log read back by OMPL's own `ompl_benchmark_statistics`.

use std::path::PathBuf;

use serde_json::Value;

use crate::common::{arg, python_json, repo, vrm_ok};

fn json(text: &str) -> Value {
    serde_json::from_str(text.trim()).expect("--json prints one JSON object")
}

fn table3(samples: &str, seed: &str, out: &std::path::Path) -> Value {
    json(&vrm_ok(&["-q", "eval", "table3", "--samples", samples, "--seed", seed, "--out", arg(out), "--json"]))
}

/// Every cell a fraction in [0, 1]; the gold standard leaves no bad edge and passes
/// exactly the safe ones; no local planner passes an edge `none` rejects or leaves more
/// bad edges than `none` on the same graph; and the same seed gives the same table.
#[test]
fn table3_invariants_and_determinism() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let report = table3("400", "5", &a);
    let graphs = report["graphs"].as_array().unwrap();
    assert_eq!(graphs.len(), 5, "five metrics: {report}");
    let metrics: Vec<&str> = graphs.iter().map(|g| g["metric"].as_str().unwrap()).collect();
    assert_eq!(metrics, ["img-l2", "rp-l2", "joint", "itp-l2", "st-hausdorff"]);
    for g in graphs {
        let metric = g["metric"].as_str().unwrap();
        let candidates = g["candidate_edges"].as_u64().unwrap();
        let unsafe_candidates = g["unsafe_candidates"].as_u64().unwrap();
        assert!(candidates > 500, "{metric}: only {candidates} edges between free nodes");
        assert!(g["colliding_nodes"].as_u64().unwrap() > 0, "{metric}: the obstacles prune no node");
        assert!(unsafe_candidates > 0, "{metric}: no unsafe edge to catch at n = 400");
        assert_eq!(g["missed_collisions"], 0, "{metric}: a node free in the images collides in truth");
        let planner =
            |name: &str| g["planners"].as_array().unwrap().iter().find(|p| p["local_planner"] == name).unwrap().clone();
        let none = planner("none");
        assert_eq!(none["passed"].as_u64().unwrap(), candidates, "{metric}: none passes every edge between free nodes");
        assert_eq!(none["unsafe_passed"].as_u64().unwrap(), unsafe_candidates);
        let gold = planner("gold");
        assert_eq!(gold["unsafe_passed"], 0, "{metric}: the gold standard left a bad edge");
        assert_eq!(gold["passed"].as_u64().unwrap(), candidates - unsafe_candidates);
        for name in ["none", "lts", "itp", "jnst", "gold"] {
            let p = planner(name);
            let (passed, bad) = (p["passed"].as_u64().unwrap(), p["unsafe_passed"].as_u64().unwrap());
            assert!(bad <= passed && passed <= candidates, "{metric} {name}: {p}");
            for key in ["unsafe_fraction", "unsafe_of_candidates"] {
                let f = p[key].as_f64().unwrap();
                assert!((0.0..=1.0).contains(&f), "{metric} {name}: {key} = {f}");
            }
            let expected = if passed == 0 { 0.0 } else { bad as f64 / passed as f64 };
            assert!((p["unsafe_fraction"].as_f64().unwrap() - expected).abs() < 1e-12, "{metric} {name}: {p}");
            assert!(bad <= none["unsafe_passed"].as_u64().unwrap(), "{metric}: {name} left more bad edges than none");
        }
        // The image local planners reject something (the obstacles are in the way).
        assert!(planner("lts")["passed"].as_u64().unwrap() < candidates, "{metric}: LTS rejected nothing");
    }
    for cell in report["cells"].as_array().unwrap() {
        let pct = cell["unsafe_pct"].as_f64().unwrap();
        assert!((0.0..=100.0).contains(&pct), "{cell}");
        if cell["local_planner"] != "gold" {
            assert!(cell["paper_pct"].is_number(), "the paper's value is beside ours: {cell}");
        }
    }
    // The files, and the same table from the same seed.
    let _ = table3("400", "5", &b);
    for file in ["table3.md", "table3.csv", "table3.json"] {
        assert!(a.join(file).is_file(), "{file} missing");
    }
    let csv_a = std::fs::read_to_string(a.join("table3.csv")).unwrap();
    assert_eq!(csv_a, std::fs::read_to_string(b.join("table3.csv")).unwrap(), "same seed, different table");
    assert_eq!(csv_a.lines().count(), 1 + 5 * 5, "{csv_a}");
    let md = std::fs::read_to_string(a.join("table3.md")).unwrap();
    assert!(md.contains("| none |") && md.contains("(10.59)"), "{md}");
}

/// More samples do not raise the unsafe fraction on average over seeds (the paper's
/// density figure), and the plots are PNG files.
#[test]
fn density_more_samples_fewer_bad_edges() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("density");
    let report = json(&vrm_ok(&[
        "-q",
        "eval",
        "density",
        "--samples",
        "150,1200",
        "--seeds",
        "3",
        "--metrics",
        "joint,itp-l2",
        "--local-planners",
        "none,lts",
        "--out",
        arg(&out),
        "--json",
    ]));
    let means = report["means"].as_array().unwrap();
    assert_eq!(means.len(), 2 * 2 * 2, "{report}");
    for metric in ["joint", "itp-l2"] {
        for lp in ["none", "lts"] {
            let at = |n: u64| {
                means.iter().find(|m| m["metric"] == metric && m["local_planner"] == lp && m["samples"] == n).unwrap()
                    ["unsafe_pct"]
                    .as_f64()
                    .unwrap()
            };
            let (sparse, dense) = (at(150), at(1200));
            eprintln!("{metric} {lp}: unsafe {sparse:.3} % at 150 samples, {dense:.3} % at 1200");
            assert!(dense <= sparse, "{metric} {lp}: {dense} % at 1200 samples > {sparse} % at 150");
            if lp == "none" {
                assert!(sparse > 0.0, "{metric}: no unsafe edge at 150 samples");
            }
        }
    }
    for png in ["density_none.png", "density_joint.png", "density_itp-l2.png"] {
        let bytes = std::fs::read(out.join(png)).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{png} is not a PNG");
        assert!(bytes.len() > 5_000, "{png}: {} bytes, an empty plot?", bytes.len());
    }
    let csv = std::fs::read_to_string(out.join("density.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 3 * 2 * 2, "{csv}");
}

/// Visual ITP's veto across views on elbow_3cam (three cameras of three sizes), every
/// edge between free nodes judged by the gold standard: without the veto some view that
/// sees two mirror poses alike clears edges that collide (measured: 4 of 5,486 passed at
/// 3,000 nodes); with it none is passed, and nearly every other edge still is
/// (measured: 5,363).
#[test]
fn density_visual_itp_vetoes_mirror_edges_one_view_sees_alike() {
    let dir = tempfile::tempdir().unwrap();
    let report = json(&vrm_ok(&[
        "-q",
        "eval",
        "density",
        "--scenario",
        "elbow_3cam",
        "--samples",
        "3000",
        "--metrics",
        "img-l2",
        "--local-planners",
        "vitp-each-view,vitp",
        "--out",
        arg(&dir.path().join("density")),
        "--json",
    ]));
    let run = &report["runs"][0];
    let tally = |name: &str| {
        let p = run["planners"].as_array().unwrap().iter().find(|p| p["local_planner"] == name).unwrap();
        (p["passed"].as_u64().unwrap(), p["unsafe_passed"].as_u64().unwrap())
    };
    let ((each, each_unsafe), (veto, veto_unsafe)) = (tally("vitp-each-view"), tally("vitp"));
    eprintln!("elbow_3cam at 3,000 nodes: each view {each} passed ({each_unsafe} unsafe), veto {veto} ({veto_unsafe})");
    assert!(each_unsafe > 0, "without the veto no unsafe edge passes: the check cannot fail here: {run}");
    assert_eq!(veto_unsafe, 0, "with the veto an unsafe edge passes: {run}");
    assert!(veto <= each, "the veto only refuses: {run}");
    assert!(veto * 20 >= each * 19, "the veto refuses more than 5 % of the edges: {run}");
}

/// The torus: graph distances of the joint roadmap follow the flat torus, the image
/// roadmap's the workspace-induced one; 2 DOF (at 1,000 samples rp-l2's scree reads 3);
/// the embedding files, and the shoulder circle is Isomap's first plane.
#[test]
fn torus_correlations_and_embedding() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("torus");
    let report = json(&vrm_ok(&[
        "-q",
        "eval",
        "torus",
        "--samples",
        "2000",
        "--metrics",
        "joint,rp-l2",
        "--isomap-metric",
        "rp-l2",
        "--isomap-nodes",
        "500",
        "--sources",
        "20",
        "--grid",
        "48",
        "--out",
        arg(&out),
        "--rerun-save",
        arg(&out.join("torus.rrd")),
        "--json",
    ]));
    let metric =
        |name: &str| report["metrics"].as_array().unwrap().iter().find(|m| m["metric"] == name).unwrap().clone();
    let joint = metric("joint");
    assert!(joint["spearman_flat"].as_f64().unwrap() >= 0.95, "{joint}");
    let rp = metric("rp-l2");
    assert!(rp["spearman_induced"].as_f64().unwrap() >= 0.9, "{rp}");
    for m in [&joint, &rp] {
        assert_eq!(m["estimated_dof"], 2, "{m}");
        assert_eq!(m["components"], 1, "{m}");
    }
    assert_eq!(report["isomap_nodes"], 500);
    let variance: Vec<f64> =
        report["isomap_variance"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(
        variance.iter().all(|v| (0.0..=1.0).contains(v)) && variance.iter().sum::<f64>() <= 1.0 + 1e-9,
        "{variance:?}"
    );
    assert!(
        variance[0] > 0.3 && variance[1] > 0.3,
        "the first two Isomap components carry the shoulder circle: {variance:?}"
    );
    let csv = std::fs::read_to_string(out.join("isomap.csv")).unwrap();
    assert_eq!(csv.lines().count(), 501);
    let ply = std::fs::read_to_string(out.join("isomap.ply")).unwrap();
    assert!(ply.starts_with("ply\nformat ascii 1.0\n") && ply.contains("element vertex 500\n"), "{}", &ply[..200]);
    assert_eq!(ply.lines().skip_while(|l| *l != "end_header").count(), 501);
    for png in ["scree_joint.png", "scree_rp-l2.png", "isomap_12_theta1.png"] {
        let bytes = std::fs::read(out.join(png)).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{png} is not a PNG");
    }
    // The embedding as a Rerun recording, read back by Rerun's own reader (rerun-sdk).
    let rrd = python_json(&[repo().join("python/rrd_check.py"), out.join("torus.rrd")]);
    assert_eq!(rrd["verify"]["ok"], true, "rerun rrd verify: {}", rrd["verify"]["output"]);
    assert_eq!(rrd["application_ids"], serde_json::json!(["vrm"]));
    let nodes = &rrd["entities"]["/isomap/nodes"];
    assert_eq!(nodes["archetypes"], serde_json::json!(["Points3D"]), "{rrd}");
    assert_eq!(nodes["static"], true, "{nodes}");
    assert_eq!(nodes["last"]["Points3D:positions"], 500, "{nodes}");
    assert_eq!(nodes["last"]["Points3D:colors"], 500, "{nodes}");
}

/// `vrm eval plan --ompl-log` read back by OMPL's `ompl_benchmark_statistics`: one
/// experiment, one planner per local planner with one run per pair, and the `solved`,
/// `status`, `correct_solution` and `graph_states` columns as the JSON report says.
#[test]
fn ompl_benchmark_log_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("plan.log");
    let db = dir.path().join("plan.db");
    let report = json(&vrm_ok(&[
        "-q",
        "eval",
        "plan",
        "planar3",
        "--samples",
        "600",
        "--pairs",
        "6",
        "--seed",
        "2",
        "--local-planners",
        "none,lts,gold",
        "--ompl-log",
        arg(&log),
        "--json",
    ]));
    let db = python_json(&[repo().join("python/ompl_log_check.py"), log.clone(), db]);
    let experiments = db["experiments"].as_array().unwrap();
    assert_eq!(experiments.len(), 1, "{db}");
    assert_eq!(experiments[0]["name"], "vrm_eval_plan_planar3");
    assert_eq!(experiments[0]["runcount"], 6);
    assert_eq!(experiments[0]["seed"], "2");
    assert_eq!(experiments[0]["samples"], 600);
    assert_eq!(experiments[0]["metric"], "rp-l2");
    assert_eq!(db["status_enum"]["6"], "Exact solution", "{db}");
    let planners = db["planners"].as_object().unwrap();
    assert_eq!(planners.len(), 3, "{db}");
    let mut solved_somewhere = 0;
    for p in report["planners"].as_array().unwrap() {
        let name = format!("vrm_{}", p["local_planner"].as_str().unwrap());
        let runs = &planners[&name];
        assert_eq!(runs["runs"], 6, "{name}: {runs}");
        let pairs = p["pairs"].as_array().unwrap();
        for (i, pair) in pairs.iter().enumerate() {
            let found = pair["status"] == "found";
            solved_somewhere += usize::from(found);
            assert_eq!(runs["solved"][i], u64::from(found), "{name} run {i}: {pair}");
            // OMPL's PlannerStatus: 1 invalid start, 2 invalid goal, 4 timeout, 6 exact
            // solution, 9 infeasible.
            let status = match pair["status"].as_str().unwrap() {
                "found" => 6,
                "no_path" => 9,
                "start_in_collision" | "start_not_attached" => 1,
                "goal_in_collision" | "goal_not_attached" => 2,
                "timeout" => 4,
                other => panic!("unknown status {other}"),
            };
            assert_eq!(runs["status"][i], status, "{name} run {i}: {pair}");
            let correct = found && pair["unsafe_edges"] == 0 && pair["colliding_nodes"] == 0;
            assert_eq!(runs["correct"][i], u64::from(correct), "{name} run {i}: {pair}");
            assert_eq!(runs["graph_states"][i], 600);
            assert_eq!(runs["edges_validated"][i], pair["edges_validated"]);
            if found {
                let length = runs["length"][i].as_f64().unwrap();
                assert!((length - pair["joint_length"].as_f64().unwrap()).abs() < 1e-9, "{name} run {i}");
                assert!(length > 0.0);
            } else {
                assert!(runs["length"][i].is_null(), "{name} run {i}: a length without a solution");
            }
        }
    }
    assert!(solved_somewhere > 0, "no pair solved by any planner: {report}");

    // The model-based baseline on the same pairs (python/ompl_compare.py: OMPL's
    // RRTConnect and PRM with the true geometry), its log in one database with vrm's.
    let ompl_log = dir.path().join("ompl.log");
    let pairs = PathBuf::from(format!("{}.pairs.json", log.display()));
    let scenario = repo().join("recordings/scenarios/planar3.toml");
    let summary = python_json(&[
        repo().join("python/ompl_compare.py"),
        pairs,
        scenario,
        ompl_log.clone(),
        "--planners".into(),
        "RRTConnect,PRM".into(),
        // A roadmap of a fixed size, not of a fixed time: the same on a loaded machine.
        "--roadmap-milestones".into(),
        "400".into(),
        "--time".into(),
        "1".into(),
    ]);
    let both = python_json(&[repo().join("python/ompl_log_check.py"), log, ompl_log, dir.path().join("both.db")]);
    let planners = both["planners"].as_object().unwrap();
    assert_eq!(planners.len(), 3 + 2, "vrm's three and OMPL's two planners: {both}");
    for name in ["RRTConnect", "PRM"] {
        let s = &summary["planners"][name];
        let runs = &planners[&format!("geometric_{name}")];
        assert_eq!((s["runs"].as_u64(), runs["runs"].as_u64()), (Some(6), Some(6)), "{name}: {s} {runs}");
        let solved: u64 = runs["solved"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).sum();
        assert_eq!(Some(solved), s["solved"].as_u64(), "{name}: the database's solved column and the summary");
        // OMPL checks motions with the true geometry at the gold standard's step, so its
        // paths pass the gold standard.
        assert_eq!(s["correct"], s["solved"], "{name}: {s}");
        assert!(solved >= 3, "{name} solved {solved} of 6 pairs with the true geometry: {s}");
    }
    let prm = &summary["planners"]["PRM"]["roadmap"];
    assert!(prm["milestones"].as_u64().unwrap() >= 400, "PRM's roadmap: {prm}");
}
