//! OMPL's benchmark log format (`ompl::tools::Benchmark::saveResultsToStream`), so that
//! `ompl_benchmark_statistics` (PyPI `ompl`) turns a `vrm eval plan` run into its SQLite
//! database and Planner Arena plots it beside OMPL's planners.
//!
//! One experiment per run, one "planner" per local planner (`vrm_<name>`), one run per
//! start/goal pair, with the per-run properties `time REAL` (seconds), `solved BOOLEAN`,
//! `solution length REAL` (the path's length in joint space, radians: true start, the
//! path's nodes, true goal, each step the shortest way round), `graph states INTEGER`
//! (roadmap nodes), `correct solution BOOLEAN` (every node and edge free by the gold
//! standard), `status ENUM` (OMPL's `PlannerStatus` values), `edges validated INTEGER`,
//! `solvable BOOLEAN` (the joint-space reference planner joins the pair) and
//! `path nodes INTEGER`. `vrm eval plan` has no per-run time limit: the log says 0.

use std::fmt::Write as _;

use vrm_core::plan::{PlanStatus, Validation};

/// OMPL's `ompl::base::PlannerStatus` names, in its enum order (the `status` values).
pub const OMPL_STATUS: [&str; 10] = [
    "Unknown status",
    "Invalid start",
    "Invalid goal",
    "Unrecognized goal type",
    "Timeout",
    "Approximate solution",
    "Exact solution",
    "Crashed",
    "Abort",
    "Infeasible",
];

/// The OMPL status of a vrm plan status: found = exact solution, the start or goal in
/// collision or not attachable = invalid start / goal, timeout = timeout, no path on the
/// roadmap = infeasible (on this roadmap).
pub fn ompl_status(status: PlanStatus) -> usize {
    match status {
        PlanStatus::Found => 6,
        PlanStatus::StartInCollision | PlanStatus::StartNotAttached => 1,
        PlanStatus::GoalInCollision | PlanStatus::GoalNotAttached => 2,
        PlanStatus::Timeout => 4,
        PlanStatus::NoPath => 9,
    }
}

/// One run (one start/goal pair with one local planner).
pub struct Run {
    /// Planning time, seconds.
    pub time_s: f64,
    /// How the plan ended.
    pub status: PlanStatus,
    /// The path's length in joint space, radians.
    pub joint_length: f64,
    /// Every node and edge free by the gold standard.
    pub correct: bool,
    /// Roadmap edges validated.
    pub edges_validated: usize,
    /// The reference planner joins the pair.
    pub solvable: bool,
    /// Nodes on the path.
    pub path_nodes: usize,
}

/// One experiment.
pub struct Experiment<'a> {
    /// One token (OMPL reads the last word of the line).
    pub name: String,
    /// Free text: what was run.
    pub setup: String,
    /// The random seed.
    pub seed: u64,
    /// Roadmap nodes asked for.
    pub samples: usize,
    /// The roadmap's metric.
    pub metric: &'a str,
    /// Neighbours per node.
    pub k: usize,
    /// Roadmap nodes built.
    pub graph_states: usize,
    /// Time spent on all runs, seconds.
    pub total_time_s: f64,
    /// `(local planner, runs)`.
    pub planners: Vec<(String, Vec<Run>)>,
}

const PROPERTIES: [&str; 8] = [
    "time REAL",
    "solved BOOLEAN",
    "solution length REAL",
    "graph states INTEGER",
    "correct solution BOOLEAN",
    "status ENUM",
    "edges validated INTEGER",
    "solvable BOOLEAN",
];

/// The log's text.
pub fn log_text(e: &Experiment<'_>) -> String {
    let mut s = String::new();
    let runs = e.planners.first().map_or(0, |(_, r)| r.len());
    let _ = writeln!(s, "vrm version {}", env!("CARGO_PKG_VERSION"));
    let _ = writeln!(s, "Experiment {}", e.name.replace(char::is_whitespace, "_"));
    let _ = writeln!(s, "3 experiment properties");
    let _ = writeln!(s, "samples INTEGER = {}", e.samples);
    let _ = writeln!(s, "k INTEGER = {}", e.k);
    let _ = writeln!(s, "metric VARCHAR(32) = {}", e.metric);
    let _ = writeln!(s, "Running on {}", hostname());
    let _ = writeln!(s, "Starting at {}", utc_now());
    let _ = writeln!(s, "<<<|\n{}\n|>>>", e.setup.trim_end());
    if let Some(cpu) = cpu_info() {
        let _ = writeln!(s, "<<<|\n{cpu}\n|>>>");
    }
    let _ = writeln!(s, "{} is the random seed", e.seed);
    let _ = writeln!(s, "0 seconds per run");
    let _ = writeln!(s, "0 MB per run");
    let _ = writeln!(s, "{runs} runs per planner");
    let _ = writeln!(s, "{} seconds spent to collect the data", e.total_time_s);
    let _ = writeln!(s, "1 enum types");
    let _ = writeln!(s, "status|{}", OMPL_STATUS.join("|"));
    let _ = writeln!(s, "{} planners", e.planners.len());
    for (name, runs) in &e.planners {
        let _ = writeln!(s, "vrm_{name}");
        let _ = writeln!(s, "0 common properties");
        let _ = writeln!(s, "{} properties for each run", PROPERTIES.len() + 1);
        for p in PROPERTIES {
            let _ = writeln!(s, "{p}");
        }
        let _ = writeln!(s, "path nodes INTEGER");
        let _ = writeln!(s, "{} runs", runs.len());
        for r in runs {
            let solved = r.status == PlanStatus::Found;
            let length = if solved { format!("{}", r.joint_length) } else { "nan".to_owned() };
            let _ = writeln!(
                s,
                "{}; {}; {length}; {}; {}; {}; {}; {}; {}; ",
                r.time_s,
                u8::from(solved),
                e.graph_states,
                u8::from(solved && r.correct),
                ompl_status(r.status),
                r.edges_validated,
                u8::from(r.solvable),
                r.path_nodes
            );
        }
        let _ = writeln!(s, ".");
    }
    s
}

