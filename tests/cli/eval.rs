//! `vrm eval plan`: plans on random start/goal images judged by the simulator's ground
//! truth (a joint-space reference planner and the gold-standard edge check).

use std::f64::consts::{PI, TAU};

use serde_json::Value;
use vrm_sim::{JointKind, Simulator};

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

/// `vrm eval plan <scenario> --samples N --pairs P --local-planners L <extra> --json`,
/// its report parsed (one object, or an array with `--formats`).
fn eval_plan(scenario: &str, samples: usize, pairs: usize, planners: &str, extra: &[&str]) -> Value {
    let (samples, pairs) = (samples.to_string(), pairs.to_string());
    let mut args =
        vec!["-q", "eval", "plan", scenario, "--samples", &samples, "--pairs", &pairs, "--local-planners", planners];
    args.extend_from_slice(extra);
    args.push("--json");
    serde_json::from_str(vrm_ok(&args).trim()).unwrap()
}

#[test]
fn eval_plan_judges_paths_by_the_gold_standard() {
    let r = eval_plan("planar2", 1500, 12, "none,itp,gold", &[]);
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
    // The gold standard as the local planner: every path it returns passes the test's own
    // check at a quarter of its step (not the `edge_is_safe` it plans with), and it joins
    // no pair the reference planner cannot. The report agrees with that check, path by path.
    let sim = Simulator::builtin("planar2").unwrap();
    for p in r["planners"].as_array().unwrap() {
        own_verdict(&sim, &r, p);
    }
    let gold = planner(&r, "gold");
    let own = own_verdict(&sim, &r, gold);
    assert!(own.found >= 6, "gold finds half the pairs or more (measured 9 of 12): {gold}");
    assert_eq!(own.collision_free, own.found, "gold's paths by the finer check: {gold}");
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

/// `--dimension-blur-cap` decides which blurs the DOF estimate counts: at 0 every blur, at
/// a cap far below one neighbour shift only the finest (which always counts); and the
/// screes themselves do not depend on it.
#[test]
fn eval_plan_dimension_blur_cap_decides_which_blurs_count() {
    let scales = |cap: &str| -> Vec<Value> {
        let r = eval_plan("planar2", 600, 1, "gold", &["--dimension-blur-cap", cap]);
        r["dimension_scales"].as_array().unwrap().clone()
    };
    let (open, tight) = (scales("0"), scales("0.001"));
    assert!(open.len() >= 2, "{open:?}");
    assert!(open.iter().all(|s| s["counted"] == true), "cap 0: every blur counts: {open:?}");
    let counted: Vec<bool> = tight.iter().map(|s| s["counted"] == true).collect();
    assert!(counted[0] && counted[1..].iter().all(|&c| !c), "a tiny cap: only the finest: {tight:?}");
    for (a, b) in open.iter().zip(&tight) {
        assert_eq!(a["residual"], b["residual"], "the cap changes which blurs count, not their screes");
    }
    let err = vrm_err(&["-q", "eval", "plan", "planar2", "--dimension-blur-cap=-1"]);
    assert!(err.contains("--dimension-blur-cap"), "{err}");
}

/// The cameras as a user's recording has them: `--resolution` gives the cameras
/// that size (a 4:3 camera is worked at its own 128x96, a 640x480 one at 128x96 too), and
/// `--jpeg-quality` sends every image through a JPEG encode and decode, which changes what
/// the masks see (JPEG q75's ringing around the robot and the obstacles shows as foreground:
/// more nodes collide) but never frees a node that collides in truth.
#[test]
fn eval_plan_takes_the_cameras_of_a_users_recording() {
    // One command, one row per camera format (`--formats`).
    let out = eval_plan("planar2", 800, 4, "none,gold", &["--formats", "rendered+128x96,jpeg75+128x96,jpeg90+640x480"]);
    let rows = out.as_array().unwrap_or_else(|| panic!("--formats: one report per format: {out}"));
    assert_eq!(rows.len(), 3, "{out}");
    let (rendered, jpeg, large) = (&rows[0], &rows[1], &rows[2]);
    // Quality 75 at 128x96 (averaged by nothing) gets a threshold above the codec's error;
    // quality 90, and quality 90 averaged 5x5 down to 128x96, keep the default 20.
    for (r, format, images, camera, threshold) in [
        (rendered, "rendered+128x96", "rendered", [128, 96], 20),
        (jpeg, "jpeg75+128x96", "jpeg q75", [128, 96], 39),
        (large, "jpeg90+640x480", "jpeg q90", [640, 480], 20),
    ] {
        assert_eq!(r["format"], format, "{r}");
        assert_eq!(r["images"], images, "{r}");
        assert_eq!(r["camera_sizes"], serde_json::json!([camera]), "{images}");
        assert_eq!(r["working_sizes"], serde_json::json!([[128, 96]]), "{images}");
        assert_eq!(r["foreground_thresholds"], serde_json::json!([threshold]), "{images}");
        assert_eq!(count(r, "missed_collisions"), 0, "{images}: free images are free poses");
        // Visual IK on the 8 query poses (node spacing at 800 nodes is about 13 degrees).
        let ik = &r["ik"];
        assert_eq!(count(ik, "poses"), 8, "{images}: {ik}");
        let median = ik["median_max_error_deg"].as_f64().unwrap();
        assert!(median < 6.0, "{images}: IK median {median}°");
        // Both DOF estimators are reported (800 nodes are too few for either to be right
        // on every format; the 3,000-node matrix is in docs/results.md, "The DOF estimate").
        assert!(count(r, "estimated_dof") >= 1, "{images}");
        let mle = r["dof_mle"].as_f64().unwrap();
        assert!(mle > 0.0 && mle.is_finite(), "{images}: maximum-likelihood dimension {mle}");
        assert_eq!(r["residual_variance"].as_array().map(Vec::len), Some(10), "{images}");
    }
    // With the threshold at 20 the q75 ringing called a fifth of the free nodes colliding
    // (21 % at 3,000 nodes); above the codec's error it is within a few points of the
    // rendered images'.
    let fc = |r: &Value| r["false_collision_rate"].as_f64().unwrap();
    assert!(fc(jpeg) < fc(rendered) + 0.04, "false collisions: q75 {} against rendered {}", fc(jpeg), fc(rendered));
    let err = vrm_err(&["-q", "eval", "plan", "planar2", "--jpeg-quality", "0"]);
    assert!(err.contains("--jpeg-quality"), "{err}");
    let err = vrm_err(&["-q", "eval", "plan", "planar2", "--formats", "jpeg75+webp"]);
    assert!(err.contains("\"webp\": not a format"), "{err}");
    let err = vrm_err(&["-q", "eval", "plan", "planar2", "--formats", "jpeg0"]);
    assert!(err.contains("JPEG quality must be 1-100"), "{err}");
}

/// `--formats` rows of a video beside independent poses: the video's k-NN lists follow the
/// recording (a slower video more so), and its plans are judged as the others are.
#[test]
fn eval_plan_rows_of_a_video_beside_independent_poses() {
    let out = eval_plan("planar2", 800, 4, "jseg,gold", &["--formats", "random,video4,video2+jpeg90"]);
    let rows = out.as_array().unwrap_or_else(|| panic!("--formats: one report per format: {out}"));
    assert_eq!(rows.len(), 3, "{out}");
    let temporal = |r: &Value| r["temporal_neighbours"].as_f64().unwrap();
    let (random, video, slow) = (&rows[0], &rows[1], &rows[2]);
    // Independent poses: about 2k / n of the entries by chance (0.025); a video at 4° a
    // frame, most; at 2° and JPEG, more.
    assert!(temporal(random) < 0.1, "{random}");
    assert!(temporal(video) > 0.3 && temporal(slow) > temporal(video), "{} {}", temporal(video), temporal(slow));
    assert_eq!(slow["images"], "jpeg q90", "{slow}");
    for r in rows {
        assert_eq!(count(r, "missed_collisions"), 0, "{}: free images are free poses", r["format"]);
        for p in r["planners"].as_array().unwrap() {
            assert_eq!(p["found"], p["collision_free"], "{}: {p}", r["format"]);
        }
    }
    let err = vrm_err(&["-q", "eval", "plan", "planar2", "--formats", "video0"]);
    assert!(err.contains("must be positive"), "{err}");
    let err = vrm_err(&["-q", "eval", "plan", "planar2", "--formats", "videox"]);
    assert!(err.contains("video takes degrees a frame"), "{err}");
}

/// The evaluation at the paper's size: 50 random pairs per scenario on 20,000-node
/// roadmaps; ITP's returned paths are at least 99 % collision-free by the gold standard.
/// Slow in a debug build (minutes):
/// `cargo test --release -p vrm_cli --test cli eval_at_20000 -- --ignored --nocapture`.
#[test]
#[ignore = "minutes: the full evaluation"]
fn eval_at_20000_nodes_itp_paths_are_collision_free() {
    for scenario in ["planar3", "scara", "crs_a465"] {
        let r = eval_plan(scenario, 20000, 50, "itp,gold", &[]);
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

// ---------------------------------------------------------------------------------------
// The CI-sized evaluation of planar3, scara and crs_a465: the claims each
// scenario supports at a size that runs in the test profile in about a minute, every path
// re-judged by the test's own check of the simulator's geometry.

/// The test's own gold standard, independent of the binary's (`Simulator::edge_is_safe`):
/// true when some pose along the motion from `a` to `b` collides, the poses at most
/// `step` apart (continuous joints move the short way round, limited joints linearly:
/// the way the robot moves), both ends included.
fn motion_collides(sim: &Simulator, a: &[f64], b: &[f64], step: f64) -> bool {
    assert_eq!((a.len(), b.len()), (sim.dof(), sim.dof()), "a path pose has the robot's joints");
    let delta: Vec<f64> = sim
        .joints()
        .iter()
        .zip(a.iter().zip(b))
        .map(|(j, (x, y))| match j.kind {
            JointKind::Continuous => (y - x + PI).rem_euclid(TAU) - PI,
            _ => y - x,
        })
        .collect();
    let travel = delta.iter().fold(0.0f64, |m, d| m.max(d.abs()));
    let steps = ((travel / step).ceil() as usize).max(1);
    (0..=steps).any(|i| {
        let t = i as f64 / steps as f64;
        let q: Vec<f64> = a.iter().zip(&delta).map(|(x, d)| x + t * d).collect();
        sim.collides(&q)
    })
}

/// Edges of a path (`path_joints`: start, nodes, goal) on which a joint with limits moves
/// more than half a turn: the images show such a joint the short way round, the robot
/// moves it the long way.
fn long_way_edges(sim: &Simulator, chain: &[Vec<f64>]) -> usize {
    let limited: Vec<bool> = sim.joints().iter().map(|j| !matches!(j.kind, JointKind::Continuous)).collect();
    chain
        .windows(2)
        .filter(|w| w[0].iter().zip(&w[1]).zip(&limited).any(|((x, y), &l)| l && (x - y).abs() > PI))
        .count()
}

fn joints_of(pair: &Value) -> Vec<Vec<f64>> {
    pair["path_joints"]
        .as_array()
        .unwrap_or_else(|| panic!("path_joints missing in {pair}"))
        .iter()
        .map(|q| q.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect())
        .collect()
}

/// What the test's own check says of one planner's paths.
#[derive(Debug, Default)]
struct OwnVerdict {
    found: usize,
    /// Paths whose every node and edge is free at a quarter of the gold step.
    collision_free: usize,
    /// The pairs whose path collides by the finer check.
    colliding_pairs: Vec<u64>,
    /// Edges where a limited joint goes the long way round, over all paths.
    long_way_edges: usize,
    /// Paths with such an edge that collide by the finer check.
    long_way_colliding: usize,
}

/// Re-judges every path of planner `p` of report `r` with [`motion_collides`] at a quarter
/// of the gold-standard step and checks the report against it: the edges the report calls
/// unsafe collide, the nodes it counts as colliding collide, and a path is collision-free
/// in the report exactly when it is by the finer check.
fn own_verdict(sim: &Simulator, r: &Value, p: &Value) -> OwnVerdict {
    let scenario = r["scenario"].as_str().unwrap();
    let name = p["local_planner"].as_str().unwrap();
    let fine = 0.25f64.to_radians();
    let mut v = OwnVerdict::default();
    for pair in p["pairs"].as_array().unwrap() {
        let chain = joints_of(pair);
        if pair["status"] != "found" {
            assert!(chain.is_empty(), "{scenario} {name}: joints without a path: {pair}");
            continue;
        }
        v.found += 1;
        assert_eq!(chain.len() as u64, count(pair, "path_nodes") + 2, "{scenario} {name}: start, nodes, goal");
        let colliding_nodes = chain[1..chain.len() - 1].iter().filter(|q| sim.collides(q)).count();
        assert_eq!(count(pair, "colliding_nodes") as usize, colliding_nodes, "{scenario} {name}: {pair}");
        let unsafe_edges: Vec<u64> = (0..chain.len() - 1)
            .filter(|&e| motion_collides(sim, &chain[e], &chain[e + 1], fine))
            .map(|e| e as u64)
            .collect();
        let reported: Vec<u64> =
            pair["unsafe_edges_at"].as_array().unwrap().iter().map(|e| e.as_u64().unwrap()).collect();
        assert!(
            reported.iter().all(|e| unsafe_edges.contains(e)),
            "{scenario} {name}: the report rejects edges {reported:?}, the finer check {unsafe_edges:?}"
        );
        let free = unsafe_edges.is_empty() && colliding_nodes == 0;
        let reported_free = reported.is_empty() && count(pair, "colliding_nodes") == 0;
        assert_eq!(
            reported_free, free,
            "{scenario} {name}: the report calls the path free: {reported_free}, the finer check: {free} (unsafe edges {unsafe_edges:?}) {pair}"
        );
        v.collision_free += usize::from(free);
        if !free {
            v.colliding_pairs.push(count(pair, "pair"));
        }
        let long = long_way_edges(sim, &chain);
        v.long_way_edges += long;
        v.long_way_colliding += usize::from(long > 0 && !free);
    }
    assert_eq!(count(p, "found") as usize, v.found, "{scenario} {name}");
    assert_eq!(count(p, "collision_free") as usize, v.collision_free, "{scenario} {name}");
    v
}

/// A robot that looks real (shading, cast shadows, one link colour with joint covers, a
/// checker floor, JPEG q85, no markers) at the defaults: `auto` picks the joint-segment
/// planner from the recorded joint states, its paths are collision-free by this test's own
/// check, starts and goals free in truth are attached, and the foreground is the robot
/// rather than its shadow.
#[test]
fn a_realistic_arm_is_planned_safely_at_the_defaults() {
    let scenario = "industrial_2cam";
    let r = eval_plan(scenario, 1500, 16, "auto,lts", &["--grid-deg", "6"]);
    let sim = Simulator::builtin(scenario).unwrap();
    assert_eq!(r["images"], "jpeg q85", "the scenario's cameras deliver JPEG");
    assert_eq!(count(&r, "missed_collisions"), 0, "free images are free poses");
    let auto = planner(&r, "auto");
    assert_eq!(auto["resolved"], "jseg", "recorded joint states decide auto");
    let own = own_verdict(&sim, &r, auto);
    assert_eq!(own.collision_free, own.found, "auto's paths collide: pairs {:?}", own.colliding_pairs);
    let solvable = count(&r, "solvable");
    assert!(solvable >= 10, "{r}");
    assert!(count(auto, "found_solvable") * 10 >= solvable * 8, "auto solves too few: {auto}");
    // A start or goal the images call free is attached: jseg judges its attachment edges
    // from where the robot is (its recorded joints), not from the poses around it.
    for status in ["start_not_attached", "goal_not_attached"] {
        assert!(auto["statuses"].get(status).is_none(), "auto: {status} on a free start/goal: {auto}");
    }
    // Starts and goals free in truth are refused no more often than by the true
    // silhouettes (plus one image of slack for the masks' outlines).
    let (refused, limit) = (count(&r, "query_false_collisions"), count(&r, "query_silhouette_collisions"));
    assert!(refused <= limit + 1, "{refused} free starts/goals refused, {limit} by the true silhouettes");
    for c in r["camera_masks"].as_array().unwrap() {
        let iou = c["iou_mean"].as_f64().unwrap();
        let shadow = c["shadow_called_foreground"].as_f64().unwrap();
        assert!(count(c, "shadow_pixels") > 0, "the robot casts a shadow: {c}");
        // Pieces of shadow with no texture to read (inside one tile at 106x80) stay
        // foreground, the safe side: about a quarter of the shadow at this size.
        assert!(iou >= 0.75 && shadow <= 0.3, "the foreground is the robot, not its shadow: {c}");
    }
}

/// One scenario of the CI-sized evaluation and the bounds it is held to there.
struct CiEval {
    scenario: &'static str,
    samples: usize,
    pairs: usize,
    /// ITP's paths among the solvable pairs, at least (a fraction).
    itp_success_floor: f64,
    /// Visual ITP's, likewise (`None`: it is not held to find any at this size).
    vitp_success_floor: Option<f64>,
    /// Truly free roadmap nodes the images call colliding, below (a fraction).
    false_collision_ceiling: f64,
    /// The reference grid's cell, degrees: it only decides which pairs are solvable.
    grid_deg: &'static str,
}

fn run_eval(e: &CiEval, planners: &str, extra: &[&str]) -> Value {
    let mut args = Vec::with_capacity(extra.len() + 2);
    if !extra.contains(&"--grid-deg") {
        args.extend(["--grid-deg", e.grid_deg]);
    }
    args.extend_from_slice(extra);
    eval_plan(e.scenario, e.samples, e.pairs, planners, &args)
}

/// The claims of one scenario at its CI size.
fn ci_eval(e: &CiEval) -> Value {
    let sim = Simulator::builtin(e.scenario).unwrap();
    let r = run_eval(e, "none,itp,vitp,gold", &[]);
    let s = e.scenario;
    assert_eq!(count(&r, "pairs") as usize, e.pairs);
    assert_eq!(r["joint_limits_declared"], true);
    assert_eq!(count(&r, "missed_collisions"), 0, "{s}: free images are free poses");
    // The DOF claim at this size (the scree at each blur, and the neighbour shift
    // that caps the blurs counted, in the message).
    assert_eq!(
        count(&r, "estimated_dof") as usize,
        sim.dof(),
        "{s}: estimated DOF; scales {} shift {}",
        r["dimension_scales"],
        r["dimension_neighbour_shift"]
    );
    let false_rate = r["false_collision_rate"].as_f64().unwrap();
    assert!(
        false_rate < e.false_collision_ceiling,
        "{s}: false-collision rate {false_rate} ≥ {}",
        e.false_collision_ceiling
    );
    let solvable = count(&r, "solvable");
    let verdicts: Vec<(String, OwnVerdict)> = r["planners"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p["local_planner"].as_str().unwrap().to_string(), own_verdict(&sim, &r, p)))
        .collect();
    fn of<'a>(verdicts: &'a [(String, OwnVerdict)], name: &str) -> &'a OwnVerdict {
        verdicts.iter().find(|(n, _)| n == name).map(|(_, v)| v).unwrap_or_else(|| panic!("no verdict of {name}"))
    }
    let verdict = |name: &str| of(&verdicts, name);
    let (itp, gold, none) = (planner(&r, "itp"), planner(&r, "gold"), planner(&r, "none"));
    let vitp = planner(&r, "vitp");
    eprintln!(
        "{s} at {} nodes: false-collision rate {:.1} %, {solvable}/{} pairs solvable; found (collision-free): none {} ({}), itp {} ({}, {} on solvable), vitp {} ({}, {} on solvable), gold {} ({})",
        e.samples,
        100.0 * false_rate,
        e.pairs,
        count(none, "found"),
        count(none, "collision_free"),
        count(itp, "found"),
        count(itp, "collision_free"),
        count(itp, "found_solvable"),
        count(vitp, "found"),
        count(vitp, "collision_free"),
        count(vitp, "found_solvable"),
        count(gold, "found"),
        count(gold, "collision_free"),
    );
    // The gold standard on the nodes' joints: every path free by the finer check too.
    let (g, i) = (verdict("gold"), verdict("itp"));
    assert_eq!(
        g.collision_free, g.found,
        "{s}: gold's paths of pairs {:?} collide by the test's 0.25° check: {gold}",
        g.colliding_pairs
    );
    assert_eq!(count(gold, "found_unsolvable"), 0, "{s}: gold joins no pair the reference planner cannot");
    // ITP: every returned path is collision-free, and it finds enough of them.
    assert_eq!(
        i.collision_free, i.found,
        "{s}: ITP returned {} paths, those of pairs {:?} collide by the test's 0.25° check: {itp}",
        i.found, i.colliding_pairs
    );
    let success = itp["success_rate"].as_f64().unwrap();
    assert!(success >= e.itp_success_floor, "{s}: ITP success {success} below {}: {itp}", e.itp_success_floor);
    // Visual ITP (no tracked points: correspondences read from the segmented links): every
    // returned path is collision-free, and it finds some.
    let vi = verdict("vitp");
    assert_eq!(
        vi.collision_free, vi.found,
        "{s}: visual ITP returned {} paths, those of pairs {:?} collide by the test's 0.25° check: {vitp}",
        vi.found, vi.colliding_pairs
    );
    let success = vitp["success_rate"].as_f64().unwrap();
    if let Some(floor) = e.vitp_success_floor {
        assert!(success >= floor, "{s}: visual ITP success {success} below {floor}: {vitp}");
    }
    // The joint-limit guard (limits declared, the default): no image planner's path moves a
    // limited joint the long way round.
    for name in ["none", "itp", "vitp"] {
        assert_eq!(verdict(name).long_way_edges, 0, "{s}: {name}'s path edges move a limited joint the long way round");
    }
    r
}

