//! The offline source: recording → decode (parallel, bounded batches) → sync → frame sets.

use std::collections::{BTreeMap, VecDeque};
use std::io::{Read, Seek};
use std::sync::Arc;

use rayon::prelude::*;
use serde::Serialize;
use vrm_core::preprocess::{PreprocessConfig, WorkingSize};
use vrm_core::{FrameSet, JointState, TrackedPoint};

use crate::decode::{self, DecodeError};
use crate::error::{CameraSizeError, IngestError};
use crate::reader::{ChannelInfo, Diagnostic, MessageStream, Poll, RawMessage, ReadMode, ReadOptions};
use crate::sync::{plan_sync, SyncOptions, SyncPlan, SyncStats, Syncer};

/// Options of [`FrameSetReader`].
#[derive(Clone, Debug, Default)]
pub struct IngestOptions {
    /// Reading (topics are chosen from the sync options; time range, bad chunks, follow).
    pub read: ReadOptions,
    /// Camera selection and sync.
    pub sync: SyncOptions,
    /// Pixel decoding (JPEG at a reduced scale).
    pub decode: DecodeOptions,
}

impl IngestOptions {
    /// The same options for images used at `width × height` (the preprocessing's working
    /// resolution): sets [`DecodeOptions::working_size`], so JPEG is decoded at the DCT scale
    /// that size allows (unless [`DecodeOptions::full_decode`]).
    #[must_use]
    pub fn at_working_size(mut self, width: u32, height: u32) -> Self {
        self.decode.working_size = Some(WorkingSize::Fixed { width, height });
        self
    }

    /// The same options for images preprocessed with `config`: its working size (fixed, or
    /// each camera's native size capped; see [`DecodeOptions`]).
    #[must_use]
    pub fn for_preprocess(mut self, config: &PreprocessConfig) -> Self {
        self.decode.working_size = Some(config.working_size());
        self
    }
}

/// How images are decoded.
///
/// With a working size (the size the images are used at, e.g. the preprocessing's working
/// resolution), a JPEG image is decoded at one of its DCT scales 1, 1/2, 1/4, 1/8 (sizes
/// rounded up, as libjpeg does) instead of in full: the scale that gives exactly the working
/// size when there is one (640×480 used at 320×240 or 160×120), else the smallest whose size is
/// at least [`oversampling`](Self::oversampling) times the working size in both dimensions
/// ([`decode::jpeg_scale_denominator`]) — much cheaper than a full decode followed by
/// averaging down. PNG and raw images are always decoded in full.
///
/// Accuracy: a DCT-scaled image is as good as the exact area average of the full image to the
/// same size, but when that size is not the working size, the preprocessing's second resize
/// (e.g. 160×120 → 100×100) blurs edges a little more than one resize from the full image. With
/// 640×480 JPEG (q90) of thin links used at 100×100, the mask IoU against the truth was 0.862
/// with full decoding, 0.859 with `oversampling` 2 (decoded at 320×240), 0.840 with 1 (160×120;
/// a full decode averaged to 160×120 first gives 0.836 too); see `tests/rigs.rs`. On two
/// 640×480 crs_a465 cameras (`examples/ingest_jpeg.rs`): 0.916 full, 0.915 at 320×240, 0.900 at
/// 160×120. Speed: `jpeg-decoder` (the maintained decoder with DCT scaling; zune-jpeg, which
/// the `image` crate uses for full decodes, has none) decodes at 1/4 in about 70 % of the CPU
/// time of a full zune-jpeg decode, at 1/2 in about the same: oversampling 2 buys the accuracy
/// back but no speed.
///
/// The frame sets then carry the smaller images, and everything about them agrees with that
/// size: tracked points are rescaled to the decoded image's pixels (`u · decoded_width /
/// camera_width`, same for `v`), and a background model made from frames read with the same
/// options records the decoded size as its source size (vrm_core's preprocessor also accepts
/// a camera's images at a DCT scale of its background model's size, and the other way round).
/// [`IngestStats::image_sizes`] gives both sizes per camera.
///
/// With a [`WorkingSize::Native`] working size, each JPEG camera's working size follows from
/// its images' own size and the decoded image is brought to exactly that size (see
/// [`decode::JpegTarget`]); the frame sets then carry such a camera at its working size.
///
/// [`camera_source_size`](Self::camera_source_size) names the size each camera's images must
/// have (as encoded): another size is [`IngestError::CameraSize`], naming the camera and
/// both sizes (queries against a roadmap's cameras).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DecodeOptions {
    /// Working size of every camera; `None` decodes in full.
    pub working_size: Option<WorkingSize>,
    /// Working size per camera name (as in the frame sets), overriding
    /// [`working_size`](Self::working_size).
    pub camera_working_size: BTreeMap<String, (u32, u32)>,
    /// How many times the working size a JPEG is decoded at, at least, when no DCT scale gives
    /// it exactly; default 1 (fastest).
    pub oversampling: u32,
    /// Decode every image in full, whatever the working size.
    pub full_decode: bool,
    /// The size `(width, height)` each named camera's images must have, as encoded (or the
    /// camera's working size: an image already at it).
    pub camera_source_size: BTreeMap<String, (u32, u32)>,
}

