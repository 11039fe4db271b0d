//! `vrm build`: a Visual Roadmap from a recording — frame sets, background subtraction,
//! the chosen metric's features, the symmetric k-NN graph, the estimated DOF — saved as
//! a roadmap file.

use std::path::PathBuf;
use std::time::Instant;

use vrm_core::features::{Metric, ProjectionKind, RpConfig};
use vrm_core::preprocess::PreprocessConfig;
use vrm_core::roadmap::{BuildOptions, DimensionWindow};
use vrm_pipeline::{build_roadmap, elapsed_ms, BuildConfig, FrameSetSource as _, McapSource, Observers};

use crate::cmd::pipeline::{self, BackgroundSource};
use crate::cmd::source::RecordingArgs;
use crate::cmd::Context;
use crate::output::{print_json, print_line};
use crate::progress::ProgressObserver;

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
    /// Foreground without the shadow test: darker pixels of the background's colour (a cast
    /// shadow) stay foreground. By default they are background.
    #[arg(long)]
    pub no_shadow_test: bool,
    /// Working resolution of every view, WIDTHxHEIGHT (aspect ratio not kept). Default: each
    /// camera at its own size and aspect ratio, never upsampled, and a camera whose long side
    /// exceeds 128 px downscaled by the integer factor f = ceil(long side / 128) to
    /// (width / f, height / f): 640x480 -> 128x96, 1280x720 -> 128x72, 100x100 stays.
    #[arg(long, value_parser = crate::cmd::simulate::parse_resolution)]
    pub resolution: Option<(u32, u32)>,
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
    /// recordings (rp-l2: descent on the first 256 projections, then two rounds on all of
    /// them); its recall is estimated and reported.
    #[arg(long)]
    pub approximate: bool,
    /// The DOF estimate's neighbourhoods on a video: `auto` (when the k-NN lists follow the
    /// recording, each sampled node's neighbours taken outside its own pass of the motion,
    /// at most one from each other pass; the graph's own otherwise), `passes` (so, whatever
    /// the recording) or a number of frames each side to leave out (0: the graph's own
    /// neighbourhoods).
    #[arg(long, default_value = "auto", value_parser = parse_dimension_window)]
    pub dimension_window: DimensionWindow,
    /// On a roadmap of more nodes than this, the DOF estimate reads its neighbourhoods
    /// among a random subsample of this many nodes: the density its threshold was
    /// calibrated at (0: always the graph's own lists).
    #[arg(long, value_name = "NODES", default_value_t = vrm_core::roadmap::DEFAULT_DIMENSION_REFERENCE_NODES)]
    pub dimension_reference_nodes: usize,
    /// The roadmap file to write.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub source: RecordingArgs,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub rerun: vrm_rerun::RerunOutput,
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

/// How one camera was worked.
#[derive(Debug, serde::Serialize)]
struct CameraFormat {
    name: String,
    /// `[width, height]` of its images, when recorded.
    source_size: Option<[u32; 2]>,
    /// `[width, height]` it was worked at.
    working_size: [u32; 2],
    /// The JPEG quality estimated from its images' tables; null for lossless images.
    jpeg_quality: Option<u8>,
    /// Its foreground threshold (max-channel difference), raised above a JPEG's error.
    foreground_threshold: Option<u16>,
}

#[derive(Debug, serde::Serialize)]
struct Summary {
    roadmap: String,
    bytes: u64,
    metric: String,
    k: usize,
    cameras: Vec<String>,
    camera_formats: Vec<CameraFormat>,
    nodes: usize,
    edges: usize,
    components: usize,
    largest_component: usize,
    estimated_dof: Option<usize>,
    /// Levina–Bickel's maximum-likelihood dimension (no threshold), beside the scree's.
    dimension_mle: Option<f64>,
    residual_variance: Vec<f64>,
    /// The blur the scree was read at (σ as a fraction of each view's longer side), and the
    /// neighbour shift that caps the blurs counted (`vrm_core::roadmap::BuildOptions`).
    dimension_blur: Option<f64>,
    dimension_neighbour_shift: Option<f64>,
    dimension_left_out_frames: Option<f64>,
    dimension_neighbours_among: Option<usize>,
    /// The share of k-NN entries among a node's k frames before and after it.
    temporal_neighbours: Option<f64>,
    coverage: Option<vrm_core::knn::Coverage>,
    /// Recall of an approximate graph (sampled against brute force); null when exact.
    recall: Option<f64>,
    dropped_frame_sets: u64,
    timings_ms: Timings,
}

