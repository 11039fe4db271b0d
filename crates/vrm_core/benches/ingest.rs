//! Preprocessing and projection benchmarks (divan): the per-frame work of `vrm build`.
//!
//! Sizes from the environment (small defaults so `cargo bench` stays quick):
//! - `VRM_BENCH_N` frame sets (default 500; a 3,000-frame-set recording is a realistic case),
//! - `VRM_BENCH_SIDE` camera side (default 96), `VRM_BENCH_WORK` working side (default 100),
//! - `VRM_BENCH_RP_DIM` projection dimension (default 2000).
//!
//! Benches (three views per frame set; each prints its rate to stderr):
//! - `resize`: `resize_area` camera → working size, one image at a time;
//! - `process`: the whole per-view preprocessing (resize, mask, clean-up, foreground),
//!   one thread and rayon;
//! - `project`: `rp-l2` features of `n` frame sets — generating the matrix, then projecting
//!   (rayon).
//!
//! Full size: `VRM_BENCH_N=3000 cargo bench -p vrm_core --bench ingest`.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::time::Instant;

use divan::Bencher;
use rayon::prelude::*;
use vrm_core::features::{hash::uniform, rp_l2_features, RandomProjection, RpConfig, ViewWeighting};
use vrm_core::preprocess::{resize_area, BackgroundModel, BackgroundSet, PreprocessConfig, Preprocessor};
use vrm_core::{FrameSet, RgbImage, View};

fn env(name: &str, default: usize) -> usize {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// CPU time of this thread, ns (`/proc/thread-self/schedstat`, Linux): wall-clock figures
/// on a shared machine mostly measure the other processes.
fn thread_cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(0)
}

/// CPU time of the whole process (every thread), seconds (`/proc/self/stat`, clock ticks
/// of 10 ms).
fn process_cpu_s() -> f64 {
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            let fields: Vec<&str> = s.rsplit(')').next()?.split_whitespace().collect();
            let ticks = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
            Some(ticks / 100.0)
        })
        .unwrap_or(0.0)
}

fn n() -> usize {
    env("VRM_BENCH_N", 500)
}
fn side() -> u32 {
    env("VRM_BENCH_SIDE", 96) as u32
}
fn work() -> u32 {
    env("VRM_BENCH_WORK", 100) as u32
}
fn rp_dim() -> usize {
    env("VRM_BENCH_RP_DIM", 2000)
}

const CAMERAS: [&str; 3] = ["front", "side", "oblique"];

/// A tiled background: 8-pixel tiles of two colours per camera.
fn background(camera: usize, side: u32) -> RgbImage {
    let mut img = RgbImage::new(side, side);
    for y in 0..side {
        for x in 0..side {
            let tile = (x / 8 + y / 8 + camera as u32).is_multiple_of(2);
            img.put(x, y, if tile { [90, 110, 95] } else { [150, 140, 120] });
        }
    }
    img
}

/// The background with a three-link arm at pseudo-random angles drawn over it (about a
/// tenth of the pixels).
fn frame_image(i: usize, camera: usize, side: u32) -> RgbImage {
    let mut img = background(camera, side);
    let s = side as f32;
    let lens = [0.3 * s, 0.22 * s, 0.15 * s];
    let r = 0.045 * s;
    let mut p = [s / 2.0, 0.85 * s];
    let mut angle = -std::f32::consts::FRAC_PI_2;
    for (l, len) in lens.iter().enumerate() {
        angle += (uniform(42, (i * 3 + camera) as u64, l as u64) as f32 - 0.5) * 2.0;
        let q = [p[0] + len * angle.cos(), p[1] + len * angle.sin()];
        let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
        let len2 = dx * dx + dy * dy;
        for y in 0..side {
            for x in 0..side {
                let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
                let t = (((px - p[0]) * dx + (py - p[1]) * dy) / len2).clamp(0.0, 1.0);
                if (px - p[0] - t * dx).hypot(py - p[1] - t * dy) <= r {
                    img.put(x, y, [200 + 20 * l as u8, 60, 40 + 60 * l as u8]);
                }
            }
        }
        p = q;
    }
    img
}

