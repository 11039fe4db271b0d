//! Ingest benchmark of a JPEG camera rig: read + decode + sync, and read + decode + sync +
//! preprocessing (as `vrm build` streams a recording), with JPEG decoded in full and at the
//! DCT scale of the working size; then mask IoU against the simulator's truth for both.
//!
//! ```text
//! vrm simulate crs_a465 --samples 3000 --resolution 640x480 --out /tmp/crs.mcap --background /tmp/crs_bg.mcap
//! cargo run --release -p vrm_mcap --example transcode -- /tmp/crs.mcap /tmp/crs_jpeg.mcap ros2-jpeg 90
//! cargo run --release -p vrm_mcap --example transcode -- /tmp/crs_bg.mcap /tmp/crs_bg_jpeg.mcap ros2-jpeg 90
//! cargo run --release -p vrm_mcap --example ingest_jpeg -- /tmp/crs_jpeg.mcap /tmp/crs_bg_jpeg.mcap crs_a465
//! ```
//!
//! Prints wall-clock and CPU times (best of `--runs`, default 3; CPU time divided by the
//! cores is what an idle machine's wall clock would be) and IoUs; asserts nothing about time.
//! `--no-iou` skips the IoU part; `--oversampling N` is [`DecodeOptions::oversampling`];
//! `--only-scaled` skips the full decode.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Instant;

use rayon::prelude::*;
use vrm_core::preprocess::{resize_mask, BackgroundModel, BackgroundSet, MaskResize, PreprocessConfig, Preprocessor};
use vrm_core::FrameSet;
use vrm_mcap::{DecodeOptions, FrameSetReader, IngestOptions};

/// CPU seconds (user + system) of this process so far, from /proc (Linux); 0 elsewhere.
fn cpu_s() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let fields: Vec<&str> = stat.rsplit_once(')').map_or("", |(_, r)| r).split_whitespace().collect();
    let tick = |i: usize| fields.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}

/// The fixed working size this example measures at.
const WORK: (u32, u32) = (100, 100);

fn options(scaled: bool, oversampling: u32) -> IngestOptions {
    let decode = if scaled {
        DecodeOptions { oversampling, ..DecodeOptions::working_size(WORK.0, WORK.1) }
    } else {
        DecodeOptions::default()
    };
    IngestOptions { decode, ..IngestOptions::default() }
}

fn background(path: &str, options: &IngestOptions) -> BackgroundSet {
    let mut o = options.clone();
    o.sync.require_joints = false;
    o.sync.require_tracked_points = false;
    let mut set = BackgroundSet::new();
    for fs in FrameSetReader::open(path, o).unwrap() {
        for v in fs.unwrap().views {
            set.insert(v.camera, BackgroundModel::from_image(v.image));
        }
    }
    set
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    assert!(args.len() >= 3, "usage: ingest_jpeg REC.mcap BACKGROUND.mcap SCENARIO [--runs N]");
    let runs: usize = args.iter().position(|a| a == "--runs").map_or(3, |i| args[i + 1].parse().unwrap());
    let oversampling: u32 = args.iter().position(|a| a == "--oversampling").map_or(1, |i| args[i + 1].parse().unwrap());
    let only_scaled = args.iter().any(|a| a == "--only-scaled");
    let (rec, bg, scenario) = (&args[0], &args[1], &args[2]);
    let config = PreprocessConfig::fixed(WORK.0, WORK.1);
    println!("{rec}: working size {}x{}, rayon threads {}", WORK.0, WORK.1, rayon::current_num_threads());
    for scaled in [false, true] {
        if only_scaled && !scaled {
            continue;
        }
        let opts = options(scaled, oversampling);
        let label = if scaled { "DCT-scaled" } else { "full decode" };
        let mut best_ingest = f64::INFINITY;
        let mut best_total = f64::INFINITY;
        let mut cpu_ingest = f64::INFINITY;
        let mut cpu_total = f64::INFINITY;
        let mut sets = 0;
        let mut size = None;
        for _ in 0..runs {
            let t = Instant::now();
            let c = cpu_s();
            let mut r = FrameSetReader::open(rec, opts.clone()).unwrap();
            sets = r.by_ref().map(|f| drop(f.unwrap())).count();
            best_ingest = best_ingest.min(t.elapsed().as_secs_f64());
            cpu_ingest = cpu_ingest.min(cpu_s() - c);
            size = r.stats().image_sizes.values().next().copied();
            let t = Instant::now();
            let c = cpu_s();
            let pre = Preprocessor::new(config.clone(), background(bg, &opts)).unwrap();
            let mut batch: Vec<FrameSet> = Vec::with_capacity(256);
            let mut n = 0usize;
            let mut flush = |batch: &mut Vec<FrameSet>| {
                n += batch.par_iter().map(|fs| pre.process(fs).unwrap()).collect::<Vec<_>>().len();
                batch.clear();
            };
            for fs in FrameSetReader::open(rec, opts.clone()).unwrap() {
                batch.push(fs.unwrap());
                if batch.len() == 256 {
                    flush(&mut batch);
                }
            }
            flush(&mut batch);
            assert_eq!(n, sets);
            best_total = best_total.min(t.elapsed().as_secs_f64());
            cpu_total = cpu_total.min(cpu_s() - c);
        }
        println!(
            "{label:>12}: {sets} sets, images {size:?}; ingest (read+decode+sync) {best_ingest:.3} s wall \
             ({cpu_ingest:.2} s CPU), + background + preprocessing {best_total:.3} s wall ({cpu_total:.2} s CPU) \
             (best of {runs})"
        );
        if args.iter().any(|a| a == "--no-iou") {
            continue;
        }
        // Mask IoU against the truth on every 10th set.
        let first = FrameSetReader::open(rec, opts.clone()).unwrap().next().unwrap().unwrap();
        let (w, h) = size.map_or((0, 0), |s| s.source);
        let mut sc = vrm_sim::Scenario::resolve(scenario).unwrap();
        sc.set_resolution(w, h);
        let sim = vrm_sim::Simulator::new(sc).unwrap();
        let cams = sim.camera_names();
        assert_eq!(first.views.len(), cams.len());
        let pre = Preprocessor::new(config.clone(), background(bg, &opts)).unwrap();
        let sample: Vec<FrameSet> =
            FrameSetReader::open(rec, opts.clone()).unwrap().step_by(10).map(Result::unwrap).collect();
        let ious: Vec<f64> = sample
            .par_iter()
            .flat_map_iter(|fs| {
                let q = fs.joints.as_ref().unwrap().positions.clone();
                let p = pre.process(fs).unwrap();
                let sim = &sim;
                let cams = &cams;
                p.views.into_iter().map(move |v| {
                    let c = cams.iter().position(|n| *n == v.camera).unwrap();
                    let truth = resize_mask(&sim.robot_mask(&q, c), WORK.0, WORK.1, MaskResize::Majority);
                    v.mask.iou(&truth)
                })
            })
            .collect();
        let mean = ious.iter().sum::<f64>() / ious.len() as f64;
        let min = ious.iter().copied().fold(f64::INFINITY, f64::min);
        println!("{label:>12}: mask IoU vs truth over {} views: mean {mean:.4}, min {min:.4}", ious.len());
    }
}
