//! `vrm eval table3`: the paper's Table III. The planar 3-link arm among its obstacles,
//! a roadmap of `--samples` simulated images per metric (the same frames for every
//! metric), colliding nodes pruned by mask overlap, and every edge between free nodes
//! judged by each local planner; a cell is the percentage of the edges a local planner
//! passes (the edges that remain after pruning) that the gold standard (joint-space
//! interpolation at 1° on the true geometry) finds unsafe. As markdown ([`markdown`]) and
//! CSV ([`csv`]) with the paper's values beside ours.

use std::fmt::Write as _;
use std::time::Instant;

use vrm_core::features::Metric;
use vrm_pipeline::{elapsed_ms, SweepSettings};
use vrm_sim::{Scenario, Simulator};

use crate::edges::{check_planners, tally, GraphTally};
use crate::error::ensure;
use crate::{EvalError, Progress};

/// What [`run`] measures.
#[derive(Clone, Debug)]
pub struct Options {
    /// The scenario (the paper's arm: planar3).
    pub scenario: Scenario,
    /// Roadmap nodes (simulated frame sets) per metric; the paper's 20,000.
    pub samples: usize,
    /// Seed of the roadmap's frames (the same frames for every metric).
    pub seed: u64,
    /// Neighbours per node.
    pub k: usize,
    /// The metrics (columns).
    pub metrics: Vec<Metric>,
    /// The local planners (rows), of [`planner_names`](crate::edges::planner_names).
    pub local_planners: Vec<String>,
    /// The local planners' sweep.
    pub sweep: SweepSettings,
}

/// The paper's Table III (percent), rows none, LTS, ITP, JNST; columns in
/// [`Metric::ALL`]'s order (Img L2, RP L2, θ-G, ITP L2, ST-H).
pub const PAPER: [(&str, [f64; 5]); 4] = [
    ("none", [10.59, 10.79, 1.25, 0.39, 0.55]),
    ("lts", [9.18, 9.34, 0.43, 0.09, 0.19]),
    ("itp", [7.97, 8.11, 0.17, 0.11, 0.12]),
    ("jnst", [9.58, 9.74, 0.16, 0.12, 0.12]),
];

/// The paper's value for `planner` and `metric`, percent.
pub fn paper_value(planner: &str, metric: &str) -> Option<f64> {
    let column = Metric::ALL.iter().position(|m| m.name() == metric)?;
    PAPER.iter().find(|(p, _)| *p == planner).map(|(_, row)| row[column])
}

/// What a cell means (also written into the outputs).
pub const DEFINITION: &str = "percentage of the edges a local planner passes between free nodes \
(colliding nodes pruned by mask overlap) that the gold standard (joint-space interpolation at 1 degree \
on the true geometry) finds unsafe";

/// One cell of the table.
#[derive(Debug, serde::Serialize)]
pub struct Cell {
    /// The local planner (row).
    pub local_planner: String,
    /// The metric (column).
    pub metric: String,
    /// Ours, percent.
    pub unsafe_pct: f64,
    /// The paper's, percent (none for a planner the paper does not list).
    pub paper_pct: Option<f64>,
    /// Edges between free nodes the planner passed.
    pub passed: usize,
    /// Of those, the ones the gold standard finds unsafe.
    pub unsafe_passed: usize,
    /// Edges between free nodes.
    pub candidate_edges: usize,
    /// Bad edges left as a percentage of all edges between free nodes.
    pub unsafe_of_candidates_pct: f64,
    /// Safe edges rejected as a percentage of the safe edges between free nodes.
    pub safe_rejected_pct: f64,
}

/// The table and the roadmaps behind it.
#[derive(Debug, serde::Serialize)]
pub struct Report {
    /// The scenario's name.
    pub scenario: String,
    /// Roadmap nodes per metric.
    pub samples: usize,
    /// Seed of the roadmaps' frames.
    pub seed: u64,
    /// Neighbours per node.
    pub k: usize,
    /// The gold standard's step, degrees.
    pub gold_step_deg: f64,
    /// What a cell means ([`DEFINITION`]).
    pub definition: &'static str,
    /// The cells, row by row.
    pub cells: Vec<Cell>,
    /// One roadmap per metric.
    pub graphs: Vec<GraphTally>,
    /// Time of the whole table, milliseconds.
    pub total_ms: f64,
}

