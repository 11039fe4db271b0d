//! Writing recordings: [`RecordingWriter`] over any `Write + Seek`, with the real
//! `mcap::Writer` (chunked, compressed, with summary and indexes).
//!
//! Topics written:
//! - `/<camera>/image` — one per camera, in the [`ImageFormat`] chosen (default
//!   `foxglove.CompressedImage` PNG, protobuf); `frame_id` = camera name, header/timestamp =
//!   [`View::stamp_ns`](vrm_core::View), log time = publish time = stamp.
//! - `/<camera>/tracked_points` — `vrm.TrackedPoints` (jsonschema / json, see
//!   [`crate::schema::json`]), when the view has tracked points.
//! - `/joint_states` — `sensor_msgs/msg/JointState` (ros2msg / cdr), stamped with
//!   [`FrameSet::time_ns`], when the frame set has joints; velocity and effort empty.
//! - a metadata record per [`RecordingWriter::write_metadata`] call (e.g. `vrm.recording`).
//!
//! Output is deterministic: same input ⇒ byte-identical file (fixed library string,
//! single-threaded chunk compression, no wall clock).

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use prost::Message as _;
use rayon::prelude::*;
use vrm_core::{FrameSet, RgbImage, View};

use crate::cdr;
use crate::error::{EncodeError, WriteError};
use crate::json::{base64_encode, TrackedPointsMessage};
use crate::schema::{self, json as json_schema, protobuf as pb, ros2};

/// Library string written into the MCAP header.
pub const LIBRARY: &str = concat!("vrm_mcap/", env!("CARGO_PKG_VERSION"));

/// Name of the metadata record vrm writes for a recording's parameters.
pub const RECORDING_METADATA: &str = "vrm.recording";

/// Topic of joint states.
pub const JOINT_STATES_TOPIC: &str = "/joint_states";

/// The image topic of a camera.
#[must_use]
pub fn image_topic(camera: &str) -> String {
    format!("/{camera}/image")
}

/// The tracked-points topic of a camera.
#[must_use]
pub fn tracked_points_topic(camera: &str) -> String {
    format!("/{camera}/tracked_points")
}

/// How images are written.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ImageFormat {
    /// `foxglove.CompressedImage`, PNG, protobuf.
    #[default]
    FoxgloveCompressedPng,
    /// `foxglove.RawImage`, `rgb8`, protobuf.
    FoxgloveRaw,
    /// ROS 2 `sensor_msgs/msg/Image`, `rgb8`, cdr.
    Ros2Image,
    /// `foxglove.CompressedImage`, JPEG (baseline, 4:2:0) at this quality (1–100), protobuf.
    FoxgloveCompressedJpeg(u8),
    /// ROS 2 `sensor_msgs/msg/CompressedImage`, JPEG at this quality (1–100), cdr: what a
    /// ROS 2 camera driver's `image_transport` publishes.
    Ros2CompressedJpeg(u8),
}

/// JPEG quality of the JPEG [`ImageFormat`]s when no other is asked for.
pub const DEFAULT_JPEG_QUALITY: u8 = 90;

/// Chunk compression.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ChunkCompression {
    /// Uncompressed chunks.
    None,
    /// zstd (default).
    #[default]
    Zstd,
    /// lz4.
    Lz4,
}

/// Options of [`RecordingWriter`].
#[derive(Clone, Debug)]
pub struct WriterOptions {
    /// Image message format.
    pub image_format: ImageFormat,
    /// Chunk compression.
    pub compression: ChunkCompression,
    /// Target uncompressed chunk size in bytes.
    pub chunk_size: u64,
    /// Compression level, 0 = the compressor's default.
    pub compression_level: u32,
    /// Frame sets encoded in parallel per batch by [`RecordingWriter::write_frame_sets`].
    pub batch_size: usize,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            image_format: ImageFormat::default(),
            compression: ChunkCompression::default(),
            chunk_size: 1024 * 1024,
            compression_level: 0,
            batch_size: 256,
        }
    }
}

#[derive(Debug)]
struct CameraChannels {
    name: String,
    image: u16,
    tracked: Option<u16>,
}