/// One line on how evenly a roadmap covers its space (`vrm build`, `vrm inspect`), with
/// advice when a region is sparse or only a chain of frames.
pub fn coverage_line(c: &vrm_core::knn::Coverage) -> String {
    let advice = if c.chain_share > 0.2 || c.sparse_share > 0.05 {
        format!("; record more around node {} and passes that cross", c.sparsest_node)
    } else {
        String::new()
    };
    format!(
        "coverage: neighbourhood radius median {:.3}, 90 % {:.3}, max {:.3} (node {}); {:.1} % of the nodes in sparse regions (radius above twice the median), {:.1} % near only their own {} frames before and after{advice}",
        c.radius_median,
        c.radius_p90,
        c.radius_max,
        c.sparsest_node,
        100.0 * c.sparse_share,
        100.0 * c.chain_share,
        c.window
    )
}

/// `--dimension-window`: `auto`, `passes` or a number of frames.
pub fn parse_dimension_window(s: &str) -> Result<DimensionWindow, String> {
    match s {
        "auto" => Ok(DimensionWindow::Auto),
        "passes" => Ok(DimensionWindow::Passes),
        n => n
            .parse()
            .map(DimensionWindow::Frames)
            .map_err(|_| format!("{n:?}: expected auto, passes or a number of frames")),
    }
}

/// The build configuration these arguments ask for, with the source's declared link
/// colours for `--link-colors auto`.
fn config(args: &Args, source: &McapSource) -> anyhow::Result<BuildConfig> {
    let links = match args.link_colors.as_str() {
        "auto" => source.info().link_colors.clone(),
        "none" => Vec::new(),
        text => pipeline::parse_link_colors(text)?,
    };
    let working = match args.resolution {
        Some((w, h)) => PreprocessConfig::fixed(w, h),
        None => PreprocessConfig::default(),
    };
    let mut preprocess = PreprocessConfig { links, ..working };
    preprocess.foreground.shadow.enabled = !args.no_shadow_test;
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
        dimension_window: args.dimension_window,
        dimension_reference_nodes: args.dimension_reference_nodes,
        ..BuildOptions::default()
    };
    Ok(BuildConfig { options, preprocess })
}

