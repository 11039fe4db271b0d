//! Peak memory while streaming a large recording.
//!
//! ```text
//! cargo run -p vrm_mcap --example stream_rss -- generate /tmp/big.mcap 18000
//! /usr/bin/time -v cargo run -p vrm_mcap --example stream_rss -- read /tmp/big.mcap
//! ```
//!
//! `generate` writes two 100×100 cameras of noisy images (≈ 60 kB of PNG per frame set) with
//! joint states; `read` streams every frame set and prints the count, the rate and the peak
//! resident set size (`VmHWM`).
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

use std::io::BufWriter;
use std::time::Instant;

use vrm_core::{FrameSet, JointState, RgbImage, View};
use vrm_mcap::{FrameSetReader, IngestOptions, RecordingWriter, WriterOptions};

fn noisy(k: usize, cam: usize) -> RgbImage {
    let mut s = (k as u64 * 2 + cam as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    let mut data = vec![0u8; 100 * 100 * 3];
    for b in &mut data {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        *b = s as u8;
    }
    RgbImage::from_raw(100, 100, data).unwrap()
}

fn peak_rss_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    match args.get(1).map(String::as_str) {
        Some("generate") => {
            let path = &args[2];
            let n: usize = args[3].parse().unwrap();
            let file = BufWriter::new(std::fs::File::create(path).unwrap());
            let mut w = RecordingWriter::new(file, WriterOptions::default()).unwrap();
            let start = Instant::now();
            for batch in (0..n).collect::<Vec<_>>().chunks(500) {
                let sets: Vec<FrameSet> = batch
                    .iter()
                    .map(|&k| {
                        let t = 1_700_000_000_000_000_000 + k as i64 * 33_333_333;
                        FrameSet {
                            time_ns: t,
                            views: (0..2)
                                .map(|c| View {
                                    camera: format!("cam{c}"),
                                    stamp_ns: t,
                                    image: noisy(k, c),
                                    tracked_points: None,
                                })
                                .collect(),
                            joints: Some(JointState {
                                names: vec!["j1".into(), "j2".into()],
                                positions: vec![k as f64, -(k as f64)],
                            }),
                        }
                    })
                    .collect();
                w.write_frame_sets(&sets).unwrap();
            }
            w.finish().unwrap();
            let size = std::fs::metadata(path).unwrap().len();
            println!(
                "wrote {n} frame sets, {:.2} GB, in {:.1} s; peak RSS {} kB",
                size as f64 / 1e9,
                start.elapsed().as_secs_f64(),
                peak_rss_kb().unwrap_or(0)
            );
        }
        Some("read") => {
            let path = &args[2];
            let start = Instant::now();
            let mut r = FrameSetReader::open(path, IngestOptions::default()).unwrap();
            let mut n = 0usize;
            let mut checksum = 0u64;
            for s in r.by_ref() {
                let s = s.unwrap();
                checksum = checksum.wrapping_add(u64::from(s.views[1].image.as_raw()[7]));
                n += 1;
            }
            let secs = start.elapsed().as_secs_f64();
            let st = r.stats();
            println!(
                "read {n} frame sets ({:.2} GB, {:?} mode) in {secs:.1} s = {:.0} sets/s; dropped {}; checksum {checksum}; peak RSS {} kB",
                st.total_bytes as f64 / 1e9,
                st.mode,
                n as f64 / secs,
                st.sync.dropped_sets,
                peak_rss_kb().unwrap_or(0)
            );
        }
        _ => println!("usage: stream_rss generate PATH N | read PATH"),
    }
}
