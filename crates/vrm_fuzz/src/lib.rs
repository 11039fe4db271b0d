//! Every decoder a remote peer reaches, as a fuzz target: one function per target that takes
//! arbitrary bytes, runs them through the decoder the live service (`vrm serve`) or the
//! readers run them through, and returns whether they decoded. A target must never panic,
//! hang or allocate without bound, whatever the bytes; an `Err` is the right answer to bad
//! input.
//!
//! | target | what a peer sends | decoder |
//! |---|---|---|
//! | [`ros2_image`] | a camera key's `sensor_msgs/msg/Image` CDR | `vrm_mcap::decode::parse_image` + `to_rgb` |
//! | [`ros2_compressed_image`] | `sensor_msgs/msg/CompressedImage` CDR (PNG, JPEG) | the same, full and DCT-scaled |
//! | [`foxglove_raw_image`] | `foxglove.RawImage` protobuf | the same |
//! | [`foxglove_compressed_image`] | `foxglove.CompressedImage` protobuf | the same |
//! | [`joint_state`] | the joint key's `sensor_msgs/msg/JointState` CDR | `decode_joint_state` |
//! | [`plan_request`] | the plan query's JSON, images in base64 | `PlanRequest` + `into_query` (images decoded) |
//! | [`recording`] | an MCAP file (a recording, the learn mode's journal) | `FrameSetReader` |
//!
//! Two ways to run them: `fuzz/` is a cargo-fuzz project with one libFuzzer target per
//! function (`cargo +nightly fuzz run <target>`, `scripts/fuzz.sh`), and this crate's test
//! `short_run` feeds each target vrm's own messages and thousands of deterministic
//! mutations of them on the stable toolchain, in CI. Figures: docs/results.md ("Fuzzing").
//!
//! ```
//! // Bytes that are no message are an error, not a panic.
//! assert!(!vrm_fuzz::ros2_image(b"\x00\x01\x00\x00\xff\xff\xff\xff"));
//! assert!(!vrm_fuzz::plan_request(br#"{"start":{"kind":"node","node":1},"goal":{}}"#));
//! ```

use std::io::Cursor;

use vrm_core::preprocess::PreprocessConfig;
use vrm_mcap::decode::{decode_joint_state, parse_image, JpegTarget};
use vrm_mcap::{FrameSetReader, IngestOptions, MessageKind};

/// The most frame sets [`recording`] reads from one input (bounds a run's time).
pub const RECORDING_FRAME_SETS: usize = 64;

fn image(kind: MessageKind, data: &[u8]) -> bool {
    let Ok(msg) = parse_image(kind, data) else { return false };
    let full = msg.payload.to_rgb().is_ok();
    // The build decodes JPEG cameras scaled to the working size (DCT scaling).
    let target = JpegTarget { working_size: PreprocessConfig::default().working_size(), oversampling: 1 };
    let scaled = msg.payload.to_rgb_scaled(Some(target)).is_ok();
    full || scaled
}

/// A ROS 2 `sensor_msgs/msg/Image` (CDR); true when it decodes to pixels.
pub fn ros2_image(data: &[u8]) -> bool {
    image(MessageKind::Ros2Image, data)
}

/// A ROS 2 `sensor_msgs/msg/CompressedImage` (CDR).
pub fn ros2_compressed_image(data: &[u8]) -> bool {
    image(MessageKind::Ros2CompressedImage, data)
}

/// A `foxglove.RawImage` (protobuf).
pub fn foxglove_raw_image(data: &[u8]) -> bool {
    image(MessageKind::FoxgloveRawImageProtobuf, data)
}

/// A `foxglove.CompressedImage` (protobuf).
pub fn foxglove_compressed_image(data: &[u8]) -> bool {
    image(MessageKind::FoxgloveCompressedImageProtobuf, data)
}

/// A ROS 2 `sensor_msgs/msg/JointState` (CDR).
pub fn joint_state(data: &[u8]) -> bool {
    decode_joint_state(MessageKind::Ros2JointState, data).is_ok()
}

/// The plan query's payload: a `PlanRequest` JSON, made a query (images decoded, the
/// timeout turned into a deadline) as the service does.
pub fn plan_request(data: &[u8]) -> bool {
    let Ok(request) = serde_json::from_slice::<vrm_pipeline::PlanRequest>(data) else { return false };
    request.into_query(std::time::Instant::now()).is_ok()
}

/// An MCAP recording (or a journal file): up to [`RECORDING_FRAME_SETS`] frame sets read;
/// true when every one read was whole.
pub fn recording(data: &[u8]) -> bool {
    let Ok(reader) = FrameSetReader::new(Cursor::new(data), "fuzz input", IngestOptions::default()) else {
        return false;
    };
    let mut ok = true;
    for set in reader.take(RECORDING_FRAME_SETS) {
        ok &= set.is_ok();
        if set.is_err() {
            break;
        }
    }
    ok
}

/// A fuzz target: the bytes decoded, `true` when they were a whole message.
pub type Target = fn(&[u8]) -> bool;

/// Every target by name, for the drivers.
pub const TARGETS: [(&str, Target); 7] = [
    ("ros2_image", ros2_image),
    ("ros2_compressed_image", ros2_compressed_image),
    ("foxglove_raw_image", foxglove_raw_image),
    ("foxglove_compressed_image", foxglove_compressed_image),
    ("joint_state", joint_state),
    ("plan_request", plan_request),
    ("recording", recording),
];