impl Default for DecodeOptions {
    fn default() -> Self {
        Self {
            working_size: None,
            camera_working_size: BTreeMap::new(),
            oversampling: 1,
            full_decode: false,
            camera_source_size: BTreeMap::new(),
        }
    }
}

impl DecodeOptions {
    /// Every camera used at `width × height`.
    #[must_use]
    pub fn working_size(width: u32, height: u32) -> Self {
        Self { working_size: Some(WorkingSize::Fixed { width, height }), ..Self::default() }
    }

    /// What camera `name`'s JPEG images are decoded for (`None`: in full).
    #[must_use]
    pub fn target(&self, name: &str) -> Option<decode::JpegTarget> {
        if self.full_decode {
            return None;
        }
        let working_size = match self.camera_working_size.get(name) {
            Some(&(width, height)) => WorkingSize::Fixed { width, height },
            None => self.working_size?,
        };
        Some(decode::JpegTarget { working_size, oversampling: self.oversampling })
    }
}

/// A camera's image sizes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct ImageSizes {
    /// Width and height of the camera's (encoded) images.
    pub source: (u32, u32),
    /// Width and height of the decoded images in the frame sets.
    pub decoded: (u32, u32),
}

/// What an ingest saw, available at the end (and during) the stream.
#[derive(Clone, Debug, Default, Serialize)]
pub struct IngestStats {
    /// How the file was read.
    pub mode: Option<ReadMode>,
    /// Sync counts.
    pub sync: SyncStats,
    /// Undecodable messages skipped, per topic.
    pub undecodable: BTreeMap<String, u64>,
    /// The first decoding error per topic (names the time and field).
    pub first_decode_error: BTreeMap<String, String>,
    /// Messages of schemas vrm does not read, per topic.
    pub unknown_schema: BTreeMap<String, u64>,
    /// Messages of image topics that are not cameras of the sync (not selected, or first seen
    /// after the camera set was fixed when reading linearly), per topic.
    pub ignored_image_topics: BTreeMap<String, u64>,
    /// Image sizes per camera (encoded and decoded; see [`DecodeOptions`]).
    pub image_sizes: BTreeMap<String, ImageSizes>,
    /// Per JPEG camera, the lowest JPEG quality of its images so far, as estimated from
    /// their quantisation tables ([`crate::jpeg::quality`]); PNG and raw cameras are absent.
    pub jpeg_quality: BTreeMap<String, u8>,
    /// Corrupt chunks skipped.
    pub skipped_chunks: usize,
    /// Reader diagnostics (truncation, skipped chunks, cameras that appeared too late).
    pub diagnostics: Vec<Diagnostic>,
    /// Bytes read so far.
    pub bytes_read: u64,
    /// File size.
    pub total_bytes: u64,
}

/// The camera name of an image topic: `/front/image` → `front`; `/cam/left/image_raw` →
/// `cam/left`; `/a/image/compressed` → `a`; other topics lose their leading `/`.
#[must_use]
pub fn camera_name(topic: &str) -> String {
    let t = topic.trim_start_matches('/');
    let t = t.strip_suffix("/compressed").unwrap_or(t);
    let t = t
        .strip_suffix("/image_raw")
        .or_else(|| t.strip_suffix("/image_rect"))
        .or_else(|| t.strip_suffix("/image_color"))
        .or_else(|| t.strip_suffix("/image"))
        .unwrap_or(t);
    if t.is_empty() {
        topic.to_owned()
    } else {
        t.to_owned()
    }
}