/// Writes frame sets to an MCAP recording. See the [module docs](self) for the layout.
pub struct RecordingWriter<W: Write + Seek> {
    mcap: Option<mcap::Writer<W>>,
    options: WriterOptions,
    cameras: Vec<CameraChannels>,
    image_schema: Option<u16>,
    tracked_schema: Option<u16>,
    joint_schema: Option<u16>,
    joint_channel: Option<u16>,
    sequences: BTreeMap<u16, u32>,
    messages: u64,
}

impl<W: Write + Seek> std::fmt::Debug for RecordingWriter<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingWriter")
            .field("options", &self.options)
            .field("cameras", &self.cameras)
            .field("messages", &self.messages)
            .finish_non_exhaustive()
    }
}

/// A frame set's messages, encoded (pure work, done in parallel).
struct EncodedSet {
    views: Vec<EncodedView>,
    joints: Option<(u64, Vec<u8>)>,
}

struct EncodedView {
    camera: String,
    log_time: u64,
    image: Vec<u8>,
    points: Option<Vec<u8>>,
}

fn mcap_err(context: impl Into<String>) -> impl FnOnce(mcap::McapError) -> WriteError {
    let context = context.into();
    move |source| WriteError::Mcap { context, source }
}

fn log_time(topic: impl FnOnce() -> String, stamp_ns: i64) -> Result<u64, WriteError> {
    u64::try_from(stamp_ns).map_err(|_| WriteError::Time { topic: topic(), stamp_ns, field: "log_time" })
}

fn check_camera(name: &str) -> Result<(), WriteError> {
    if name.is_empty() || name.contains('/') || name.chars().any(char::is_whitespace) {
        return Err(WriteError::CameraName(name.to_owned()));
    }
    Ok(())
}

/// Encodes an RGB image as JPEG at `quality` (1–100; the `image` crate's encoder).
pub fn encode_jpeg(image: &RgbImage, quality: u8) -> Result<Vec<u8>, EncodeError> {
    let mut out = Vec::with_capacity(image.pixel_count() / 4 + 1024);
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality.clamp(1, 100))
        .encode(image.as_raw(), image.width(), image.height(), image::ExtendedColorType::Rgb8)
        .map_err(|e| EncodeError::Jpeg(Box::new(e)))?;
    Ok(out)
}

/// Encodes an RGB image as PNG (8-bit RGB, fast deterministic compression).
pub fn encode_png(image: &RgbImage) -> Result<Vec<u8>, EncodeError> {
    let mut out = Vec::with_capacity(image.pixel_count() + 1024);
    let mut enc = png::Encoder::new(&mut out, image.width(), image.height());
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    let mut w = enc.write_header().map_err(EncodeError::Png)?;
    w.write_image_data(image.as_raw()).map_err(EncodeError::Png)?;
    w.finish().map_err(EncodeError::Png)?;
    Ok(out)
}

fn encode_image(view: &View, format: ImageFormat) -> Result<Vec<u8>, WriteError> {
    let topic = || image_topic(&view.camera);
    let img = &view.image;
    let step = img.width().checked_mul(3).ok_or_else(|| WriteError::Encode {
        topic: topic(),
        stamp_ns: view.stamp_ns,
        source: EncodeError::TooWide { width: img.width() },
    })?;
    Ok(match format {
        ImageFormat::FoxgloveCompressedPng => {
            let data = encode_png(img).map_err(|source| WriteError::Encode {
                topic: topic(),
                stamp_ns: view.stamp_ns,
                source,
            })?;
            pb::CompressedImage {
                timestamp: Some(pb::Timestamp::from_ns(view.stamp_ns)),
                frame_id: view.camera.clone(),
                data,
                format: "png".into(),
            }
            .encode_to_vec()
        }
        ImageFormat::FoxgloveCompressedJpeg(quality) => {
            let data = encode_jpeg(img, quality).map_err(|source| WriteError::Encode {
                topic: topic(),
                stamp_ns: view.stamp_ns,
                source,
            })?;
            pb::CompressedImage {
                timestamp: Some(pb::Timestamp::from_ns(view.stamp_ns)),
                frame_id: view.camera.clone(),
                data,
                format: "jpeg".into(),
            }
            .encode_to_vec()
        }
        ImageFormat::Ros2CompressedJpeg(quality) => {
            let stamp = cdr::Time::from_ns(view.stamp_ns).ok_or_else(|| WriteError::Time {
                topic: topic(),
                stamp_ns: view.stamp_ns,
                field: "header.stamp.sec",
            })?;
            let data = encode_jpeg(img, quality).map_err(|source| WriteError::Encode {
                topic: topic(),
                stamp_ns: view.stamp_ns,
                source,
            })?;
            cdr::CompressedImage { header: cdr::Header { stamp, frame_id: &view.camera }, format: "jpeg", data: &data }
                .encode()
        }
        ImageFormat::FoxgloveRaw => pb::RawImage {
            timestamp: Some(pb::Timestamp::from_ns(view.stamp_ns)),
            frame_id: view.camera.clone(),
            width: img.width(),
            height: img.height(),
            encoding: "rgb8".into(),
            step,
            data: img.as_raw().to_vec(),
        }
        .encode_to_vec(),
        ImageFormat::Ros2Image => {
            let stamp = cdr::Time::from_ns(view.stamp_ns).ok_or_else(|| WriteError::Time {
                topic: topic(),
                stamp_ns: view.stamp_ns,
                field: "header.stamp.sec",
            })?;
            cdr::Image {
                header: cdr::Header { stamp, frame_id: &view.camera },
                height: img.height(),
                width: img.width(),
                encoding: "rgb8",
                is_bigendian: 0,
                step,
                data: img.as_raw(),
            }
            .encode()
        }
    })
}