/// Runs `vrm build`.
pub fn run(ctx: &Context, args: &Args) -> anyhow::Result<()> {
    let total = Instant::now();
    // JPEG frames are decoded at the DCT scale the working resolution allows.
    let working = args.resolution.map_or_else(PreprocessConfig::default, |(w, h)| PreprocessConfig::fixed(w, h));
    let ingest = args.source.ingest_options()?.for_preprocess(&working);
    // The recording is opened once: its metadata (link colours) and frames in one pass.
    let mut source = McapSource::open(&args.recording, ingest.clone())?;
    let config = config(args, &source)?;
    let started = Instant::now();
    let background = args.background.resolve(&ingest)?;
    let background_file_ms = elapsed_ms(started);
    let progress = ProgressObserver::new(ctx.quiet, source.progress().total_bytes, None);
    let mut observers = Observers::new().with(std::sync::Arc::new(progress));
    let rerun = vrm_rerun::RerunObserver::attach(&args.rerun, "vrm build", false, &mut observers)?;
    let built = build_roadmap(&mut source, background, &config, &observers)?;
    if let Some(rerun) = rerun {
        rerun.finish()?;
    }
    let started = Instant::now();
    built.roadmap.save(&args.out)?;
    let save_ms = elapsed_ms(started);
    let s = &built.summary;
    let pre = built.roadmap.preprocessor()?;
    let camera_formats = built
        .roadmap
        .params()
        .cameras
        .iter()
        .map(|c| CameraFormat {
            name: c.name.clone(),
            source_size: c.source_size,
            working_size: [c.width, c.height],
            jpeg_quality: built.roadmap.params().preprocess.jpeg_quality.get(&c.name).copied(),
            foreground_threshold: pre.foreground_threshold(&c.name),
        })
        .collect();
    let summary = Summary {
        roadmap: args.out.display().to_string(),
        bytes: std::fs::metadata(&args.out).map(|m| m.len()).unwrap_or(0),
        metric: s.metric.clone(),
        k: s.k,
        cameras: s.cameras.clone(),
        camera_formats,
        nodes: s.nodes,
        edges: s.edges,
        components: s.components,
        largest_component: s.largest_component,
        estimated_dof: s.estimated_dof,
        dimension_mle: s.dimension_mle,
        residual_variance: s.residual_variance.clone(),
        dimension_blur: s.dimension_blur,
        dimension_neighbour_shift: s.dimension_neighbour_shift,
        dimension_left_out_frames: s.dimension_left_out_frames,
        dimension_neighbours_among: s.dimension_neighbours_among,
        temporal_neighbours: s.temporal_neighbours,
        coverage: s.coverage.clone(),
        recall: s.recall,
        dropped_frame_sets: s.dropped_frame_sets,
        timings_ms: Timings {
            background: background_file_ms + s.timings_ms.background,
            read_and_preprocess: s.timings_ms.read_and_preprocess,
            features: s.timings_ms.features,
            knn: s.timings_ms.knn,
            dimension: s.timings_ms.dimension,
            save: save_ms,
            total: elapsed_ms(total),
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
    for c in &summary.camera_formats {
        let source = c.source_size.map_or_else(String::new, |[w, h]| format!("{w}x{h} images, "));
        let codec = c.jpeg_quality.map_or_else(String::new, |q| format!(", JPEG quality {q}"));
        let threshold = c.foreground_threshold.map_or_else(String::new, |t| format!(", foreground threshold {t}"));
        print_line(&format!(
            "camera {}: {source}worked at {}x{}{codec}{threshold}",
            c.name, c.working_size[0], c.working_size[1]
        ))?;
    }
    if let Some(dof) = summary.estimated_dof {
        let scree: Vec<String> = summary.residual_variance.iter().map(|r| format!("{r:.3}")).collect();
        let mle = summary.dimension_mle.map_or_else(String::new, |m| format!("; maximum-likelihood dimension {m:.2}"));
        let blur = summary.dimension_blur.map_or_else(String::new, |b| format!(" at blur {b}"));
        let shift = summary
            .dimension_neighbour_shift
            .map_or_else(String::new, |v| format!("; neighbours' outlines {v:.4} of the view apart"));
        let hoods = summary.dimension_left_out_frames.map_or_else(String::new, |f| {
            format!("; neighbours taken outside each node's own stretch of the recording ({f:.0} frames left out on average)")
        });
        let among = summary.dimension_neighbours_among.map_or_else(String::new, |m| {
            format!("; neighbours drawn among a random {m} of the nodes, the density the estimate is calibrated at")
        });
        print_line(&format!(
            "estimated DOF {dof} (local-PCA residual variance by d{blur}: {}{shift}{mle}{hoods}{among})",
            scree.join(" ")
        ))?;
    }
    if let Some(share) = summary.temporal_neighbours {
        let note = if share > 0.5 {
            ": the graph follows the recording more than the robot's configuration space; record passes that cross"
        } else {
            ""
        };
        print_line(&format!(
            "k-NN lists: {:.1} % of the entries are a node's {} frames before or after it{note}",
            100.0 * share,
            summary.k
        ))?;
    }
    if let Some(c) = &summary.coverage {
        print_line(&coverage_line(c))?;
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