#[derive(Clone, Debug)]
struct Camera {
    topic: String,
    name: String,
    /// What to decode JPEG for.
    target: Option<decode::JpegTarget>,
    /// (source, decoded) size of the first image.
    size: Option<ImageSizes>,
    /// The lowest JPEG quality of its images so far.
    jpeg_quality: Option<u8>,
}

enum Decoded {
    Image { cam: usize, stamp: i64, result: Result<decode::ScaledImage, DecodeError> },
    Joints { stamp: i64, result: Result<JointState, DecodeError> },
    Points { cam: Option<usize>, stamp: i64, result: Result<Vec<TrackedPoint>, DecodeError> },
    Unknown,
    Ignored,
}

/// Messages read before the camera set and the tolerance are fixed, at least (see
/// [`Warmup::ready`]).
const WARMUP_MESSAGES: usize = 256;
/// Images per camera the warm-up waits for (within its bounds) to measure frame intervals.
const WARMUP_IMAGES: usize = 4;
/// Bounds of the warm-up.
const WARMUP_MAX_MESSAGES: usize = 4096;
const WARMUP_MAX_BYTES: usize = 64 << 20;

/// The first messages of a recording, held until the camera set, the anchor and the tolerance
/// can be fixed.
#[derive(Default)]
pub(crate) struct Warmup {
    pub(crate) messages: Vec<RawMessage>,
    bytes: usize,
    images: BTreeMap<String, usize>,
}

impl Warmup {
    pub(crate) fn push(&mut self, m: RawMessage) {
        self.bytes += m.data.len();
        if m.channel.kind.is_some_and(crate::schema::MessageKind::is_image) {
            *self.images.entry(m.channel.topic.clone()).or_insert(0) += 1;
        }
        self.messages.push(m);
    }

    /// Whether to stop warming up: after [`WARMUP_MESSAGES`] once every camera topic (`cameras`,
    /// or every image channel known so far) has [`WARMUP_IMAGES`] images; when following and no
    /// new message is available yet (`pending`), once each has two; always at 4096 messages
    /// or 64 MiB. (The end of the input ends it too.)
    pub(crate) fn ready<R: Read + Seek>(
        &self,
        stream: &MessageStream<R>,
        cameras: Option<&[String]>,
        pending: bool,
    ) -> bool {
        if self.messages.len() >= WARMUP_MAX_MESSAGES || self.bytes >= WARMUP_MAX_BYTES {
            return true;
        }
        let count = |t: &str| self.images.get(t).copied().unwrap_or(0);
        let min = match cameras {
            Some(c) => c.iter().map(|t| count(t)).min(),
            None => stream.channels().filter(|c| c.kind.is_some_and(|k| k.is_image())).map(|c| count(&c.topic)).min(),
        };
        let Some(min) = min else {
            return false;
        };
        (self.messages.len() >= WARMUP_MESSAGES && min >= WARMUP_IMAGES) || (pending && min >= 2)
    }

    /// The anchor and tolerance for `topics` (view order) from the warm-up's image stamps.
    pub(crate) fn plan(&self, topics: &[String], options: &SyncOptions) -> SyncPlan {
        let stamps: Vec<Vec<i64>> = topics
            .iter()
            .map(|t| {
                self.messages
                    .iter()
                    .filter(|m| m.channel.topic == *t)
                    .filter_map(|m| {
                        let img = decode::parse_image(m.channel.kind?, &m.data).ok()?;
                        Some(stamp_or_log(img.stamp_ns, m.log_time))
                    })
                    .collect()
            })
            .collect();
        plan_sync(&stamps, options)
    }
}

/// Encoded bytes per decode batch (bounds memory with large images).
const MAX_BATCH_BYTES: usize = 32 << 20;

