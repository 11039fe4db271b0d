//! Reader robustness against known truth: truncation, corrupt chunks, unknown schemas, size
//! changes, undecodable images, empty recordings, sync with jitter and missing cameras, and a
//! no-panic fuzz over byte flips and truncations.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::Cursor;

use crate::common::*;
use prost::Message as _;
use vrm_mcap::cdr;
use vrm_mcap::schema::{protobuf as pb, ros2};
use vrm_mcap::{
    inspect_reader, ChunkCompression, FrameSetReader, ImageFormat, IngestError, IngestOptions, InspectOptions,
    MessageStream, ReadMode, ReadOptions, SyncOptions, WriterOptions,
};

fn small_chunks(format: ImageFormat, compression: ChunkCompression) -> WriterOptions {
    WriterOptions { image_format: format, compression, chunk_size: 2048, ..WriterOptions::default() }
}

/// Messages per chunk of a complete file, in file order, with chunk (start, end) offsets.
fn chunk_table(bytes: &[u8]) -> Vec<(u64, u64, usize)> {
    let summary = mcap::read::Summary::read(bytes).unwrap().unwrap();
    let mut idx = summary.chunk_indexes.clone();
    idx.sort_by_key(|c| c.chunk_start_offset);
    idx.iter()
        .map(|c| {
            let n = summary.stream_chunk(bytes, c).unwrap().count();
            (c.chunk_start_offset, c.chunk_start_offset + c.chunk_length, n)
        })
        .collect()
}

#[test]
fn truncated_file_delivers_complete_chunks_and_one_warning() {
    let sets = frame_sets(30, &["a", "b"], 8, 8, true, false);
    let full = write(&sets, small_chunks(ImageFormat::FoxgloveRaw, ChunkCompression::Zstd));
    let table = chunk_table(&full);
    assert!(table.len() > 5, "want many chunks, got {}", table.len());
    for cut in [table[2].1 + 3, (table[4].0 + table[4].1) / 2, table[table.len() - 1].1 + 1, full.len() as u64 - 20] {
        let data = &full[..cut as usize];
        let mut s = MessageStream::new(Cursor::new(data.to_vec()), "cut.mcap", ReadOptions::default()).unwrap();
        assert_eq!(s.mode(), ReadMode::Linear);
        let n = s.by_ref().collect::<Result<Vec<_>, _>>().unwrap().len();
        let complete: usize = table.iter().filter(|c| c.1 <= cut).map(|c| c.2).sum();
        assert_eq!(n, complete, "cut at {cut}: every complete chunk's messages");
        let d = s.diagnostics();
        assert_eq!(d.len(), 1, "{d:?}");
        assert_eq!(d[0].code, "truncated");
        let off = d[0].offset.unwrap();
        let last_complete_end = table.iter().filter(|c| c.1 <= cut).map(|c| c.1).max().unwrap_or(8);
        assert!(off >= last_complete_end && off <= cut, "offset {off} in [{last_complete_end}, {cut}]");
        assert!(d[0].message.contains(&format!("byte {off}")) && d[0].message.contains("cut.mcap"), "{}", d[0].message);

        // Frame sets too: the diagnostic is in the stats.
        let (fs, stats) = read(data);
        assert!(!fs.is_empty());
        assert_eq!(stats.diagnostics.len(), 1);
        assert_eq!(stats.diagnostics[0].code, "truncated");
        for f in &fs {
            let k = ((f.time_ns - T0) / DT) as usize;
            assert_eq!(f, &sets[k]);
        }
    }
}

fn corrupt_chunk(full: &[u8], which: usize) -> (Vec<u8>, u64) {
    let table = chunk_table(full);
    let (start, end, _) = table[which];
    let mut bad = full.to_vec();
    // A byte in the last quarter of the chunk's records.
    let pos = (start + (end - start) * 3 / 4) as usize;
    bad[pos] ^= 0x55;
    (bad, start)
}