/// `vrm eval plan`'s runs as an OMPL benchmark log, and beside it the pairs' true start
/// and goal joints and the scenario (the `<FILE>.pairs.json` the CLI writes next to the
/// log), for a model-based planner to be run on the same queries (`python/ompl_compare.py`).
pub fn plan_log(options: &crate::plan::Options, evaluation: &crate::plan::Evaluation) -> (String, serde_json::Value) {
    let sim = &evaluation.sim;
    let planners = &evaluation.report.planners;
    let nodes = evaluation.state.roadmap().len();
    let scenario = sim.scenario().name.as_str();
    let total_ms: f64 = planners.iter().flat_map(|p| p.pairs.iter().map(|o| o.plan_ms)).sum();
    let experiment = Experiment {
        name: format!("vrm_eval_plan_{scenario}"),
        setup: format!(
            "vrm eval plan {scenario} --samples {} --pairs {} --seed {} --metric {} --k {}{}: a Visual Roadmap of \
             {nodes} simulated images, start and goal given as images; solution length in joint space (radians); \
             correct solution = every node and edge free by the gold standard (joint interpolation at 1 degree); \
             no time limit per run (0).",
            options.samples,
            options.pairs,
            options.seed,
            options.metric,
            options.k,
            if options.validation == Validation::Eager { " --eager" } else { "" },
        ),
        seed: options.seed,
        samples: options.samples,
        metric: options.metric.name(),
        k: options.k,
        graph_states: nodes,
        total_time_s: total_ms / 1e3,
        planners: planners
            .iter()
            .map(|p| {
                let runs = p
                    .pairs
                    .iter()
                    .map(|o| Run {
                        time_s: o.plan_ms / 1e3,
                        status: o.status,
                        joint_length: o.joint_length,
                        correct: o.unsafe_edges == 0 && o.colliding_nodes == 0,
                        edges_validated: o.edges_validated,
                        solvable: o.solvable,
                        path_nodes: o.path_nodes,
                    })
                    .collect();
                (p.local_planner.clone(), runs)
            })
            .collect(),
    };
    let pairs = serde_json::json!({
        "scenario": options.scenario_given,
        "scenario_name": scenario,
        "joint_names": sim.joint_names(),
        "seed": options.seed,
        "gold_step_rad": crate::GOLD_STEP,
        "pairs": evaluation.poses.chunks(2).map(|p| serde_json::json!({"start": p.first(), "goal": p.get(1)})).collect::<Vec<_>>(),
        "solvable": planners.first().map(|p| p.pairs.iter().map(|o| o.solvable).collect::<Vec<_>>()),
    });
    (log_text(&experiment), pairs)
}

fn hostname() -> String {
    std::fs::read_to_string("/etc/hostname")
        .ok()
        .map(|h| h.trim().to_owned())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "localhost".to_owned())
}

/// The CPU model and count from /proc/cpuinfo, when there is one.
fn cpu_info() -> Option<String> {
    let text = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    let model = text.lines().find(|l| l.starts_with("model name"))?.split(':').nth(1)?.trim().to_owned();
    let cores = text.lines().filter(|l| l.starts_with("processor")).count();
    Some(format!("{cores} x {model}"))
}

/// `YYYY-MM-DD HH:MM:SS UTC` now.
fn utc_now() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02} {:02}:{:02}:{:02} UTC", rem / 3600, rem % 3600 / 60, rem % 60)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_values_are_ompls() {
        assert_eq!(OMPL_STATUS[ompl_status(PlanStatus::Found)], "Exact solution");
        assert_eq!(OMPL_STATUS[ompl_status(PlanStatus::Timeout)], "Timeout");
        assert_eq!(OMPL_STATUS[ompl_status(PlanStatus::StartInCollision)], "Invalid start");
        assert_eq!(OMPL_STATUS[ompl_status(PlanStatus::GoalNotAttached)], "Invalid goal");
    }
}
