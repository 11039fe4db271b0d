//! Tests of the k-NN graph builders against naive brute force.

use super::*;
use crate::features::hash::uniform;
use crate::features::{
    img_l2_features, itp_features, joint_distance, rp_l2_features, st_distance, st_embedding, st_features, RpConfig,
    ShiTomasiParams, StFeatures, ViewWeighting,
};
use crate::{BitMask, RgbImage, TrackedPoint};

/// Naive directed k-NN: all `j != i` sorted by `(d(i, j), j)` in f64.
fn naive(n: usize, k: usize, d: impl Fn(usize, usize) -> f64) -> Vec<Vec<(u32, f64)>> {
    (0..n)
        .map(|i| {
            let mut all: Vec<(u32, f64)> = (0..n).filter(|&j| j != i).map(|j| (j as u32, d(i, j))).collect();
            all.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
            all.truncate(k);
            all
        })
        .collect()
}

fn naive_l2(x: &FeatureMatrix, k: usize) -> Vec<Vec<(u32, f64)>> {
    naive(x.n, k, |i, j| {
        x.row(i).iter().zip(x.row(j)).map(|(&a, &b)| (f64::from(a) - f64::from(b)).powi(2)).sum::<f64>().sqrt()
    })
}

/// The graph's lists equal the naive ones: same ids in the same order.
fn assert_same_ids(g: &KnnGraph, want: &[Vec<(u32, f64)>], what: &str) {
    assert_eq!(g.len(), want.len());
    for (i, w) in want.iter().enumerate() {
        let got: Vec<u32> = g.knn_ids(i).to_vec();
        let exp: Vec<u32> = w.iter().map(|e| e.0).collect();
        assert_eq!(got, exp, "{what}: node {i}");
        for (nb, e) in g.knn(i).zip(w) {
            assert!((f64::from(nb.dist) - e.1).abs() <= 1e-5 * (1.0 + e.1), "{what}: node {i}: {} vs {}", nb.dist, e.1);
        }
    }
    assert_symmetric_csr(g);
}

/// Up to floating-point near-ties: the distance profile equals the naive one and every
/// listed id really is at its listed distance.
fn assert_same_distances(
    g: &KnnGraph,
    want: &[Vec<(u32, f64)>],
    d: impl Fn(usize, usize) -> f64,
    tol: f64,
    what: &str,
) {
    assert_eq!(g.len(), want.len(), "{what}");
    for (i, w) in want.iter().enumerate() {
        let got: Vec<Neighbor> = g.knn(i).collect();
        assert_eq!(got.len(), w.len(), "{what}: node {i}");
        for (nb, e) in got.iter().zip(w) {
            let scale = 1.0 + e.1;
            assert!((f64::from(nb.dist) - e.1).abs() <= tol * scale, "{what}: node {i}: {} vs {}", nb.dist, e.1);
            let real = d(i, nb.id as usize);
            assert!((real - e.1).abs() <= tol * scale, "{what}: node {i} lists {} at {real}, slot {}", nb.id, e.1);
        }
    }
    assert_symmetric_csr(g);
}

fn assert_symmetric_csr(g: &KnnGraph) {
    let n = g.len();
    let mut want: Vec<std::collections::BTreeSet<u32>> = vec![Default::default(); n];
    for i in 0..n {
        for j in g.knn_ids(i) {
            want[i].insert(*j);
            want[*j as usize].insert(i as u32);
        }
    }
    let mut edges = 0;
    for (i, w) in want.iter().enumerate() {
        let got: Vec<u32> = g.neighbors(i).to_vec();
        assert_eq!(got, w.iter().copied().collect::<Vec<_>>(), "adjacency of {i}");
        edges += got.len();
        for (j, w) in g.edges_of(i) {
            let back = g.edges_of(j as usize).find(|e| e.0 == i as u32).map(|e| e.1);
            assert_eq!(back, Some(w), "weight of {i}-{j} not symmetric");
        }
    }
    assert_eq!(g.edge_count() * 2, edges);
    assert_eq!(g.edges().count(), g.edge_count());
}

/// Integer-valued features (every f32 operation exact), values in `0..levels`.
fn int_matrix(n: usize, dim: usize, levels: u64, seed: u64) -> FeatureMatrix {
    let data = (0..n * dim).map(|t| (uniform(seed, t as u64, 0) * levels as f64).floor() as f32).collect();
    FeatureMatrix::new(n, dim, data).unwrap()
}

