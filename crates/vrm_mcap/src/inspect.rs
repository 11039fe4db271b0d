//! Inspection for `vrm inspect`: what a recording holds and how it would sync, without
//! decoding pixels (image sizes come from headers). The result is `serde::Serialize` for
//! `--json`. The sync report is the [`FrameSetReader`](crate::FrameSetReader)'s: same camera
//! set, warm-up, anchor and tolerance ([`SyncStats::tolerance_ns`],
//! [`SyncStats::tolerance_source`]). With [`ReadOptions::follow`] it follows a file that is
//! still being written until its footer or a quiet period.

use std::collections::{BTreeMap, VecDeque};
use std::io::{Read, Seek};

use serde::Serialize;
use vrm_core::RgbImage;

use crate::decode;
use crate::error::IngestError;
use crate::ingest::{camera_name, stamp_or_log, Warmup};
use crate::reader::{Diagnostic, MessageStream, RawMessage, ReadMode, ReadOptions};
use crate::schema::MessageKind;
use crate::sync::{SyncOptions, SyncStats, Syncer};

/// Options of [`inspect`].
#[derive(Clone, Debug, Default)]
pub struct InspectOptions {
    /// Reading options (time range, bad chunks).
    pub read: ReadOptions,
    /// Sync options (cameras, tolerance) for the sync report.
    pub sync: SyncOptions,
}

/// One topic.
#[derive(Clone, Debug, Serialize, PartialEq, Eq)]
pub struct TopicInfo {
    /// Topic.
    pub topic: String,
    /// Schema name.
    pub schema_name: String,
    /// Schema encoding.
    pub schema_encoding: String,
    /// Message encoding.
    pub message_encoding: String,
    /// Messages read.
    pub message_count: u64,
    /// How vrm reads it (`null` = unknown schema, skipped).
    pub kind: Option<MessageKind>,
}

/// One camera.
#[derive(Clone, Debug, Serialize, PartialEq, Eq)]
pub struct CameraInfo {
    /// Camera name.
    pub name: String,
    /// Image topic.
    pub topic: String,
    /// Width of the first image.
    pub width: u32,
    /// Height of the first image.
    pub height: u32,
    /// Pixel encoding or compressed format of the first image.
    pub encoding: String,
    /// Images read.
    pub frames: u64,
    /// Images whose header could not be parsed.
    pub undecodable: u64,
    /// Images with a size different from the first (an ingest error).
    pub size_changes: u64,
}

/// Time span of the messages read (log time).
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct TimeSpan {
    /// First log time, ns.
    pub start_ns: i64,
    /// Last log time, ns.
    pub end_ns: i64,
    /// Duration, seconds.
    pub duration_s: f64,
}

/// A metadata record.
#[derive(Clone, Debug, Serialize, PartialEq, Eq)]
pub struct MetadataRecord {
    /// Record name (e.g. `vrm.recording`).
    pub name: String,
    /// Key/values.
    pub metadata: BTreeMap<String, String>,
}

/// What [`inspect`] found.
#[derive(Clone, Debug, Serialize)]
pub struct Inspection {
    /// File name.
    pub file: String,
    /// File size in bytes.
    pub file_size: u64,
    /// Indexed (summary) or linear reading.
    pub mode: ReadMode,
    /// Every topic, by name.
    pub topics: Vec<TopicInfo>,
    /// Cameras, in view order.
    pub cameras: Vec<CameraInfo>,
    /// Sync report (complete sets, dropped by reason).
    pub sync: SyncStats,
    /// Joint-state topic used.
    pub joint_topic: Option<String>,
    /// Joint names of the first joint state.
    pub joint_names: Vec<String>,
    /// Time span.
    pub time_span: Option<TimeSpan>,
    /// Topics with schemas vrm does not read.
    pub unknown_schema_topics: Vec<String>,
    /// Metadata records.
    pub metadata: Vec<MetadataRecord>,
    /// Diagnostics (truncation, skipped chunks, size changes).
    pub diagnostics: Vec<Diagnostic>,
    /// Corrupt chunks skipped.
    pub skipped_chunks: usize,
}

