//! foxglove `RawImage` and `CompressedImage` (package `foxglove`, official field numbers) as
//! hand-written prost messages, and their binary `FileDescriptorSet` (schema encoding
//! `protobuf`), built with prost-types: no protoc, no build script.

use prost::Message as _;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};

/// Schema name of foxglove's raw image.
pub const RAW_IMAGE_NAME: &str = "foxglove.RawImage";
/// Schema name of foxglove's compressed image.
pub const COMPRESSED_IMAGE_NAME: &str = "foxglove.CompressedImage";

/// `google.protobuf.Timestamp`.
#[derive(Clone, Copy, PartialEq, Eq, prost::Message)]
pub struct Timestamp {
    /// Seconds since the epoch.
    #[prost(int64, tag = "1")]
    pub seconds: i64,
    /// Nanoseconds within the second, `0..1e9`.
    #[prost(int32, tag = "2")]
    pub nanos: i32,
}

impl Timestamp {
    /// From nanoseconds (negative times use a negative `seconds` and positive `nanos`).
    #[must_use]
    pub fn from_ns(ns: i64) -> Self {
        Self {
            seconds: ns.div_euclid(1_000_000_000),
            // In 0..1e9, fits.
            nanos: i32::try_from(ns.rem_euclid(1_000_000_000)).unwrap_or(0),
        }
    }

    /// To nanoseconds, `None` on overflow.
    #[must_use]
    pub fn to_ns(self) -> Option<i64> {
        self.seconds.checked_mul(1_000_000_000)?.checked_add(i64::from(self.nanos))
    }
}

/// `foxglove.CompressedImage`.
#[derive(Clone, PartialEq, prost::Message)]
pub struct CompressedImage {
    /// Timestamp of the image.
    #[prost(message, optional, tag = "1")]
    pub timestamp: Option<Timestamp>,
    /// Frame of reference (vrm writes the camera name).
    #[prost(string, tag = "4")]
    pub frame_id: String,
    /// Compressed image data.
    #[prost(bytes = "vec", tag = "2")]
    pub data: Vec<u8>,
    /// `png`, `jpeg`, ...
    #[prost(string, tag = "3")]
    pub format: String,
}

/// `foxglove.RawImage`.
#[derive(Clone, PartialEq, prost::Message)]
pub struct RawImage {
    /// Timestamp of the image.
    #[prost(message, optional, tag = "1")]
    pub timestamp: Option<Timestamp>,
    /// Frame of reference (vrm writes the camera name).
    #[prost(string, tag = "7")]
    pub frame_id: String,
    /// Width in pixels.
    #[prost(fixed32, tag = "2")]
    pub width: u32,
    /// Height in pixels.
    #[prost(fixed32, tag = "3")]
    pub height: u32,
    /// Pixel encoding (`rgb8`, `mono16`, ...).
    #[prost(string, tag = "4")]
    pub encoding: String,
    /// Bytes per row.
    #[prost(fixed32, tag = "5")]
    pub step: u32,
    /// Pixel data.
    #[prost(bytes = "vec", tag = "6")]
    pub data: Vec<u8>,
}

fn field(name: &str, number: i32, ty: Type, type_name: Option<&str>) -> FieldDescriptorProto {
    FieldDescriptorProto {
        name: Some(name.to_owned()),
        number: Some(number),
        label: Some(Label::Optional as i32),
        r#type: Some(ty as i32),
        type_name: type_name.map(str::to_owned),
        json_name: Some(json_name(name)),
        ..Default::default()
    }
}

fn json_name(name: &str) -> String {
    let mut out = String::with_capacity(name.len());
    let mut upper = false;
    for c in name.chars() {
        if c == '_' {
            upper = true;
        } else if upper {
            out.extend(c.to_uppercase());
            upper = false;
        } else {
            out.push(c);
        }
    }
    out
}

fn timestamp_file() -> FileDescriptorProto {
    FileDescriptorProto {
        name: Some("google/protobuf/timestamp.proto".to_owned()),
        package: Some("google.protobuf".to_owned()),
        message_type: vec![DescriptorProto {
            name: Some("Timestamp".to_owned()),
            field: vec![field("seconds", 1, Type::Int64, None), field("nanos", 2, Type::Int32, None)],
            ..Default::default()
        }],
        syntax: Some("proto3".to_owned()),
        ..Default::default()
    }
}

fn foxglove_file(file: &str, message: DescriptorProto) -> FileDescriptorProto {
    FileDescriptorProto {
        name: Some(file.to_owned()),
        package: Some("foxglove".to_owned()),
        dependency: vec!["google/protobuf/timestamp.proto".to_owned()],
        message_type: vec![message],
        syntax: Some("proto3".to_owned()),
        ..Default::default()
    }
}

const TS: Option<&str> = Some(".google.protobuf.Timestamp");

/// The `FileDescriptorSet` of `foxglove.CompressedImage` (with `google/protobuf/timestamp.proto`).
#[must_use]
pub fn compressed_image_descriptor_set() -> FileDescriptorSet {
    let message = DescriptorProto {
        name: Some("CompressedImage".to_owned()),
        field: vec![
            field("timestamp", 1, Type::Message, TS),
            field("frame_id", 4, Type::String, None),
            field("data", 2, Type::Bytes, None),
            field("format", 3, Type::String, None),
        ],
        ..Default::default()
    };
    FileDescriptorSet { file: vec![timestamp_file(), foxglove_file("foxglove/CompressedImage.proto", message)] }
}

/// The `FileDescriptorSet` of `foxglove.RawImage` (with `google/protobuf/timestamp.proto`).
#[must_use]
pub fn raw_image_descriptor_set() -> FileDescriptorSet {
    let message = DescriptorProto {
        name: Some("RawImage".to_owned()),
        field: vec![
            field("timestamp", 1, Type::Message, TS),
            field("frame_id", 7, Type::String, None),
            field("width", 2, Type::Fixed32, None),
            field("height", 3, Type::Fixed32, None),
            field("encoding", 4, Type::String, None),
            field("step", 5, Type::Fixed32, None),
            field("data", 6, Type::Bytes, None),
        ],
        ..Default::default()
    };
    FileDescriptorSet { file: vec![timestamp_file(), foxglove_file("foxglove/RawImage.proto", message)] }
}

/// Binary schema data of `foxglove.CompressedImage`.
#[must_use]
pub fn compressed_image_schema_data() -> Vec<u8> {
    compressed_image_descriptor_set().encode_to_vec()
}

/// Binary schema data of `foxglove.RawImage`.
#[must_use]
pub fn raw_image_schema_data() -> Vec<u8> {
    raw_image_descriptor_set().encode_to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn descriptor_set_round_trips() {
        let data = raw_image_schema_data();
        let set = FileDescriptorSet::decode(data.as_slice()).unwrap();
        assert_eq!(set.file.len(), 2);
        assert_eq!(set.file[1].package.as_deref(), Some("foxglove"));
        let fields = &set.file[1].message_type[0].field;
        assert_eq!(fields[1].name.as_deref(), Some("frame_id"));
        assert_eq!(fields[1].number, Some(7));
        assert_eq!(json_name("frame_id"), "frameId");
    }

    #[test]
    fn timestamp_ns() {
        for ns in [0, 1, 1_700_000_000_123_456_789, -1, -1_500_000_000] {
            assert_eq!(Timestamp::from_ns(ns).to_ns(), Some(ns));
        }
        assert_eq!(Timestamp::from_ns(-1).nanos, 999_999_999);
    }
}
