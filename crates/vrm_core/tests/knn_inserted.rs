//! `KnnGraph::inserted_l2`: the graph grown by rows held apart from the graph's own (the
//! live service's insertion, computed beside the current roadmap) equals the exact graph
//! rebuilt on all rows, bit for bit, with every kernel, on the direct and blocked paths.
#![allow(clippy::unwrap_used)]

use vrm_core::features::FeatureMatrix;
use vrm_core::knn::kernel::Isa;
use vrm_core::knn::{brute_force, exact_l2, ExactOptions};

/// Deterministic values in `[0, 1)` (a 64-bit LCG, top bits).
fn lcg(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    move || {
        s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Dense floats in `[-1, 1)`.
fn dense(n: usize, dim: usize, seed: u64) -> FeatureMatrix {
    let mut r = lcg(seed);
    FeatureMatrix::new(n, dim, (0..n * dim).map(|_| (r() * 2.0 - 1.0) as f32).collect()).unwrap()
}

/// Rows zero but for runs of few integer levels (sparse, with exact ties and duplicates).
fn sparse_ties(n: usize, dim: usize, seed: u64) -> FeatureMatrix {
    let mut r = lcg(seed);
    let mut data = vec![0.0f32; n * dim];
    for row in data.chunks_exact_mut(dim) {
        let start = (r() * dim as f64) as usize;
        for v in row.iter_mut().skip(start).take(70) {
            *v = (r() * 3.0).floor() as f32;
        }
    }
    FeatureMatrix::new(n, dim, data).unwrap()
}

fn rows(x: &FeatureMatrix, a: usize, b: usize) -> FeatureMatrix {
    FeatureMatrix::new(b - a, x.dim, x.data[a * x.dim..b * x.dim].to_vec()).unwrap()
}

fn isas() -> Vec<Isa> {
    let isas: Vec<Isa> = [Isa::Portable, Isa::Avx2, Isa::Avx512].into_iter().filter(|i| i.is_available()).collect();
    assert!(isas.contains(&Isa::Portable), "{isas:?}");
    isas
}

#[test]
fn a_graph_grown_by_rows_held_apart_equals_the_rebuild() {
    // 300 coordinates: two KC chunks and a partial sub-chunk.
    for (name, x) in [("dense", dense(620, 300, 1)), ("sparse with ties", sparse_ties(620, 300, 2))] {
        for isa in isas() {
            let opts = ExactOptions { isa: Some(isa), ..ExactOptions::default() };
            for splits in [vec![400, 620], vec![612, 620], vec![619, 620], vec![5, 300, 301, 309, 620]] {
                let mut g = exact_l2(&rows(&x, 0, splits[0]), 7, &opts).unwrap();
                for w in splits.windows(2) {
                    let (old, new) = (rows(&x, 0, w[0]), rows(&x, w[0], w[1]));
                    let before = g.clone();
                    let grown = g.inserted_l2(&old, &new, &opts).unwrap();
                    assert_eq!(g, before, "the graph itself is not changed");
                    // The same as inserting into the concatenation, and as the rebuild.
                    let mut concatenated = g.clone();
                    concatenated.insert_l2(&rows(&x, 0, w[1]), &opts).unwrap();
                    assert_eq!(grown, concatenated, "{name} {isa:?} {w:?}");
                    assert_eq!(grown, exact_l2(&rows(&x, 0, w[1]), 7, &opts).unwrap(), "{name} {isa:?} {w:?}");
                    g = grown;
                }
                assert_eq!(g.len(), 620);
            }
        }
    }
}

#[test]
fn rows_that_do_not_fit_the_graph_are_refused() {
    let x = dense(60, 12, 3);
    let opts = ExactOptions::default();
    let g = exact_l2(&rows(&x, 0, 40), 5, &opts).unwrap();
    // Not the rows the graph was built on.
    assert!(g.inserted_l2(&rows(&x, 0, 39), &rows(&x, 39, 60), &opts).is_err());
    // Other dimensions.
    assert!(g.inserted_l2(&rows(&x, 0, 40), &dense(3, 11, 4), &opts).is_err());
    // A value that is not finite.
    let mut bad = rows(&x, 40, 50);
    bad.data[7] = f32::NAN;
    assert!(g.inserted_l2(&rows(&x, 0, 40), &bad, &opts).is_err());
    // A graph not built by exact_l2.
    let b = brute_force(40, 5, |i, j| (i as f32 - j as f32).abs()).unwrap();
    assert!(b.inserted_l2(&rows(&x, 0, 40), &rows(&x, 40, 60), &opts).is_err());
    // Nothing new: the same graph.
    assert_eq!(g.inserted_l2(&rows(&x, 0, 40), &rows(&x, 40, 40), &opts).unwrap(), g);
}