// The reference grid: 5° cells for planar3 and crs_a465 instead of the default 3°. It
// decides only `solvable` (and so `found_unsolvable` and the success rates); at 3°, 4°,
// 5° and 6° it gave the same report (all 20 pairs solvable, the same found_solvable per
// planner), and at 5° it costs 1.3 s instead of 6.3 s on planar3, 4.1 s instead of 18.7 s
// on crs_a465 (117 x 60 x 74 cells of three-dimensional collision checks at 3°).

/// planar3 at 6,000 nodes. At 3,000 ITP finds no path at all: the 3-torus is sampled so
/// sparsely that between most neighbours some link turns more than ITP's 30° in the
/// image, so the view cannot bound the sweep and the edge is refused (13 of 20 pairs
/// `no_path`, 7 not attached); at 6,000 it finds 6 of 20, every one collision-free, and
/// so does visual ITP.
const PLANAR3: CiEval = CiEval {
    scenario: "planar3",
    samples: 6000,
    pairs: 20,
    itp_success_floor: 0.2,
    vitp_success_floor: Some(0.2),
    false_collision_ceiling: 0.05,
    grid_deg: "5",
};
/// scara at 3,000 nodes (measured: ITP and visual ITP 8 of 20 found, false-collision
/// rate 5.4 %).
const SCARA: CiEval = CiEval {
    scenario: "scara",
    samples: 3000,
    pairs: 20,
    itp_success_floor: 0.3,
    vitp_success_floor: Some(0.3),
    false_collision_ceiling: 0.08,
    grid_deg: "3",
};
/// crs_a465 at 3,000 nodes (measured: ITP 5 of 20, false-collision rate 29.3 %: the
/// cylinder stands between the side camera and the column). Visual ITP finds none: each
/// of the two paths it found before its veto across views crossed an edge where one view
/// sees a link in one pose only and the other view's hulls were trusted
/// (elbow_3cam holds it to finding paths on three cameras).
const CRS: CiEval = CiEval {
    scenario: "crs_a465",
    samples: 3000,
    pairs: 20,
    itp_success_floor: 0.15,
    vitp_success_floor: None,
    false_collision_ceiling: 0.35,
    grid_deg: "5",
};