/// Encodes a frame set; `one_instant` stamps every view with the set's time instead of its own.
fn encode_set(set: &FrameSet, format: ImageFormat, one_instant: bool) -> Result<EncodedSet, WriteError> {
    let mut views = Vec::with_capacity(set.views.len());
    for view in &set.views {
        check_camera(&view.camera)?;
        let restamped;
        let view = if one_instant && view.stamp_ns != set.time_ns {
            restamped = View { stamp_ns: set.time_ns, ..view.clone() };
            &restamped
        } else {
            view
        };
        let log_time = log_time(|| image_topic(&view.camera), view.stamp_ns)?;
        let image = encode_image(view, format)?;
        let points = match &view.tracked_points {
            None => None,
            Some(points) => {
                let msg = TrackedPointsMessage::new(&view.camera, view.stamp_ns, points);
                Some(serde_json::to_vec(&msg).map_err(|e| WriteError::Encode {
                    topic: tracked_points_topic(&view.camera),
                    stamp_ns: view.stamp_ns,
                    source: EncodeError::Json(e),
                })?)
            }
        };
        views.push(EncodedView { camera: view.camera.clone(), log_time, image, points });
    }
    let joints = match &set.joints {
        None => None,
        Some(js) => {
            let topic = || JOINT_STATES_TOPIC.to_owned();
            let t = log_time(topic, set.time_ns)?;
            let stamp = cdr::Time::from_ns(set.time_ns).ok_or_else(|| WriteError::Time {
                topic: topic(),
                stamp_ns: set.time_ns,
                field: "header.stamp.sec",
            })?;
            let msg = cdr::JointState {
                header: cdr::Header { stamp, frame_id: "" },
                name: js.names.iter().map(String::as_str).collect(),
                position: js.positions.clone(),
                velocity: Vec::new(),
                effort: Vec::new(),
            };
            Some((t, msg.encode()))
        }
    };
    Ok(EncodedSet { views, joints })
}

impl<W: Write + Seek> RecordingWriter<W> {
    /// Starts a recording (writes the MCAP header).
    pub fn new(writer: W, options: WriterOptions) -> Result<Self, WriteError> {
        let compression = match options.compression {
            ChunkCompression::None => None,
            ChunkCompression::Zstd => Some(mcap::Compression::Zstd),
            ChunkCompression::Lz4 => Some(mcap::Compression::Lz4),
        };
        let mcap = mcap::WriteOptions::new()
            .library(LIBRARY)
            .profile("")
            .compression(compression)
            .compression_level(options.compression_level)
            // Multi-threaded zstd output depends on the thread count: keep it deterministic.
            .compression_threads(0)
            .chunk_size(Some(options.chunk_size.max(1)))
            .create(writer)
            .map_err(mcap_err("header"))?;
        Ok(Self {
            mcap: Some(mcap),
            options,
            cameras: Vec::new(),
            image_schema: None,
            tracked_schema: None,
            joint_schema: None,
            joint_channel: None,
            sequences: BTreeMap::new(),
            messages: 0,
        })
    }

