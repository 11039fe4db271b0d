//! Logging a roadmap of 20,000 nodes (`VRM_BENCH_NODES`, e.g. 100000) with its edges
//! (target at 20,000: at most 5 s).
//!
//! The roadmap: a simulated 2-link arm on a torus of joint angles, two 100×100 views whose
//! masks are the two links drawn as thick segments, the `joint` metric's k = 10 graph
//! (about 130,000 edges); its features are then replaced by 2,000-dimensional vectors (the
//! size of the default `rp-l2` features) so that the embedding costs what it costs on a
//! real `rp-l2` roadmap. Measured: the embedding, nodes, (thinned) edges, scree and info,
//! plus 300 sampled node images per view, into Rerun's in-memory sink and into an `.rrd`
//! file (flushed, footer written).
//!
//! Run: `cargo bench -p vrm_rerun --bench log_roadmap` (or `--profile dev` to reuse the test
//! build); `VRM_BENCH_NODES=100000 cargo bench -p vrm_rerun --bench log_roadmap` for 100,000.
//! The figures of the geodesic layout are in docs/results.md ("The Rerun view"). Measured on the 2-core development machine, shared with other builds, dev profile
//! (dependencies at opt-level 2): embedding 1.11 s, everything into memory 1.06 s, into an
//! `.rrd` file 1.11 s (median of 3; 113,878 edges, 40,000 drawn).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::OnceLock;

use vrm_core::features::{FeatureMatrix, Metric};
use vrm_core::preprocess::{PreprocessConfig, ProcessedFrameSet, ProcessedView};
use vrm_core::roadmap::{BuildOptions, Roadmap, RoadmapBuilder};
use vrm_core::{BitMask, JointState, RgbImage};
use vrm_rerun::{sample_indices, LogOptions, RoadmapLogger};

const SIZE: u32 = 100;

/// Nodes of the bench roadmap: `VRM_BENCH_NODES`, default 20,000.
fn nodes() -> usize {
    std::env::var("VRM_BENCH_NODES").ok().and_then(|v| v.parse().ok()).unwrap_or(20_000)
}

fn main() {
    divan::main();
}

/// splitmix64 in [0, 1).
fn unit(i: u64) -> f64 {
    let mut z = i.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

fn arm_view(camera: &str, q: [f64; 2], tilt: f64) -> ProcessedView {
    let c = f64::from(SIZE) / 2.0;
    let (l1, l2) = (25.0, 18.0);
    let p1 = (c + l1 * q[0].cos(), c + l1 * q[0].sin() * tilt);
    let p2 = (p1.0 + l2 * (q[0] + q[1]).cos(), p1.1 + l2 * (q[0] + q[1]).sin() * tilt);
    let near = |x: f64, y: f64, a: (f64, f64), b: (f64, f64)| {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let t = (((x - a.0) * dx + (y - a.1) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
        let (px, py) = (a.0 + t * dx - x, a.1 + t * dy - y);
        px * px + py * py <= 9.0
    };
    let mask = BitMask::from_fn(SIZE, SIZE, |x, y| {
        let (x, y) = (f64::from(x), f64::from(y));
        near(x, y, (c, c), p1) || near(x, y, p1, p2)
    });
    let mut fg = RgbImage::new(SIZE, SIZE);
    for y in 0..SIZE {
        for x in 0..SIZE {
            if mask.get(x, y) {
                fg.put(x, y, [200, 60, 60]);
            }
        }
    }
    ProcessedView { camera: camera.into(), stamp_ns: 0, foreground: fg, mask, links: Vec::new(), tracked_points: None }
}

fn roadmap() -> &'static Roadmap {
    static R: OnceLock<Roadmap> = OnceLock::new();
    R.get_or_init(|| {
        let n = nodes();
        let options = BuildOptions { metric: Metric::Joint, ..BuildOptions::default() };
        let mut builder = RoadmapBuilder::new(options, PreprocessConfig::default()).unwrap();
        let names = vec!["j1".to_owned(), "j2".to_owned()];
        let mut batch = Vec::new();
        for i in 0..n {
            let q = [unit(2 * i as u64) * std::f64::consts::TAU, unit(2 * i as u64 + 1) * std::f64::consts::TAU];
            let t = 1_700_000_000_000_000_000 + i as i64 * 100_000_000;
            batch.push(ProcessedFrameSet {
                time_ns: t,
                views: vec![arm_view("front", q, 1.0), arm_view("side", q, 0.6)],
                joints: Some(JointState { names: names.clone(), positions: q.to_vec() }),
            });
            if batch.len() == 1000 {
                builder.push(&batch).unwrap();
                batch.clear();
            }
        }
        let (roadmap, _) = builder.finish("bench", "none", vrm_core::preprocess::BackgroundSet::new()).unwrap();
        let dim = 2000;
        let data: Vec<f32> = (0..n * dim).map(|j| unit(j as u64 ^ 0xABCD) as f32).collect();
        let mut parts = roadmap.into_parts();
        parts.features = FeatureMatrix::new(n, dim, data).unwrap();
        parts.params.metric = Metric::RpL2;
        let roadmap = Roadmap::from_parts(parts).unwrap();
        eprintln!("bench roadmap: {} nodes, {} edges", roadmap.len(), roadmap.graph().edge_count());
        roadmap
    })
}

fn log_all(rec: rerun::RecordingStream) {
    let r = roadmap();
    let logger = RoadmapLogger::new(rec, LogOptions::default());
    let drawn = logger.log_roadmap(r).unwrap();
    assert!(drawn.thinned);
    logger.log_node_images(r, &sample_indices(r.len(), logger.options().max_images)).unwrap();
    logger.finish().unwrap();
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn roadmap_to_memory(bencher: divan::Bencher) {
    roadmap();
    bencher.bench(|| {
        let (rec, storage) = rerun::RecordingStreamBuilder::new("bench").memory().unwrap();
        log_all(rec);
        divan::black_box(storage.take().len());
    });
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn roadmap_to_rrd_file(bencher: divan::Bencher) {
    roadmap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bench.rrd");
    bencher.bench(|| {
        log_all(rerun::RecordingStreamBuilder::new("bench").save(&path).unwrap());
    });
    eprintln!("rrd size: {} bytes", std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0));
}

#[divan::bench(sample_count = 3, sample_size = 1, args = [vrm_rerun::EmbeddingMethod::Isomap, vrm_rerun::EmbeddingMethod::Pca])]
fn embedding(bencher: divan::Bencher, method: vrm_rerun::EmbeddingMethod) {
    let r = roadmap();
    bencher.bench(|| divan::black_box(vrm_rerun::Embedding::of_roadmap(r, method)));
}