fn float_matrix(n: usize, dim: usize, seed: u64) -> FeatureMatrix {
    let data = (0..n * dim).map(|t| (uniform(seed, t as u64, 1) * 2.0 - 1.0) as f32).collect();
    FeatureMatrix::new(n, dim, data).unwrap()
}

fn isas() -> Vec<Isa> {
    let isas: Vec<Isa> = [Isa::Portable, Isa::Avx2, Isa::Avx512].into_iter().filter(|i| i.is_available()).collect();
    // The portable kernel runs everywhere: a loop over the kernels never runs empty.
    assert!(isas.contains(&Isa::Portable), "{isas:?}");
    isas
}

#[test]
fn exact_l2_equals_naive_on_integer_data_with_ties_every_kernel() {
    // Sizes not multiples of any block (256, 240), a dimension spanning two KC chunks,
    // few levels so duplicates and exact ties abound, k from 1 to beyond n - 1.
    for &(n, dim, levels) in &[(1, 3, 4), (2, 1, 2), (7, 5, 2), (37, 3, 3), (300, 17, 3), (517, 300, 2), (260, 1, 5)] {
        let x = int_matrix(n, dim, levels, n as u64);
        for k in [1, 4, n.saturating_sub(1).max(1), n + 3] {
            let want = naive_l2(&x, k);
            for isa in isas() {
                for (skip, reorder) in [(true, Reorder::Auto), (false, Reorder::Never), (true, Reorder::Always)] {
                    let opts = ExactOptions { isa: Some(isa), skip_zero_blocks: skip, reorder, ..Default::default() };
                    let g = exact_l2(&x, k, &opts).unwrap();
                    assert_same_ids(&g, &want, &format!("n={n} dim={dim} k={k} {isa:?} skip={skip} {reorder:?}"));
                }
            }
        }
    }
}

#[test]
fn exact_l2_equals_naive_on_float_and_sparse_data() {
    for &(n, dim) in &[(100, 7), (333, 64), (270, 520)] {
        let mut x = float_matrix(n, dim, 3);
        // Zero out most rows' blocks of coordinates so zero-panel skipping is exercised.
        for i in 0..n {
            for c in 0..dim {
                if (c / 40 + i / 9) % 3 != 0 {
                    x.data[i * dim + c] = 0.0;
                }
            }
        }
        let k = 10;
        let want = naive_l2(&x, k);
        let d = |i: usize, j: usize| want_dist(&x, i, j);
        for isa in isas() {
            let g = exact_l2(&x, k, &ExactOptions { isa: Some(isa), ..Default::default() }).unwrap();
            assert_same_distances(&g, &want, d, 1e-4, &format!("n={n} dim={dim} {isa:?}"));
            // Reordering only changes the blocking: identical graph.
            let r = exact_l2(&x, k, &ExactOptions { isa: Some(isa), reorder: Reorder::Always, ..Default::default() })
                .unwrap();
            let nr = exact_l2(&x, k, &ExactOptions { isa: Some(isa), reorder: Reorder::Never, ..Default::default() })
                .unwrap();
            assert_eq!(r, nr);
        }
    }
}

fn want_dist(x: &FeatureMatrix, i: usize, j: usize) -> f64 {
    x.row(i).iter().zip(x.row(j)).map(|(&a, &b)| (f64::from(a) - f64::from(b)).powi(2)).sum::<f64>().sqrt()
}

#[test]
fn duplicates_are_at_distance_exactly_zero() {
    let base = float_matrix(50, 300, 9);
    let mut rows: Vec<Vec<f32>> = (0..50).map(|i| base.row(i).to_vec()).collect();
    rows.push(base.row(7).to_vec());
    rows.push(base.row(7).to_vec());
    let x = FeatureMatrix::from_rows(&rows).unwrap();
    for isa in isas() {
        let g = exact_l2(&x, 3, &ExactOptions { isa: Some(isa), ..Default::default() }).unwrap();
        let nb: Vec<Neighbor> = g.knn(7).collect();
        assert_eq!((nb[0].id, nb[0].dist, nb[1].id, nb[1].dist), (50, 0.0, 51, 0.0), "{isa:?}");
        assert_eq!(g.knn(51).next().map(|n| (n.id, n.dist)), Some((7, 0.0)));
    }
}

