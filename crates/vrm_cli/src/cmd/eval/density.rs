//! `vrm eval density`: the paper's samples figure ([`vrm_eval::density`]). Writes
//! `density.csv` (every run), `density_mean.csv` (the means that are plotted),
//! `density_none.png` and `density_<metric>.png`.

use std::path::PathBuf;

use anyhow::Context as _;
use vrm_core::features::Metric;
use vrm_eval::density::{means_csv, points, runs_csv, Mean, Options};
use vrm_eval::edges::GraphTally;
use vrm_sim::Scenario;

use super::plot::{line_plot, Series};
use super::write_file;
use crate::cmd::plan::{local_planner_help, local_planner_long_help, SweepArgs};
use crate::cmd::Context;
use crate::output::{print_json, print_line};
use crate::progress::EvalProgress;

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
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "none,lts,itp,jnst",
        help = local_planner_help("The local planners", &vrm_eval::edges::VARIANTS),
        long_help = local_planner_long_help("The local planners", &vrm_eval::edges::VARIANTS)
    )]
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

/// The report as `--json` prints it: the experiment's, with the plots written.
#[derive(serde::Serialize)]
struct Printed<'a> {
    scenario: &'a str,
    k: usize,
    means: &'a [Mean],
    runs: &'a [GraphTally],
    plots: Vec<String>,
    total_ms: f64,
}

/// Runs `vrm eval density`.
pub fn run(ctx: &Context, args: &DensityArgs) -> anyhow::Result<()> {
    let options = Options {
        scenario: Scenario::resolve(&args.scenario)?,
        samples: args.samples.clone(),
        seeds: args.seeds,
        seed: args.seed,
        k: args.k,
        metrics: args.metrics.clone(),
        local_planners: args.local_planners.clone(),
        sweep: args.sweep.settings()?,
    };
    let report = vrm_eval::density::run(&options, &EvalProgress::new(ctx.quiet)).map_err(super::with_flags)?;
    let means = &report.means;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    write_file(&args.out.join("density.csv"), runs_csv(&report.runs).as_bytes())?;
    write_file(&args.out.join("density_mean.csv"), means_csv(means).as_bytes())?;
    let mut plots = Vec::new();
    let size = (900, 600);
    let title_of = |what: &str| format!("{}: unsafe edges left, {what} ({} seed(s))", report.scenario, args.seeds);
    if args.local_planners.iter().any(|p| p == "none") {
        let series: Vec<Series> = args
            .metrics
            .iter()
            .map(|m| Series { name: m.to_string(), points: points(means, m.name(), "none") })
            .collect();
        let path = args.out.join("density_none.png");
        line_plot(&path, size, &title_of("no local planner"), "samples (log)", "unsafe edges left (%)", &series)?;
        plots.push(path.display().to_string());
    }
    for m in &args.metrics {
        let series: Vec<Series> = args
            .local_planners
            .iter()
            .map(|p| Series { name: p.clone(), points: points(means, m.name(), p) })
            .collect();
        let path = args.out.join(format!("density_{m}.png"));
        line_plot(&path, size, &title_of(&format!("{m} metric")), "samples (log)", "unsafe edges left (%)", &series)?;
        plots.push(path.display().to_string());
    }
    if args.json {
        return print_json(&Printed {
            scenario: &report.scenario,
            k: report.k,
            means,
            runs: &report.runs,
            plots,
            total_ms: report.total_ms,
        });
    }
    print_line(&format!("{:<14} {:<6} {:>8} {:>10}", "metric", "lp", "samples", "unsafe %"))?;
    for m in means {
        print_line(&format!("{:<14} {:<6} {:>8} {:>10.3}", m.metric, m.local_planner, m.samples, m.unsafe_pct))?;
    }
    print_line(&format!("plots: {}", plots.join(", ")))
}