#[test]
fn corrupt_chunk_crc_is_named_and_can_be_skipped() {
    let sets = frame_sets(30, &["a", "b"], 8, 8, false, false);
    for compression in [ChunkCompression::None, ChunkCompression::Zstd] {
        let full = write(&sets, small_chunks(ImageFormat::FoxgloveRaw, compression));
        let table = chunk_table(&full);
        let (bad, offset) = corrupt_chunk(&full, 3);
        for force_linear in [false, true] {
            let read_opts = ReadOptions { force_linear, ..ReadOptions::default() };
            let err =
                read_with(&bad, IngestOptions { read: read_opts.clone(), ..IngestOptions::default() }).unwrap_err();
            let msg = err.to_string();
            assert!(
                matches!(err, IngestError::BadChunk { index: 3, .. }),
                "{compression:?} linear={force_linear}: {msg}"
            );
            assert!(msg.contains("chunk 3") && msg.contains(&format!("byte {offset}")), "{msg}");
            if compression == ChunkCompression::None {
                assert!(msg.contains("CRC"), "{msg}");
            }
            // skip option
            let (fs, stats) = read_with(
                &bad,
                IngestOptions { read: ReadOptions { skip_bad_chunks: true, ..read_opts }, ..IngestOptions::default() },
            )
            .unwrap();
            assert_eq!(stats.skipped_chunks, 1);
            assert!(stats.diagnostics.iter().any(|d| d.code == "bad_chunk_skipped" && d.offset == Some(offset)));
            let total_msgs: usize = table.iter().map(|c| c.2).sum();
            assert_eq!(total_msgs, 60);
            assert!(fs.len() < 30 && fs.len() >= 30 - table[3].2, "{} sets", fs.len());
            for f in &fs {
                let k = ((f.time_ns - T0) / DT) as usize;
                assert_eq!(f, &sets[k]);
            }
        }
    }
}

fn image_topic_ros(name: &str) -> RawTopic {
    RawTopic {
        topic: name.into(),
        schema_name: ros2::IMAGE_NAME.into(),
        schema_encoding: "ros2msg".into(),
        schema_data: ros2::image_definition().into_bytes(),
        message_encoding: "cdr".into(),
    }
}

fn ros_image(t: i64, w: u32, h: u32, fill: u8) -> Vec<u8> {
    let data = vec![fill; (w * h * 3) as usize];
    cdr::Image {
        header: cdr::Header { stamp: cdr::Time::from_ns(t).unwrap(), frame_id: "cam" },
        height: h,
        width: w,
        encoding: "rgb8",
        is_bigendian: 0,
        step: w * 3,
        data: &data,
    }
    .encode()
}

#[test]
fn unknown_schemas_are_skipped_and_counted() {
    let topics = [
        image_topic_ros("/cam/image"),
        RawTopic {
            topic: "/lidar/points".into(),
            schema_name: "sensor_msgs/msg/PointCloud2".into(),
            schema_encoding: "ros2msg".into(),
            schema_data: b"uint32 height\n".to_vec(),
            message_encoding: "cdr".into(),
        },
        RawTopic {
            topic: "/odd".into(),
            schema_name: String::new(),
            schema_encoding: String::new(),
            schema_data: Vec::new(),
            message_encoding: "cbor".into(),
        },
    ];
    let mut msgs = Vec::new();
    for k in 0..5i64 {
        let t = T0 + k * DT;
        msgs.push((0, t as u64, ros_image(t, 4, 2, k as u8)));
        msgs.push((1, t as u64 + 1, vec![1, 2, 3]));
        msgs.push((1, t as u64 + 2, vec![1, 2, 3]));
        msgs.push((2, t as u64 + 3, vec![9]));
    }
    let bytes = raw_recording(&topics, &msgs, None);
    let (fs, stats) = read(&bytes);
    assert_eq!(fs.len(), 5);
    assert_eq!(stats.unknown_schema.get("/lidar/points"), Some(&10));
    assert_eq!(stats.unknown_schema.get("/odd"), Some(&5));
    let ins = inspect_reader(Cursor::new(bytes), "mem", &InspectOptions::default(), &mut |_, _| {}).unwrap();
    assert_eq!(ins.unknown_schema_topics, vec!["/lidar/points", "/odd"]);
    let lidar = ins.topics.iter().find(|t| t.topic == "/lidar/points").unwrap();
    assert_eq!(lidar.message_count, 10);
    assert_eq!(lidar.schema_name, "sensor_msgs/msg/PointCloud2");
    assert!(lidar.kind.is_none());
}

