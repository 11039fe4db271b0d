//! Validity-checker benchmarks (divan): the obstacle check of every node of a roadmap of
//! `VRM_BENCH_N` nodes (default 20000, the paper's setting) × two 100×100 views whose
//! masks are thick random "arms" from near a base, as in a robot's images.
//!
//! Benches:
//! - `check_nodes_full`: every node against two obstacle masks (O(n), bounding rows and
//!   word columns only);
//! - `checker_new`: `ValidityChecker::new` (node bounding boxes + the full check);
//! - `update_after_1px_move`: `ValidityChecker::update` after both obstacles move one
//!   pixel (only nodes whose boxes touch the changed region are rechecked).
//!
//! `cargo bench -p vrm_core --bench plan`; `vrm bench plan` measures the same on a
//! simulated CRS A465 roadmap, with plan queries.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::sync::OnceLock;

use divan::Bencher;
use vrm_core::features::Metric;
use vrm_core::plan::{check_nodes, draw_segment, ObstacleSet, ValidityChecker};
use vrm_core::preprocess::{PreprocessConfig, ProcessedFrameSet, ProcessedView};
use vrm_core::roadmap::{BuildOptions, Roadmap, RoadmapBuilder};
use vrm_core::{BitMask, JointState, RgbImage};

const SIDE: u32 = 100;

fn n() -> usize {
    std::env::var("VRM_BENCH_N").ok().and_then(|v| v.parse().ok()).unwrap_or(20_000)
}

/// xorshift, deterministic.
struct Rng(u64);

impl Rng {
    fn below(&mut self, n: u32) -> u32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 % u64::from(n.max(1))) as u32
    }
}

fn roadmap() -> &'static Roadmap {
    static ROADMAP: OnceLock<Roadmap> = OnceLock::new();
    ROADMAP.get_or_init(|| {
        let mut rng = Rng(7);
        let options = BuildOptions { metric: Metric::Joint, k: 10, ..BuildOptions::default() };
        let mut builder = RoadmapBuilder::new(options, PreprocessConfig::default()).unwrap();
        let frames: Vec<ProcessedFrameSet> = (0..n())
            .map(|i| {
                let views = ["front", "side"]
                    .iter()
                    .map(|camera| {
                        let mut mask = BitMask::new(SIDE, SIDE);
                        let (bx, by) = (45.0 + rng.below(10) as f32, 80.0 + rng.below(10) as f32);
                        let (ex, ey) = (rng.below(SIDE) as f32 + 0.5, rng.below(SIDE) as f32 + 0.5);
                        draw_segment(&mut mask, [bx, by], [ex, ey], 3.0);
                        let mut foreground = RgbImage::new(SIDE, SIDE);
                        for y in 0..SIDE {
                            for x in 0..SIDE {
                                if mask.get(x, y) {
                                    foreground.put(x, y, [200, 40, 40]);
                                }
                            }
                        }
                        ProcessedView {
                            camera: (*camera).into(),
                            stamp_ns: i as i64,
                            foreground,
                            mask,
                            links: Vec::new(),
                            tracked_points: None,
                        }
                    })
                    .collect();
                ProcessedFrameSet {
                    time_ns: i as i64,
                    views,
                    joints: Some(JointState { names: vec!["j".into()], positions: vec![i as f64 * 1e-3] }),
                }
            })
            .collect();
        for chunk in frames.chunks(1024) {
            builder.push(chunk).unwrap();
        }
        builder.finish("bench", "bench", Default::default()).unwrap().0
    })
}

fn obstacles(dx: u32) -> ObstacleSet {
    let rect = |x0: u32, y0: u32, s: u32| {
        BitMask::from_fn(SIDE, SIDE, |x, y| (x0..x0 + s).contains(&x) && (y0..y0 + s).contains(&y))
    };
    ObstacleSet::for_roadmap(roadmap(), vec![rect(20 + dx, 20, 12), rect(60, 30 + dx, 12)]).unwrap()
}

#[divan::bench(sample_count = 20)]
fn check_nodes_full(bencher: Bencher) {
    let (r, o) = (roadmap(), obstacles(0));
    bencher.bench(|| check_nodes(r, &o).unwrap());
}

#[divan::bench(sample_count = 20)]
fn checker_new(bencher: Bencher) {
    let (r, o) = (roadmap(), obstacles(0));
    bencher.bench(|| ValidityChecker::new(r, o.clone()).unwrap());
}

#[divan::bench(sample_count = 20)]
fn update_after_1px_move(bencher: Bencher) {
    let r = roadmap();
    let (a, b) = (obstacles(0), obstacles(1));
    bencher.with_inputs(|| ValidityChecker::new(r, a.clone()).unwrap()).bench_local_values(|mut checker| {
        checker.update(r, b.clone()).unwrap();
        checker
    });
}

fn main() {
    divan::main();
}
