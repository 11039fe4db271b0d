//! `vrm inspect`: what a recording holds and how its cameras sync into frame sets.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context as _;
use vrm_mcap::{InspectOptions, Inspection};

use crate::cmd::source::RecordingArgs;
use crate::cmd::Context;
use crate::output::{print_json, print_line};
use crate::progress;

/// Arguments of `vrm inspect`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The recording (MCAP).
    pub recording: PathBuf,
    #[command(flatten)]
    pub source: RecordingArgs,
    /// Print the result as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Runs `vrm inspect`.
pub fn run(ctx: &Context, args: &Args) -> anyhow::Result<()> {
    if is_roadmap(&args.recording) {
        return inspect_roadmap(args);
    }
    let ingest = args.source.ingest_options()?;
    let options = InspectOptions { read: ingest.read, sync: ingest.sync };
    if args.source.follow {
        tracing::info!(
            "following {} until its footer, or {} s without new data",
            args.recording.display(),
            args.source.quiet_s
        );
    }
    let size =
        std::fs::metadata(&args.recording).with_context(|| format!("reading {}", args.recording.display()))?.len();
    let bar = progress::bytes(ctx.quiet, size, "inspecting");
    let result = vrm_mcap::inspect(&args.recording, &options, &mut |read, _total| bar.set_position(read));
    bar.finish_and_clear();
    let inspection = result?;
    if inspection.topics.is_empty() {
        let why = inspection.diagnostics.first().map_or_else(String::new, |d| format!(" ({})", d.message));
        anyhow::bail!("{}: the recording holds no messages{why}", args.recording.display());
    }
    if args.json {
        // The report carries the diagnostics; repeat them on stderr for a reader of logs.
        for d in &inspection.diagnostics {
            tracing::warn!("{}", d.message);
        }
        print_json(&inspection)
    } else {
        print_line(render(&inspection).trim_end())
    }
}

/// The human-readable report.
fn render(i: &Inspection) -> String {
    let mut s = String::new();
    let mode = match i.mode {
        vrm_mcap::ReadMode::Indexed => "indexed",
        vrm_mcap::ReadMode::Linear => "linear (no usable summary)",
    };
    let _ = writeln!(s, "{}  {} bytes, read {mode}", i.file, i.file_size);
    if let Some(t) = &i.time_span {
        let _ = writeln!(s, "time      {} .. {} ns ({:.3} s)", t.start_ns, t.end_ns, t.duration_s);
    }
    let _ = writeln!(s, "\ntopics");
    for t in &i.topics {
        let kind = if t.kind.is_some() { "" } else { "  (unknown schema, skipped)" };
        let _ = writeln!(
            s,
            "  {:<28} {:<32} {}/{}  {} messages{kind}",
            t.topic, t.schema_name, t.schema_encoding, t.message_encoding, t.message_count
        );
    }
    let _ = writeln!(s, "\ncameras");
    for c in &i.cameras {
        let mut extra = String::new();
        if c.undecodable > 0 {
            let _ = write!(extra, ", {} undecodable", c.undecodable);
        }
        if c.size_changes > 0 {
            let _ = write!(extra, ", {} with another size", c.size_changes);
        }
        let _ = writeln!(
            s,
            "  {:<12} {:<24} {}x{} {}  {} frames{extra}",
            c.name, c.topic, c.width, c.height, c.encoding, c.frames
        );
    }
    let sync = &i.sync;
    let _ = writeln!(
        s,
        "\nframe sets  {} complete, {} dropped (tolerance {:.3} ms: {}; anchored on camera {})",
        sync.complete_sets,
        sync.dropped_sets,
        sync.tolerance_ns as f64 / 1e6,
        sync.tolerance_source,
        sync.anchor
    );
    if !sync.frame_interval_ns.is_empty() {
        let intervals: Vec<String> =
            sync.frame_interval_ns.iter().map(|(c, ns)| format!("{c} {:.3} ms", *ns as f64 / 1e6)).collect();
        let _ = writeln!(s, "  frame interval (median): {}", intervals.join(", "));
    }
    for (reason, n) in &sync.dropped_by_reason {
        let _ = writeln!(s, "  dropped: {reason}: {n}");
    }
    for (camera, n) in &sync.unpaired {
        let _ = writeln!(s, "  unpaired images of camera {camera}: {n}");
    }
    match &i.joint_topic {
        Some(topic) => {
            let _ = writeln!(s, "joints      {} on {topic}: {}", i.joint_names.len(), i.joint_names.join(", "));
        }
        None => {
            let _ = writeln!(s, "joints      none recorded");
        }
    }
    if !i.unknown_schema_topics.is_empty() {
        let _ = writeln!(s, "skipped     {} (unknown schemas)", i.unknown_schema_topics.join(", "));
    }
    for m in &i.metadata {
        let keys: Vec<String> =
            m.metadata.iter().filter(|(k, _)| k.as_str() != "scenario_toml").map(|(k, v)| format!("{k}={v}")).collect();
        let _ = writeln!(s, "metadata    {}: {}", m.name, keys.join(" "));
    }
    if i.skipped_chunks > 0 {
        let _ = writeln!(s, "skipped     {} corrupt chunks", i.skipped_chunks);
    }
    for d in &i.diagnostics {
        let _ = writeln!(s, "warning     {}", d.message);
    }
    s
}

