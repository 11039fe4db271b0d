//! The zenoh subscriber as a [`FrameSetSource`]: samples of the camera and joint-state keys
//! arrive on a bounded queue (filled by the subscribers' callbacks, see
//! [`SampleQueue::push`]), are decoded with `vrm_mcap`'s decoders (in parallel batches) and
//! grouped into frame sets by `vrm_mcap`'s streaming [`Syncer`].

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Duration;

use rayon::prelude::*;
use vrm_core::{FrameSet, JointState, RgbImage};
use vrm_mcap::decode::{decode_joint_state, parse_image, DecodeError};
use vrm_mcap::sync::{SyncOptions, Syncer};
use vrm_mcap::MessageKind;
use vrm_pipeline::{FrameSetSource, SourceError, SourceInfo, SourceProgress};

use crate::budget::{ByteBudget, Held};
use crate::keys::ImagePayloadFormat;
use crate::status::{inc, Counters, SyncStatus};

/// One received sample.
#[derive(Clone, Debug)]
pub enum Input {
    /// An image of camera `camera` (index in view order).
    Image {
        /// Camera index.
        camera: usize,
        /// The key it arrived on.
        key: String,
        /// The payload.
        payload: Vec<u8>,
    },
    /// A joint state.
    Joints {
        /// The key it arrived on.
        key: String,
        /// The payload.
        payload: Vec<u8>,
    },
}

impl Input {
    /// The payload's size, bytes.
    #[must_use]
    pub fn bytes(&self) -> usize {
        match self {
            Self::Image { payload, .. } | Self::Joints { payload, .. } => payload.len(),
        }
    }
}

/// A queued sample and the bytes it holds in the queue's budget (released once decoded).
pub type QueuedInput = (Input, Held);

/// The producer side of the bounded sample queue.
#[derive(Clone, Debug)]
pub struct SampleQueue {
    tx: flume::Sender<QueuedInput>,
    block: Duration,
    budget: Arc<ByteBudget>,
    counters: Arc<Counters>,
}

impl SampleQueue {
    /// Enqueues `input`. A queue full (in samples or in bytes) holds the caller (the zenoh
    /// receive thread of the publisher's link: backpressure) up to the configured time, then
    /// the sample is dropped and counted (`samples_dropped_queue_full`). Returns whether it
    /// was queued.
    pub fn push(&self, input: Input) -> bool {
        let start = std::time::Instant::now();
        let Some(held) = self.budget.reserve(input.bytes(), self.block) else {
            inc(&self.counters.samples_dropped_queue_full);
            return false;
        };
        match self.tx.try_send((input, held)) {
            Ok(()) => true,
            Err(flume::TrySendError::Full(item)) => {
                match self.tx.send_timeout(item, self.block.saturating_sub(start.elapsed())) {
                    Ok(()) => true,
                    Err(_) => {
                        inc(&self.counters.samples_dropped_queue_full);
                        false
                    }
                }
            }
            Err(flume::TrySendError::Disconnected(_)) => false,
        }
    }
}

/// A sample queue bounded by `capacity` samples and by `budget`, and its [`SampleQueue`]
/// producer.
#[must_use]
pub fn sample_queue(
    capacity: usize,
    block: Duration,
    budget: Arc<ByteBudget>,
    counters: Arc<Counters>,
) -> (SampleQueue, flume::Receiver<QueuedInput>) {
    let (tx, rx) = flume::bounded(capacity.max(1));
    (SampleQueue { tx, block, budget, counters }, rx)
}

/// A decoded image sample.
#[derive(Clone, Debug, PartialEq)]
pub struct DecodedImage {
    /// Header stamp, ns.
    pub stamp_ns: i64,
    /// The pixels.
    pub image: RgbImage,
    /// The JPEG quality of a JPEG payload (estimated from its quantisation tables).
    pub jpeg_quality: Option<u8>,
}

/// Decodes an image payload of `format`.
pub fn decode_image(format: ImagePayloadFormat, payload: &[u8]) -> Result<DecodedImage, DecodeError> {
    let msg = parse_image(format.message_kind(), payload)?;
    let image = msg.payload.to_rgb()?;
    Ok(DecodedImage { stamp_ns: msg.stamp_ns, image, jpeg_quality: msg.payload.jpeg_quality() })
}

/// Decodes a ROS 2 `sensor_msgs/msg/JointState` CDR payload: (stamp ns, joints).
pub fn decode_joints(payload: &[u8]) -> Result<(i64, JointState), DecodeError> {
    decode_joint_state(MessageKind::Ros2JointState, payload)
}

enum Decoded {
    Image(usize, DecodedImage),
    Joints(i64, JointState),
    Bad,
}

/// How the live streams are synchronised.
#[derive(Clone, Debug)]
pub struct SyncSettings {
    /// Camera names and payload formats, in view order.
    pub cameras: Vec<(String, ImagePayloadFormat)>,
    /// Joint states are attached (and required).
    pub has_joints: bool,
    /// Images of one set are at most this far apart, ns.
    pub tolerance_ns: i64,
    /// How far stamps may arrive out of order across cameras, ns.
    pub reorder_window_ns: i64,
    /// With no sample for this long, buffered images are decided.
    pub idle: Duration,
}

/// The live source (see the [module docs](self)).
pub struct ZenohSource {
    rx: flume::Receiver<QueuedInput>,
    syncer: Syncer,
    out: VecDeque<FrameSet>,
    formats: Vec<ImagePayloadFormat>,
    info: SourceInfo,
    counters: Arc<Counters>,
    idle: Duration,
    buffered: bool,
    delivered: u64,
    batch: usize,
    shared: Arc<std::sync::Mutex<SyncStatus>>,
    /// The lowest JPEG quality seen per camera.
    jpeg_quality: std::collections::BTreeMap<String, u8>,
}