/// Measures the table (see the [module docs](self)).
pub fn run(args: &Options, progress: &dyn Progress) -> Result<Report, EvalError> {
    ensure(args.k > 0, "k", "must be at least 1")?;
    ensure(args.samples >= 2, "samples", "must be at least 2")?;
    ensure(!args.metrics.is_empty(), "metrics", "none given")?;
    check_planners(&args.local_planners)?;
    let started = Instant::now();
    let sim = Simulator::new(args.scenario.clone())?;
    if sim.obstacles().is_empty() {
        return Err(EvalError::NoObstacles { scenario: sim.scenario().name.clone() });
    }
    let mut graphs = Vec::with_capacity(args.metrics.len());
    for &metric in &args.metrics {
        graphs.push(tally(progress, &sim, args.samples, args.seed, metric, args.k, &args.local_planners, args.sweep)?);
    }
    Ok(Report {
        scenario: sim.scenario().name.clone(),
        samples: args.samples,
        seed: args.seed,
        k: args.k,
        gold_step_deg: 1.0,
        definition: DEFINITION,
        cells: cells(&graphs, &args.local_planners),
        graphs,
        total_ms: elapsed_ms(started),
    })
}

fn cells(graphs: &[GraphTally], planners: &[String]) -> Vec<Cell> {
    let mut out = Vec::new();
    for name in planners {
        for g in graphs {
            let Some(p) = g.planner(name) else { continue };
            let safe = g.candidate_edges - g.unsafe_candidates;
            out.push(Cell {
                local_planner: name.clone(),
                metric: g.metric.clone(),
                unsafe_pct: 100.0 * p.unsafe_fraction,
                paper_pct: paper_value(name, &g.metric),
                passed: p.passed,
                unsafe_passed: p.unsafe_passed,
                candidate_edges: g.candidate_edges,
                unsafe_of_candidates_pct: 100.0 * p.unsafe_of_candidates,
                safe_rejected_pct: if safe == 0 { 0.0 } else { 100.0 * p.safe_rejected as f64 / safe as f64 },
            });
        }
    }
    out
}

/// A markdown table into `s`: a row per local planner, a column per metric, each cell
/// `cell` of that planner's and metric's result (`–` where there is none).
fn planner_metric_table(
    s: &mut String,
    r: &Report,
    planners: &[String],
    metrics: &[&str],
    cell: impl Fn(&Cell) -> String,
) {
    let _ = writeln!(s, "| local planner | {} |", metrics.join(" | "));
    let _ = writeln!(s, "|---|{}", "---|".repeat(metrics.len()));
    for name in planners {
        let mut row = format!("| {name} |");
        for m in metrics {
            match r.cells.iter().find(|c| &c.local_planner == name && c.metric == *m) {
                Some(c) => {
                    let _ = write!(row, " {} |", cell(c));
                }
                None => row.push_str(" – |"),
            }
        }
        let _ = writeln!(s, "{row}");
    }
}

/// The table as markdown: the cells beside the paper's, the safe edges rejected, and the
/// roadmaps; a row per local planner of `planners`.
pub fn markdown(r: &Report, planners: &[String]) -> String {
    let mut s = String::new();
    let metrics: Vec<&str> = r.graphs.iter().map(|g| g.metric.as_str()).collect();
    let _ = writeln!(
        s,
        "Table III, {}: {} nodes per metric, k = {}, seed {}, gold standard at {}°.\n",
        r.scenario, r.samples, r.k, r.seed, r.gold_step_deg
    );
    let _ = writeln!(s, "Each cell: ours % (paper %), the {DEFINITION}.\n");
    planner_metric_table(&mut s, r, planners, &metrics, |c| {
        let paper = c.paper_pct.map_or_else(|| "–".to_owned(), |p| format!("{p:.2}"));
        format!("{:.2} ({paper})", c.unsafe_pct)
    });
    let _ = writeln!(s, "\nSafe edges rejected (% of the safe edges between free nodes; the paper gives none):\n");
    planner_metric_table(&mut s, r, planners, &metrics, |c| format!("{:.2}", c.safe_rejected_pct));
    let _ = writeln!(s, "\n| metric | nodes | colliding nodes | missed collisions | graph edges | edges between free nodes | unsafe among them | time (s) |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for g in &r.graphs {
        let secs: f64 = g.timings_ms.values().sum::<f64>() + g.planners.iter().map(|p| p.judge_ms).sum::<f64>();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} ({:.2} %) | {:.1} |",
            g.metric,
            g.nodes,
            g.colliding_nodes,
            g.missed_collisions,
            g.edges,
            g.candidate_edges,
            g.unsafe_candidates,
            if g.candidate_edges == 0 { 0.0 } else { 100.0 * g.unsafe_candidates as f64 / g.candidate_edges as f64 },
            secs / 1e3
        );
    }
    let _ = writeln!(s, "\nTotal time {:.1} s.", r.total_ms / 1e3);
    s
}