    fn mcap(&mut self) -> Result<&mut mcap::Writer<W>, WriteError> {
        self.mcap.as_mut().ok_or(WriteError::Finished)
    }

    /// Number of messages written so far.
    #[must_use]
    pub fn message_count(&self) -> u64 {
        self.messages
    }

    /// Writes a metadata record with string key/values (scenario, seed, role, ...).
    pub fn write_metadata(&mut self, name: &str, metadata: BTreeMap<String, String>) -> Result<(), WriteError> {
        let record = mcap::records::Metadata { name: name.to_owned(), metadata };
        self.mcap()?.write_metadata(&record).map_err(mcap_err(format!("metadata {name}")))
    }

    fn image_schema_id(&mut self) -> Result<u16, WriteError> {
        if let Some(id) = self.image_schema {
            return Ok(id);
        }
        let (name, encoding, data) = match self.options.image_format {
            ImageFormat::FoxgloveCompressedPng | ImageFormat::FoxgloveCompressedJpeg(_) => {
                (pb::COMPRESSED_IMAGE_NAME, schema::ENCODING_PROTOBUF, pb::compressed_image_schema_data())
            }
            ImageFormat::Ros2CompressedJpeg(_) => (
                ros2::COMPRESSED_IMAGE_NAME,
                schema::ENCODING_ROS2MSG,
                ros2::compressed_image_definition().into_bytes(),
            ),
            ImageFormat::FoxgloveRaw => (pb::RAW_IMAGE_NAME, schema::ENCODING_PROTOBUF, pb::raw_image_schema_data()),
            ImageFormat::Ros2Image => {
                (ros2::IMAGE_NAME, schema::ENCODING_ROS2MSG, ros2::image_definition().into_bytes())
            }
        };
        let id = self.mcap()?.add_schema(name, encoding, &data).map_err(mcap_err(format!("schema {name}")))?;
        self.image_schema = Some(id);
        Ok(id)
    }

    fn camera_index(&mut self, camera: &str) -> Result<usize, WriteError> {
        if let Some(i) = self.cameras.iter().position(|c| c.name == camera) {
            return Ok(i);
        }
        check_camera(camera)?;
        let schema = self.image_schema_id()?;
        let encoding = match self.options.image_format {
            ImageFormat::Ros2Image | ImageFormat::Ros2CompressedJpeg(_) => schema::MESSAGE_CDR,
            _ => schema::MESSAGE_PROTOBUF,
        };
        let topic = image_topic(camera);
        let image = self
            .mcap()?
            .add_channel(schema, &topic, encoding, &BTreeMap::new())
            .map_err(mcap_err(format!("channel {topic}")))?;
        self.cameras.push(CameraChannels { name: camera.to_owned(), image, tracked: None });
        Ok(self.cameras.len() - 1)
    }

    fn tracked_channel(&mut self, camera_index: usize) -> Result<u16, WriteError> {
        if let Some(id) = self.cameras[camera_index].tracked {
            return Ok(id);
        }
        let schema = match self.tracked_schema {
            Some(id) => id,
            None => {
                let id = self
                    .mcap()?
                    .add_schema(
                        json_schema::TRACKED_POINTS_SCHEMA_NAME,
                        schema::ENCODING_JSONSCHEMA,
                        json_schema::TRACKED_POINTS_SCHEMA.as_bytes(),
                    )
                    .map_err(mcap_err("schema vrm.TrackedPoints"))?;
                self.tracked_schema = Some(id);
                id
            }
        };
        let topic = tracked_points_topic(&self.cameras[camera_index].name);
        let id = self
            .mcap()?
            .add_channel(schema, &topic, schema::MESSAGE_JSON, &BTreeMap::new())
            .map_err(mcap_err(format!("channel {topic}")))?;
        self.cameras[camera_index].tracked = Some(id);
        Ok(id)
    }

    fn joint_channel_id(&mut self) -> Result<u16, WriteError> {
        if let Some(id) = self.joint_channel {
            return Ok(id);
        }
        let schema = match self.joint_schema {
            Some(id) => id,
            None => {
                let id = self
                    .mcap()?
                    .add_schema(
                        ros2::JOINT_STATE_NAME,
                        schema::ENCODING_ROS2MSG,
                        ros2::joint_state_definition().as_bytes(),
                    )
                    .map_err(mcap_err("schema sensor_msgs/msg/JointState"))?;
                self.joint_schema = Some(id);
                id
            }
        };
        let id = self
            .mcap()?
            .add_channel(schema, JOINT_STATES_TOPIC, schema::MESSAGE_CDR, &BTreeMap::new())
            .map_err(mcap_err(format!("channel {JOINT_STATES_TOPIC}")))?;
        self.joint_channel = Some(id);
        Ok(id)
    }