impl std::fmt::Debug for ZenohSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZenohSource")
            .field("info", &self.info)
            .field("delivered", &self.delivered)
            .finish_non_exhaustive()
    }
}

impl ZenohSource {
    /// A source named `name` over the queue `rx` (see [`SyncSettings`]).
    #[must_use]
    pub fn new(
        name: String,
        rx: flume::Receiver<QueuedInput>,
        settings: SyncSettings,
        counters: Arc<Counters>,
    ) -> Self {
        let SyncSettings { cameras, has_joints, tolerance_ns, reorder_window_ns, idle } = settings;
        let options = SyncOptions { reorder_window_ns, require_joints: has_joints, ..SyncOptions::default() };
        let names: Vec<String> = cameras.iter().map(|c| c.0.clone()).collect();
        let syncer = Syncer::new(names.clone(), tolerance_ns, has_joints, vec![], &options);
        Self {
            rx,
            syncer,
            out: VecDeque::new(),
            formats: cameras.iter().map(|c| c.1).collect(),
            info: SourceInfo { name, cameras: names, ..SourceInfo::default() },
            counters,
            idle,
            buffered: false,
            delivered: 0,
            batch: 64,
            shared: Arc::default(),
            jpeg_quality: std::collections::BTreeMap::new(),
        }
    }

    /// The same source, keeping its sync counts in `shared` (readable from other threads
    /// while the source runs).
    #[must_use]
    pub fn with_shared_sync_status(mut self, shared: Arc<std::sync::Mutex<SyncStatus>>) -> Self {
        self.shared = shared;
        self
    }

    fn publish_sync_status(&self) {
        let status = self.sync_status();
        *self.shared.lock().unwrap_or_else(std::sync::PoisonError::into_inner) = status;
    }

    /// The sync's drop counts so far.
    #[must_use]
    pub fn sync_status(&self) -> SyncStatus {
        let s = self.syncer.stats();
        SyncStatus {
            dropped_sets: s.dropped_sets,
            dropped_by_reason: s.dropped_by_reason.clone(),
            late: s.late.clone(),
        }
    }

    /// Decodes the samples; each one's bytes leave the queue's budget once it is decoded.
    fn decode_batch(&self, inputs: Vec<QueuedInput>) -> Vec<Decoded> {
        inputs
            .into_par_iter()
            .map(|(input, _held)| match input {
                Input::Image { camera, key, payload } => {
                    let Some(&format) = self.formats.get(camera) else { return Decoded::Bad };
                    match decode_image(format, &payload) {
                        Ok(image) => Decoded::Image(camera, image),
                        Err(e) => {
                            self.counters
                                .malformed(&key, format!("{key}: {format:?} payload of {} bytes: {e}", payload.len()));
                            Decoded::Bad
                        }
                    }
                }
                Input::Joints { key, payload } => match decode_joints(&payload) {
                    Ok((stamp, joints)) => Decoded::Joints(stamp, joints),
                    Err(e) => {
                        self.counters
                            .malformed(&key, format!("{key}: JointState payload of {} bytes: {e}", payload.len()));
                        Decoded::Bad
                    }
                },
            })
            .collect()
    }
}

impl FrameSetSource for ZenohSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn next_frame_set(&mut self) -> Option<Result<FrameSet, SourceError>> {
        loop {
            if let Some(fs) = self.out.pop_front() {
                self.delivered += 1;
                inc(&self.counters.frame_sets_synced);
                if self.info.joint_names.is_empty() {
                    if let Some(j) = &fs.joints {
                        self.info.joint_names.clone_from(&j.names);
                    }
                }
                return Some(Ok(fs));
            }
            let first = match self.rx.recv_timeout(self.idle) {
                Ok(input) => input,
                Err(flume::RecvTimeoutError::Timeout) => {
                    if self.buffered {
                        self.syncer.finish(&mut self.out);
                        self.buffered = false;
                        self.publish_sync_status();
                    }
                    continue;
                }
                Err(flume::RecvTimeoutError::Disconnected) => {
                    self.syncer.finish(&mut self.out);
                    self.publish_sync_status();
                    if self.out.is_empty() {
                        return None;
                    }
                    continue;
                }
            };
            let mut inputs = vec![first];
            inputs.extend(self.rx.try_iter().take(self.batch - 1));
            for d in self.decode_batch(inputs) {
                match d {
                    Decoded::Image(camera, image) => {
                        if let (Some(q), Some(name)) = (image.jpeg_quality, self.info.cameras.get(camera)) {
                            vrm_mcap::jpeg::keep_lowest_quality(&mut self.jpeg_quality, name, q);
                        }
                        self.syncer.push_image(camera, image.stamp_ns, image.image);
                        self.buffered = true;
                    }
                    Decoded::Joints(stamp, joints) => self.syncer.push_joints(stamp, joints),
                    Decoded::Bad => {}
                }
            }
            self.syncer.poll(&mut self.out);
            self.publish_sync_status();
        }
    }

    fn progress(&self) -> SourceProgress {
        SourceProgress { frame_sets: self.delivered, bytes_read: 0, total_bytes: None }
    }

    fn dropped(&self) -> u64 {
        let s = self.syncer.stats();
        s.dropped_sets + s.late.values().sum::<u64>()
    }

    fn camera_jpeg_quality(&self) -> std::collections::BTreeMap<String, u8> {
        self.jpeg_quality.clone()
    }
}
