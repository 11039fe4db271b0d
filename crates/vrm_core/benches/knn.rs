//! Exact k-NN benchmarks (divan).
//!
//! Sizes from the environment (small defaults so `cargo bench` stays quick):
//! - `VRM_BENCH_N` points (default 2000; the paper's setting is 20000),
//! - `VRM_BENCH_SIDE` image side (default 100: 100×100×3 = 30000 dims per view),
//! - `VRM_BENCH_RP_DIM` random-projection dimension (default 2000),
//! - `VRM_BENCH_K` neighbours (default 10),
//! - `VRM_BENCH_THICK` the synthetic arm's link half-width in ‰ of the side (default 35:
//!   3.7 % of the pixels are foreground).
//!
//! Benches:
//! - `rp_project`: images → sparse random projection (the `rp-l2` features);
//! - `rp_knn`: (a) rp-l2 features → exact k-NN graph;
//! - `img_knn`: (b) img-l2 foreground vectors → exact k-NN graph (zero-block skipping);
//! - `kernel_dense`: (c) dense random `n × rp_dim`, skipping off: the kernel's rate;
//! - `rp_nn_descent`: the approximate graph, with its recall;
//! - `rp_insert_exact`, `rp_insert_by_search`: live insertion of `VRM_BENCH_BATCH` rows
//!   (default 64) into the exact graph and into the NN-descent graph;
//! - `rp_sampled_recall`: the build's recall estimate on 200 sampled nodes.
//!
//! Each prints GFLOP/s as `2·n²·D / t` (the rate of an unsymmetric GEMM doing the same
//! job; the kernel computes about half of it thanks to symmetry) to stderr.
//! Full size: `VRM_BENCH_N=20000 cargo bench -p vrm_core --bench knn`.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::time::Instant;

use divan::Bencher;
use rayon::prelude::*;
use vrm_core::features::{hash::uniform, image_vector, FeatureMatrix, RandomProjection, RpConfig};
use vrm_core::knn::{exact_l2, ExactOptions, Isa};
use vrm_core::RgbImage;

