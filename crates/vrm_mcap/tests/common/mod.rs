//! Shared helpers of the integration tests.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::io::Cursor;

use vrm_core::{FrameSet, JointState, RgbImage, TrackedPoint, View};
use vrm_mcap::{FrameSetReader, ImageFormat, IngestError, IngestOptions, IngestStats, RecordingWriter, WriterOptions};

pub const T0: i64 = 1_700_000_000_000_000_000;
pub const DT: i64 = 100_000_000;

/// A deterministic image: pixel (x, y) of frame `k`, camera `c`.
pub fn pattern(w: u32, h: u32, k: i64, c: usize) -> RgbImage {
    let mut img = RgbImage::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let k = k as u32;
            img.put(x, y, [(x * 7 + k * 3 + c as u32 * 50) as u8, (y * 11 + k) as u8, ((x + y) * 5 + k * 13) as u8]);
        }
    }
    img
}

/// `n` frame sets over `cams`, 100 ms apart; optional joints and tracked points.
pub fn frame_sets(n: i64, cams: &[&str], w: u32, h: u32, joints: bool, points: bool) -> Vec<FrameSet> {
    (0..n)
        .map(|k| {
            let t = T0 + k * DT;
            FrameSet {
                time_ns: t,
                views: cams
                    .iter()
                    .enumerate()
                    .map(|(c, cam)| View {
                        camera: (*cam).to_owned(),
                        stamp_ns: t,
                        image: pattern(w, h, k, c),
                        tracked_points: points.then(|| {
                            vec![
                                TrackedPoint { link: 0, u: 1.5 + k as f32, v: 2.25, visible: true },
                                TrackedPoint { link: 2, u: 0.125, v: c as f32 + 0.5, visible: false },
                            ]
                        }),
                    })
                    .collect(),
                joints: joints.then(|| JointState {
                    names: vec!["shoulder".into(), "elbow".into(), "wrist".into()],
                    positions: vec![0.1 * k as f64, -1.25 + k as f64, std::f64::consts::PI],
                }),
            }
        })
        .collect()
}

pub fn write(sets: &[FrameSet], options: WriterOptions) -> Vec<u8> {
    let mut w = RecordingWriter::new(Cursor::new(Vec::new()), options).unwrap();
    w.write_metadata(
        "vrm.recording",
        BTreeMap::from([
            ("scenario".to_owned(), "planar3".to_owned()),
            ("seed".to_owned(), "42".to_owned()),
            ("role".to_owned(), "samples".to_owned()),
        ]),
    )
    .unwrap();
    w.write_frame_sets(sets).unwrap();
    w.finish().unwrap().into_inner()
}

pub fn write_format(sets: &[FrameSet], format: ImageFormat) -> Vec<u8> {
    write(sets, WriterOptions { image_format: format, ..WriterOptions::default() })
}

pub fn read_with(bytes: &[u8], options: IngestOptions) -> Result<(Vec<FrameSet>, IngestStats), IngestError> {
    let mut r = FrameSetReader::new(Cursor::new(bytes.to_vec()), "test.mcap", options)?;
    let sets = r.by_ref().collect::<Result<Vec<_>, _>>()?;
    Ok((sets, r.stats().clone()))
}

pub fn read(bytes: &[u8]) -> (Vec<FrameSet>, IngestStats) {
    read_with(bytes, IngestOptions::default()).unwrap()
}

/// Writes a recording with raw mcap::Writer: one schema/channel per topic, messages
/// `(topic, log_time, data)`.
pub struct RawTopic {
    pub topic: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub schema_data: Vec<u8>,
    pub message_encoding: String,
}

pub fn raw_recording(topics: &[RawTopic], messages: &[(usize, u64, Vec<u8>)], chunk_size: Option<u64>) -> Vec<u8> {
    let mut w =
        mcap::WriteOptions::new().compression(None).chunk_size(chunk_size).create(Cursor::new(Vec::new())).unwrap();
    let ids: Vec<u16> = topics
        .iter()
        .map(|t| {
            let sid = if t.schema_name.is_empty() {
                0
            } else {
                w.add_schema(&t.schema_name, &t.schema_encoding, &t.schema_data).unwrap()
            };
            w.add_channel(sid, &t.topic, &t.message_encoding, &BTreeMap::new()).unwrap()
        })
        .collect();
    for (i, (ti, t, data)) in messages.iter().enumerate() {
        w.write_to_known_channel(
            &mcap::records::MessageHeader { channel_id: ids[*ti], sequence: i as u32, log_time: *t, publish_time: *t },
            data,
        )
        .unwrap();
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}