/// Streams frame sets from a recording: an iterator of `Result<FrameSet, IngestError>` in time
/// order, with [`stats`](Self::stats) at the end. Memory is bounded by the decode batch (64
/// messages or 32 MiB), the per-stream sync buffers, the warm-up and one chunk.
///
/// The camera set is every image topic of the recording (from the summary's channels, or —
/// read linearly — from a first pass over the file's channel records; when following a
/// growing file, the channels seen during the warm-up) or [`SyncOptions::cameras`]. The anchor
/// camera and the default tolerance ([`crate::sync`]) are fixed after a warm-up of the first
/// messages (256 and more, until every camera has a few images; at most 4096
/// messages or 64 MiB). With explicit [`SyncOptions::cameras`] only those topics, their
/// `/<camera>/tracked_points` and the joint topic (default `/joint_states`) are read. Image
/// and joint messages whose header stamp is 0 use their log time. JPEG images may be decoded
/// at a reduced scale ([`DecodeOptions`]).
///
/// Following a growing file ([`ReadOptions::follow`]), frame sets come out as soon as they are
/// decided, and the iterator waits for more data (until the footer or a quiet period).
///
/// Errors end the stream: a corrupt chunk (unless skipped), an image whose size changes
/// within a topic, a recording with nothing to sync. Undecodable messages are skipped and
/// counted in [`IngestStats::undecodable`].
pub struct FrameSetReader<R: Read + Seek> {
    stream: MessageStream<R>,
    options: IngestOptions,
    cameras: Vec<Camera>,
    joint_topic: Option<String>,
    points_topics: BTreeMap<String, usize>,
    syncer: Option<Syncer>,
    warmup: Warmup,
    out: VecDeque<FrameSet>,
    stats: IngestStats,
    extra_diagnostics: Vec<Diagnostic>,
    ended: bool,
    failed: bool,
    /// A read error met after messages: returned once the frame sets decided from the
    /// messages before it have been.
    stream_error: Option<IngestError>,
    any_message: bool,
}

impl<R: Read + Seek> std::fmt::Debug for FrameSetReader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameSetReader").field("stats", &self.stats).finish_non_exhaustive()
    }
}

impl FrameSetReader<std::fs::File> {
    /// Opens a recording file.
    pub fn open(path: impl AsRef<std::path::Path>, options: IngestOptions) -> Result<Self, IngestError> {
        let stream = MessageStream::open(path, Self::read_options(&options))?;
        Ok(Self::from_stream(stream, options))
    }
}

impl<R: Read + Seek> FrameSetReader<R> {
    /// Reads from any seekable source (`name` is used in messages).
    pub fn new(source: R, name: impl Into<String>, options: IngestOptions) -> Result<Self, IngestError> {
        let stream = MessageStream::new(source, name, Self::read_options(&options))?;
        Ok(Self::from_stream(stream, options))
    }

    fn read_options(options: &IngestOptions) -> ReadOptions {
        let mut read = options.read.clone();
        // With explicit cameras, only their topics (and joints / tracked points) are needed.
        if let Some(cams) = &options.sync.cameras {
            if read.topics.is_none() {
                let mut topics = cams.clone();
                for c in cams {
                    topics.push(format!("/{}/tracked_points", camera_name(c)));
                }
                topics.push(
                    options.sync.joint_topic.clone().unwrap_or_else(|| crate::writer::JOINT_STATES_TOPIC.to_owned()),
                );
                read.topics = Some(topics);
            }
        }
        read
    }

    fn from_stream(stream: MessageStream<R>, options: IngestOptions) -> Self {
        let stats =
            IngestStats { mode: Some(stream.mode()), total_bytes: stream.total_bytes(), ..IngestStats::default() };
        Self {
            stream,
            options,
            cameras: Vec::new(),
            joint_topic: None,
            points_topics: BTreeMap::new(),
            syncer: None,
            warmup: Warmup::default(),
            out: VecDeque::new(),
            stats,
            extra_diagnostics: Vec::new(),
            ended: false,
            failed: false,
            stream_error: None,
            any_message: false,
        }
    }

    /// Counts so far (complete at the end of the stream).
    #[must_use]
    pub fn stats(&self) -> &IngestStats {
        &self.stats
    }

    /// Camera names in view order (known after the first frame set).
    #[must_use]
    pub fn cameras(&self) -> Vec<String> {
        self.cameras.iter().map(|c| c.name.clone()).collect()
    }

    /// The message stream (channels, metadata, progress).
    #[must_use]
    pub fn stream(&self) -> &MessageStream<R> {
        &self.stream
    }

    fn file(&self) -> String {
        self.stream.file().to_owned()
    }