    fn write_message(
        &mut self,
        channel_id: u16,
        log_time: u64,
        data: &[u8],
        topic: impl FnOnce() -> String,
    ) -> Result<(), WriteError> {
        let seq = self.sequences.entry(channel_id).or_insert(0);
        let sequence = *seq;
        *seq = seq.wrapping_add(1);
        let header = mcap::records::MessageHeader { channel_id, sequence, log_time, publish_time: log_time };
        self.mcap()?.write_to_known_channel(&header, data).map_err(|source| WriteError::Mcap {
            context: format!("message on {} at {log_time} ns", topic()),
            source,
        })?;
        self.messages += 1;
        Ok(())
    }

    fn write_encoded(&mut self, set: EncodedSet) -> Result<(), WriteError> {
        for view in set.views {
            let ci = self.camera_index(&view.camera)?;
            let ch = self.cameras[ci].image;
            self.write_message(ch, view.log_time, &view.image, || image_topic(&view.camera))?;
            if let Some(points) = view.points {
                let ch = self.tracked_channel(ci)?;
                self.write_message(ch, view.log_time, &points, || tracked_points_topic(&view.camera))?;
            }
        }
        if let Some((t, data)) = set.joints {
            let ch = self.joint_channel_id()?;
            self.write_message(ch, t, &data, || JOINT_STATES_TOPIC.to_owned())?;
        }
        Ok(())
    }

    /// Ends the current chunk and flushes the underlying writer, so that every message
    /// written so far is in the file: a reader following the growing file sees it, and a
    /// journal keeps it when the process is killed (see [`crate::reader`]).
    pub fn flush(&mut self) -> Result<(), WriteError> {
        self.mcap()?.flush().map_err(mcap_err("flush"))
    }

    /// Writes one frame set: an image per view, its tracked points, the joint state.
    pub fn write_frame_set(&mut self, set: &FrameSet) -> Result<(), WriteError> {
        let encoded = encode_set(set, self.options.image_format, false)?;
        self.write_encoded(encoded)
    }

    /// Writes a frame set with every view stamped with the set's time (`time_ns`), so that
    /// a reader's sync groups exactly these views into one set again, however far apart
    /// their own stamps were (within the sync tolerance that made the set). The live
    /// service's journal writes this way.
    pub fn write_frame_set_as_one_instant(&mut self, set: &FrameSet) -> Result<(), WriteError> {
        let encoded = encode_set(set, self.options.image_format, true)?;
        self.write_encoded(encoded)
    }

    /// Writes frame sets in order, encoding them (PNG) in parallel in batches of
    /// [`WriterOptions::batch_size`]. The bytes are the same as writing them one by one.
    pub fn write_frame_sets(&mut self, sets: &[FrameSet]) -> Result<(), WriteError> {
        let format = self.options.image_format;
        for batch in sets.chunks(self.options.batch_size.max(1)) {
            let encoded: Vec<EncodedSet> =
                batch.par_iter().map(|s| encode_set(s, format, false)).collect::<Result<_, _>>()?;
            for e in encoded {
                self.write_encoded(e)?;
            }
        }
        Ok(())
    }

    /// Writes the summary, indexes and footer, and returns the underlying writer.
    pub fn finish(mut self) -> Result<W, WriteError> {
        let mut mcap = self.mcap.take().ok_or(WriteError::Finished)?;
        mcap.finish().map_err(mcap_err("summary"))?;
        Ok(mcap.into_inner())
    }
}

/// The foxglove JSON form of a compressed image (used by tests and tools writing JSON).
#[must_use]
pub fn foxglove_compressed_image_json(camera: &str, stamp_ns: i64, format: &str, data: &[u8]) -> String {
    serde_json::json!({
        "timestamp": crate::json::JsonTime::from_ns(stamp_ns),
        "frame_id": camera,
        "format": format,
        "data": base64_encode(data),
    })
    .to_string()
}
