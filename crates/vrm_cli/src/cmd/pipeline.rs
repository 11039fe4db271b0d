//! The shared front of every command that turns a recording into roadmap input: read
//! frame sets, model the background, preprocess (resize, foreground masks, link masks).

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context as _;
use rayon::prelude::*;
use vrm_core::preprocess::{
    BackgroundModel, BackgroundSet, LinkColor, PreprocessConfig, Preprocessor, ProcessedFrameSet,
};
use vrm_core::FrameSet;
use vrm_mcap::{FrameSetReader, IngestOptions};

use crate::progress;

/// Frame sets preprocessed per parallel batch.
pub const BATCH: usize = 256;

/// Where the background model comes from.
#[derive(Debug, Clone)]
pub enum BackgroundSource {
    /// A recording of the empty scene (per-pixel median of its frame sets).
    Recording(std::path::PathBuf),
    /// The per-pixel median over the roadmap recording itself.
    Median,
}

impl std::str::FromStr for BackgroundSource {
    type Err = std::convert::Infallible;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(if s == "median" { Self::Median } else { Self::Recording(s.into()) })
    }
}

impl std::fmt::Display for BackgroundSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Recording(p) => write!(f, "recording {}", p.display()),
            Self::Median => f.write_str("median"),
        }
    }
}

/// The robot colours a simulated recording declares in its `vrm.recording` metadata
/// (`robot_colors`, or `link_colors`), as link colours for segmentation and background
/// estimation; empty for recordings without them.
pub fn declared_link_colors(path: &Path, ingest: &IngestOptions) -> anyhow::Result<Vec<LinkColor>> {
    let reader = FrameSetReader::open(path, ingest.clone())?;
    let meta: Option<&BTreeMap<String, String>> = reader
        .stream()
        .metadata()
        .iter()
        .find(|(name, _)| name == vrm_mcap::writer::RECORDING_METADATA)
        .map(|(_, m)| m);
    let Some(text) = meta.and_then(|m| m.get("robot_colors").or_else(|| m.get("link_colors"))) else {
        return Ok(Vec::new());
    };
    let colors: Vec<[u8; 3]> = serde_json::from_str(text)
        .with_context(|| format!("{}: metadata robot_colors is not a list of [r, g, b]: {text}", path.display()))?;
    Ok(link_colors(colors))
}

/// Robot colours as link colours named `link0`, `link1`, ...
pub fn link_colors(colors: Vec<[u8; 3]>) -> Vec<LinkColor> {
    colors.into_iter().enumerate().map(|(i, rgb)| LinkColor { name: format!("link{i}"), rgb }).collect()
}

/// Parses `r,g,b;r,g,b;...` into link colours.
pub fn parse_link_colors(text: &str) -> anyhow::Result<Vec<LinkColor>> {
    text.split(';')
        .filter(|s| !s.trim().is_empty())
        .enumerate()
        .map(|(i, part)| {
            let values: Vec<u8> = part
                .split(',')
                .map(|v| v.trim().parse::<u8>())
                .collect::<Result<_, _>>()
                .with_context(|| format!("link colour {part:?}: expected r,g,b with values 0-255"))?;
            let rgb: [u8; 3] =
                values.try_into().map_err(|_| anyhow::anyhow!("link colour {part:?}: expected three values r,g,b"))?;
            Ok(LinkColor { name: format!("link{i}"), rgb })
        })
        .collect()
}

/// The background model of every camera.
pub fn backgrounds(
    quiet: bool,
    recording: &Path,
    source: &BackgroundSource,
    config: &PreprocessConfig,
    ingest: &IngestOptions,
) -> anyhow::Result<BackgroundSet> {
    match source {
        BackgroundSource::Recording(path) => {
            let mut options = ingest.clone();
            // The empty scene has no joints or tracked points to wait for.
            options.sync.require_joints = false;
            options.sync.require_tracked_points = false;
            let mut per_camera: BTreeMap<String, Vec<vrm_core::RgbImage>> = BTreeMap::new();
            for fs in FrameSetReader::open(path, options)? {
                let fs = fs.with_context(|| format!("reading the background {}", path.display()))?;
                for view in fs.views {
                    per_camera.entry(view.camera).or_default().push(view.image);
                }
            }
            let mut set = BackgroundSet::new();
            for (camera, images) in per_camera {
                let model = BackgroundModel::median_of(&images)
                    .with_context(|| format!("{}: camera {camera}", path.display()))?;
                if let Some(model) = model {
                    set.insert(camera, model);
                }
            }
            anyhow::ensure!(!set.is_empty(), "{}: the background recording has no images", path.display());
            Ok(set)
        }
        BackgroundSource::Median => {
            let mut estimator = config.background_estimator();
            let reader = FrameSetReader::open(recording, ingest.clone())?;
            let bar = progress::bytes(quiet, reader.stream().total_bytes(), "background");
            let mut reader = reader;
            while let Some(fs) = reader.next() {
                let fs = fs?;
                estimator
                    .push(&fs)
                    .with_context(|| format!("{}: frame set at {} ns", recording.display(), fs.time_ns))?;
                bar.set_position(reader.stream().bytes_read());
            }
            bar.finish_and_clear();
            let set = estimator.finish();
            anyhow::ensure!(!set.is_empty(), "{}: no images to estimate a background from", recording.display());
            Ok(set)
        }
    }
}

/// Streams the recording through the preprocessor in parallel batches, handing each
/// batch to `sink`; returns the reader's statistics.
pub fn for_each_batch(
    quiet: bool,
    recording: &Path,
    ingest: &IngestOptions,
    pre: &Preprocessor,
    mut sink: impl FnMut(&[ProcessedFrameSet]) -> anyhow::Result<()>,
) -> anyhow::Result<vrm_mcap::IngestStats> {
    let mut reader = FrameSetReader::open(recording, ingest.clone())?;
    let bar = progress::bytes(quiet, reader.stream().total_bytes(), "reading");
    let mut batch: Vec<FrameSet> = Vec::with_capacity(BATCH);
    let mut flush = |batch: &mut Vec<FrameSet>| -> anyhow::Result<()> {
        let processed = batch
            .par_iter()
            .map(|fs| {
                pre.process(fs).with_context(|| format!("{}: frame set at {} ns", recording.display(), fs.time_ns))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        batch.clear();
        sink(&processed)
    };
    while let Some(fs) = reader.next() {
        batch.push(fs?);
        if batch.len() == BATCH {
            flush(&mut batch)?;
            bar.set_position(reader.stream().bytes_read());
        }
    }
    flush(&mut batch)?;
    bar.finish_and_clear();
    Ok(reader.stats().clone())
}

/// A roadmap file and the preprocessor its queries (start, goal, obstacles, IK) go
/// through: the roadmap's own preprocessing and background models.
pub fn roadmap_for_queries(path: &Path) -> anyhow::Result<(vrm_core::roadmap::Roadmap, Preprocessor)> {
    let roadmap = vrm_core::roadmap::Roadmap::load(path)?;
    anyhow::ensure!(
        !roadmap.backgrounds.is_empty(),
        "{}: the roadmap holds no background models to preprocess queries with; rebuild it with this vrm",
        path.display()
    );
    let pre = Preprocessor::new(roadmap.params.preprocess.clone(), roadmap.backgrounds.clone())?;
    Ok((roadmap, pre))
}