#[test]
fn size_change_within_a_topic_is_an_error_naming_topic_and_time() {
    let mut msgs = Vec::new();
    for k in 0..6i64 {
        let t = T0 + k * DT;
        let w = if k == 4 { 5 } else { 4 };
        msgs.push((0, t as u64, ros_image(t, w, 2, 1)));
    }
    let bytes = raw_recording(&[image_topic_ros("/cam/image")], &msgs, None);
    let mut r = FrameSetReader::new(Cursor::new(bytes.clone()), "sz.mcap", IngestOptions::default()).unwrap();
    let results: Vec<_> = r.by_ref().collect();
    let err = results.iter().find_map(|r| r.as_ref().err()).expect("an error");
    let msg = err.to_string();
    let t4 = T0 + 4 * DT;
    assert!(matches!(err, IngestError::SizeChange { time_ns, .. } if *time_ns == t4), "{msg}");
    assert!(
        msg.contains("/cam/image") && msg.contains(&t4.to_string()) && msg.contains("4x2") && msg.contains("5x2"),
        "{msg}"
    );
    assert!(results.last().unwrap().is_err(), "the error ends the stream");
    let ins = inspect_reader(Cursor::new(bytes), "sz.mcap", &InspectOptions::default(), &mut |_, _| {}).unwrap();
    assert_eq!(ins.cameras[0].size_changes, 1);
    assert!(ins.diagnostics.iter().any(|d| d.code == "size_change"));
}

#[test]
fn undecodable_images_are_skipped_and_counted() {
    let topic = RawTopic {
        topic: "/cam/image".into(),
        schema_name: pb::COMPRESSED_IMAGE_NAME.into(),
        schema_encoding: "protobuf".into(),
        schema_data: pb::compressed_image_schema_data(),
        message_encoding: "protobuf".into(),
    };
    let mut msgs = Vec::new();
    for k in 0..8i64 {
        let t = T0 + k * DT;
        let data = match k {
            3 => b"\x89PNG\r\n\x1a\nnot really".to_vec(),
            5 => vec![0xFF, 0xD8, 0, 1, 2],
            _ => vrm_mcap::writer::encode_png(&pattern(4, 4, k, 0)).unwrap(),
        };
        let m = pb::CompressedImage {
            timestamp: Some(pb::Timestamp::from_ns(t)),
            frame_id: "cam".into(),
            data,
            format: "png".into(),
        };
        msgs.push((0, t as u64, m.encode_to_vec()));
    }
    msgs.push((0, (T0 + 8 * DT) as u64, vec![0xFF, 0xFF, 0xFF])); // not protobuf
    let (fs, stats) = read(&raw_recording(&[topic], &msgs, None));
    assert_eq!(fs.len(), 6);
    assert_eq!(stats.undecodable.get("/cam/image"), Some(&3));
    let first = &stats.first_decode_error["/cam/image"];
    assert!(
        first.contains("/cam/image") && first.contains(&(T0 + 3 * DT).to_string()) && first.contains("field `data`"),
        "{first}"
    );
    for f in &fs {
        let k = (f.time_ns - T0) / DT;
        assert_eq!(f.views[0].image, pattern(4, 4, k, 0));
    }
}

