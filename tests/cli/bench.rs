//! `vrm bench plan`: the planners it times.

use crate::common::{arg, vrm_err, vrm_ok};

#[test]
fn an_unknown_local_planner_is_refused_before_any_work() {
    let err = vrm_err(&["bench", "plan", "--local-planners", "lts,nope"]);
    assert!(err.contains("--local-planners") && err.contains("\"nope\""), "{err}");
}

#[test]
fn bench_plan_times_the_planners_asked_for() {
    let dir = tempfile::tempdir().unwrap();
    let (rec, bg, map) = (dir.path().join("c.mcap"), dir.path().join("bg.mcap"), dir.path().join("c.vrm"));
    vrm_ok(&["simulate", "crs_a465", "--samples", "300", "--out", arg(&rec), "--background", arg(&bg)]);
    vrm_ok(&["build", arg(&rec), "--background", arg(&bg), "--out", arg(&map)]);
    let out = vrm_ok(&[
        "bench",
        "plan",
        "--roadmap",
        arg(&map),
        "--queries",
        "2",
        "--repeat",
        "1",
        "--local-planners",
        "lts,itp,lts",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let names: Vec<&str> = v["latency"].as_array().unwrap().iter().map(|l| l["name"].as_str().unwrap()).collect();
    let planners: Vec<&str> = names
        .iter()
        .filter_map(|n| n.strip_prefix("plan query, lazy "))
        .map(|n| n.split([' ', ',']).next().unwrap())
        .collect();
    // In the order asked, each once; jseg (`auto`'s pick here) was not asked for.
    assert_eq!(planners, ["lts", "itp"], "{names:?}");
    // Each warmed before its queries are timed; the first also timed with the plain search
    // before the search's landmarks are computed.
    let warmed: Vec<&str> =
        names.iter().filter_map(|n| n.strip_prefix("warm ")).map(|n| n.split(' ').next().unwrap()).collect();
    assert_eq!(warmed, ["lts", "search", "itp"], "{names:?}");
    let at = |prefix: &str| names.iter().position(|n| n.starts_with(prefix)).unwrap();
    assert_eq!(at("plan query without landmarks, lazy lts "), at("warm lts ") + 1, "{names:?}");
    assert_eq!(at("plan query, lazy lts "), at("warm search ") + 1, "{names:?}");
    assert_eq!(at("plan query, lazy itp "), at("warm itp ") + 1, "{names:?}");
    assert!(names.iter().all(|n| !n.starts_with("plan query") || n.contains("nodes settled median")), "{names:?}");
}
