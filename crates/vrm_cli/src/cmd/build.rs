//! `vrm build`: a Visual Roadmap from a recording — frame sets, background subtraction,
//! the chosen metric's features, the symmetric k-NN graph, the estimated DOF — saved as
//! a roadmap file.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context as _;
use vrm_core::features::{Metric, ProjectionKind, RpConfig};
use vrm_core::preprocess::{PreprocessConfig, Preprocessor};
use vrm_core::roadmap::{BuildOptions, RoadmapBuilder};

use crate::cmd::pipeline::{self, BackgroundSource};
use crate::cmd::source::RecordingArgs;
use crate::cmd::Context;
use crate::output::{print_json, print_line};

/// Arguments of `vrm build`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The recording (MCAP) of the robot moving through random poses.
    pub recording: PathBuf,
    /// The metric: img-l2, rp-l2, joint, itp-l2 or st-hausdorff.
    #[arg(long, default_value = "rp-l2")]
    pub metric: Metric,
    /// Neighbours per node (the graph joins i and j when either is among the other's k).
    #[arg(long, default_value_t = 10)]
    pub k: usize,
    /// The background: a recording of the empty scene, or `median` (per-pixel median over
    /// the recording itself).
    #[arg(long, default_value = "median")]
    pub background: BackgroundSource,
    /// Robot link colours as `r,g,b;r,g,b;...` (link segmentation for st-hausdorff, and
    /// robot parts that never move out of view); `auto` takes them from the recording's
    /// metadata when it declares them, `none` uses none.
    #[arg(long, default_value = "auto")]
    pub link_colors: String,
    /// Working resolution of every view, WIDTHxHEIGHT.
    #[arg(long, default_value = "100x100", value_parser = crate::cmd::simulate::parse_resolution)]
    pub resolution: (u32, u32),
    /// Random-projection dimensions (rp-l2).
    #[arg(long, default_value_t = 2000)]
    pub rp_dim: usize,
    /// Random-projection seed (rp-l2).
    #[arg(long, default_value_t = 0)]
    pub rp_seed: u64,
    /// Gaussian random projection (the paper's) instead of the sparse one.
    #[arg(long)]
    pub rp_gaussian: bool,
    /// st-hausdorff: candidates per node from its cheap embedding, re-ranked exactly
    /// (0: exact brute force over all pairs).
    #[arg(long, default_value_t = 80)]
    pub st_candidates: usize,
    /// An approximate k-NN graph (NN-descent) for the L2 metrics, for very large
    /// recordings; its recall is estimated and reported.
    #[arg(long)]
    pub approximate: bool,
    /// The roadmap file to write.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub source: RecordingArgs,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, serde::Serialize)]
struct Timings {
    background: f64,
    read_and_preprocess: f64,
    features: f64,
    knn: f64,
    dimension: f64,
    save: f64,
    total: f64,
}

#[derive(Debug, serde::Serialize)]
struct Summary {
    roadmap: String,
    bytes: u64,
    metric: String,
    k: usize,
    cameras: Vec<String>,
    nodes: usize,
    edges: usize,
    components: usize,
    largest_component: usize,
    estimated_dof: Option<usize>,
    residual_variance: Vec<f64>,
    /// Recall of an approximate graph (sampled against brute force); null when exact.
    recall: Option<f64>,
    dropped_frame_sets: u64,
    timings_ms: Timings,
}

