//! `vrm eval torus`: the paper's Fig. 1 on the planar 2-link arm ([`vrm_eval::torus`]).
//! Writes torus.json, torus.csv, a scree plot per metric and the Isomap embedding as CSV,
//! PLY and PNG scatter plots coloured by each joint, and optionally an `.rrd`.

use std::path::PathBuf;

use anyhow::Context as _;
use vrm_core::features::Metric;
use vrm_eval::torus::{angle_hue, embedding_csv, embedding_ply, hue_rgb, Embedding, MetricResult, Options, Report};
use vrm_sim::Scenario;

use super::plot::{bar_plot, scatter_plot};
use super::write_file;
use crate::cmd::Context;
use crate::output::{print_json, print_line};
use crate::progress::EvalProgress;

/// Arguments of `vrm eval torus`.
#[derive(Debug, clap::Args)]
pub struct TorusArgs {
    /// Roadmap nodes (simulated frame sets).
    #[arg(long, default_value_t = 2000)]
    pub samples: usize,
    /// Seed of the roadmap's frames.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A built-in scenario or a scenario file with a 2-joint arm of fully rotating joints.
    #[arg(long, default_value = "planar2")]
    pub scenario: String,
    /// Neighbours per node.
    #[arg(long, default_value_t = 10)]
    pub k: usize,
    /// The metrics to correlate.
    #[arg(long, value_delimiter = ',', default_value = "img-l2,rp-l2,joint,itp-l2,st-hausdorff")]
    pub metrics: Vec<Metric>,
    /// The metric of the Isomap embedding.
    #[arg(long, default_value = "img-l2")]
    pub isomap_metric: Metric,
    /// Nodes embedded by Isomap (evenly spaced; geodesics on the whole graph).
    #[arg(long, default_value_t = 2000)]
    pub isomap_nodes: usize,
    /// Source nodes of the correlation (every other node is a target).
    #[arg(long, default_value_t = 40)]
    pub sources: usize,
    /// Cells per joint of the grid the workspace-induced geodesics are computed on.
    #[arg(long, default_value_t = 96)]
    pub grid: usize,
    /// Folder for torus.json, torus.csv, the scree plots and the embedding.
    #[arg(long, default_value = "torus")]
    pub out: PathBuf,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub rerun: vrm_rerun::RerunOutput,
}

/// One metric as torus.json has it: the experiment's, with its scree plot's file.
#[derive(serde::Serialize)]
struct PrintedMetric<'a> {
    #[serde(flatten)]
    result: &'a MetricResult,
    scree_png: String,
}

/// torus.json: the experiment's report with the files written.
#[derive(serde::Serialize)]
struct Printed<'a> {
    scenario: &'a str,
    samples: usize,
    seed: u64,
    k: usize,
    metrics: Vec<PrintedMetric<'a>>,
    isomap_metric: &'a str,
    isomap_nodes: usize,
    isomap_variance: [f64; 3],
    outputs: Vec<String>,
    total_ms: f64,
}

