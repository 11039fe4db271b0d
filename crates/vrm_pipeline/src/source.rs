//! Sources: where frame sets come from. A source yields synchronised frame sets (one
//! image per camera at one instant, with optional joints and tracked points) together
//! with what is known of the recording up front ([`SourceInfo`]). The MCAP file source
//! lives here ([`McapSource`]); the simulator and the zenoh subscriber implement the
//! same trait in their crates, and [`VecSource`] serves frame sets already in memory.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use vrm_core::preprocess::LinkColor;
use vrm_core::FrameSet;
use vrm_mcap::{FrameSetReader, IngestOptions, IngestStats};

use crate::error::{PipelineError, SourceError};

/// What a source knows before (or while) it streams.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SourceInfo {
    /// What it is, for messages and the roadmap's parameters (a file path, `simulated
    /// planar2`, a key expression).
    pub name: String,
    /// Camera names in view order (empty until known: a file source learns them from
    /// its first frame set).
    pub cameras: Vec<String>,
    /// Joint names, when known.
    pub joint_names: Vec<String>,
    /// Link colours the recording declares (a simulated recording's metadata), for link
    /// segmentation and background estimation.
    pub link_colors: Vec<LinkColor>,
    /// Frame sets expected, for progress, when known.
    pub expected_frame_sets: Option<u64>,
}

/// How far a source has got.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SourceProgress {
    /// Frame sets delivered.
    pub frame_sets: u64,
    /// Bytes read, for sources that read bytes.
    pub bytes_read: u64,
    /// Total bytes, when known.
    pub total_bytes: Option<u64>,
}

/// A stream of frame sets with their metadata.
pub trait FrameSetSource: Send {
    /// What is known of the source.
    fn info(&self) -> &SourceInfo;

    /// The next frame set; `None` at the end. An error ends the stream.
    fn next_frame_set(&mut self) -> Option<Result<FrameSet, SourceError>>;

    /// How far the source has got.
    fn progress(&self) -> SourceProgress;

    /// Frame sets dropped so far (incomplete, unsynchronised, undecodable), counted by
    /// the source; never silent.
    fn dropped(&self) -> u64 {
        0
    }

    /// The size `(width, height)` of each camera's images as the source received them (e.g.
    /// encoded JPEG, before reduced-scale decoding), for the cameras it knows so far; empty
    /// when the images are delivered at their own size.
    fn camera_sizes(&self) -> BTreeMap<String, (u32, u32)> {
        BTreeMap::new()
    }

    /// The JPEG quality of each JPEG camera's images (the lowest seen so far, estimated from
    /// their quantisation tables: `vrm_mcap::jpeg::quality`), for the cameras it knows so
    /// far; empty for lossless images. The build raises these cameras' foreground threshold
    /// above the codec's error (`PreprocessConfig::jpeg_quality`).
    fn camera_jpeg_quality(&self) -> BTreeMap<String, u8> {
        BTreeMap::new()
    }
}

/// Frame sets already in memory (queries, tests, batches received elsewhere).
#[derive(Debug)]
pub struct VecSource {
    info: SourceInfo,
    frames: std::vec::IntoIter<FrameSet>,
    delivered: u64,
}

impl VecSource {
    /// A source named `name` yielding `frames` in order.
    pub fn new(name: impl Into<String>, frames: Vec<FrameSet>) -> Self {
        let cameras = frames.first().map(|f| f.cameras().map(str::to_owned).collect()).unwrap_or_default();
        let joint_names = frames.first().and_then(|f| f.joints.as_ref()).map(|j| j.names.clone()).unwrap_or_default();
        let info = SourceInfo {
            name: name.into(),
            cameras,
            joint_names,
            link_colors: Vec::new(),
            expected_frame_sets: Some(frames.len() as u64),
        };
        Self { info, frames: frames.into_iter(), delivered: 0 }
    }

    /// The same source, declaring `link_colors`.
    #[must_use]
    pub fn with_link_colors(mut self, link_colors: Vec<LinkColor>) -> Self {
        self.info.link_colors = link_colors;
        self
    }
}

impl FrameSetSource for VecSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn next_frame_set(&mut self) -> Option<Result<FrameSet, SourceError>> {
        let next = self.frames.next()?;
        self.delivered += 1;
        Some(Ok(next))
    }

    fn progress(&self) -> SourceProgress {
        SourceProgress { frame_sets: self.delivered, bytes_read: 0, total_bytes: None }
    }
}

/// Robot colours as link colours named `link0`, `link1`, ...
#[must_use]
pub fn link_colors(colors: Vec<[u8; 3]>) -> Vec<LinkColor> {
    colors.into_iter().enumerate().map(|(i, rgb)| LinkColor { name: format!("link{i}"), rgb }).collect()
}

