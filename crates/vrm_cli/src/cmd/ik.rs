//! `vrm ik`: visual inverse kinematics — locate each query frame set on the roadmap:
//! its nearest nodes, their interpolation weights on the local chart, and (when the
//! nodes have joints) the estimated joints.

use std::path::PathBuf;

use anyhow::Context as _;
use vrm_core::features::circular_distance;
use vrm_mcap::FrameSetReader;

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
    /// Nodes on the local chart of each query.
    #[arg(long, default_value_t = 6)]
    pub k: usize,
    #[command(flatten)]
    pub source: RecordingArgs,
    /// One JSON object per query, one per line.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, serde::Serialize)]
struct Neighbor {
    node: usize,
    weight: f64,
}

#[derive(Debug, serde::Serialize)]
struct Joints {
    names: Vec<String>,
    positions: Vec<f64>,
}

#[derive(Debug, serde::Serialize)]
struct Located {
    query: usize,
    time_ns: i64,
    neighbors: Vec<Neighbor>,
    joints: Option<Joints>,
    /// When the query carries its true joints: the largest joint error, degrees.
    max_error_deg: Option<f64>,
}

/// Runs `vrm ik`.
pub fn run(_ctx: &Context, args: &Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.k > 0, "--k must be at least 1");
    let (roadmap, pre) = crate::cmd::pipeline::roadmap_for_queries(&args.roadmap)?;
    let mut ingest = args.source.ingest_options()?;
    ingest.sync.require_joints = false;
    ingest.sync.require_tracked_points = false;
    let frames = FrameSetReader::open(&args.queries, ingest)?
        .collect::<Result<Vec<_>, _>>()
        .with_context(|| format!("reading {}", args.queries.display()))?;
    anyhow::ensure!(!frames.is_empty(), "{}: no complete query frame set", args.queries.display());
    let processed =
        pre.process_all(&frames).with_context(|| format!("{}: preprocessing the queries", args.queries.display()))?;
    let features = roadmap
        .query_features_all(&processed)
        .with_context(|| format!("{}: the queries do not fit the roadmap", args.queries.display()))?;
    for (index, (fs, features)) in frames.iter().zip(&features).enumerate() {
        let estimate = vrm_core::ik::locate(&roadmap, features, args.k);
        let truth = fs.joints.as_ref().filter(|j| j.names == roadmap.joint_names);
        let max_error_deg = estimate.joints.as_ref().zip(truth).map(|(est, t)| {
            est.iter().zip(&t.positions).map(|(a, b)| circular_distance(*a, *b).to_degrees()).fold(0.0, f64::max)
        });
        let located = Located {
            query: index,
            time_ns: fs.time_ns,
            neighbors: estimate.neighbors.iter().map(|w| Neighbor { node: w.node, weight: w.weight }).collect(),
            joints: estimate.joints.map(|positions| Joints { names: roadmap.joint_names.clone(), positions }),
            max_error_deg,
        };
        if args.json {
            print_json(&located)?;
        } else {
            let near: Vec<String> = located.neighbors.iter().map(|n| format!("{}:{:.2}", n.node, n.weight)).collect();
            let joints = located.joints.as_ref().map_or_else(
                || "no joints".to_string(),
                |j| {
                    let deg: Vec<String> =
                        j.names.iter().zip(&j.positions).map(|(n, p)| format!("{n}={:.1}°", p.to_degrees())).collect();
                    deg.join(" ")
                },
            );
            let error = max_error_deg.map_or_else(String::new, |e| format!("  (max error {e:.2}°)"));
            print_line(&format!("query {index} at {} ns: {joints}{error}  nodes {}", fs.time_ns, near.join(" ")))?;
        }
    }
    Ok(())
}