fn frames(n: usize, side: u32) -> Vec<FrameSet> {
    (0..n)
        .into_par_iter()
        .map(|i| FrameSet {
            time_ns: i as i64,
            views: (0..CAMERAS.len())
                .map(|c| View {
                    camera: CAMERAS[c].into(),
                    stamp_ns: i as i64,
                    image: frame_image(i, c, side),
                    tracked_points: None,
                })
                .collect(),
            joints: None,
        })
        .collect()
}

fn preprocessor(side: u32, work: u32) -> Preprocessor {
    let mut set = BackgroundSet::new();
    for (c, name) in CAMERAS.iter().enumerate() {
        set.insert(*name, BackgroundModel::from_image(background(c, side)));
    }
    let config = PreprocessConfig::fixed(work, work);
    Preprocessor::new(config, set).unwrap()
}

#[divan::bench(sample_count = 5, sample_size = 1)]
fn resize(b: Bencher) {
    let (side, work) = (side(), work());
    let images: Vec<RgbImage> = (0..200).map(|i| frame_image(i, 0, side)).collect();
    b.bench(|| {
        let (t, c) = (Instant::now(), thread_cpu_ns());
        for img in &images {
            divan::black_box(resize_area(img, work, work));
        }
        let us = t.elapsed().as_secs_f64() * 1e6 / images.len() as f64;
        let cpu = (thread_cpu_ns() - c) as f64 / 1e3 / images.len() as f64;
        eprintln!("[resize] {side}x{side} -> {work}x{work}: {us:.2} us/image (cpu {cpu:.2} us)");
    });
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn process(b: Bencher) {
    let (n, side, work) = (n(), side(), work());
    let frames = frames(n, side);
    let pre = preprocessor(side, work);
    b.bench(|| {
        let (t, c) = (Instant::now(), thread_cpu_ns());
        for f in &frames {
            divan::black_box(pre.process(f).unwrap());
        }
        let one = t.elapsed().as_secs_f64();
        let one_cpu = (thread_cpu_ns() - c) as f64 / 1e9;
        let t = Instant::now();
        divan::black_box(pre.process_all(&frames).unwrap());
        let all = t.elapsed().as_secs_f64();
        let views = (n * CAMERAS.len()) as f64;
        eprintln!(
            "[process] {n} x 3 views {side}x{side} -> {work}x{work}: 1 thread {:.2} us/view (cpu {:.2} us), rayon \
             ({} threads) {:.3} s ({:.2} us/view)",
            one * 1e6 / views,
            one_cpu * 1e6 / views,
            rayon::current_num_threads(),
            all,
            all * 1e6 / views
        );
    });
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn project(b: Bencher) {
    let (n, side, work, dim) = (n(), side(), work(), rp_dim());
    let pre = preprocessor(side, work);
    let samples: Vec<Vec<RgbImage>> = pre
        .process_all(&frames(n, side))
        .unwrap()
        .into_iter()
        .map(|p| p.views.into_iter().map(|v| v.foreground).collect())
        .collect();
    let nonzero: usize = samples.iter().flatten().map(|v| v.as_raw().iter().filter(|&&b| b != 0).count()).sum();
    let d = CAMERAS.len() * (work * work * 3) as usize;
    b.bench(|| {
        let (t, c) = (Instant::now(), process_cpu_s());
        let rp = RandomProjection::new(d, &RpConfig::with_dim(dim)).unwrap();
        let (gen, gen_cpu) = (t.elapsed().as_secs_f64(), process_cpu_s() - c);
        divan::black_box(rp);
        let (t, c) = (Instant::now(), process_cpu_s());
        let x = rp_l2_features(&samples, ViewWeighting::Concatenate, &RpConfig::with_dim(dim)).unwrap();
        let (all, all_cpu) = (t.elapsed().as_secs_f64(), process_cpu_s() - c);
        eprintln!(
            "[project] n={n} D={d} -> {dim} ({:.1} % nonzero bytes): matrix {gen:.3} s (cpu {gen_cpu:.2} s), \
             rp_l2_features (matrix included) {all:.3} s (cpu {all_cpu:.2} s; {} threads)",
            100.0 * nonzero as f64 / (n * d) as f64,
            rayon::current_num_threads()
        );
        x
    });
}

fn main() {
    divan::main();
}