#[test]
fn empty_recordings_are_clear_errors() {
    // no channels, no messages
    let empty = raw_recording(&[], &[], None);
    let e = read_with(&empty, IngestOptions::default()).unwrap_err();
    assert!(matches!(e, IngestError::Empty { .. }), "{e}");
    assert!(e.to_string().contains("empty recording"), "{e}");
    // image channel, no messages
    let no_msgs = raw_recording(&[image_topic_ros("/cam/image")], &[], None);
    let e = read_with(&no_msgs, IngestOptions::default()).unwrap_err();
    assert!(e.to_string().contains("no messages"), "{e}");
    // only a non-image topic
    let js = RawTopic {
        topic: "/joint_states".into(),
        schema_name: ros2::JOINT_STATE_NAME.into(),
        schema_encoding: "ros2msg".into(),
        schema_data: ros2::joint_state_definition().into_bytes(),
        message_encoding: "cdr".into(),
    };
    let data = cdr::JointState {
        header: cdr::Header::default(),
        name: vec!["a"],
        position: vec![1.0],
        velocity: vec![],
        effort: vec![],
    }
    .encode();
    let only_joints = raw_recording(&[js], &[(0, 5, data)], None);
    let e = read_with(&only_joints, IngestOptions::default()).unwrap_err();
    let m = e.to_string();
    assert!(m.contains("no image topic") && m.contains("/joint_states"), "{m}");
    // not an MCAP at all
    let e = read_with(b"hello world, not an mcap", IngestOptions::default()).unwrap_err();
    assert!(e.to_string().contains("test.mcap"), "{e}");
    // zero bytes
    let e = read_with(b"", IngestOptions::default()).unwrap_err();
    assert!(e.to_string().contains("test.mcap"), "{e}");
    // a camera that does not exist
    let sets = frame_sets(3, &["a"], 2, 2, false, false);
    let e = read_with(
        &write_format(&sets, ImageFormat::FoxgloveRaw),
        IngestOptions {
            sync: SyncOptions { cameras: Some(vec!["/nope/image".into()]), ..SyncOptions::default() },
            ..IngestOptions::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("/nope/image"), "{e}");
}

#[test]
fn sync_with_jittered_stamps_and_missing_camera_counts_by_reason() {
    // 3 cameras at 10 Hz, stamps jittered by up to ±20 ms; camera "b" misses frames 5 and 17,
    // camera "c" misses frame 9; joint state missing at frame 12.
    let n = 40i64;
    let mut sets = frame_sets(n, &["a", "b", "c"], 4, 4, true, false);
    let mut lcg = 12345u64;
    let mut jitter = || {
        lcg = lcg.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((lcg >> 33) % 41) as i64 * 1_000_000 - 20_000_000
    };
    for s in &mut sets {
        for v in &mut s.views {
            v.stamp_ns += jitter();
        }
        s.time_ns = s.views[0].stamp_ns;
    }
    let mut expected = Vec::new();
    let mut writer_input = Vec::new();
    for (k, s) in sets.iter().enumerate() {
        let mut s = s.clone();
        if k == 5 || k == 17 {
            s.views.remove(1);
        } else if k == 9 {
            s.views.remove(2);
        } else if k != 12 {
            expected.push(s.clone());
        }
        if k == 12 {
            s.joints = None;
        }
        writer_input.push(s);
    }
    let bytes = write_format(&writer_input, ImageFormat::FoxgloveCompressedPng);
    let (fs, stats) = read(&bytes);
    let tol = stats.sync.tolerance_ns;
    assert!((45_000_000..=55_000_000).contains(&tol), "half the median interval (~100 ms): {tol}");
    assert_eq!(fs, expected);
    assert_eq!(stats.sync.complete_sets, 36);
    assert_eq!(stats.sync.dropped_sets, 4);
    assert_eq!(stats.sync.dropped_by_reason.get("missing camera b"), Some(&2));
    assert_eq!(stats.sync.dropped_by_reason.get("missing camera c"), Some(&1));
    assert_eq!(stats.sync.dropped_by_reason.get("no joint state"), Some(&1));
    assert_eq!(stats.sync.images.get("b"), Some(&38));

    // explicit camera selection and order
    let (fs2, st2) = read_with(
        &bytes,
        IngestOptions {
            sync: SyncOptions { cameras: Some(vec!["/c/image".into(), "/a/image".into()]), ..SyncOptions::default() },
            ..IngestOptions::default()
        },
    )
    .unwrap();
    assert_eq!(st2.sync.cameras, ["c", "a"]);
    assert!(st2.ignored_image_topics.is_empty(), "unselected topics are not even read (indexed)");
    assert_eq!(fs2.len(), 38);
    assert!(fs2.iter().all(|f| f.views[0].camera == "c" && f.time_ns == f.views[0].stamp_ns));

    // inspection agrees, without decoding pixels; progress is reported
    let size = bytes.len() as u64;
    let mut calls = Vec::new();
    let ins = inspect_reader(Cursor::new(bytes), "sync.mcap", &InspectOptions::default(), &mut |read, total| {
        calls.push((read, total));
    })
    .unwrap();
    assert!(!calls.is_empty());
    assert!(calls.iter().all(|&(r, t)| t == size && r <= t && r > 0), "{calls:?}");
    assert!(calls.windows(2).all(|w| w[0].0 <= w[1].0));
    assert_eq!(ins.sync.complete_sets, 36);
    assert_eq!(ins.sync.dropped_by_reason, stats.sync.dropped_by_reason);
    assert_eq!(ins.cameras.len(), 3);
    assert_eq!((ins.cameras[0].width, ins.cameras[0].height), (4, 4));
    assert_eq!(ins.cameras[0].encoding, "png");
    assert_eq!(ins.cameras[1].frames, 38);
    assert_eq!(ins.joint_names, ["shoulder", "elbow", "wrist"]);
    assert_eq!(ins.metadata[0].name, "vrm.recording");
    let json = serde_json::to_value(&ins).unwrap();
    assert_eq!(json["sync"]["complete_sets"], 36);
}

#[test]
fn time_range_and_topic_selection_use_the_index() {
    let sets = frame_sets(50, &["a", "b"], 8, 8, true, false);
    let bytes = write(&sets, small_chunks(ImageFormat::FoxgloveRaw, ChunkCompression::Zstd));
    let opts = ReadOptions {
        start_ns: Some(T0 + 10 * DT),
        end_ns: Some(T0 + 20 * DT),
        topics: Some(vec!["/a/image".into()]),
        ..ReadOptions::default()
    };
    let mut s = MessageStream::new(Cursor::new(bytes.clone()), "mem", opts).unwrap();
    assert_eq!(s.mode(), ReadMode::Indexed);
    let msgs: Vec<_> = s.by_ref().collect::<Result<_, _>>().unwrap();
    assert_eq!(msgs.len(), 10);
    assert!(msgs.iter().all(|m| m.channel.topic == "/a/image"));
    assert!(msgs.windows(2).all(|w| w[0].log_time <= w[1].log_time));
    assert!(s.bytes_read() < bytes.len() as u64 / 2, "read {} of {}", s.bytes_read(), bytes.len());
    let (fs, _) = read_with(
        &bytes,
        IngestOptions {
            read: ReadOptions { start_ns: Some(T0 + 10 * DT), end_ns: Some(T0 + 20 * DT), ..ReadOptions::default() },
            ..IngestOptions::default()
        },
    )
    .unwrap();
    assert_eq!(fs, sets[10..20]);
}

#[test]
fn fuzz_byte_flips_and_truncations_never_panic() {
    let sets = frame_sets(6, &["a", "b"], 6, 6, true, true);
    let bases = [
        write(&sets, small_chunks(ImageFormat::FoxgloveCompressedPng, ChunkCompression::Zstd)),
        write(&sets, small_chunks(ImageFormat::Ros2Image, ChunkCompression::None)),
        write(&sets, small_chunks(ImageFormat::FoxgloveRaw, ChunkCompression::Lz4)),
    ];
    let mut rng = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    let mut variants = 0;
    for v in 0..360 {
        let base = &bases[v % bases.len()];
        let mut data = base.clone();
        let kind = next() % 3;
        if kind != 1 {
            for _ in 0..1 + next() % 4 {
                let i = (next() % data.len() as u64) as usize;
                data[i] ^= 1 << (next() % 8);
            }
        }
        if kind != 0 {
            let len = (next() % data.len() as u64) as usize;
            data.truncate(len);
        }
        variants += 1;
        let result = std::panic::catch_unwind(|| {
            for skip in [false, true] {
                for force_linear in [false, true] {
                    let read = ReadOptions { skip_bad_chunks: skip, force_linear, ..ReadOptions::default() };
                    if let Ok(r) = FrameSetReader::new(
                        Cursor::new(data.clone()),
                        "fuzz",
                        IngestOptions { read: read.clone(), ..IngestOptions::default() },
                    ) {
                        for item in r {
                            let _ = item;
                        }
                    }
                    let _ = inspect_reader(
                        Cursor::new(data.clone()),
                        "fuzz",
                        &InspectOptions { read, ..InspectOptions::default() },
                        &mut |_, _| {},
                    );
                }
            }
        });
        assert!(result.is_ok(), "variant {v} (kind {kind}, {} bytes) panicked", data.len());
    }
    assert_eq!(variants, 360);
}

#[test]
fn a_recording_still_being_written_is_read_linearly() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("growing.mcap");
    let sets = frame_sets(40, &["a", "b"], 8, 8, true, false);
    let file = std::fs::File::create(&path).unwrap();
    let mut w =
        vrm_mcap::RecordingWriter::new(file, small_chunks(ImageFormat::FoxgloveRaw, ChunkCompression::Zstd)).unwrap();
    w.write_frame_sets(&sets[..30]).unwrap();
    // The writer is still open: complete chunks are on disk, no summary yet.
    let mut r = FrameSetReader::open(&path, IngestOptions::default()).unwrap();
    let got: Vec<_> = r.by_ref().collect::<Result<_, _>>().unwrap();
    assert_eq!(r.stats().mode, Some(ReadMode::Linear));
    assert!(got.len() >= 20 && got.len() <= 30, "{}", got.len());
    assert_eq!(got[..], sets[..got.len()]);
    assert_eq!(r.stats().diagnostics.len(), 1);
    assert!(r.stats().diagnostics[0].message.contains("still being written"));
    w.write_frame_sets(&sets[30..]).unwrap();
    w.finish().unwrap();
    let (all, stats) = read(&std::fs::read(&path).unwrap());
    assert_eq!(all, sets);
    assert!(stats.diagnostics.is_empty());
}

