//! Decode + sync throughput of a two-camera 100×100 PNG recording (the paper's setting).
//!
//! `cargo bench -p vrm_mcap --bench ingest`; frame sets/s = 2000 / reported time.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::io::Cursor;

use vrm_core::{FrameSet, JointState, RgbImage, View};
use vrm_mcap::{FrameSetReader, IngestOptions, RecordingWriter, WriterOptions};

const SETS: usize = 2000;

fn main() {
    divan::main();
}

/// A robot-like image: dark background, a bright moving bar (compresses like real masks).
fn image(k: usize, cam: usize) -> RgbImage {
    let mut img = RgbImage::filled(100, 100, [20, 20, 25]);
    let x0 = (k * 7 + cam * 31) % 80;
    for y in 30..70 {
        for x in x0..x0 + 20 {
            img.put(x as u32, y, [200, (x * 2) as u8, (y * 3) as u8]);
        }
    }
    img
}

fn recording() -> Vec<u8> {
    let sets: Vec<FrameSet> = (0..SETS)
        .map(|k| {
            let t = 1_700_000_000_000_000_000 + k as i64 * 33_333_333;
            FrameSet {
                time_ns: t,
                views: (0..2)
                    .map(|c| View { camera: format!("cam{c}"), stamp_ns: t, image: image(k, c), tracked_points: None })
                    .collect(),
                joints: Some(JointState {
                    names: vec!["j1".into(), "j2".into(), "j3".into()],
                    positions: vec![k as f64 * 0.01, 0.5, -0.5],
                }),
            }
        })
        .collect();
    let mut w = RecordingWriter::new(Cursor::new(Vec::new()), WriterOptions::default()).unwrap();
    w.write_frame_sets(&sets).unwrap();
    w.finish().unwrap().into_inner()
}

#[divan::bench(sample_count = 10)]
fn decode_and_sync_2000_sets(bencher: divan::Bencher) {
    let bytes = recording();
    bencher.counter(divan::counter::ItemsCount::new(SETS)).bench(|| {
        let r = FrameSetReader::new(Cursor::new(bytes.as_slice()), "bench", IngestOptions::default()).unwrap();
        let mut n = 0;
        for s in r {
            divan::black_box(s.unwrap());
            n += 1;
        }
        assert_eq!(n, SETS);
    });
}

#[divan::bench(sample_count = 5)]
fn write_2000_sets(bencher: divan::Bencher) {
    bencher.counter(divan::counter::ItemsCount::new(SETS)).bench(recording);
}