#[test]
fn result_does_not_depend_on_thread_count() {
    let x = float_matrix(700, 40, 4);
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let three = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
    let a = one.install(|| exact_l2(&x, 8, &ExactOptions::default()).unwrap());
    let b = three.install(|| exact_l2(&x, 8, &ExactOptions::default()).unwrap());
    assert_eq!(a, b);
    let j = |i: usize, j: usize| joint_distance(x.row(i), x.row(j));
    let a = one.install(|| brute_force(x.n, 8, j).unwrap());
    let b = three.install(|| brute_force(x.n, 8, j).unwrap());
    assert_eq!(a, b);
}

#[test]
fn errors_and_trivial_sizes() {
    let x = float_matrix(5, 2, 1);
    assert!(matches!(exact_l2(&x, 0, &ExactOptions::default()), Err(KnnError::ZeroK)));
    let bad = FeatureMatrix { n: 3, dim: 2, data: vec![0.0; 5].into() };
    assert!(matches!(exact_l2(&bad, 1, &ExactOptions::default()), Err(KnnError::Shape { .. })));
    let nan = FeatureMatrix::new(2, 1, vec![0.0, f32::NAN]).unwrap();
    assert!(matches!(exact_l2(&nan, 1, &ExactOptions::default()), Err(KnnError::NotFinite { row: 1, col: 0 })));
    let empty = exact_l2(&FeatureMatrix::zeros(0, 4), 3, &ExactOptions::default()).unwrap();
    assert!(empty.is_empty() && empty.edge_count() == 0);
    let zero_dim = exact_l2(&FeatureMatrix::zeros(4, 0), 2, &ExactOptions::default()).unwrap();
    assert_eq!(zero_dim.knn_ids(3), &[0, 1]);
    assert!(matches!(brute_force(3, 1, |_, _| f32::NAN), Err(KnnError::NanDistance(..))));
}

#[test]
fn components_of_separated_clusters() {
    let mut rows = Vec::new();
    for c in 0..3 {
        for t in 0..20 {
            rows.push(vec![c as f32 * 1000.0 + t as f32 * 0.1, (t % 3) as f32 * 0.1]);
        }
    }
    let x = FeatureMatrix::from_rows(&rows).unwrap();
    let g = exact_l2(&x, 4, &ExactOptions::default()).unwrap();
    let comps = g.connected_components();
    assert_eq!(comps.count, 3);
    assert_eq!(comps.sizes(), vec![20, 20, 20]);
    assert_eq!(comps.labels[0], 0);
    assert_eq!(comps.labels[59], 2);
}

#[test]
fn query_matches_naive_and_respects_filter() {
    let x = float_matrix(200, 30, 6);
    let q: Vec<f32> = x.row(17).iter().map(|v| v + 0.01).collect();
    let got = query_l2(&x, &q, 5, |i| i % 2 == 1).unwrap();
    let mut all: Vec<(f64, u32)> = (0..200)
        .filter(|i| i % 2 == 1)
        .map(|i| {
            let d = x.row(i).iter().zip(&q).map(|(&a, &b)| (f64::from(a) - f64::from(b)).powi(2)).sum::<f64>();
            (d.sqrt(), i as u32)
        })
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert_eq!(got.len(), 5, "k = 5 of the 100 odd rows: {got:?}");
    for (g, w) in got.iter().zip(&all) {
        assert_eq!(g.id, w.1);
        assert!((f64::from(g.dist) - w.0).abs() < 1e-4);
    }
}

// ---- every metric of Table I -------------------------------------------------------

/// A synthetic planar 2-link arm: per sample a foreground image, per-link masks,
/// tracked points and joint angles (the robot is drawn as thick segments).
struct Arm {
    images: Vec<Vec<RgbImage>>,
    links: Vec<Vec<Vec<BitMask>>>,
    points: Vec<Vec<Vec<TrackedPoint>>>,
    joints: Vec<Vec<f32>>,
}