/// Runs `vrm eval torus`.
pub fn run(ctx: &Context, args: &TorusArgs) -> anyhow::Result<()> {
    let options = Options {
        scenario: Scenario::resolve(&args.scenario)?,
        samples: args.samples,
        seed: args.seed,
        k: args.k,
        metrics: args.metrics.clone(),
        isomap_metric: args.isomap_metric,
        isomap_nodes: args.isomap_nodes,
        sources: args.sources,
        grid: args.grid,
    };
    let (report, embedding) =
        vrm_eval::torus::run(&options, &EvalProgress::new(ctx.quiet)).map_err(super::with_flags)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let mut metrics = Vec::with_capacity(report.metrics.len());
    for m in &report.metrics {
        let png = args.out.join(format!("scree_{}.png", m.metric));
        if !m.scree.is_empty() {
            bar_plot(
                &png,
                (700, 450),
                &format!(
                    "{}: local-PCA scree, {} (estimated DOF {})",
                    report.scenario,
                    m.metric,
                    m.estimated_dof.unwrap_or(0)
                ),
                "dimension d",
                "residual variance r(d)",
                &m.scree,
                m.estimated_dof,
            )?;
        }
        metrics.push(PrintedMetric { result: m, scree_png: png.display().to_string() });
    }
    let outputs = write_embedding(args, &report, &embedding)?;
    if let Some(rec) = args.rerun.open("vrm eval torus")? {
        let positions: Vec<[f32; 3]> =
            embedding.coords.iter().map(|c| [c[0] as f32, c[1] as f32, c[2] as f32]).collect();
        let colors: Vec<vrm_rerun::rerun::Color> = embedding
            .joints
            .iter()
            .map(|q| {
                let [r, g, b] = hue_rgb(angle_hue(q[0]));
                vrm_rerun::rerun::Color::from_rgb(r, g, b)
            })
            .collect();
        rec.log_static(
            "isomap/nodes",
            &vrm_rerun::rerun::Points3D::new(positions)
                .with_colors(colors)
                .with_radii([vrm_rerun::rerun::Radius::new_ui_points(2.5)]),
        )?;
        rec.flush_blocking()?;
        rec.finalize_deferred_sinks();
    }
    let printed = Printed {
        scenario: &report.scenario,
        samples: report.samples,
        seed: report.seed,
        k: report.k,
        metrics,
        isomap_metric: &report.isomap_metric,
        isomap_nodes: report.isomap_nodes,
        isomap_variance: report.isomap_variance,
        outputs,
        total_ms: report.total_ms,
    };
    write_file(&args.out.join("torus.json"), serde_json::to_string_pretty(&printed)?.as_bytes())?;
    write_file(&args.out.join("torus.csv"), vrm_eval::torus::csv(&report).as_bytes())?;
    if args.json {
        return print_json(&printed);
    }
    print_line(&format!("{}: {} nodes, k = {}, seed {}", report.scenario, report.samples, report.k, report.seed))?;
    print_line("metric         Spearman (workspace-induced)  Spearman (flat torus)  DOF")?;
    for m in &report.metrics {
        print_line(&format!(
            "{:<14} {:>28.4}  {:>21.4}  {}",
            m.metric,
            m.spearman_induced,
            m.spearman_flat,
            m.estimated_dof.map_or_else(|| "-".to_owned(), |d| d.to_string())
        ))?;
    }
    print_line(&format!(
        "Isomap ({}, {} nodes): variance in 3 components {:.3} {:.3} {:.3}; outputs in {}",
        report.isomap_metric,
        report.isomap_nodes,
        report.isomap_variance[0],
        report.isomap_variance[1],
        report.isomap_variance[2],
        args.out.display()
    ))
}

/// Writes the embedding as CSV, PLY and four scatter plots; returns the files.
fn write_embedding(args: &TorusArgs, report: &Report, e: &Embedding) -> anyhow::Result<Vec<String>> {
    let mut out = Vec::new();
    let path = args.out.join("isomap.csv");
    write_file(&path, embedding_csv(e).as_bytes())?;
    out.push(path.display().to_string());
    let path = args.out.join("isomap.ply");
    write_file(&path, embedding_ply(report, e).as_bytes())?;
    out.push(path.display().to_string());
    for (j, name) in [(0usize, "theta1"), (1, "theta2")] {
        let hue: Vec<f64> = e.joints.iter().map(|q| angle_hue(q[j])).collect();
        for (a, b, axes) in [(0usize, 1usize, ("Isomap 1", "Isomap 2")), (0, 2, ("Isomap 1", "Isomap 3"))] {
            let points: Vec<(f64, f64)> = e.coords.iter().map(|c| (c[a], c[b])).collect();
            let path = args.out.join(format!("isomap_{}{}_{name}.png", a + 1, b + 1));
            scatter_plot(
                &path,
                (700, 650),
                &format!("{} Isomap ({}), coloured by {name}", report.scenario, args.isomap_metric),
                axes,
                &points,
                &hue,
            )?;
            out.push(path.display().to_string());
        }
    }
    Ok(out)
}