/// True when the file starts with the roadmap file magic.
fn is_roadmap(path: &std::path::Path) -> bool {
    use std::io::Read as _;
    let mut magic = [0u8; 8];
    std::fs::File::open(path).and_then(|mut f| f.read_exact(&mut magic)).is_ok_and(|()| &magic == b"VRMROADM")
}

#[derive(Debug, serde::Serialize)]
struct RoadmapInfo {
    file: String,
    bytes: u64,
    format_version: u32,
    nodes: usize,
    edges: usize,
    components: usize,
    largest_component: usize,
    params: vrm_core::roadmap::BuildParams,
    joint_names: Vec<String>,
    estimated_dof: Option<usize>,
    residual_variance: Vec<f64>,
    tracked_points: bool,
    time_span_ns: Option<(i64, i64)>,
    /// How evenly the nodes cover their space; the share of k-NN entries that are a node's
    /// own `k` frames before or after it.
    coverage: Option<vrm_core::knn::Coverage>,
    temporal_neighbours: Option<f64>,
}

/// `vrm inspect robot.vrm`: what a roadmap file holds.
fn inspect_roadmap(args: &Args) -> anyhow::Result<()> {
    let roadmap = vrm_core::roadmap::Roadmap::load(&args.recording)?;
    let components = roadmap.graph().connected_components();
    let info = RoadmapInfo {
        file: args.recording.display().to_string(),
        bytes: std::fs::metadata(&args.recording).map(|m| m.len()).unwrap_or(0),
        format_version: vrm_core::roadmap::FORMAT_VERSION,
        nodes: roadmap.len(),
        edges: roadmap.graph().edge_count(),
        components: components.count,
        largest_component: components.sizes().into_iter().max().unwrap_or(0),
        joint_names: roadmap.joint_names().to_vec(),
        estimated_dof: roadmap.dimension().map(|d| d.estimated_dof),
        residual_variance: roadmap.dimension().map(|d| d.residual.clone()).unwrap_or_default(),
        tracked_points: roadmap.tracked().is_some(),
        time_span_ns: roadmap.nodes().first().zip(roadmap.nodes().last()).map(|(a, b)| (a.time_ns, b.time_ns)),
        params: roadmap.params().clone(),
        coverage: roadmap.graph().coverage(roadmap.params().k),
        temporal_neighbours: roadmap.graph().index_window_share(roadmap.params().k),
    };
    if args.json {
        return print_json(&info);
    }
    let p = &info.params;
    let cameras: Vec<String> = p.cameras.iter().map(|c| format!("{} {}x{}", c.name, c.width, c.height)).collect();
    let mut s = String::new();
    let _ = writeln!(s, "{}  {} bytes, vrm roadmap format {}", info.file, info.bytes, info.format_version);
    let _ = writeln!(
        s,
        "graph       {} nodes, {} edges, {} components (largest {}), metric {} k={}{}",
        info.nodes,
        info.edges,
        info.components,
        info.largest_component,
        p.metric,
        p.k,
        if p.approximate { " (approximate)" } else { "" }
    );
    let _ = writeln!(s, "cameras     {}", cameras.join(", "));
    if let Some(dof) = info.estimated_dof {
        let scree: Vec<String> = info.residual_variance.iter().map(|r| format!("{r:.3}")).collect();
        let _ = writeln!(s, "DOF         {dof} (residual variance by d: {})", scree.join(" "));
    }
    if let Some(share) = info.temporal_neighbours {
        let _ = writeln!(
            s,
            "k-NN lists  {:.1} % of the entries are a node's {} frames before or after it",
            100.0 * share,
            p.k
        );
    }
    if let Some(c) = &info.coverage {
        let _ = writeln!(s, "{}", crate::cmd::build::coverage_line(c));
    }
    let joints = if info.joint_names.is_empty() { "none".to_string() } else { info.joint_names.join(", ") };
    let _ = writeln!(s, "joints      {joints}");
    let _ = writeln!(s, "source      {} (background: {})", p.source, p.background);
    print_line(s.trim_end())
}