/// The cells as CSV (no timings: the same seed gives the same file).
pub fn csv(r: &Report) -> String {
    let mut s = String::from(
        "local_planner,metric,samples,seed,unsafe_pct,paper_pct,passed,unsafe_passed,candidate_edges,unsafe_of_candidates_pct,safe_rejected_pct\n",
    );
    for c in &r.cells {
        let _ = writeln!(
            s,
            "{},{},{},{},{:.4},{},{},{},{},{:.4},{:.4}",
            c.local_planner,
            c.metric,
            r.samples,
            r.seed,
            c.unsafe_pct,
            c.paper_pct.map_or_else(String::new, |p| format!("{p:.2}")),
            c.passed,
            c.unsafe_passed,
            c.candidate_edges,
            c.unsafe_of_candidates_pct,
            c.safe_rejected_pct
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::edges::PlannerTally;
    use std::collections::BTreeMap;

    #[test]
    fn a_cell_is_the_unsafe_share_of_the_passed_edges_beside_the_papers() {
        // 200 edges between free nodes, 20 unsafe; LTS passes 150 of them, 6 unsafe, and
        // rejects 36 of the 180 safe ones.
        let graph = GraphTally {
            metric: "img-l2".into(),
            nodes: 500,
            seed: 3,
            edges: 260,
            colliding_nodes: 40,
            missed_collisions: 0,
            candidate_edges: 200,
            unsafe_candidates: 20,
            planners: vec![PlannerTally {
                local_planner: "lts".into(),
                passed: 150,
                unsafe_passed: 6,
                safe_rejected: 36,
                unsafe_fraction: 6.0 / 150.0,
                unsafe_of_candidates: 6.0 / 200.0,
                judge_ms: 0.0,
            }],
            timings_ms: BTreeMap::new(),
        };
        let planners = ["lts".to_string(), "jnst".to_string()];
        let cells = cells(std::slice::from_ref(&graph), &planners);
        assert_eq!(cells.len(), 1, "jnst was not run: no cell");
        let c = &cells[0];
        assert!((c.unsafe_pct - 4.0).abs() < 1e-12);
        assert_eq!(c.paper_pct, Some(9.18));
        assert!((c.unsafe_of_candidates_pct - 3.0).abs() < 1e-12);
        assert!((c.safe_rejected_pct - 20.0).abs() < 1e-12);
        assert_eq!(paper_value("gold", "img-l2"), None);
        assert_eq!(paper_value("jnst", "st-hausdorff"), Some(0.12));
        let report = Report {
            scenario: "planar3".into(),
            samples: 500,
            seed: 3,
            k: 10,
            gold_step_deg: 1.0,
            definition: DEFINITION,
            cells,
            graphs: vec![graph],
            total_ms: 0.0,
        };
        let md = markdown(&report, &planners);
        assert!(md.contains("| lts | 4.00 (9.18) |"), "{md}");
        assert!(md.contains("| jnst | – |"), "{md}");
        assert!(md.contains("| img-l2 | 500 | 40 | 0 | 260 | 200 | 20 (10.00 %) |"), "{md}");
        assert_eq!(csv(&report).lines().nth(1), Some("lts,img-l2,500,3,4.0000,9.18,150,6,200,3.0000,20.0000"));
    }
}