fn arm(n: usize, size: u32, seed: u64) -> Arm {
    let mut out = Arm { images: vec![], links: vec![], points: vec![], joints: vec![] };
    let c = size as f32 / 2.0;
    let (l1, l2, r) = (size as f32 * 0.25, size as f32 * 0.2, size as f32 * 0.04 + 1.0);
    for i in 0..n {
        let q1 = (uniform(seed, i as u64, 0) * std::f64::consts::TAU) as f32;
        let q2 = ((uniform(seed, i as u64, 1) - 0.5) * 5.0) as f32;
        let p0 = [c, c];
        let p1 = [c + l1 * q1.cos(), c + l1 * q1.sin()];
        let p2 = [p1[0] + l2 * (q1 + q2).cos(), p1[1] + l2 * (q1 + q2).sin()];
        let seg = |a: [f32; 2], b: [f32; 2], x: f32, y: f32| {
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let t = (((x - a[0]) * dx + (y - a[1]) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
            (x - a[0] - t * dx).hypot(y - a[1] - t * dy) <= r
        };
        let m1 = BitMask::from_fn(size, size, |x, y| seg(p0, p1, x as f32 + 0.5, y as f32 + 0.5));
        let m2 = BitMask::from_fn(size, size, |x, y| !m1.get(x, y) && seg(p1, p2, x as f32 + 0.5, y as f32 + 0.5));
        let mut img = RgbImage::new(size, size);
        for y in 0..size {
            for x in 0..size {
                if m1.get(x, y) {
                    img.put(x, y, [200, 60, 60]);
                } else if m2.get(x, y) {
                    img.put(x, y, [60, 60, 200]);
                }
            }
        }
        let tp = |link: u16, p: [f32; 2]| TrackedPoint { link, u: p[0], v: p[1], visible: true };
        out.images.push(vec![img]);
        out.links.push(vec![vec![m1, m2]]);
        out.points.push(vec![vec![tp(0, p1), tp(1, p2)]]);
        out.joints.push(vec![q1, q2]);
    }
    out
}

#[test]
fn every_metric_exact_equals_naive() {
    let a = arm(260, 32, 1);
    let k = 6;
    // img-l2
    let x = img_l2_features(&a.images, ViewWeighting::Concatenate).unwrap();
    let g = exact_l2(&x, k, &ExactOptions::default()).unwrap();
    assert_same_distances(&g, &naive_l2(&x, k), |i, j| want_dist(&x, i, j), 1e-4, "img-l2");
    // rp-l2
    let x = rp_l2_features(&a.images, ViewWeighting::Concatenate, &RpConfig::with_dim(200)).unwrap();
    let g = exact_l2(&x, k, &ExactOptions::default()).unwrap();
    assert_same_distances(&g, &naive_l2(&x, k), |i, j| want_dist(&x, i, j), 1e-4, "rp-l2");
    // itp-l2
    let x = itp_features(&a.points).unwrap();
    let g = exact_l2(&x, k, &ExactOptions::default()).unwrap();
    assert_same_distances(&g, &naive_l2(&x, k), |i, j| want_dist(&x, i, j), 1e-4, "itp-l2");
    // joint
    let jd = |i: usize, j: usize| joint_distance(&a.joints[i], &a.joints[j]);
    let g = brute_force(a.joints.len(), k, jd).unwrap();
    assert_same_ids(&g, &naive(a.joints.len(), k, |i, j| f64::from(jd(i.min(j), i.max(j)))), "joint");
    // st-hausdorff, exact mode
    let st = st_set(&a);
    let sd = |i: usize, j: usize| st_distance(&st[i], &st[j]);
    let g = brute_force(st.len(), k, sd).unwrap();
    assert_same_ids(&g, &naive(st.len(), k, |i, j| f64::from(sd(i.min(j), i.max(j)))), "st-hausdorff");
}

fn st_set(a: &Arm) -> Vec<StFeatures> {
    let params = ShiTomasiParams { max_corners: 8, quality_level: 0.05, min_distance: 2.0, block_size: 3 };
    a.images.iter().zip(&a.links).map(|(v, l)| st_features(v, l, &params).unwrap()).collect()
}

#[test]
fn st_hausdorff_rerank_recall() {
    let a = arm(600, 48, 2);
    let st = st_set(&a);
    let k = 10;
    let sd = |i: usize, j: usize| st_distance(&st[i], &st[j]);
    let exact = brute_force(st.len(), k, sd).unwrap();
    let emb = st_embedding(&st).unwrap();
    let mut report = Vec::new();
    for c in [20, 40, 80] {
        let cand = exact_l2(&emb, c, &ExactOptions::default()).unwrap();
        let approx = rerank(&cand, k, sd).unwrap();
        report.push((c, recall(&approx, &exact)));
    }
    eprintln!("st-hausdorff rerank recall (n=600, k=10): {report:?}");
    assert_eq!(st_hausdorff(&st, k, StMode::Exact).unwrap(), exact);
    // The sampled estimate: exact on the exact graph, close to the full recall otherwise.
    assert_eq!(sampled_recall(&exact, 50, 1, sd), 1.0);
    let c20 = rerank(&exact_l2(&emb, 20, &ExactOptions::default()).unwrap(), k, sd).unwrap();
    let est = sampled_recall(&c20, 200, 1, sd);
    assert!((est - report[0].1).abs() < 0.05, "{est} vs {}", report[0].1);
    let conv = st_hausdorff(&st, k, StMode::Rerank { candidates: 80 }).unwrap();
    assert!((recall(&conv, &exact) - report[2].1).abs() < 1e-12);
    assert!(report.windows(2).all(|w| w[1].1 >= w[0].1 - 1e-9));
    assert!(report[2].1 > 0.85, "{report:?}");
    // Candidates from rp-l2 of the foreground instead.
    let rp = rp_l2_features(&a.images, ViewWeighting::Concatenate, &RpConfig::with_dim(256)).unwrap();
    let cand = exact_l2(&rp, 80, &ExactOptions::default()).unwrap();
    let r = recall(&rerank(&cand, k, sd).unwrap(), &exact);
    eprintln!("st-hausdorff rerank recall with rp-l2 candidates (C=80): {r}");
    assert!(r > 0.7);
}

// ---- incremental insertion -------------------------------------------------------

#[test]
fn incremental_insertion_equals_rebuild_l2() {
    let x = float_matrix(620, 48, 8);
    for isa in isas() {
        let opts = ExactOptions { isa: Some(isa), ..Default::default() };
        let full = exact_l2(&x, 7, &opts).unwrap();
        for splits in [
            vec![1, 620],
            vec![5, 300, 301, 620],
            vec![600, 620],
            vec![256, 512, 620],
            vec![2, 3, 9, 16, 17, 600, 601, 603, 611, 619, 620],
        ] {
            let first = FeatureMatrix { n: splits[0], dim: x.dim, data: x.data[..splits[0] * x.dim].to_vec().into() };
            let mut g = exact_l2(&first, 7, &opts).unwrap();
            for &s in &splits[1..] {
                let part = FeatureMatrix { n: s, dim: x.dim, data: x.data[..s * x.dim].to_vec().into() };
                g.insert_l2(&part, &opts).unwrap();
            }
            assert_eq!(g, full, "{isa:?} {splits:?}");
        }
    }
}

#[test]
fn incremental_insertion_equals_rebuild_on_reordered_sparse_images() {
    let a = arm(900, 24, 4);
    let x = img_l2_features(&a.images, ViewWeighting::Concatenate).unwrap();
    let full = exact_l2(&x, 6, &ExactOptions { reorder: Reorder::Always, ..Default::default() }).unwrap();
    let first = FeatureMatrix { n: 550, dim: x.dim, data: x.data[..550 * x.dim].to_vec().into() };
    let mut g = exact_l2(&first, 6, &ExactOptions::default()).unwrap();
    g.insert_l2(&x, &ExactOptions::default()).unwrap();
    assert_eq!(g, full);
    // One image at a time (the direct path).
    let first = FeatureMatrix { n: 890, dim: x.dim, data: x.data[..890 * x.dim].to_vec().into() };
    let mut g = exact_l2(&first, 6, &ExactOptions::default()).unwrap();
    for s in 891..=900 {
        let part = FeatureMatrix { n: s, dim: x.dim, data: x.data[..s * x.dim].to_vec().into() };
        g.insert_l2(&part, &ExactOptions::default()).unwrap();
    }
    assert_eq!(g, full);
}

#[test]
fn incremental_insertion_equals_rebuild_brute() {
    let a = arm(200, 24, 3);
    let jd = |i: usize, j: usize| joint_distance(&a.joints[i], &a.joints[j]);
    let full = brute_force(200, 5, jd).unwrap();
    let mut g = brute_force(3, 5, jd).unwrap();
    g.insert_with(90, jd).unwrap();
    g.insert_with(200, jd).unwrap();
    assert_eq!(g, full);
    let mut l2 = exact_l2(&float_matrix(3, 2, 1), 2, &ExactOptions::default()).unwrap();
    assert!(l2.insert_with(5, jd).is_err());
    assert!(g.insert_l2(&float_matrix(300, 2, 1), &ExactOptions::default()).is_err());
    assert!(l2.insert_l2(&float_matrix(2, 2, 1), &ExactOptions::default()).is_err());
}

// ---- approximate -----------------------------------------------------------------

#[test]
fn nn_descent_recall_and_determinism() {
    // Points near a 3-dimensional manifold in 24 dimensions.
    let n = 3000;
    let rows: Vec<Vec<f32>> = (0..n)
        .map(|i| {
            let t: Vec<f64> = (0..3).map(|c| uniform(21, i as u64, c) * std::f64::consts::TAU).collect();
            (0..24)
                .map(|d| {
                    let a = t[d % 3] * (1 + d / 8) as f64;
                    (if d % 2 == 0 { a.cos() } else { a.sin() }) as f32
                })
                .collect()
        })
        .collect();
    let x = FeatureMatrix::from_rows(&rows).unwrap();
    let exact = exact_l2(&x, 10, &ExactOptions::default()).unwrap();
    let opts = NnDescentOptions { seed: 5, ..Default::default() };
    let approx = nn_descent(&x, 10, &opts).unwrap();
    let r = recall(&approx, &exact);
    eprintln!("nn-descent recall (n={n}, k=10, 24-d): {r}");
    assert!(r > 0.9, "recall {r}");
    assert_eq!(approx, nn_descent(&x, 10, &opts).unwrap());
    assert_symmetric_csr(&approx);
    // k >= n - 1: exact.
    let small = float_matrix(6, 3, 2);
    assert_eq!(nn_descent(&small, 9, &opts).unwrap(), exact_l2(&small, 9, &ExactOptions::default()).unwrap());
}

#[test]
fn the_blocked_sampled_recall_equals_the_recall_against_the_exact_graph() {
    // Rows on a coarse grid (exact ties) with every 7th row a duplicate of the one before.
    let mut x = int_matrix(1500, 40, 6, 3);
    for i in (7..x.n).step_by(7) {
        let prev = x.row(i - 1).to_vec();
        x.data[i * x.dim..(i + 1) * x.dim].copy_from_slice(&prev);
    }
    let k = 8;
    // A descent stopped early, so that its lists miss some neighbours.
    let opts = NnDescentOptions { seed: 2, max_iterations: 1, ..Default::default() };
    let approx = nn_descent(&x, k, &opts).unwrap();
    for isa in isas() {
        let options = ExactOptions { isa: Some(isa), ..Default::default() };
        let exact = exact_l2(&x, k, &options).unwrap();
        let full = recall(&approx, &exact);
        assert!(full < 0.999, "the early descent should miss neighbours: {full}");
        // Sampling every node: each node's k nearest others, as the exact graph lists them.
        let all = sampled_recall_l2(&approx, &x, x.n, 0, &options).unwrap();
        assert_eq!(all, full, "{isa:?}");
        assert_eq!(sampled_recall_l2(&exact, &x, x.n, 0, &options).unwrap(), 1.0);
        // A sample: the same nodes as the scan with the same seed, so the same estimate.
        let scan = sampled_recall(&approx, 200, 4, |i, j| exact_dist(&x, isa, i, j));
        assert_eq!(sampled_recall_l2(&approx, &x, 200, 4, &options).unwrap(), scan, "{isa:?}");
    }
    let wrong = float_matrix(10, 40, 1);
    assert!(matches!(
        sampled_recall_l2(&approx, &wrong, 5, 0, &ExactOptions::default()),
        Err(KnnError::Rows { rows: 10, nodes: 1500 })
    ));
}

/// The squared distance of rows `i` and `j` as the exact kernel computes it
/// (`‖a‖² + ‖b‖² − 2a·b`).
fn exact_dist(x: &FeatureMatrix, isa: Isa, i: usize, j: usize) -> f32 {
    let (a, b) = (x.row(i), x.row(j));
    (kernel::norm_sq(isa, a) + kernel::norm_sq(isa, b) - 2.0 * kernel::dot(isa, a, b)).max(0.0)
}

#[test]
fn nn_descent_on_a_projection_prefix_keeps_the_recall_of_the_full_descent() {
    // The 24-D manifold of the test above under a Gaussian random projection to 1,024
    // coordinates (Box-Muller of the counter hash): every prefix of the coordinates is
    // itself a random projection, which the prefix descent relies on.
    let n = 3000;
    let (d_in, d_out) = (24usize, 1024usize);
    let gauss = |a: u64, b: u64| {
        let (u1, u2) = (uniform(77, a, 2 * b).max(1e-12), uniform(77, a, 2 * b + 1));
        ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
    };
    let r: Vec<f32> = (0..d_in * d_out).map(|e| gauss(e as u64, 0) / (d_out as f32).sqrt()).collect();
    let rows: Vec<Vec<f32>> = (0..n)
        .map(|i| {
            let t: Vec<f64> = (0..3).map(|c| uniform(21, i as u64, c) * std::f64::consts::TAU).collect();
            let p: Vec<f32> = (0..d_in)
                .map(|d| {
                    let a = t[d % 3] * (1 + d / 8) as f64;
                    (if d % 2 == 0 { a.cos() } else { a.sin() }) as f32
                })
                .collect();
            (0..d_out).map(|o| (0..d_in).map(|d| p[d] * r[d * d_out + o]).sum()).collect()
        })
        .collect();
    let x = FeatureMatrix::from_rows(&rows).unwrap();
    let exact = exact_l2(&x, 10, &ExactOptions::default()).unwrap();
    let opts = NnDescentOptions { seed: 5, ..Default::default() };
    let full = recall(&nn_descent(&x, 10, &opts).unwrap(), &exact);
    let approx = nn_descent_prefix(&x, 10, 128, 10, &opts).unwrap();
    let r = recall(&approx, &exact);
    eprintln!("prefix nn-descent recall (n={n}, k=10, 128 of 1024 coordinates): {r}, full descent {full}");
    assert!(r > 0.9 && r > full - 0.05, "recall {r}, full descent {full}");
    assert_eq!(approx, nn_descent_prefix(&x, 10, 128, 10, &opts).unwrap());
    assert_symmetric_csr(&approx);
    // Its weights are the full distances.
    for (u, v, w) in approx.edges().take(200) {
        let d: f32 = x.row(u as usize).iter().zip(x.row(v as usize)).map(|(a, b)| (a - b) * (a - b)).sum();
        assert!((w - d.sqrt()).abs() <= 1e-4 * d.sqrt().max(1.0), "edge {u}-{v}: {w} against {}", d.sqrt());
    }
    // A prefix as long as the features: the full descent.
    assert_eq!(nn_descent_prefix(&x, 10, 1024, 10, &opts).unwrap(), nn_descent(&x, 10, &opts).unwrap());
}

#[test]
fn index_window_share_counts_the_list_entries_near_in_recording_order() {
    // Points on a line in recording order: each one's 2 nearest are the frames beside it.
    let line: Vec<Vec<f32>> = (0..50).map(|i| vec![i as f32]).collect();
    let g = exact_l2(&FeatureMatrix::from_rows(&line).unwrap(), 2, &ExactOptions::default()).unwrap();
    assert_eq!(g.index_window_share(2), Some(1.0));
    // By hand: the end node 0 has neighbours 1 and 2; with a window of 1 only 1 is near. The
    // inner nodes have both neighbours at distance 1, node 49 has 48 and 47.
    assert_eq!(g.index_window_share(1), Some(98.0 / 100.0));
    // The same points in a scrambled order: few neighbours are near in the recording.
    let order: Vec<usize> = {
        let mut o: Vec<usize> = (0..50).collect();
        o.sort_by_key(|&i| (uniform(3, i as u64, 0) * 1e9) as u64);
        o
    };
    let scrambled: Vec<Vec<f32>> = order.iter().map(|&i| vec![i as f32]).collect();
    let s = exact_l2(&FeatureMatrix::from_rows(&scrambled).unwrap(), 2, &ExactOptions::default()).unwrap();
    let share = s.index_window_share(2).unwrap();
    assert!(share < 0.3, "{share}");
    let empty = exact_l2(&FeatureMatrix::from_rows(&[vec![0.0f32]]).unwrap(), 2, &ExactOptions::default()).unwrap();
    assert_eq!(empty.index_window_share(2), None);
}
