//! # vrm_mcap — reading and writing vrm recordings (MCAP)
//!
//! Multi-camera recordings in, [`FrameSet`](vrm_core::FrameSet)s out — and back.
//!
//! Key types:
//! - [`RecordingWriter`] with [`WriterOptions`] / [`ImageFormat`]: writes frame sets as a
//!   chunked, compressed, indexed MCAP file, deterministically (same input ⇒ same bytes).
//! - [`FrameSetReader`] with [`IngestOptions`] ([`ReadOptions`] + [`SyncOptions`] +
//!   [`DecodeOptions`]): streams a recording as an iterator of `Result<FrameSet, IngestError>`
//!   in time order, with bounded memory, parallel decoding (JPEG at the DCT scale the images are
//!   used at) and [`IngestStats`] at the end.
//! - [`MessageStream`]: the raw message layer (indexed or linear reading, following a file
//!   that is still being written ([`FollowOptions`]), truncation and corrupt-chunk handling,
//!   [`Diagnostic`]s).
//! - [`inspect()`](inspect::inspect) → [`Inspection`]: what `vrm inspect` prints.
//!
//! Modules by job: [`schema`] (protobuf descriptors, ROS 2 definitions, JSON Schemas),
//! [`cdr`], [`json`], [`decode`], [`writer`], [`reader`], [`sync`], [`ingest`], [`inspect`](mod@inspect).
//!
//! ## Recording layout (what [`RecordingWriter`] writes)
//!
//! | topic | schema | schema encoding | message encoding |
//! |---|---|---|---|
//! | `/<camera>/image` | `foxglove.CompressedImage` (PNG, the default, or JPEG), `foxglove.RawImage` (rgb8), `sensor_msgs/msg/Image` (rgb8) or `sensor_msgs/msg/CompressedImage` (JPEG) | `protobuf` / `ros2msg` | `protobuf` / `cdr` |
//! | `/<camera>/tracked_points` | `vrm.TrackedPoints` ([schema](schema::json)) | `jsonschema` | `json` |
//! | `/joint_states` | `sensor_msgs/msg/JointState` | `ros2msg` | `cdr` |
//!
//! plus metadata records such as `vrm.recording` (scenario, seed, role, …). Image stamps
//! (header / timestamp, log time and publish time) are [`View::stamp_ns`](vrm_core::View);
//! `frame_id` is the camera name; joint states are stamped with the frame set's time.
//!
//! ## What the reader accepts
//!
//! Images: `foxglove.RawImage` / `foxglove.CompressedImage` in protobuf or JSON (base64
//! `data`), `sensor_msgs/msg/Image` / `sensor_msgs/msg/CompressedImage` in CDR; pixel
//! encodings and rules in [`decode`]. Joint states: `sensor_msgs/msg/JointState` in CDR or
//! JSON ([`json`]). Tracked points: `vrm.TrackedPoints`. Other schemas are skipped and counted
//! per topic. Sync rules in [`sync`]: each set is anchored on the slowest camera and takes the
//! nearest image of every other camera within the tolerance; the default tolerance is half the
//! anchor's frame interval, or 50 ms ([`DEFAULT_FALLBACK_TOLERANCE_NS`]) for one-shot captures
//! that have no interval to measure.
//!
//! ## Example
//!
//! ```
//! use std::collections::BTreeMap;
//! use std::io::Cursor;
//! use vrm_core::{FrameSet, JointState, RgbImage, View};
//! use vrm_mcap::{FrameSetReader, ImageFormat, IngestOptions, RecordingWriter, WriterOptions};
//!
//! let sets: Vec<FrameSet> = (0..5i64)
//!     .map(|k| {
//!         let t = 1_700_000_000_000_000_000 + k * 100_000_000;
//!         FrameSet {
//!             time_ns: t,
//!             views: ["left", "right"]
//!                 .iter()
//!                 .map(|cam| View {
//!                     camera: cam.to_string(),
//!                     stamp_ns: t,
//!                     image: RgbImage::filled(8, 6, [k as u8 * 40, 0, 200]),
//!                     tracked_points: None,
//!                 })
//!                 .collect(),
//!             joints: Some(JointState { names: vec!["j1".into()], positions: vec![k as f64] }),
//!         }
//!     })
//!     .collect();
//!
//! let options = WriterOptions { image_format: ImageFormat::FoxgloveCompressedPng, ..Default::default() };
//! let mut writer = RecordingWriter::new(Cursor::new(Vec::new()), options)?;
//! writer.write_metadata("vrm.recording", BTreeMap::from([("seed".into(), "7".into())]))?;
//! writer.write_frame_sets(&sets)?;
//! let bytes = writer.finish()?.into_inner();
//!
//! let mut reader = FrameSetReader::new(Cursor::new(bytes), "<memory>", IngestOptions::default())?;
//! let read: Vec<FrameSet> = reader.by_ref().collect::<Result<_, _>>()?;
//! assert_eq!(read, sets);
//! assert_eq!(reader.stats().sync.complete_sets, 5);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod cdr;
pub mod decode;
pub mod error;
pub mod ingest;
pub mod inspect;
pub mod jpeg;
pub mod json;
pub mod reader;
pub mod schema;
pub mod sync;
pub mod writer;

pub use error::{CameraSizeError, EncodeError, IngestError, WriteError};
pub use ingest::{camera_name, DecodeOptions, FrameSetReader, ImageSizes, IngestOptions, IngestStats};
pub use inspect::{inspect, inspect_reader, InspectOptions, Inspection};
pub use reader::{ChannelInfo, Diagnostic, FollowOptions, MessageStream, Poll, RawMessage, ReadMode, ReadOptions};
pub use schema::MessageKind;
pub use sync::{SyncOptions, SyncStats, ToleranceSource, DEFAULT_FALLBACK_TOLERANCE_NS};
pub use writer::{
    image_topic, tracked_points_topic, ChunkCompression, ImageFormat, RecordingWriter, WriterOptions,
    DEFAULT_JPEG_QUALITY, JOINT_STATES_TOPIC, RECORDING_METADATA,
};
