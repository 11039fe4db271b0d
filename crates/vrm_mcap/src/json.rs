//! JSON message forms: vrm's tracked points (see [`crate::schema::json`] for the schema),
//! foxglove's JSON `RawImage` / `CompressedImage` (`data` base64), and a JSON joint state.
//!
//! The JSON joint state accepted on a channel whose schema is named
//! `sensor_msgs/msg/JointState` with message encoding `json` has the ROS 2 field names:
//! `{"header": {"stamp": {"sec": 1, "nanosec": 2}, "frame_id": ""}, "name": [...],
//! "position": [...]}`; a top-level foxglove-style `"timestamp": {"sec", "nsec"}` is accepted
//! instead of `header`.

use std::borrow::Cow;

use base64::engine::general_purpose::{GeneralPurpose, GeneralPurposeConfig, STANDARD};
use base64::engine::DecodePaddingMode;
use base64::{alphabet, Engine as _};
use serde::{Deserialize, Serialize};
use vrm_core::TrackedPoint;

/// foxglove's JSON time, `{"sec": .., "nsec": ..}`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct JsonTime {
    /// Seconds.
    pub sec: i64,
    /// Nanoseconds within the second.
    #[serde(default)]
    pub nsec: i64,
}

impl JsonTime {
    /// From nanoseconds.
    #[must_use]
    pub fn from_ns(ns: i64) -> Self {
        Self { sec: ns.div_euclid(1_000_000_000), nsec: ns.rem_euclid(1_000_000_000) }
    }
    /// To nanoseconds, `None` on overflow.
    #[must_use]
    pub fn to_ns(self) -> Option<i64> {
        self.sec.checked_mul(1_000_000_000)?.checked_add(self.nsec)
    }
}

/// One point of a [`TrackedPointsMessage`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct JsonPoint {
    /// Link index.
    pub link: u16,
    /// Column, pixels.
    pub u: f32,
    /// Row, pixels.
    pub v: f32,
    /// Visibility.
    pub visible: bool,
}

/// The `vrm.TrackedPoints` message.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackedPointsMessage {
    /// Stamp of the image the points belong to.
    pub timestamp: JsonTime,
    /// Camera name.
    pub camera: String,
    /// The points.
    pub points: Vec<JsonPoint>,
}

impl TrackedPointsMessage {
    /// Builds the message of one view.
    #[must_use]
    pub fn new(camera: &str, stamp_ns: i64, points: &[TrackedPoint]) -> Self {
        Self {
            timestamp: JsonTime::from_ns(stamp_ns),
            camera: camera.to_owned(),
            points: points.iter().map(|p| JsonPoint { link: p.link, u: p.u, v: p.v, visible: p.visible }).collect(),
        }
    }

    /// The points as core types.
    #[must_use]
    pub fn to_points(&self) -> Vec<TrackedPoint> {
        self.points.iter().map(|p| TrackedPoint { link: p.link, u: p.u, v: p.v, visible: p.visible }).collect()
    }
}

/// foxglove `CompressedImage` in JSON.
#[derive(Clone, Debug, Deserialize)]
pub struct JsonCompressedImage {
    /// Stamp.
    #[serde(default)]
    pub timestamp: Option<JsonTime>,
    /// Frame id.
    #[serde(default)]
    pub frame_id: String,
    /// Base64 data.
    #[serde(default)]
    pub data: String,
    /// Format.
    #[serde(default)]
    pub format: String,
}

/// foxglove `RawImage` in JSON.
#[derive(Clone, Debug, Deserialize)]
pub struct JsonRawImage {
    /// Stamp.
    #[serde(default)]
    pub timestamp: Option<JsonTime>,
    /// Frame id.
    #[serde(default)]
    pub frame_id: String,
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Pixel encoding.
    pub encoding: String,
    /// Bytes per row.
    #[serde(default)]
    pub step: u32,
    /// Base64 pixels.
    #[serde(default)]
    pub data: String,
}

/// ROS 2 JSON time.
#[derive(Clone, Copy, Debug, Deserialize, Default)]
pub struct RosJsonTime {
    /// Seconds.
    #[serde(default)]
    pub sec: i64,
    /// Nanoseconds.
    #[serde(default, alias = "nsec")]
    pub nanosec: i64,
}

/// ROS 2 JSON header.
#[derive(Clone, Debug, Deserialize, Default)]
pub struct RosJsonHeader {
    /// Stamp.
    #[serde(default)]
    pub stamp: RosJsonTime,
}