/// Inspects a recording file; `progress(bytes_read, total_bytes)` is called as it goes.
pub fn inspect(
    path: impl AsRef<std::path::Path>,
    options: &InspectOptions,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Inspection, IngestError> {
    let stream = MessageStream::open(path, options.read.clone())?;
    inspect_stream(stream, options, progress)
}

/// Inspects any seekable source.
pub fn inspect_reader<R: Read + Seek>(
    source: R,
    name: &str,
    options: &InspectOptions,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Inspection, IngestError> {
    let stream = MessageStream::new(source, name, options.read.clone())?;
    inspect_stream(stream, options, progress)
}

struct Cam {
    info: CameraInfo,
}

fn inspect_stream<R: Read + Seek>(
    mut stream: MessageStream<R>,
    options: &InspectOptions,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Inspection, IngestError> {
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let mut span: Option<(u64, u64)> = None;
    let mut warmup = Warmup::default();
    let mut state: Option<State> = None;
    let mut extra_diags = Vec::new();
    let mut n = 0u64;
    loop {
        let next = stream.next();
        let msg = match next {
            Some(Err(e)) => return Err(e),
            Some(Ok(m)) => Some(m),
            None => None,
        };
        if let Some(m) = &msg {
            *counts.entry(m.channel.id).or_insert(0) += 1;
            span = Some(match span {
                None => (m.log_time, m.log_time),
                Some((a, b)) => (a.min(m.log_time), b.max(m.log_time)),
            });
            n += 1;
            if n.is_multiple_of(256) {
                progress(stream.bytes_read(), stream.total_bytes());
            }
        }
        match state.as_mut() {
            Some(st) => match msg {
                Some(m) => st.feed(&m, &mut extra_diags, stream.file()),
                None => break,
            },
            None => {
                let end = msg.is_none();
                if let Some(m) = msg {
                    warmup.push(m);
                }
                if end || warmup.ready(&stream, options.sync.cameras.as_deref(), false) {
                    let mut st = State::new(&stream, &warmup, &options.sync);
                    for m in std::mem::take(&mut warmup.messages) {
                        st.feed(&m, &mut extra_diags, stream.file());
                    }
                    state = Some(st);
                }
                if end {
                    break;
                }
            }
        }
    }
    progress(stream.bytes_read(), stream.total_bytes());
    let mut st = match state {
        Some(s) => s,
        None => State::new(&stream, &warmup, &options.sync),
    };
    let mut sink = VecDeque::new();
    if let Some(s) = st.syncer.as_mut() {
        s.finish(&mut sink);
    }
    let topics: Vec<TopicInfo> = {
        let mut t: Vec<TopicInfo> = stream
            .channels()
            .map(|c| TopicInfo {
                topic: c.topic.clone(),
                schema_name: c.schema_name.clone(),
                schema_encoding: c.schema_encoding.clone(),
                message_encoding: c.message_encoding.clone(),
                message_count: counts.get(&c.id).copied().unwrap_or(0),
                kind: c.kind,
            })
            .collect();
        t.sort_by(|a, b| a.topic.cmp(&b.topic));
        t
    };
    let unknown_schema_topics = topics.iter().filter(|t| t.kind.is_none()).map(|t| t.topic.clone()).collect();
    let mut diagnostics = stream.diagnostics().to_vec();
    diagnostics.extend(extra_diags);
    Ok(Inspection {
        file: stream.file().to_owned(),
        file_size: stream.total_bytes(),
        mode: stream.mode(),
        topics,
        cameras: st.cams.into_iter().map(|c| c.info).collect(),
        sync: st.syncer.map(|s| s.stats().clone()).unwrap_or_default(),
        joint_topic: st.joint_topic,
        joint_names: st.joint_names,
        time_span: span.map(|(a, b)| {
            let a = i64::try_from(a).unwrap_or(i64::MAX);
            let b = i64::try_from(b).unwrap_or(i64::MAX);
            TimeSpan { start_ns: a, end_ns: b, duration_s: (b - a) as f64 * 1e-9 }
        }),
        unknown_schema_topics,
        metadata: stream
            .metadata()
            .iter()
            .map(|(name, metadata)| MetadataRecord { name: name.clone(), metadata: metadata.clone() })
            .collect(),
        diagnostics,
        skipped_chunks: stream.skipped_chunks(),
    })
}

struct State {
    cams: Vec<Cam>,
    joint_topic: Option<String>,
    joint_names: Vec<String>,
    points: BTreeMap<String, usize>,
    syncer: Option<Syncer>,
}

impl State {
    fn new<R: Read + Seek>(stream: &MessageStream<R>, warmup: &Warmup, sync: &SyncOptions) -> Self {
        let channels: Vec<_> = stream.channels().cloned().collect();
        let mut topics: Vec<String> = match &sync.cameras {
            Some(c) => c.clone(),
            None => {
                channels.iter().filter(|c| c.kind.is_some_and(MessageKind::is_image)).map(|c| c.topic.clone()).collect()
            }
        };
        if sync.cameras.is_none() {
            topics.sort();
            topics.dedup();
        }
        let cams: Vec<Cam> = topics
            .iter()
            .map(|t| Cam {
                info: CameraInfo {
                    name: camera_name(t),
                    topic: t.clone(),
                    width: 0,
                    height: 0,
                    encoding: String::new(),
                    frames: 0,
                    undecodable: 0,
                    size_changes: 0,
                },
            })
            .collect();
        let mut joints: Vec<String> = channels
            .iter()
            .filter(|c| c.kind.is_some_and(MessageKind::is_joint_state))
            .map(|c| c.topic.clone())
            .collect();
        joints.sort();
        let joint_topic = sync.joint_topic.clone().or_else(|| joints.first().cloned());
        let has_joints = joint_topic.as_ref().is_some_and(|t| joints.contains(t));
        let mut points = BTreeMap::new();
        let mut has_points = vec![false; cams.len()];
        for c in channels.iter().filter(|c| c.kind == Some(MessageKind::TrackedPointsJson)) {
            let name = c.topic.trim_start_matches('/').strip_suffix("/tracked_points").unwrap_or("");
            if let Some(i) = cams.iter().position(|cam| cam.info.name == name) {
                has_points[i] = true;
                points.insert(c.topic.clone(), i);
            }
        }
        let syncer = (!cams.is_empty()).then(|| {
            let plan = warmup.plan(&topics, sync);
            let names = cams.iter().map(|c| c.info.name.clone()).collect();
            Syncer::with_plan(names, &plan, has_joints, has_points, sync)
        });
        Self { cams, joint_topic: if has_joints { joint_topic } else { None }, joint_names: Vec::new(), points, syncer }
    }

    fn feed(&mut self, m: &RawMessage, diags: &mut Vec<Diagnostic>, file: &str) {
        let Some(kind) = m.channel.kind else { return };
        let topic = &m.channel.topic;
        if kind.is_image() {
            let Some(ci) = self.cams.iter().position(|c| c.info.topic == *topic) else {
                return;
            };
            let cam = &mut self.cams[ci].info;
            cam.frames += 1;
            let parsed = decode::parse_image(kind, &m.data).and_then(|img| {
                let dims = img.payload.dimensions()?;
                Ok((img.stamp_ns, dims, img.payload.encoding_name()))
            });
            match parsed {
                Err(_) => cam.undecodable += 1,
                Ok((stamp, (w, h), enc)) => {
                    let stamp = stamp_or_log(stamp, m.log_time);
                    if cam.encoding.is_empty() {
                        cam.width = w;
                        cam.height = h;
                        cam.encoding = enc;
                    } else if (cam.width, cam.height) != (w, h) {
                        cam.size_changes += 1;
                        if cam.size_changes == 1 {
                            diags.push(Diagnostic {
                                code: "size_change",
                                offset: None,
                                message: format!(
                                    "{file}: topic {topic} at {stamp} ns: image size changed from {}x{} to {w}x{h}",
                                    cam.width, cam.height
                                ),
                            });
                        }
                    }
                    if let Some(s) = self.syncer.as_mut() {
                        s.push_image(ci, stamp, RgbImage::new(0, 0));
                        let mut sink = VecDeque::new();
                        s.poll(&mut sink);
                    }
                }
            }
        } else if kind.is_joint_state() {
            if self.joint_topic.as_deref() != Some(topic.as_str()) {
                return;
            }
            if let Ok((stamp, js)) = decode::decode_joint_state(kind, &m.data) {
                if self.joint_names.is_empty() {
                    self.joint_names.clone_from(&js.names);
                }
                if let Some(s) = self.syncer.as_mut() {
                    s.push_joints(stamp_or_log(stamp, m.log_time), js);
                }
            }
        } else if let Some(&ci) = self.points.get(topic) {
            if let Ok((stamp, _, p)) = decode::decode_tracked_points(&m.data) {
                if let Some(s) = self.syncer.as_mut() {
                    s.push_points(ci, stamp_or_log(stamp, m.log_time), p);
                }
            }
        }
    }
}