    fn refresh_stats(&mut self) {
        self.stats.diagnostics = self.stream.diagnostics().to_vec();
        self.stats.diagnostics.extend(self.extra_diagnostics.iter().cloned());
        self.stats.skipped_chunks = self.stream.skipped_chunks();
        self.stats.bytes_read = self.stream.bytes_read();
        self.stats.total_bytes = self.stream.total_bytes();
        for c in &self.cameras {
            if let Some(sizes) = c.size {
                self.stats.image_sizes.insert(c.name.clone(), sizes);
            }
            if let Some(q) = c.jpeg_quality {
                self.stats.jpeg_quality.insert(c.name.clone(), q);
            }
        }
        if let Some(s) = &self.syncer {
            self.stats.sync = s.stats().clone();
        }
    }

    /// Fixes cameras, joint topic and tolerance from the channels and warm-up messages.
    fn start_sync(&mut self) -> Result<(), IngestError> {
        let channels: Vec<Arc<ChannelInfo>> = self.stream.channels().cloned().collect();
        let image_topics: Vec<&Arc<ChannelInfo>> =
            channels.iter().filter(|c| c.kind.is_some_and(|k| k.is_image())).collect();
        let topics: Vec<String> = match &self.options.sync.cameras {
            Some(cams) => {
                for t in cams {
                    match channels.iter().find(|c| c.topic == *t) {
                        None => {
                            return Err(IngestError::Topic {
                                file: self.file(),
                                topic: t.clone(),
                                reason: "no such topic in the recording".into(),
                            })
                        }
                        Some(c) if !c.kind.is_some_and(|k| k.is_image()) => {
                            return Err(IngestError::Topic {
                                file: self.file(),
                                topic: t.clone(),
                                reason: format!(
                                    "schema {:?} ({}/{}) is not an image schema vrm reads",
                                    c.schema_name, c.schema_encoding, c.message_encoding
                                ),
                            })
                        }
                        Some(_) => {}
                    }
                }
                cams.clone()
            }
            None => {
                let mut t: Vec<String> = image_topics.iter().map(|c| c.topic.clone()).collect();
                t.sort();
                t.dedup();
                t
            }
        };
        if topics.is_empty() {
            let reason = if channels.is_empty() && !self.any_message {
                "empty recording: no channels and no messages".to_owned()
            } else {
                let list: Vec<String> = channels
                    .iter()
                    .map(|c| {
                        format!("{} ({})", c.topic, if c.schema_name.is_empty() { "no schema" } else { &c.schema_name })
                    })
                    .collect();
                format!(
                    "no image topic (foxglove.RawImage / foxglove.CompressedImage / sensor_msgs/msg/Image / sensor_msgs/msg/CompressedImage); topics: [{}]",
                    list.join(", ")
                )
            };
            return Err(IngestError::Empty { file: self.file(), reason });
        }
        self.cameras = topics
            .iter()
            .map(|t| {
                let name = camera_name(t);
                Camera {
                    topic: t.clone(),
                    target: self.options.decode.target(&name),
                    name,
                    size: None,
                    jpeg_quality: None,
                }
            })
            .collect();
        let mut joint_topics: Vec<&Arc<ChannelInfo>> =
            channels.iter().filter(|c| c.kind.is_some_and(|k| k.is_joint_state())).collect();
        joint_topics.sort_by(|a, b| a.topic.cmp(&b.topic));
        self.joint_topic = match &self.options.sync.joint_topic {
            Some(t) => Some(t.clone()),
            None => joint_topics.first().map(|c| c.topic.clone()),
        };
        let has_joints = self
            .joint_topic
            .as_ref()
            .is_some_and(|t| channels.iter().any(|c| c.topic == *t && c.kind.is_some_and(|k| k.is_joint_state())));
        let mut has_points = vec![false; self.cameras.len()];
        for c in channels.iter().filter(|c| c.kind == Some(crate::schema::MessageKind::TrackedPointsJson)) {
            let name = c.topic.trim_start_matches('/').strip_suffix("/tracked_points").unwrap_or("");
            if let Some(i) = self.cameras.iter().position(|cam| cam.name == name) {
                has_points[i] = true;
                self.points_topics.insert(c.topic.clone(), i);
            }
        }
        if let Some(t) = self.options.sync.tolerance_ns.filter(|t| *t < 0) {
            return Err(IngestError::Option { option: "tolerance_ns", reason: format!("{t} is negative") });
        }
        let plan = self.warmup.plan(&topics, &self.options.sync);
        let names = self.cameras.iter().map(|c| c.name.clone()).collect();
        self.syncer = Some(Syncer::with_plan(names, &plan, has_joints, has_points, &self.options.sync));
        Ok(())
    }