/// A JSON joint state.
#[derive(Clone, Debug, Deserialize)]
pub struct JsonJointState {
    /// ROS 2 header.
    #[serde(default)]
    pub header: Option<RosJsonHeader>,
    /// Foxglove-style stamp (used when there is no header).
    #[serde(default)]
    pub timestamp: Option<JsonTime>,
    /// Joint names.
    #[serde(alias = "names")]
    pub name: Vec<String>,
    /// Joint positions.
    #[serde(alias = "positions")]
    pub position: Vec<f64>,
}

impl JsonJointState {
    /// Stamp in nanoseconds (0 when absent).
    #[must_use]
    pub fn stamp_ns(&self) -> i64 {
        if let Some(h) = &self.header {
            return h.stamp.sec.saturating_mul(1_000_000_000).saturating_add(h.stamp.nanosec);
        }
        self.timestamp.and_then(JsonTime::to_ns).unwrap_or(0)
    }
}

/// Decoding accepts what JSON producers write: padding or none, and bits after the last
/// full byte ignored.
const LENIENT: GeneralPurposeConfig = GeneralPurposeConfig::new()
    .with_decode_padding_mode(DecodePaddingMode::Indifferent)
    .with_decode_allow_trailing_bits(true);
const STANDARD_LENIENT: GeneralPurpose = GeneralPurpose::new(&alphabet::STANDARD, LENIENT);
const URL_SAFE_LENIENT: GeneralPurpose = GeneralPurpose::new(&alphabet::URL_SAFE, LENIENT);

/// Standard base64 with padding (the `base64` crate).
#[must_use]
pub fn base64_encode(data: &[u8]) -> String {
    STANDARD.encode(data)
}

/// Decodes standard or URL-safe base64 (padding optional, ASCII whitespace — space, tab,
/// CR, LF — ignored) with the `base64` crate. A text with `-` or `_` is read as URL-safe.
pub fn base64_decode(s: &str) -> Result<Vec<u8>, base64::DecodeError> {
    let space = |b: &u8| matches!(b, b' ' | b'\n' | b'\r' | b'\t');
    let bytes = s.as_bytes();
    let compact: Cow<'_, [u8]> =
        if bytes.iter().any(space) { bytes.iter().copied().filter(|b| !space(b)).collect() } else { bytes.into() };
    let engine = if compact.iter().any(|&b| b == b'-' || b == b'_') { &URL_SAFE_LENIENT } else { &STANDARD_LENIENT };
    engine.decode(&compact)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trip() {
        for n in 0..20u8 {
            let data: Vec<u8> = (0..n).map(|i| i.wrapping_mul(37)).collect();
            let enc = base64_encode(&data);
            assert_eq!(enc.len() % 4, 0);
            assert_eq!(base64_decode(&enc).unwrap(), data);
        }
        assert_eq!(base64_encode(b"foobar"), "Zm9vYmFy");
        assert_eq!(base64_encode(b"fo"), "Zm8=");
        assert!(base64_decode("Zm9v!").is_err());
        // RFC 4648 test vectors, and the lenient forms: no padding, whitespace, URL-safe.
        for (plain, coded) in
            [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foob", "Zm9vYg=="), ("fooba", "Zm9vYmE=")]
        {
            assert_eq!(base64_encode(plain.as_bytes()), coded);
            assert_eq!(base64_decode(coded).unwrap(), plain.as_bytes());
            assert_eq!(base64_decode(coded.trim_end_matches('=')).unwrap(), plain.as_bytes());
        }
        assert_eq!(base64_decode("Zm9v\nYmFy\r\n").unwrap(), b"foobar");
        assert_eq!(base64_decode(" Zm9v YmE ").unwrap(), b"fooba");
        // 0xfb 0xff: `+/8=` standard, `-_8` URL-safe.
        assert_eq!(base64_decode("+/8=").unwrap(), [0xfb, 0xff]);
        assert_eq!(base64_decode("-_8").unwrap(), [0xfb, 0xff]);
        assert!(base64_decode("Zm9v=Zm9v").is_err());
    }

    #[test]
    fn joint_state_json_forms() {
        let a: JsonJointState = serde_json::from_str(
            r#"{"header":{"stamp":{"sec":1,"nanosec":5},"frame_id":""},"name":["a"],"position":[1.0]}"#,
        )
        .unwrap();
        assert_eq!(a.stamp_ns(), 1_000_000_005);
        let b: JsonJointState =
            serde_json::from_str(r#"{"timestamp":{"sec":2,"nsec":0},"names":["a"],"positions":[1.0]}"#).unwrap();
        assert_eq!(b.stamp_ns(), 2_000_000_000);
    }
}
