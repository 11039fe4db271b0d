//! `vrm eval table3`: the paper's Table III. The planar 3-link arm among its obstacles,
//! a roadmap of `--samples` simulated images per metric (the same frames for every
//! metric), colliding nodes pruned by mask overlap, and every edge between free nodes
//! judged by each local planner; a cell is the percentage of the edges a local planner
//! passes (the edges that remain after pruning) that the gold standard (joint-space
//! interpolation at 1° on the true geometry) finds unsafe. Printed as markdown (or JSON)
//! and written as markdown, CSV and JSON with the paper's values beside ours.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use vrm_core::features::Metric;
use vrm_pipeline::elapsed_ms;
use vrm_sim::{Scenario, Simulator};

use super::edges::{check_planners, tally, GraphTally};
use crate::cmd::plan::SweepArgs;
use crate::cmd::Context;
use crate::output::{print_json, print_line};

/// Arguments of `vrm eval table3`.
#[derive(Debug, clap::Args)]
pub struct Table3Args {
    /// Roadmap nodes (simulated frame sets) per metric; the paper's 20,000.
    #[arg(long, default_value_t = 20_000)]
    pub samples: usize,
    /// Seed of the roadmap's frames (the same frames for every metric).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A built-in scenario or a scenario file (the paper's arm: planar3).
    #[arg(long, default_value = "planar3")]
    pub scenario: String,
    /// Neighbours per node.
    #[arg(long, default_value_t = 10)]
    pub k: usize,
    /// The metrics (columns).
    #[arg(long, value_delimiter = ',', default_value = "img-l2,rp-l2,joint,itp-l2,st-hausdorff")]
    pub metrics: Vec<Metric>,
    /// The local planners (rows): none, lts, itp, jnst, vitp, jseg, vitp-each-view, vitp-veto-all
    /// (see `vrm eval density`), and `gold`, the gold standard itself (it leaves none).
    #[arg(long, value_delimiter = ',', default_value = "none,lts,itp,jnst,gold")]
    pub local_planners: Vec<String>,
    #[command(flatten)]
    pub sweep: SweepArgs,
    /// Write table3.md, table3.csv and table3.json into this folder (created if missing).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the report as one JSON object instead of the markdown table.
    #[arg(long)]
    pub json: bool,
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
struct Cell {
    local_planner: String,
    metric: String,
    /// Ours, percent.
    unsafe_pct: f64,
    /// The paper's, percent (none for a planner the paper does not list).
    paper_pct: Option<f64>,
    passed: usize,
    unsafe_passed: usize,
    candidate_edges: usize,
    /// Bad edges left as a percentage of all edges between free nodes.
    unsafe_of_candidates_pct: f64,
    /// Safe edges rejected as a percentage of the safe edges between free nodes.
    safe_rejected_pct: f64,
}

#[derive(Debug, serde::Serialize)]
struct Report {
    scenario: String,
    samples: usize,
    seed: u64,
    k: usize,
    gold_step_deg: f64,
    definition: &'static str,
    cells: Vec<Cell>,
    graphs: Vec<GraphTally>,
    total_ms: f64,
}

/// Runs `vrm eval table3`.
pub fn run(ctx: &Context, args: &Table3Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.k > 0, "--k must be at least 1");
    anyhow::ensure!(args.samples >= 2, "--samples must be at least 2");
    anyhow::ensure!(!args.metrics.is_empty(), "--metrics: none given");
    check_planners(&args.local_planners)?;
    let started = Instant::now();
    let sim = Simulator::new(Scenario::resolve(&args.scenario)?)?;
    anyhow::ensure!(!sim.obstacles().is_empty(), "scenario {}: has no obstacles", sim.scenario().name);
    let sweep = args.sweep.settings()?;
    let mut graphs = Vec::with_capacity(args.metrics.len());
    for &metric in &args.metrics {
        graphs.push(tally(ctx.quiet, &sim, args.samples, args.seed, metric, args.k, &args.local_planners, sweep)?);
    }
    let report = Report {
        scenario: sim.scenario().name.clone(),
        samples: args.samples,
        seed: args.seed,
        k: args.k,
        gold_step_deg: 1.0,
        definition: DEFINITION,
        cells: cells(&graphs, &args.local_planners),
        graphs,
        total_ms: elapsed_ms(started),
    };
    let markdown = markdown(&report, &args.local_planners);
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("creating {}: {e}", dir.display()))?;
        write_file(&dir.join("table3.md"), markdown.as_bytes())?;
        write_file(&dir.join("table3.csv"), csv(&report).as_bytes())?;
        let json = serde_json::to_string_pretty(&report)?;
        write_file(&dir.join("table3.json"), json.as_bytes())?;
    }
    if args.json {
        return print_json(&report);
    }
    print_line(markdown.trim_end())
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

fn markdown(r: &Report, planners: &[String]) -> String {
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
fn csv(r: &Report) -> String {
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

/// Writes `bytes` to `path` atomically.
pub fn write_file(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut file = crate::output::AtomicFile::create(path)?;
    file.writer().write_all(bytes).map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
    file.commit()
}
