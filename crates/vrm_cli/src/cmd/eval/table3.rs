//! `vrm eval table3`: the paper's Table III ([`vrm_eval::table3`]), printed as markdown (or
//! JSON) and written as markdown, CSV and JSON with the paper's values beside ours.

use std::path::PathBuf;

use anyhow::Context as _;
use vrm_core::features::Metric;
use vrm_eval::table3::{csv, markdown, Options};
use vrm_sim::Scenario;

use super::write_file;
use crate::cmd::plan::{local_planner_help, local_planner_long_help, SweepArgs};
use crate::cmd::Context;
use crate::output::{print_json, print_line};
use crate::progress::EvalProgress;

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
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "none,lts,itp,jnst,gold",
        help = local_planner_help("The local planners (rows)", &vrm_eval::edges::VARIANTS),
        long_help = local_planner_long_help("The local planners (rows)", &vrm_eval::edges::VARIANTS)
    )]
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

/// Runs `vrm eval table3`.
pub fn run(ctx: &Context, args: &Table3Args) -> anyhow::Result<()> {
    let options = Options {
        scenario: Scenario::resolve(&args.scenario)?,
        samples: args.samples,
        seed: args.seed,
        k: args.k,
        metrics: args.metrics.clone(),
        local_planners: args.local_planners.clone(),
        sweep: args.sweep.settings()?,
    };
    let report = vrm_eval::table3::run(&options, &EvalProgress::new(ctx.quiet)).map_err(super::with_flags)?;
    let markdown = markdown(&report, &args.local_planners);
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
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