    fn classify(&self, m: &RawMessage) -> (Option<usize>, u8) {
        // (camera index, class): 0 image, 1 joints, 2 points, 3 unknown, 4 ignored
        let Some(kind) = m.channel.kind else {
            return (None, 3);
        };
        if kind.is_image() {
            return match self.cameras.iter().position(|c| c.topic == m.channel.topic) {
                Some(i) => (Some(i), 0),
                None => (None, 4),
            };
        }
        if kind.is_joint_state() {
            return if self.joint_topic.as_deref() == Some(m.channel.topic.as_str()) { (None, 1) } else { (None, 4) };
        }
        match self.points_topics.get(&m.channel.topic) {
            Some(&i) => (Some(i), 2),
            None => (None, 4),
        }
    }

    fn undecodable(&mut self, topic: &str, stamp: i64, e: &DecodeError) {
        *self.stats.undecodable.entry(topic.to_owned()).or_insert(0) += 1;
        if !self.stats.first_decode_error.contains_key(topic) {
            let msg = format!("{}: topic {topic} at {stamp} ns: {e}", self.stream.file());
            tracing::debug!("{msg}");
            self.stats.first_decode_error.insert(topic.to_owned(), msg);
        }
    }

    fn process(&mut self, batch: Vec<RawMessage>) -> Result<(), IngestError> {
        let jobs: Vec<(Option<usize>, u8, Option<decode::JpegTarget>)> = batch
            .iter()
            .map(|m| {
                let (cam, class) = self.classify(m);
                (cam, class, cam.and_then(|c| self.cameras.get(c)).and_then(|c| c.target))
            })
            .collect();
        let decoded: Vec<Decoded> = batch
            .par_iter()
            .zip(jobs.par_iter())
            .map(|(m, &(cam, class, target))| decode_one(m, cam, class, target))
            .collect();
        for (m, d) in batch.iter().zip(decoded) {
            let topic = &m.channel.topic;
            match d {
                Decoded::Unknown => *self.stats.unknown_schema.entry(topic.clone()).or_insert(0) += 1,
                Decoded::Ignored => {
                    if m.channel.kind.is_some_and(crate::schema::MessageKind::is_image) {
                        let n = self.stats.ignored_image_topics.entry(topic.clone()).or_insert(0);
                        *n += 1;
                        if *n == 1 && self.options.sync.cameras.is_none() {
                            self.extra_diagnostics.push(Diagnostic {
                                code: "late_camera",
                                offset: None,
                                message: format!(
                                    "{}: image topic {topic} first appeared after the camera set was fixed \
                                     (at {} ns); its images are ignored (name every camera with the camera \
                                     option to wait for it)",
                                    self.stream.file(),
                                    m.log_time
                                ),
                            });
                        }
                    }
                }
                Decoded::Image { cam, stamp, result } => match result {
                    Err(e) => self.undecodable(topic, stamp, &e),
                    Ok(scaled) => {
                        let camera = &self.cameras[cam];
                        if let Some(&(ew, eh)) = self.options.decode.camera_source_size.get(&camera.name) {
                            let decode = &self.options.decode;
                            let working = decode
                                .camera_working_size
                                .get(&camera.name)
                                .copied()
                                .unwrap_or_else(|| decode.working_size.map_or((ew, eh), |w| w.for_source(ew, eh)));
                            if scaled.source_size != (ew, eh) && scaled.source_size != working {
                                return Err(IngestError::CameraSize(Box::new(CameraSizeError {
                                    file: self.stream.file().to_owned(),
                                    topic: topic.clone(),
                                    camera: camera.name.clone(),
                                    time_ns: stamp,
                                    expected_width: ew,
                                    expected_height: eh,
                                    working_width: working.0,
                                    working_height: working.1,
                                    width: scaled.source_size.0,
                                    height: scaled.source_size.1,
                                })));
                            }
                        }
                        let img = scaled.image;
                        let sizes = ImageSizes { source: scaled.source_size, decoded: (img.width(), img.height()) };
                        let camera = &mut self.cameras[cam];
                        if let Some(q) = scaled.jpeg_quality {
                            camera.jpeg_quality = Some(camera.jpeg_quality.map_or(q, |old| old.min(q)));
                        }
                        match camera.size {
                            None => camera.size = Some(sizes),
                            Some(old) if old != sizes => {
                                let (old, new) = if old.source == sizes.source {
                                    (old.decoded, sizes.decoded)
                                } else {
                                    (old.source, sizes.source)
                                };
                                return Err(IngestError::SizeChange {
                                    file: self.stream.file().to_owned(),
                                    topic: topic.clone(),
                                    time_ns: stamp,
                                    old_width: old.0,
                                    old_height: old.1,
                                    width: new.0,
                                    height: new.1,
                                });
                            }
                            Some(_) => {}
                        }
                        if let Some(s) = self.syncer.as_mut() {
                            s.push_image(cam, stamp, img);
                        }
                    }
                },
                Decoded::Joints { stamp, result } => match result {
                    Err(e) => self.undecodable(topic, stamp, &e),
                    Ok(js) => {
                        if let Some(s) = self.syncer.as_mut() {
                            s.push_joints(stamp, js);
                        }
                    }
                },
                Decoded::Points { cam, stamp, result } => match (cam, result) {
                    (Some(cam), Ok(p)) => {
                        if let Some(s) = self.syncer.as_mut() {
                            s.push_points(cam, stamp, p);
                        }
                    }
                    (_, Err(e)) => self.undecodable(topic, stamp, &e),
                    (None, Ok(_)) => {}
                },
            }
        }
        if let Some(s) = self.syncer.as_mut() {
            s.poll(&mut self.out);
        }
        Ok(())
    }