#[test]
fn fuzz_message_decoders_never_panic() {
    use vrm_mcap::decode;
    use vrm_mcap::MessageKind as K;
    let kinds = [
        K::FoxgloveRawImageProtobuf,
        K::FoxgloveCompressedImageProtobuf,
        K::FoxgloveRawImageJson,
        K::FoxgloveCompressedImageJson,
        K::Ros2Image,
        K::Ros2CompressedImage,
        K::Ros2JointState,
        K::JointStateJson,
        K::TrackedPointsJson,
    ];
    let valid: Vec<Vec<u8>> = vec![
        ros_image(T0, 3, 2, 9),
        pb::CompressedImage {
            timestamp: Some(pb::Timestamp::from_ns(T0)),
            frame_id: "x".into(),
            data: vrm_mcap::writer::encode_png(&pattern(3, 3, 0, 0)).unwrap(),
            format: "png".into(),
        }
        .encode_to_vec(),
        cdr::JointState {
            header: cdr::Header::default(),
            name: vec!["a", "b"],
            position: vec![1.0, 2.0],
            velocity: vec![],
            effort: vec![],
        }
        .encode(),
        br#"{"timestamp":{"sec":1,"nsec":2},"camera":"a","points":[{"link":1,"u":1.0,"v":2.0,"visible":true}]}"#
            .to_vec(),
    ];
    let mut rng = 7u64;
    let mut next = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    for v in 0..400 {
        let mut data = valid[v % valid.len()].clone();
        for _ in 0..1 + next() % 3 {
            let i = (next() % data.len() as u64) as usize;
            data[i] = next() as u8;
        }
        if v % 3 == 0 {
            data.truncate((next() % data.len() as u64) as usize);
        }
        let r = std::panic::catch_unwind(|| {
            for k in kinds {
                if k.is_image() {
                    if let Ok(m) = decode::parse_image(k, &data) {
                        let _ = m.payload.dimensions();
                        let _ = m.payload.to_rgb();
                    }
                } else if k.is_joint_state() {
                    let _ = decode::decode_joint_state(k, &data);
                } else {
                    let _ = decode::decode_tracked_points(&data);
                }
            }
        });
        assert!(r.is_ok(), "decoder input variant {v} panicked: {data:?}");
    }
}

