//! Writer tests: round trip through our reader for every image format and compression,
//! determinism, layout (topics, schemas, metadata).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::Cursor;

use crate::common::*;
use vrm_mcap::{
    ChunkCompression, ImageFormat, MessageKind, MessageStream, ReadOptions, RecordingWriter, WriterOptions,
};

const FORMATS: [ImageFormat; 3] =
    [ImageFormat::FoxgloveCompressedPng, ImageFormat::FoxgloveRaw, ImageFormat::Ros2Image];

#[test]
fn round_trip_every_format_and_compression() {
    let sets = frame_sets(12, &["left", "right"], 9, 7, true, true);
    for format in FORMATS {
        for compression in [ChunkCompression::Zstd, ChunkCompression::Lz4, ChunkCompression::None] {
            let bytes = write(
                &sets,
                WriterOptions { image_format: format, compression, chunk_size: 4096, ..WriterOptions::default() },
            );
            let (read, stats) = read(&bytes);
            assert_eq!(read, sets, "{format:?} {compression:?}");
            assert_eq!(stats.sync.complete_sets, 12);
            assert_eq!(stats.sync.dropped_sets, 0);
            assert_eq!(stats.sync.cameras, vec!["left", "right"]);
        }
    }
}

#[test]
fn round_trip_without_joints_or_points_and_with_jitter() {
    let mut sets = frame_sets(10, &["a", "b", "c"], 4, 4, false, false);
    for (k, s) in sets.iter_mut().enumerate() {
        s.views[1].stamp_ns += (k as i64 % 3 - 1) * 7_000_000;
        s.views[2].stamp_ns -= (k as i64 % 2) * 11_000_000;
    }
    let (read, _) = read(&write_format(&sets, ImageFormat::Ros2Image));
    assert_eq!(read, sets);
}

#[test]
fn deterministic_bytes() {
    let sets = frame_sets(40, &["left", "right"], 16, 12, true, true);
    for format in FORMATS {
        let a = write_format(&sets, format);
        let b = write_format(&sets, format);
        assert_eq!(a, b, "{format:?}: two writes differ");
        // one by one == batched (parallel encoding does not change bytes)
        let mut w = RecordingWriter::new(
            Cursor::new(Vec::new()),
            WriterOptions { image_format: format, ..WriterOptions::default() },
        )
        .unwrap();
        w.write_metadata(
            "vrm.recording",
            [("scenario", "planar3"), ("seed", "42"), ("role", "samples")]
                .into_iter()
                .map(|(k, v)| (k.to_owned(), v.to_owned()))
                .collect(),
        )
        .unwrap();
        for s in &sets {
            w.write_frame_set(s).unwrap();
        }
        let c = w.finish().unwrap().into_inner();
        assert_eq!(a, c, "{format:?}: batched and one-by-one writes differ");
    }
}

#[test]
fn layout_topics_schemas_metadata() {
    let sets = frame_sets(3, &["front", "side"], 4, 3, true, true);
    let jpeg = [ImageFormat::FoxgloveCompressedJpeg(90), ImageFormat::Ros2CompressedJpeg(90)];
    for format in FORMATS.into_iter().chain(jpeg) {
        let bytes = write_format(&sets, format);
        let mut stream = MessageStream::new(Cursor::new(bytes), "mem", ReadOptions::default()).unwrap();
        let n = stream.by_ref().count();
        assert_eq!(n, 3 * (2 + 2 + 1));
        let mut chans: Vec<_> = stream
            .channels()
            .map(|c| (c.topic.clone(), c.schema_name.clone(), c.schema_encoding.clone(), c.message_encoding.clone()))
            .collect();
        chans.sort();
        let (img_schema, img_enc, msg_enc) = match format {
            ImageFormat::FoxgloveCompressedPng => ("foxglove.CompressedImage", "protobuf", "protobuf"),
            ImageFormat::FoxgloveRaw => ("foxglove.RawImage", "protobuf", "protobuf"),
            ImageFormat::Ros2Image => ("sensor_msgs/msg/Image", "ros2msg", "cdr"),
            ImageFormat::FoxgloveCompressedJpeg(_) => ("foxglove.CompressedImage", "protobuf", "protobuf"),
            ImageFormat::Ros2CompressedJpeg(_) => ("sensor_msgs/msg/CompressedImage", "ros2msg", "cdr"),
        };
        let s = |a: &str, b: &str, c: &str, d: &str| (a.to_owned(), b.to_owned(), c.to_owned(), d.to_owned());
        assert_eq!(
            chans,
            vec![
                s("/front/image", img_schema, img_enc, msg_enc),
                s("/front/tracked_points", "vrm.TrackedPoints", "jsonschema", "json"),
                s("/joint_states", "sensor_msgs/msg/JointState", "ros2msg", "cdr"),
                s("/side/image", img_schema, img_enc, msg_enc),
                s("/side/tracked_points", "vrm.TrackedPoints", "jsonschema", "json"),
            ]
        );
        assert!(stream.channels().all(|c| c.kind.is_some()));
        assert!(stream.channels().any(|c| c.kind == Some(MessageKind::TrackedPointsJson)));
        let md = stream.metadata();
        assert_eq!(md.len(), 1);
        assert_eq!(md[0].0, "vrm.recording");
        assert_eq!(md[0].1.get("seed").map(String::as_str), Some("42"));
    }
}

#[test]
fn rejects_bad_camera_names_and_negative_times() {
    let mut sets = frame_sets(1, &["a"], 2, 2, false, false);
    sets[0].views[0].camera = "a/b".into();
    let mut w = RecordingWriter::new(Cursor::new(Vec::new()), WriterOptions::default()).unwrap();
    let e = w.write_frame_set(&sets[0]).unwrap_err();
    assert!(e.to_string().contains("a/b"), "{e}");
    let mut sets = frame_sets(1, &["a"], 2, 2, false, false);
    sets[0].views[0].stamp_ns = -5;
    let e = w.write_frame_set(&sets[0]).unwrap_err();
    assert!(e.to_string().contains("/a/image") && e.to_string().contains("-5"), "{e}");
}