    /// Decodes `batch` in bounded sub-batches.
    fn process_all(&mut self, batch: Vec<RawMessage>) -> Result<(), IngestError> {
        let size = self.options.sync.decode_batch.max(1);
        let mut rest = batch;
        while !rest.is_empty() {
            let tail = rest.split_off(rest.len().min(size));
            self.process(rest)?;
            rest = tail;
        }
        Ok(())
    }

    /// Reads the warm-up, fixes the sync, and processes the warm-up's messages.
    fn warm_up(&mut self) -> Result<(), IngestError> {
        let cameras = self.options.sync.cameras.clone();
        let mut end = false;
        loop {
            match self.poll() {
                Poll::Message(m) => {
                    self.any_message = true;
                    self.warmup.push(m);
                    if self.warmup.ready(&self.stream, cameras.as_deref(), false) {
                        break;
                    }
                }
                Poll::End => {
                    end = true;
                    break;
                }
                Poll::Pending => {
                    if self.warmup.ready(&self.stream, cameras.as_deref(), true) {
                        break;
                    }
                    self.stream.wait();
                }
            }
        }
        if !self.any_message {
            if let Some(e) = self.stream_error.take() {
                return Err(e);
            }
        }
        self.start_sync()?;
        if !self.any_message {
            return Err(IngestError::Empty {
                file: self.file(),
                reason: "empty recording: no messages (in the selected topics and time range)".into(),
            });
        }
        let batch = std::mem::take(&mut self.warmup.messages);
        self.warmup = Warmup::default();
        self.process_all(batch)?;
        if end {
            self.end()?;
        }
        self.refresh_stats();
        Ok(())
    }

    fn step(&mut self) -> Result<(), IngestError> {
        if self.syncer.is_none() {
            return self.warm_up();
        }
        let batch_size = self.options.sync.decode_batch.max(1);
        let mut batch = Vec::with_capacity(batch_size);
        let mut end = false;
        let mut bytes = 0usize;
        while batch.len() < batch_size && bytes < MAX_BATCH_BYTES {
            match self.poll() {
                Poll::Message(m) => {
                    bytes += m.data.len();
                    batch.push(m);
                }
                Poll::End => {
                    end = true;
                    break;
                }
                Poll::Pending => {
                    // Following: decode what there is before waiting for more.
                    if !batch.is_empty() {
                        break;
                    }
                    self.stream.wait();
                }
            }
        }
        self.process_all(batch)?;
        if end {
            self.end()?;
        }
        self.refresh_stats();
        Ok(())
    }