/// An MCAP recording, read once as a stream (see [`vrm_mcap::FrameSetReader`]).
pub struct McapSource {
    reader: FrameSetReader<File>,
    path: PathBuf,
    info: SourceInfo,
    delivered: u64,
}

impl std::fmt::Debug for McapSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapSource").field("path", &self.path).field("info", &self.info).finish_non_exhaustive()
    }
}

impl McapSource {
    /// Opens `path` with `options`. The link colours a simulated recording declares in
    /// its `vrm.recording` metadata (`robot_colors`, or `link_colors`) are read from the
    /// same open.
    pub fn open(path: impl AsRef<Path>, options: IngestOptions) -> Result<Self, PipelineError> {
        let path = path.as_ref().to_path_buf();
        let name = path.display().to_string();
        let reader = FrameSetReader::open(&path, options).map_err(|e| SourceError::new(&name, e))?;
        let meta: Option<&BTreeMap<String, String>> =
            reader.stream().metadata().iter().find(|(n, _)| n == vrm_mcap::writer::RECORDING_METADATA).map(|(_, m)| m);
        let link_colors = match meta.and_then(|m| m.get("robot_colors").or_else(|| m.get("link_colors"))) {
            None => Vec::new(),
            Some(text) => {
                let colors: Vec<[u8; 3]> = serde_json::from_str(text).map_err(|e| {
                    SourceError::new(&name, format!("metadata robot_colors is not a list of [r, g, b]: {text}: {e}"))
                })?;
                link_colors(colors)
            }
        };
        let info =
            SourceInfo { name, cameras: Vec::new(), joint_names: Vec::new(), link_colors, expected_frame_sets: None };
        Ok(Self { reader, path, info, delivered: 0 })
    }

    /// Options for a query recording (obstacles, start, goal, IK): no joint states or
    /// tracked points are required.
    #[must_use]
    pub fn query_options(mut options: IngestOptions) -> IngestOptions {
        options.sync.require_joints = false;
        options.sync.require_tracked_points = false;
        options
    }

    /// The reader's counts (complete at the end of the stream).
    #[must_use]
    pub fn stats(&self) -> &IngestStats {
        self.reader.stats()
    }

    /// The file.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Every frame set of `path` (a query recording).
    pub fn read_all(path: impl AsRef<Path>, options: IngestOptions) -> Result<Vec<FrameSet>, PipelineError> {
        let mut source = Self::open(path, Self::query_options(options))?;
        let mut out = Vec::new();
        while let Some(fs) = source.next_frame_set() {
            out.push(fs?);
        }
        Ok(out)
    }

    /// Frame set `index` of `path` (0 = the first), read only up to it.
    pub fn read_nth(path: impl AsRef<Path>, index: usize, options: IngestOptions) -> Result<FrameSet, PipelineError> {
        let mut source = Self::open(path, Self::query_options(options))?;
        let mut count = 0;
        while let Some(fs) = source.next_frame_set() {
            let fs = fs?;
            if count == index {
                return Ok(fs);
            }
            count += 1;
        }
        Err(PipelineError::FrameSetIndex { source_name: source.info.name.clone(), index, count })
    }
}

impl FrameSetSource for McapSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn camera_sizes(&self) -> BTreeMap<String, (u32, u32)> {
        self.reader.stats().image_sizes.iter().map(|(name, s)| (name.clone(), s.source)).collect()
    }

    fn camera_jpeg_quality(&self) -> BTreeMap<String, u8> {
        self.reader.stats().jpeg_quality.clone()
    }

    fn next_frame_set(&mut self) -> Option<Result<FrameSet, SourceError>> {
        match self.reader.next()? {
            Ok(fs) => {
                if self.info.cameras.is_empty() {
                    self.info.cameras = fs.cameras().map(str::to_owned).collect();
                }
                if self.info.joint_names.is_empty() {
                    if let Some(j) = &fs.joints {
                        self.info.joint_names.clone_from(&j.names);
                    }
                }
                self.delivered += 1;
                Some(Ok(fs))
            }
            Err(e) => Some(Err(SourceError::new(&self.info.name, e))),
        }
    }

    fn progress(&self) -> SourceProgress {
        SourceProgress {
            frame_sets: self.delivered,
            bytes_read: self.reader.stream().bytes_read(),
            total_bytes: Some(self.reader.stream().total_bytes()),
        }
    }

    fn dropped(&self) -> u64 {
        self.reader.stats().sync.dropped_sets
    }
}
