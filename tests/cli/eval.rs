//! `vrm eval plan`: plans on random start/goal images judged by the simulator's ground
//! truth (a joint-space reference planner and the gold-standard edge check).

use serde_json::Value;

use crate::common::{vrm_err, vrm_ok};

fn planner<'a>(report: &'a Value, name: &str) -> &'a Value {
    report["planners"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["local_planner"] == name)
        .unwrap_or_else(|| panic!("no {name} in {report}"))
}

fn count(v: &Value, key: &str) -> u64 {
    v[key].as_u64().unwrap_or_else(|| panic!("{key} missing in {v}"))
}

#[test]
fn eval_plan_judges_paths_by_the_gold_standard() {
    let out = vrm_ok(&[
        "-q",
        "eval",
        "plan",
        "planar2",
        "--samples",
        "1500",
        "--pairs",
        "12",
        "--local-planners",
        "none,itp,gold",
        "--json",
    ]);
    let r: Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(count(&r, "pairs"), 12);
    assert_eq!(count(&r, "missed_collisions"), 0, "free images are free poses");
    assert_eq!(r["grid_cells"], serde_json::json!([120, 120]));
    let solvable = count(&r, "solvable");
    assert!(solvable >= 10, "planar2's free space is one piece: {r}");
    for p in r["planners"].as_array().unwrap() {
        let pairs = p["pairs"].as_array().unwrap();
        assert_eq!(pairs.len(), 12);
        // The summary is what the pairs say.
        let found: Vec<&Value> = pairs.iter().filter(|x| x["status"] == "found").collect();
        assert_eq!(count(p, "found"), found.len() as u64);
        let free = found.iter().filter(|x| count(x, "unsafe_edges") == 0 && count(x, "colliding_nodes") == 0).count();
        assert_eq!(count(p, "collision_free"), free as u64);
        for x in &found {
            assert_eq!(count(x, "unsafe_edges") as usize, x["unsafe_edges_at"].as_array().unwrap().len());
            assert!(count(x, "path_nodes") >= 1);
        }
        let statuses: u64 = p["statuses"].as_object().unwrap().values().map(|v| v.as_u64().unwrap()).sum();
        assert_eq!(statuses, 12);
    }
    // The gold standard as the local planner: every path it returns passes the
    // gold-standard check, and it joins no pair the reference planner cannot.
    let gold = planner(&r, "gold");
    assert_eq!(count(gold, "collision_free"), count(gold, "found"));
    assert_eq!(count(gold, "found_unsolvable"), 0);
    // No local planner: some path sweeps through an obstacle (the check can fail).
    let none = planner(&r, "none");
    assert!(count(none, "collision_free") < count(none, "found"), "{none}");
    // ITP: every returned path is collision-free here.
    let itp = planner(&r, "itp");
    assert!(count(itp, "found") >= 6, "{itp}");
    assert_eq!(count(itp, "collision_free"), count(itp, "found"), "{itp}");
    assert!(count(itp, "found_solvable") <= count(gold, "found_solvable"));
}

#[test]
fn eval_plan_rejects_bad_arguments() {
    let err = vrm_err(&["-q", "eval", "plan", "planar2", "--local-planners", "itp,warp"]);
    assert!(err.contains("warp"), "{err}");
    let err = vrm_err(&["-q", "eval", "plan", "planar2", "--pairs", "0"]);
    assert!(err.contains("--pairs"), "{err}");
    let err = vrm_err(&["-q", "eval", "plan", "no_such_robot"]);
    assert!(err.contains("no_such_robot"), "{err}");
    let err = vrm_err(&["-q", "eval", "plan", "planar2", "--grid-deg", "0.001"]);
    assert!(err.contains("cells"), "{err}");
}

/// The evaluation at the paper's size: 50 random pairs per scenario on 20,000-node
/// roadmaps; ITP's returned paths are at least 99 % collision-free by the gold standard.
/// Slow in a debug build (minutes):
/// `cargo test --release -p vrm_cli --test cli eval_at_20000 -- --ignored --nocapture`.
#[test]
#[ignore = "minutes: the full evaluation"]
fn eval_at_20000_nodes_itp_paths_are_collision_free() {
    for scenario in ["planar3", "scara", "crs_a465"] {
        let out = vrm_ok(&[
            "-q",
            "eval",
            "plan",
            scenario,
            "--samples",
            "20000",
            "--pairs",
            "50",
            "--local-planners",
            "itp,gold",
            "--json",
        ]);
        let r: Value = serde_json::from_str(out.trim()).unwrap();
        let (itp, gold) = (planner(&r, "itp"), planner(&r, "gold"));
        eprintln!(
            "{scenario}: {} solvable; itp found {} ({} collision-free), gold found {}",
            count(&r, "solvable"),
            count(itp, "found"),
            count(itp, "collision_free"),
            count(gold, "found")
        );
        assert_eq!(count(&r, "missed_collisions"), 0);
        assert!(count(itp, "found") > 0);
        assert!(count(itp, "collision_free") as f64 >= 0.99 * count(itp, "found") as f64, "{scenario}: {itp}");
    }
}
