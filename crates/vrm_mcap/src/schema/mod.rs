//! Schemas: names, encodings and schema data of every message type vrm reads or writes.
//!
//! - [`protobuf`]: foxglove `RawImage` / `CompressedImage` as prost messages, and the binary
//!   `FileDescriptorSet` written as their MCAP schema data.
//! - [`ros2`]: ROS 2 `.msg` definitions (`ros2msg`, concatenated the way rosbag2 writes them).
//! - [`json`]: JSON Schemas for the JSON forms (our tracked points, foxglove images).

pub mod json;
pub mod protobuf;
pub mod ros2;

/// Schema encoding of protobuf schemas.
pub const ENCODING_PROTOBUF: &str = "protobuf";
/// Schema encoding of ROS 2 message definitions.
pub const ENCODING_ROS2MSG: &str = "ros2msg";
/// Schema encoding of JSON Schemas.
pub const ENCODING_JSONSCHEMA: &str = "jsonschema";
/// Message encoding of CDR (ROS 2).
pub const MESSAGE_CDR: &str = "cdr";
/// Message encoding of protobuf.
pub const MESSAGE_PROTOBUF: &str = "protobuf";
/// Message encoding of JSON.
pub const MESSAGE_JSON: &str = "json";

/// The kind of message a channel carries, decided from its schema name and message encoding.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MessageKind {
    /// `foxglove.RawImage` in protobuf.
    FoxgloveRawImageProtobuf,
    /// `foxglove.CompressedImage` in protobuf.
    FoxgloveCompressedImageProtobuf,
    /// `foxglove.RawImage` in JSON (`data` base64).
    FoxgloveRawImageJson,
    /// `foxglove.CompressedImage` in JSON (`data` base64).
    FoxgloveCompressedImageJson,
    /// ROS 2 `sensor_msgs/msg/Image` in CDR.
    Ros2Image,
    /// ROS 2 `sensor_msgs/msg/CompressedImage` in CDR.
    Ros2CompressedImage,
    /// ROS 2 `sensor_msgs/msg/JointState` in CDR.
    Ros2JointState,
    /// A JSON joint state (`sensor_msgs/msg/JointState` field names, see [`crate::json`]).
    JointStateJson,
    /// Our tracked points ([`json::TRACKED_POINTS_SCHEMA_NAME`]) in JSON.
    TrackedPointsJson,
}

impl MessageKind {
    /// Classifies a channel; `None` for schemas vrm does not read.
    #[must_use]
    pub fn classify(schema_name: &str, message_encoding: &str) -> Option<Self> {
        let name = schema_name.trim();
        match message_encoding {
            MESSAGE_PROTOBUF => match name {
                protobuf::RAW_IMAGE_NAME => Some(Self::FoxgloveRawImageProtobuf),
                protobuf::COMPRESSED_IMAGE_NAME => Some(Self::FoxgloveCompressedImageProtobuf),
                _ => None,
            },
            MESSAGE_JSON => match name {
                protobuf::RAW_IMAGE_NAME => Some(Self::FoxgloveRawImageJson),
                protobuf::COMPRESSED_IMAGE_NAME => Some(Self::FoxgloveCompressedImageJson),
                json::TRACKED_POINTS_SCHEMA_NAME => Some(Self::TrackedPointsJson),
                n if ros2_name_is(n, "sensor_msgs", "JointState") => Some(Self::JointStateJson),
                _ => None,
            },
            MESSAGE_CDR => {
                if ros2_name_is(name, "sensor_msgs", "Image") {
                    Some(Self::Ros2Image)
                } else if ros2_name_is(name, "sensor_msgs", "CompressedImage") {
                    Some(Self::Ros2CompressedImage)
                } else if ros2_name_is(name, "sensor_msgs", "JointState") {
                    Some(Self::Ros2JointState)
                } else {
                    None
                }
            }
            _ => None,
        }
    }

    /// Whether the kind carries images.
    #[must_use]
    pub fn is_image(self) -> bool {
        matches!(
            self,
            Self::FoxgloveRawImageProtobuf
                | Self::FoxgloveCompressedImageProtobuf
                | Self::FoxgloveRawImageJson
                | Self::FoxgloveCompressedImageJson
                | Self::Ros2Image
                | Self::Ros2CompressedImage
        )
    }

    /// Whether the kind carries joint states.
    #[must_use]
    pub fn is_joint_state(self) -> bool {
        matches!(self, Self::Ros2JointState | Self::JointStateJson)
    }
}

/// `pkg/msg/Name` or the ROS 1 style `pkg/Name`.
fn ros2_name_is(name: &str, package: &str, message: &str) -> bool {
    let Some(rest) = name.strip_prefix(package).and_then(|r| r.strip_prefix('/')) else {
        return false;
    };
    rest == message || rest.strip_prefix("msg/") == Some(message)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classify_known_and_unknown() {
        assert_eq!(MessageKind::classify("sensor_msgs/msg/Image", "cdr"), Some(MessageKind::Ros2Image));
        assert_eq!(MessageKind::classify("sensor_msgs/Image", "cdr"), Some(MessageKind::Ros2Image));
        assert_eq!(
            MessageKind::classify("foxglove.CompressedImage", "json"),
            Some(MessageKind::FoxgloveCompressedImageJson)
        );
        assert_eq!(MessageKind::classify("sensor_msgs/msg/Imagery", "cdr"), None);
        assert_eq!(MessageKind::classify("foxglove.RawImage", "cdr"), None);
    }
}
