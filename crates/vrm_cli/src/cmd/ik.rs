//! `vrm ik`: visual inverse kinematics — locate each query frame set on the roadmap:
//! its nearest nodes, their interpolation weights on the local chart, and (when the
//! nodes have joints) the estimated joints.

use std::path::PathBuf;

use anyhow::Context as _;
use vrm_pipeline::{McapSource, Observers, PlanService, ServiceOptions};

use crate::cmd::source::RecordingArgs;
use crate::cmd::Context;
use crate::output::{print_json, print_line};

/// Arguments of `vrm ik`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The roadmap file (from `vrm build`).
    pub roadmap: PathBuf,
    /// The query recording: one or more frame sets with the roadmap's cameras.
    pub queries: PathBuf,
    /// Nearest nodes reported with their weights (and averaged when no local chart can be
    /// fitted; the chart itself is fitted on the 60 nearest).
    #[arg(long, default_value_t = 6)]
    pub k: usize,
    #[command(flatten)]
    pub source: RecordingArgs,
    /// One JSON object per query, one per line.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub rerun: vrm_rerun::RerunOutput,
}

/// Runs `vrm ik`.
pub fn run(_ctx: &Context, args: &Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.k > 0, "--k must be at least 1");
    let mut observers = Observers::new();
    let rerun = vrm_rerun::RerunObserver::attach(&args.rerun, "vrm ik", false, &mut observers)?;
    let service = PlanService::open(&args.roadmap, ServiceOptions::default())
        .with_context(|| format!("{}: the roadmap cannot locate poses", args.roadmap.display()))?
        .with_observers(observers);
    // Decoded at the roadmap's working sizes; each camera's images at the roadmap camera's size.
    let ingest = args.source.ingest_options()?;
    let ingest = service.with_state(|s| crate::cmd::source::roadmap_queries(ingest, s.roadmap()));
    let frames = McapSource::read_all(&args.queries, ingest)?;
    anyhow::ensure!(!frames.is_empty(), "{}: no complete query frame set", args.queries.display());
    let located = service.locate(&frames, args.k, &args.queries.display().to_string())?;
    if let Some(rerun) = rerun {
        rerun.finish()?;
    }
    for result in &located {
        if args.json {
            print_json(result)?;
            continue;
        }
        let near: Vec<String> = result.neighbors.iter().map(|n| format!("{}:{:.2}", n.node, n.weight)).collect();
        let joints = result.joints.as_ref().map_or_else(
            || "no joints".to_string(),
            |j| {
                let deg: Vec<String> =
                    j.names.iter().zip(&j.positions).map(|(n, p)| format!("{n}={:.1}°", p.to_degrees())).collect();
                deg.join(" ")
            },
        );
        let error = result.max_error_deg.map_or_else(String::new, |e| format!("  (max error {e:.2}°)"));
        let from = match result.joints_from {
            Some(vrm_core::ik::JointsSource::Chart) => " on the local chart",
            Some(vrm_core::ik::JointsSource::Neighbors) => " from the nearest nodes",
            None => "",
        };
        print_line(&format!(
            "query {} at {} ns: {joints}{from}{error}  nodes {}",
            result.query,
            result.time_ns,
            near.join(" ")
        ))?;
    }
    Ok(())
}
