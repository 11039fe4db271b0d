//! The offline source: recording → decode (parallel, bounded batches) → sync → frame sets.

use std::collections::{BTreeMap, VecDeque};
use std::io::{Read, Seek};
use std::sync::Arc;

use rayon::prelude::*;
use serde::Serialize;
use vrm_core::{FrameSet, JointState, RgbImage, TrackedPoint};

use crate::decode::{self, DecodeError};
use crate::error::IngestError;
use crate::reader::{ChannelInfo, Diagnostic, MessageStream, RawMessage, ReadMode, ReadOptions};
use crate::sync::{default_tolerance, SyncOptions, SyncStats, Syncer};

/// Options of [`FrameSetReader`].
#[derive(Clone, Debug, Default)]
pub struct IngestOptions {
    /// Reading (topics are chosen from the sync options; time range, bad chunks).
    pub read: ReadOptions,
    /// Camera selection and sync.
    pub sync: SyncOptions,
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
    /// Corrupt chunks skipped.
    pub skipped_chunks: usize,
    /// Reader diagnostics (truncation, skipped chunks).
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
    size: Option<(u32, u32)>,
}

enum Decoded {
    Image { cam: usize, stamp: i64, result: Result<RgbImage, DecodeError> },
    Joints { stamp: i64, result: Result<JointState, DecodeError> },
    Points { cam: Option<usize>, stamp: i64, result: Result<Vec<TrackedPoint>, DecodeError> },
    Unknown,
    Ignored,
}

/// Messages read before the camera set and the tolerance are fixed.
const WARMUP_MESSAGES: usize = 256;

/// Encoded bytes per decode batch (bounds memory with large images).
const MAX_BATCH_BYTES: usize = 32 << 20;

/// Streams frame sets from a recording: an iterator of `Result<FrameSet, IngestError>` in time
/// order, with [`stats`](Self::stats) at the end. Memory is bounded by the decode batch (64
/// messages or 32 MiB), the per-stream sync buffers and one chunk.
///
/// The camera set (and the default tolerance) is fixed after the first 256 messages: from the
/// summary's channels when the file has one, else from the channels seen so far. With
/// explicit [`SyncOptions::cameras`] only those topics, their `/<camera>/tracked_points` and
/// the joint topic (default `/joint_states`) are read. Image and joint messages whose header
/// stamp is 0 use their log time.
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
    warmup: Vec<RawMessage>,
    out: VecDeque<FrameSet>,
    stats: IngestStats,
    ended: bool,
    failed: bool,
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
            warmup: Vec::new(),
            out: VecDeque::new(),
            stats,
            ended: false,
            failed: false,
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
        self.stats.skipped_chunks = self.stream.skipped_chunks();
        self.stats.bytes_read = self.stream.bytes_read();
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
        self.cameras = topics.iter().map(|t| Camera { topic: t.clone(), name: camera_name(t), size: None }).collect();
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
        let tolerance = match self.options.sync.tolerance_ns {
            Some(t) if t < 0 => {
                return Err(IngestError::Option { option: "tolerance_ns", reason: format!("{t} is negative") })
            }
            Some(t) => t,
            None => {
                let first = &self.cameras[0].topic;
                let stamps: Vec<i64> = self
                    .warmup
                    .iter()
                    .filter(|m| m.channel.topic == *first)
                    .filter_map(|m| {
                        let kind = m.channel.kind?;
                        let img = decode::parse_image(kind, &m.data).ok()?;
                        Some(stamp_or_log(img.stamp_ns, m.log_time))
                    })
                    .collect();
                default_tolerance(&stamps)
            }
        };
        let names = self.cameras.iter().map(|c| c.name.clone()).collect();
        self.syncer = Some(Syncer::new(names, tolerance, has_joints, has_points, &self.options.sync));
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
        let classes: Vec<(Option<usize>, u8)> = batch.iter().map(|m| self.classify(m)).collect();
        let decoded: Vec<Decoded> =
            batch.par_iter().zip(classes.par_iter()).map(|(m, &(cam, class))| decode_one(m, cam, class)).collect();
        for (m, d) in batch.iter().zip(decoded) {
            let topic = &m.channel.topic;
            match d {
                Decoded::Unknown => *self.stats.unknown_schema.entry(topic.clone()).or_insert(0) += 1,
                Decoded::Ignored => {
                    if m.channel.kind.is_some_and(crate::schema::MessageKind::is_image) {
                        *self.stats.ignored_image_topics.entry(topic.clone()).or_insert(0) += 1;
                    }
                }
                Decoded::Image { cam, stamp, result } => match result {
                    Err(e) => self.undecodable(topic, stamp, &e),
                    Ok(img) => {
                        let size = (img.width(), img.height());
                        let camera = &mut self.cameras[cam];
                        match camera.size {
                            None => camera.size = Some(size),
                            Some(old) if old != size => {
                                return Err(IngestError::SizeChange {
                                    file: self.stream.file().to_owned(),
                                    topic: topic.clone(),
                                    time_ns: stamp,
                                    old_width: old.0,
                                    old_height: old.1,
                                    width: size.0,
                                    height: size.1,
                                })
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

    fn step(&mut self) -> Result<(), IngestError> {
        let batch_size = self.options.sync.decode_batch.max(1);
        let mut batch = Vec::with_capacity(batch_size);
        let mut end = false;
        let want = if self.syncer.is_none() { WARMUP_MESSAGES } else { batch_size };
        let mut bytes = 0usize;
        while batch.len() < want && bytes < MAX_BATCH_BYTES {
            match self.stream.next() {
                None => {
                    end = true;
                    break;
                }
                Some(Err(e)) => return Err(e),
                Some(Ok(m)) => {
                    self.any_message = true;
                    bytes += m.data.len();
                    batch.push(m);
                }
            }
        }
        if self.syncer.is_none() {
            self.warmup = batch;
            self.start_sync()?;
            batch = std::mem::take(&mut self.warmup);
            if !self.any_message {
                return Err(IngestError::Empty {
                    file: self.file(),
                    reason: "empty recording: no messages (in the selected topics and time range)".into(),
                });
            }
        }
        // Decode in bounded sub-batches.
        let mut rest = batch;
        while !rest.is_empty() {
            let tail = rest.split_off(rest.len().min(batch_size));
            self.process(rest)?;
            rest = tail;
        }
        if end {
            self.ended = true;
            if let Some(s) = self.syncer.as_mut() {
                s.finish(&mut self.out);
            }
            self.refresh_stats();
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
                        "no complete frame set: {} images, {} incomplete sets dropped ({:?})",
                        images, st.dropped_sets, st.dropped_by_reason
                    )
                };
                return Err(IngestError::Empty { file: self.file(), reason });
            }
        }
        self.refresh_stats();
        Ok(())
    }
}

fn stamp_or_log(stamp: i64, log_time: u64) -> i64 {
    if stamp == 0 {
        i64::try_from(log_time).unwrap_or(i64::MAX)
    } else {
        stamp
    }
}

fn decode_one(m: &RawMessage, cam: Option<usize>, class: u8) -> Decoded {
    let Some(kind) = m.channel.kind else {
        return Decoded::Unknown;
    };
    match (class, cam) {
        (0, Some(cam)) => match decode::parse_image(kind, &m.data) {
            Err(e) => Decoded::Image { cam, stamp: stamp_or_log(0, m.log_time), result: Err(e) },
            Ok(img) => {
                Decoded::Image { cam, stamp: stamp_or_log(img.stamp_ns, m.log_time), result: img.payload.to_rgb() }
            }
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
            if let Some(fs) = self.out.pop_front() {
                return Some(Ok(fs));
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