/// elbow_3cam at 3,000 nodes: three cameras of three sizes, and mirror poses that only
/// the marker on the upper arm tells apart (measured: ITP 11 of 20, visual ITP 8, every
/// path collision-free; false-collision rate 8.5 %).
const ELBOW_3CAM: CiEval = CiEval {
    scenario: "elbow_3cam",
    samples: 3000,
    pairs: 20,
    itp_success_floor: 0.3,
    vitp_success_floor: Some(0.25),
    false_collision_ceiling: 0.12,
    grid_deg: "5",
};

#[test]
fn ci_eval_elbow_3cam() {
    ci_eval(&ELBOW_3CAM);
}

#[test]
fn ci_eval_planar3() {
    let r = ci_eval(&PLANAR3);
    // Without a local planner some path sweeps through an obstacle: the check can fail.
    let none = planner(&r, "none");
    assert!(count(none, "collision_free") < count(none, "found"), "{none}");
}

#[test]
fn ci_eval_scara() {
    ci_eval(&SCARA);
}

/// crs_a465, and its joint limits end to end. Declared (the default), no image planner's
/// path moves a limited joint the long way round (checked in [`ci_eval`]). Undeclared,
/// the images' short way is taken for the robot's motion: the waist's ±175° leaves poses
/// 10° apart in the image 350° apart in the joint, and returned paths take such edges
/// and collide (measured: 16 long-way edges on `none`'s paths, 5 on ITP's, one ITP path
/// through an obstacle).
#[test]
fn ci_eval_crs_a465_and_its_joint_limits() {
    let r = ci_eval(&CRS);
    let none = planner(&r, "none");
    assert!(count(none, "collision_free") < count(none, "found"), "{none}");
    let sim = Simulator::builtin("crs_a465").unwrap();
    // The reference grid only decides `solvable`, which this run does not judge: coarse
    // (0.2 s at 12°, 1.6 s at 6°).
    let r = run_eval(&CRS, "none,itp", &["--no-joint-limits", "--grid-deg", "12"]);
    assert_eq!(r["joint_limits_declared"], false);
    let verdicts: Vec<OwnVerdict> =
        r["planners"].as_array().unwrap().iter().map(|p| own_verdict(&sim, &r, p)).collect();
    let long: usize = verdicts.iter().map(|v| v.long_way_edges).sum();
    let colliding: usize = verdicts.iter().map(|v| v.long_way_colliding).sum();
    eprintln!("crs_a465 without declared limits: {long} long-way edges, {colliding} such paths collide");
    assert!(long > 0 && colliding > 0, "undeclared, some path goes the long way round into an obstacle: {r}");
}