    /// The next message; a read error ends the input here (kept in `stream_error`), so
    /// that the messages before it still make their frame sets.
    fn poll(&mut self) -> Poll {
        match self.stream.poll_message() {
            Ok(p) => p,
            Err(e) => {
                self.stream_error = Some(e);
                Poll::End
            }
        }
    }

    /// The input ended: decides what is buffered; an error when not one set came out.
    fn end(&mut self) -> Result<(), IngestError> {
        self.ended = true;
        if let Some(s) = self.syncer.as_mut() {
            s.finish(&mut self.out);
        }
        self.refresh_stats();
        if self.stream_error.is_some() {
            return Ok(());
        }
        let st = &self.stats.sync;
        if st.complete_sets == 0 {
            let images: u64 = st.images.values().sum();
            let reason = if images == 0 {
                format!(
                    "no decodable image on the camera topics [{}] (undecodable: {:?})",
                    self.cameras.iter().map(|c| c.topic.as_str()).collect::<Vec<_>>().join(", "),
                    self.stats.undecodable
                )
            } else {
                format!(
                    "no complete frame set: {} images, {} incomplete sets dropped ({:?}), tolerance {:.3} ms",
                    images,
                    st.dropped_sets,
                    st.dropped_by_reason,
                    st.tolerance_ns as f64 / 1e6
                )
            };
            return Err(IngestError::Empty { file: self.file(), reason });
        }
        Ok(())
    }

    /// Tracked points in the decoded image's pixels (see [`DecodeOptions`]).
    fn rescale_points(&self, fs: &mut FrameSet) {
        for (view, cam) in fs.views.iter_mut().zip(&self.cameras) {
            let (Some(points), Some(sizes)) = (view.tracked_points.as_mut(), cam.size) else {
                continue;
            };
            if sizes.source == sizes.decoded || sizes.source.0 == 0 || sizes.source.1 == 0 {
                continue;
            }
            let sx = sizes.decoded.0 as f32 / sizes.source.0 as f32;
            let sy = sizes.decoded.1 as f32 / sizes.source.1 as f32;
            for p in points.iter_mut() {
                p.u *= sx;
                p.v *= sy;
            }
        }
    }
}

pub(crate) fn stamp_or_log(stamp: i64, log_time: u64) -> i64 {
    if stamp == 0 {
        i64::try_from(log_time).unwrap_or(i64::MAX)
    } else {
        stamp
    }
}

fn decode_one(m: &RawMessage, cam: Option<usize>, class: u8, target: Option<decode::JpegTarget>) -> Decoded {
    let Some(kind) = m.channel.kind else {
        return Decoded::Unknown;
    };
    match (class, cam) {
        (0, Some(cam)) => match decode::parse_image(kind, &m.data) {
            Err(e) => Decoded::Image { cam, stamp: stamp_or_log(0, m.log_time), result: Err(e) },
            Ok(img) => Decoded::Image {
                cam,
                stamp: stamp_or_log(img.stamp_ns, m.log_time),
                result: img.payload.to_rgb_scaled(target),
            },
        },
        (1, _) => match decode::decode_joint_state(kind, &m.data) {
            Ok((stamp, js)) => Decoded::Joints { stamp: stamp_or_log(stamp, m.log_time), result: Ok(js) },
            Err(e) => Decoded::Joints { stamp: stamp_or_log(0, m.log_time), result: Err(e) },
        },
        (2, cam) => match decode::decode_tracked_points(&m.data) {
            Ok((stamp, _, p)) => Decoded::Points { cam, stamp: stamp_or_log(stamp, m.log_time), result: Ok(p) },
            Err(e) => Decoded::Points { cam, stamp: stamp_or_log(0, m.log_time), result: Err(e) },
        },
        (3, _) => Decoded::Unknown,
        _ => Decoded::Ignored,
    }
}

impl<R: Read + Seek> Iterator for FrameSetReader<R> {
    type Item = Result<FrameSet, IngestError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(mut fs) = self.out.pop_front() {
                self.rescale_points(&mut fs);
                return Some(Ok(fs));
            }
            if self.ended {
                if let Some(e) = self.stream_error.take() {
                    self.failed = true;
                    return Some(Err(e));
                }
            }
            if self.ended || self.failed {
                return None;
            }
            if let Err(e) = self.step() {
                self.failed = true;
                self.refresh_stats();
                return Some(Err(e));
            }
        }
    }
}
