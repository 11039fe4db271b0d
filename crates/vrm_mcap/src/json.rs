//! JSON message forms: vrm's tracked points (see [`crate::schema::json`] for the schema),
//! foxglove's JSON `RawImage` / `CompressedImage` (`data` base64), and a JSON joint state.
//!
//! The JSON joint state accepted on a channel whose schema is named
//! `sensor_msgs/msg/JointState` with message encoding `json` has the ROS 2 field names:
//! `{"header": {"stamp": {"sec": 1, "nanosec": 2}, "frame_id": ""}, "name": [...],
//! "position": [...]}`; a top-level foxglove-style `"timestamp": {"sec", "nsec"}` is accepted
//! instead of `header`.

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

const B64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Standard base64 with padding.
#[must_use]
pub fn base64_encode(data: &[u8]) -> String {
    let mut out = String::with_capacity(data.len().div_ceil(3) * 4);
    for c in data.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for i in 0..4 {
            if i <= c.len() {
                out.push(B64[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Decodes standard or URL-safe base64 (padding optional, ASCII whitespace ignored).
pub fn base64_decode(s: &str) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(s.len() / 4 * 3);
    let mut acc = 0u32;
    let mut bits = 0u32;
    for (i, c) in s.bytes().enumerate() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            b'=' => break,
            b' ' | b'\n' | b'\r' | b'\t' => continue,
            _ => return Err(format!("invalid base64 character {:?} at {i}", c as char)),
        };
        acc = (acc << 6) | u32::from(v);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Ok(out)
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