/// Runs `vrm build`.
pub fn run(ctx: &Context, args: &Args) -> anyhow::Result<()> {
    let total = Instant::now();
    let ingest = args.source.ingest_options()?;
    let links = match args.link_colors.as_str() {
        "auto" => pipeline::declared_link_colors(&args.recording, &ingest)?,
        "none" => Vec::new(),
        text => pipeline::parse_link_colors(text)?,
    };
    let config =
        PreprocessConfig { width: args.resolution.0, height: args.resolution.1, links, ..PreprocessConfig::default() };
    let options = BuildOptions {
        metric: args.metric,
        k: args.k,
        rp: RpConfig {
            dim: args.rp_dim,
            seed: args.rp_seed,
            kind: if args.rp_gaussian { ProjectionKind::Gaussian } else { RpConfig::default().kind },
        },
        st_candidates: args.st_candidates,
        approximate: args.approximate,
        ..BuildOptions::default()
    };
    let started = Instant::now();
    let backgrounds = pipeline::backgrounds(ctx.quiet, &args.recording, &args.background, &config, &ingest)?;
    let background_ms = ms(started);
    let pre = Preprocessor::new(config.clone(), backgrounds.clone())?;
    let mut builder = RoadmapBuilder::new(options, config)?;
    let started = Instant::now();
    let stats = pipeline::for_each_batch(ctx.quiet, &args.recording, &ingest, &pre, |batch| {
        builder.push(batch).map_err(anyhow::Error::from)
    })?;
    let read_ms = ms(started);
    let spinner = crate::progress::spinner(ctx.quiet, "k-NN graph");
    let built = builder.finish(&args.recording.display().to_string(), &args.background.to_string());
    spinner.finish_and_clear();
    let (mut roadmap, report) =
        built.with_context(|| format!("building the roadmap of {}", args.recording.display()))?;
    // Queries (start, goal, obstacles, IK) are preprocessed against the same backgrounds.
    roadmap.backgrounds = backgrounds;
    let started = Instant::now();
    roadmap.save(&args.out)?;
    let save_ms = ms(started);
    let timings = &report.timings;
    let components = roadmap.graph.connected_components();
    let summary = Summary {
        roadmap: args.out.display().to_string(),
        bytes: std::fs::metadata(&args.out).map(|m| m.len()).unwrap_or(0),
        metric: args.metric.to_string(),
        k: args.k,
        cameras: roadmap.params.cameras.iter().map(|c| c.name.clone()).collect(),
        nodes: roadmap.len(),
        edges: roadmap.graph.edge_count(),
        components: components.count,
        largest_component: components.sizes().into_iter().max().unwrap_or(0),
        estimated_dof: roadmap.dimension.as_ref().map(|d| d.estimated_dof),
        residual_variance: roadmap.dimension.as_ref().map(|d| d.residual.clone()).unwrap_or_default(),
        recall: report.recall,
        dropped_frame_sets: stats.sync.dropped_sets,
        timings_ms: Timings {
            background: background_ms,
            // The features are extracted while the frames stream in.
            read_and_preprocess: (read_ms - timings.features_ms).max(0.0),
            features: timings.features_ms,
            knn: timings.knn_ms,
            dimension: timings.dimension_ms,
            save: save_ms,
            total: ms(total),
        },
    };
    if args.json {
        return print_json(&summary);
    }
    let t = &summary.timings_ms;
    print_line(&format!(
        "{}: {} nodes, {} edges, {} components (largest {}), metric {} k={}, cameras [{}]",
        summary.roadmap,
        summary.nodes,
        summary.edges,
        summary.components,
        summary.largest_component,
        summary.metric,
        summary.k,
        summary.cameras.join(", ")
    ))?;
    if let Some(dof) = summary.estimated_dof {
        let scree: Vec<String> = summary.residual_variance.iter().map(|r| format!("{r:.3}")).collect();
        print_line(&format!("estimated DOF {dof} (local-PCA residual variance by d: {})", scree.join(" ")))?;
    }
    if let Some(recall) = summary.recall {
        print_line(&format!(
            "approximate graph: recall {recall:.4} of the true {} nearest neighbours ({} sampled nodes)",
            summary.k,
            vrm_core::roadmap::RECALL_SAMPLE
        ))?;
    }
    if summary.dropped_frame_sets > 0 {
        print_line(&format!("{} incomplete frame sets dropped (see vrm inspect)", summary.dropped_frame_sets))?;
    }
    print_line(&format!(
        "time: background {:.0} ms, read+preprocess {:.0} ms, features {:.0} ms, k-NN {:.0} ms, dimension {:.0} ms, save {:.0} ms, total {:.0} ms",
        t.background, t.read_and_preprocess, t.features, t.knn, t.dimension, t.save, t.total
    ))
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}