/// A 69-byte file whose attachment record is shorter than its fields (what the `recording`
/// fuzz target found making the mcap crate 0.26 panic): vrm reads no attachments, so it is
/// skipped, and the file (which holds no frame set) is an error naming it, not a crash.
#[test]
fn a_short_attachment_record_is_an_error_not_a_panic() {
    let bytes: [u8; 69] = [
        0x89, 0x4d, 0x43, 0x41, 0x50, 0x30, 0x0d, 0x0a, 0x09, 0x32, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x12,
        0x10, 0x2e, 0x12, 0x12, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x06, 0x00, 0x00, 0x00, 0x0f, 0x00, 0x00,
        0x00, 0x00, 0x00, 0x00, 0x00, 0x08, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x09, 0x00, 0x00,
        0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xd2, 0x00,
    ];
    let reader = FrameSetReader::new(Cursor::new(&bytes[..]), "short-attachment.mcap", IngestOptions::default());
    let err = match reader {
        Err(e) => e.to_string(),
        Ok(mut r) => match r.next() {
            Some(Err(e)) => e.to_string(),
            other => panic!("a malformed attachment must be an error, got {other:?}"),
        },
    };
    assert!(err.contains("short-attachment.mcap"), "{err}");
    assert!(err.contains("no channels and no messages"), "the attachment is skipped, not what is wrong: {err}");
}