fn env(name: &str, default: usize) -> usize {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn n() -> usize {
    env("VRM_BENCH_N", 2000)
}
fn side() -> u32 {
    env("VRM_BENCH_SIDE", 100) as u32
}
fn rp_dim() -> usize {
    env("VRM_BENCH_RP_DIM", 2000)
}
fn k() -> usize {
    env("VRM_BENCH_K", 10)
}
/// Link half-width as a fraction of the side, per mille (`VRM_BENCH_THICK`, default 35).
fn thickness() -> f32 {
    env("VRM_BENCH_THICK", 35) as f32 / 1000.0
}

/// A planar 3-link arm at random joint angles, drawn as thick coloured segments on a
/// black (background-subtracted) image.
fn arm_image(i: usize, side: u32) -> RgbImage {
    let s = side as f32;
    let c = [s / 2.0, s / 2.0];
    let lens = [0.2 * s, 0.15 * s, 0.1 * s];
    let r = thickness() * s + 0.5;
    let colours = [[220u8, 80, 60], [70, 200, 90], [60, 90, 230]];
    let mut pts = vec![c];
    let mut angle = 0.0f32;
    for (l, len) in lens.iter().enumerate() {
        angle += (uniform(42, i as u64, l as u64) as f32 - 0.5) * std::f32::consts::TAU;
        let p = pts[l];
        pts.push([p[0] + len * angle.cos(), p[1] + len * angle.sin()]);
    }
    let mut img = RgbImage::new(side, side);
    for l in 0..3 {
        let (a, b) = (pts[l], pts[l + 1]);
        let (x0, x1) = (a[0].min(b[0]) - r, a[0].max(b[0]) + r);
        let (y0, y1) = (a[1].min(b[1]) - r, a[1].max(b[1]) + r);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = dx * dx + dy * dy;
        for y in y0.max(0.0) as u32..(y1.ceil() as u32).min(side) {
            for x in x0.max(0.0) as u32..(x1.ceil() as u32).min(side) {
                let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
                let t = (((px - a[0]) * dx + (py - a[1]) * dy) / len2).clamp(0.0, 1.0);
                if (px - a[0] - t * dx).hypot(py - a[1] - t * dy) <= r {
                    let shade = 0.6 + 0.4 * t;
                    let col = colours[l].map(|v| (f32::from(v) * shade) as u8);
                    img.put(x, y, col);
                }
            }
        }
    }
    img
}

fn img_features(n: usize, side: u32) -> FeatureMatrix {
    let dim = (side * side * 3) as usize;
    let mut m = FeatureMatrix::zeros(n, dim);
    m.data.par_chunks_exact_mut(dim).enumerate().for_each(|(i, row)| {
        image_vector(&[arm_image(i, side)], &[1.0], row).unwrap();
    });
    m
}

fn rp_features(n: usize, side: u32, dim: usize) -> FeatureMatrix {
    let rp = RandomProjection::new((side * side * 3) as usize, &RpConfig::with_dim(dim)).unwrap();
    let mut m = FeatureMatrix::zeros(n, dim);
    m.data.par_chunks_exact_mut(dim).enumerate().for_each(|(i, row)| {
        rp.project_views(&[arm_image(i, side)], &[1.0], row).unwrap();
    });
    m
}

fn report(what: &str, n: usize, dim: usize, secs: f64) {
    let gflops = 2.0 * (n as f64).powi(2) * dim as f64 / secs / 1e9;
    eprintln!(
        "[{what}] n={n} dim={dim} k={} isa={} threads={}: {secs:.3} s, {gflops:.1} GFLOP/s (2n²D/t)",
        k(),
        Isa::detect().name(),
        rayon::current_num_threads()
    );
}

#[divan::bench(sample_count = 1, sample_size = 1)]
fn rp_project(b: Bencher) {
    let (n, side, dim) = (n(), side(), rp_dim());
    let images: Vec<RgbImage> = (0..n).into_par_iter().map(|i| arm_image(i, side)).collect();
    b.bench(|| {
        let t = Instant::now();
        let rp = RandomProjection::new((side * side * 3) as usize, &RpConfig::with_dim(dim)).unwrap();
        let gen = t.elapsed().as_secs_f64();
        let mut m = FeatureMatrix::zeros(n, dim);
        m.data.par_chunks_exact_mut(dim).zip(images.par_iter()).for_each(|(row, img)| {
            rp.project_views(std::slice::from_ref(img), &[1.0], row).unwrap();
        });
        eprintln!(
            "[rp_project] n={n} D={} -> {dim}: matrix {gen:.3} s ({} nonzeros), total {:.3} s",
            side * side * 3,
            rp.nonzeros(),
            t.elapsed().as_secs_f64()
        );
        m
    });
}

#[divan::bench(sample_count = 1, sample_size = 1)]
fn rp_knn(b: Bencher) {
    let (n, dim) = (n(), rp_dim());
    let x = rp_features(n, side(), dim);
    b.bench(|| {
        let t = Instant::now();
        let g = exact_l2(&x, k(), &ExactOptions::default()).unwrap();
        report("rp_knn", n, dim, t.elapsed().as_secs_f64());
        g
    });
}

#[divan::bench(sample_count = 1, sample_size = 1)]
fn img_knn(b: Bencher) {
    let (n, side) = (n(), side());
    let x = img_features(n, side);
    let nnz = x.data.iter().filter(|&&v| v != 0.0).count();
    eprintln!(
        "[img_knn] features {:.2} GB, {:.1} % nonzero",
        x.bytes() as f64 / 1e9,
        100.0 * nnz as f64 / x.data.len() as f64
    );
    b.bench(|| {
        let t = Instant::now();
        let g = exact_l2(&x, k(), &ExactOptions::default()).unwrap();
        report("img_knn", n, x.dim, t.elapsed().as_secs_f64());
        g
    });
}

#[divan::bench(sample_count = 1, sample_size = 1)]
fn kernel_dense(b: Bencher) {
    let (n, dim) = (n(), rp_dim());
    let mut x = FeatureMatrix::zeros(n, dim);
    x.data.par_iter_mut().enumerate().for_each(|(t, v)| *v = uniform(7, t as u64, 0) as f32);
    let opts = ExactOptions { skip_zero_blocks: false, ..Default::default() };
    b.bench(|| {
        let t = Instant::now();
        let g = exact_l2(&x, k(), &opts).unwrap();
        report("kernel_dense", n, dim, t.elapsed().as_secs_f64());
        g
    });
}

fn main() {
    divan::main();
}

/// Approximate k-NN (NN-descent) on the rp-l2 features, with its recall against the
/// exact graph (computed outside the timing).
#[divan::bench(sample_count = 1, sample_size = 1)]
fn rp_nn_descent(b: Bencher) {
    let (n, dim) = (n(), rp_dim());
    let x = rp_features(n, side(), dim);
    let exact = exact_l2(&x, k(), &ExactOptions::default()).unwrap();
    b.bench(|| {
        let t = Instant::now();
        let g = vrm_core::knn::nn_descent(&x, k(), &vrm_core::knn::NnDescentOptions::default()).unwrap();
        eprintln!(
            "[rp_nn_descent] n={n} dim={dim} k={}: {:.3} s, recall {:.4}",
            k(),
            t.elapsed().as_secs_f64(),
            vrm_core::knn::recall(&g, &exact)
        );
        g
    });
}

/// The rp-l2 features of `n` frame sets in a roadmap and of `batch` new ones.
fn old_and_new(n: usize, batch: usize, dim: usize) -> (FeatureMatrix, FeatureMatrix) {
    let all = rp_features(n + batch, side(), dim);
    let old = FeatureMatrix::new(n, dim, all.data[..n * dim].to_vec()).unwrap();
    let new = FeatureMatrix::new(batch, dim, all.data[n * dim..].to_vec()).unwrap();
    (old, new)
}

/// Live insertion of `VRM_BENCH_BATCH` (default 64) new rp-l2 rows into the exact graph
/// of the others: the growth computed beside the graph (each old row read once against
/// the batch), then written in place. Prints frame sets/s.
#[divan::bench(sample_count = 1, sample_size = 1)]
fn rp_insert_exact(b: Bencher) {
    let (n, dim, batch) = (n(), rp_dim(), env("VRM_BENCH_BATCH", 64));
    let (old, new) = old_and_new(n, batch, dim);
    let opts = ExactOptions::default();
    let graph = exact_l2(&old, k(), &opts).unwrap();
    let norms = vrm_core::knn::row_norms(&old, &opts).unwrap();
    b.bench(|| {
        let mut grown = graph.clone();
        let t = Instant::now();
        let growth = grown.insertion_l2(&old, &norms, &new, &opts).unwrap();
        let prepared = t.elapsed().as_secs_f64();
        grown.apply_insertion(growth).unwrap();
        let secs = t.elapsed().as_secs_f64();
        eprintln!(
            "[rp_insert_exact] {batch} rows into n={n} dim={dim} k={}: {:.1} ms (growth {:.1} ms), {:.0} rows/s",
            k(),
            secs * 1e3,
            prepared * 1e3,
            batch as f64 / secs
        );
        grown
    });
}

/// Live insertion of `VRM_BENCH_BATCH` (default 64) new rp-l2 rows into an NN-descent
/// graph, each row's neighbours found by a beam search of the graph (beam 64).
#[divan::bench(sample_count = 1, sample_size = 1)]
fn rp_insert_by_search(b: Bencher) {
    let (n, dim, batch) = (n(), rp_dim(), env("VRM_BENCH_BATCH", 64));
    let (old, new) = old_and_new(n, batch, dim);
    let graph = vrm_core::knn::nn_descent(&old, k(), &vrm_core::knn::NnDescentOptions::default()).unwrap();
    b.bench(|| {
        let mut grown = graph.clone();
        let t = Instant::now();
        let growth = grown.insertion_l2_by_search(&old, &new, 64, &ExactOptions::default()).unwrap();
        grown.apply_insertion(growth).unwrap();
        let secs = t.elapsed().as_secs_f64();
        eprintln!(
            "[rp_insert_by_search] {batch} rows into n={n} dim={dim} k={}: {:.1} ms, {:.0} rows/s",
            k(),
            secs * 1e3,
            batch as f64 / secs
        );
        grown
    });
}

/// The build's recall estimate of an NN-descent graph: 200 sampled nodes' exact
/// neighbours, found in one blocked pass over the rows.
#[divan::bench(sample_count = 1, sample_size = 1)]
fn rp_sampled_recall(b: Bencher) {
    let (n, dim) = (n(), rp_dim());
    let x = rp_features(n, side(), dim);
    let graph = vrm_core::knn::nn_descent(&x, k(), &vrm_core::knn::NnDescentOptions::default()).unwrap();
    b.bench(|| {
        let t = Instant::now();
        let r = vrm_core::knn::sampled_recall_l2(&graph, &x, 200, 0, &ExactOptions::default()).unwrap();
        eprintln!(
            "[rp_sampled_recall] 200 of n={n} dim={dim}: {:.1} ms, recall {r:.4}",
            t.elapsed().as_secs_f64() * 1e3
        );
        r
    });
}
