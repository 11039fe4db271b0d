//! `vrm eval density`: the paper's Fig. "Empirical analysis of metrics and local
//! planners": the fraction of unsafe edges left against the number of samples, per
//! metric without a local planner (its panel a) and per local planner under each metric
//! (its panel b is ST-H), averaged over seeds. Writes `density.csv` (every run),
//! `density_mean.csv` (the means that are plotted), `density_none.png` and
//! `density_<metric>.png`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use vrm_core::features::Metric;
use vrm_pipeline::elapsed_ms;
use vrm_sim::{Scenario, Simulator};

use super::edges::{check_planners, tally, GraphTally};
use super::plot::{line_plot, Series};
use super::table3::write_file;
use crate::cmd::plan::SweepArgs;
use crate::cmd::Context;
use crate::output::{print_json, print_line};

/// Arguments of `vrm eval density`.
#[derive(Debug, clap::Args)]
pub struct DensityArgs {
    /// Roadmap sizes (simulated frame sets).
    #[arg(long, value_delimiter = ',', default_value = "1000,2000,5000,10000,20000")]
    pub samples: Vec<usize>,
    /// Seeds per size: `--seed`, `--seed + 1`, ...; the plotted value is their mean.
    #[arg(long, default_value_t = 1)]
    pub seeds: u64,
    /// The first seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A built-in scenario or a scenario file.
    #[arg(long, default_value = "planar3")]
    pub scenario: String,
    /// Neighbours per node.
    #[arg(long, default_value_t = 10)]
    pub k: usize,
    /// The metrics.
    #[arg(long, value_delimiter = ',', default_value = "img-l2,rp-l2,joint,itp-l2,st-hausdorff")]
    pub metrics: Vec<Metric>,
    /// The local planners: none, lts, itp, jnst, vitp, jseg, gold; and vitp-each-view (no veto
    /// across views) or vitp-veto-all (a veto for every reason), to measure visual ITP's veto.
    #[arg(long, value_delimiter = ',', default_value = "none,lts,itp,jnst")]
    pub local_planners: Vec<String>,
    #[command(flatten)]
    pub sweep: SweepArgs,
    /// Folder for the CSV files and plots (created if missing).
    #[arg(long, default_value = "density")]
    pub out: PathBuf,
    /// Print the means as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// The mean over seeds of one (metric, local planner, samples).
#[derive(Debug, serde::Serialize)]
struct Mean {
    metric: String,
    local_planner: String,
    samples: usize,
    seeds: u64,
    /// Mean over seeds of the percentage of passed edges that are unsafe.
    unsafe_pct: f64,
    /// Smallest and largest over seeds.
    min_pct: f64,
    max_pct: f64,
}

#[derive(Debug, serde::Serialize)]
struct Report {
    scenario: String,
    k: usize,
    means: Vec<Mean>,
    runs: Vec<GraphTally>,
    plots: Vec<String>,
    total_ms: f64,
}

/// Runs `vrm eval density`.
pub fn run(ctx: &Context, args: &DensityArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.k > 0, "--k must be at least 1");
    anyhow::ensure!(args.seeds > 0, "--seeds must be at least 1");
    anyhow::ensure!(args.samples.iter().all(|&n| n >= 2), "--samples: every size must be at least 2");
    anyhow::ensure!(!args.samples.is_empty() && !args.metrics.is_empty(), "--samples and --metrics must not be empty");
    check_planners(&args.local_planners)?;
    let started = Instant::now();
    let sim = Simulator::new(Scenario::resolve(&args.scenario)?)?;
    anyhow::ensure!(!sim.obstacles().is_empty(), "scenario {}: has no obstacles", sim.scenario().name);
    let sweep = args.sweep.settings()?;
    let mut sizes = args.samples.clone();
    sizes.sort_unstable();
    sizes.dedup();
    let mut runs = Vec::new();
    for &n in &sizes {
        for s in 0..args.seeds {
            for &metric in &args.metrics {
                let seed = args.seed + s;
                runs.push(tally(ctx.quiet, &sim, n, seed, metric, args.k, &args.local_planners, sweep)?);
            }
        }
    }
    let means = means(&runs, args.seeds);
    std::fs::create_dir_all(&args.out).map_err(|e| anyhow::anyhow!("creating {}: {e}", args.out.display()))?;
    write_file(&args.out.join("density.csv"), runs_csv(&runs).as_bytes())?;
    write_file(&args.out.join("density_mean.csv"), means_csv(&means).as_bytes())?;
    let mut plots = Vec::new();
    let size = (900, 600);
    let title_of = |what: &str| format!("{}: unsafe edges left, {what} ({} seed(s))", sim.scenario().name, args.seeds);
    if args.local_planners.iter().any(|p| p == "none") {
        let series: Vec<Series> = args
            .metrics
            .iter()
            .map(|m| Series { name: m.to_string(), points: points(&means, m.name(), "none") })
            .collect();
        let path = args.out.join("density_none.png");
        line_plot(&path, size, &title_of("no local planner"), "samples (log)", "unsafe edges left (%)", &series)?;
        plots.push(path.display().to_string());
    }
    for m in &args.metrics {
        let series: Vec<Series> = args
            .local_planners
            .iter()
            .map(|p| Series { name: p.clone(), points: points(&means, m.name(), p) })
            .collect();
        let path = args.out.join(format!("density_{m}.png"));
        line_plot(&path, size, &title_of(&format!("{m} metric")), "samples (log)", "unsafe edges left (%)", &series)?;
        plots.push(path.display().to_string());
    }
    let report =
        Report { scenario: sim.scenario().name.clone(), k: args.k, means, runs, plots, total_ms: elapsed_ms(started) };
    if args.json {
        return print_json(&report);
    }
    print_line(&format!("{:<14} {:<6} {:>8} {:>10}", "metric", "lp", "samples", "unsafe %"))?;
    for m in &report.means {
        print_line(&format!("{:<14} {:<6} {:>8} {:>10.3}", m.metric, m.local_planner, m.samples, m.unsafe_pct))?;
    }
    print_line(&format!("plots: {}", report.plots.join(", ")))
}

fn means(runs: &[GraphTally], seeds: u64) -> Vec<Mean> {
    let mut groups: BTreeMap<(String, String, usize), Vec<f64>> = BTreeMap::new();
    for g in runs {
        for p in &g.planners {
            groups
                .entry((g.metric.clone(), p.local_planner.clone(), g.nodes))
                .or_default()
                .push(100.0 * p.unsafe_fraction);
        }
    }
    groups
        .into_iter()
        .map(|((metric, local_planner, samples), v)| Mean {
            metric,
            local_planner,
            samples,
            seeds,
            unsafe_pct: v.iter().sum::<f64>() / v.len() as f64,
            min_pct: v.iter().copied().fold(f64::INFINITY, f64::min),
            max_pct: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        })
        .collect()
}

fn points(means: &[Mean], metric: &str, planner: &str) -> Vec<(f64, f64)> {
    means
        .iter()
        .filter(|m| m.metric == metric && m.local_planner == planner)
        .map(|m| (m.samples as f64, m.unsafe_pct))
        .collect()
}

fn runs_csv(runs: &[GraphTally]) -> String {
    let mut s = String::from(
        "metric,local_planner,samples,seed,unsafe_pct,passed,unsafe_passed,candidate_edges,unsafe_candidates\n",
    );
    for g in runs {
        for p in &g.planners {
            let _ = writeln!(
                s,
                "{},{},{},{},{:.4},{},{},{},{}",
                g.metric,
                p.local_planner,
                g.nodes,
                g.seed,
                100.0 * p.unsafe_fraction,
                p.passed,
                p.unsafe_passed,
                g.candidate_edges,
                g.unsafe_candidates
            );
        }
    }
    s
}

fn means_csv(means: &[Mean]) -> String {
    let mut s = String::from("metric,local_planner,samples,seeds,unsafe_pct,min_pct,max_pct\n");
    for m in means {
        let _ = writeln!(
            s,
            "{},{},{},{},{:.4},{:.4},{:.4}",
            m.metric, m.local_planner, m.samples, m.seeds, m.unsafe_pct, m.min_pct, m.max_pct
        );
    }
    s
}
