//! k nearest neighbours of a few nodes among a subset of the nodes.
//!
//! A random subset of a roadmap's nodes is a roadmap of the same poses at a lower density:
//! the k nearest of a node among the subset are its neighbourhood as that sparser roadmap
//! would have it. The DOF estimate reads its neighbourhoods at a density it was calibrated
//! at this way, whatever the roadmap's size.

use rayon::prelude::*;

use super::rerank::nearest_rows_l2;
use super::topk::{TopK, EMPTY};
use super::windowed::{graph_of_lists, PointOutside};
use super::{check, kernel, pick_isa, ExactOptions, KeyKind, KnnError, KnnGraph};
use crate::features::hash::hash3;
use crate::features::FeatureMatrix;

/// `count` of the nodes `0..n` chosen by a seeded hash (all when there are fewer),
/// ascending.
#[must_use]
pub fn subsample(n: usize, count: usize, seed: u64) -> Vec<usize> {
    let mut nodes: Vec<usize> = (0..n).collect();
    if count < n {
        nodes.select_nth_unstable_by_key(count, |&i| (hash3(seed, i as u64, 2), i));
        nodes.truncate(count);
        nodes.sort_unstable();
    }
    nodes
}

/// The checks of both searches: `k ≥ 1`, ids that fit `u32`, and every point and member
/// one of the `n` nodes. Returns the points sorted, without repeats.
fn checked(n: usize, points: &[usize], members: &[usize], k: usize) -> Result<Vec<usize>, KnnError> {
    if k == 0 {
        return Err(KnnError::ZeroK);
    }
    if n >= u32::MAX as usize {
        return Err(KnnError::TooManyPoints(n));
    }
    if let Some(bad) = points.iter().chain(members).find(|&&i| i >= n) {
        return Err(KnnError::Insert(format!("node {bad} of {n} nodes")));
    }
    let mut sorted = points.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    Ok(sorted)
}

/// The graph over `n` nodes whose lists at `points` are `top`'s rows, each without the
/// point itself, at most `k` long.
fn graph_of_rows(
    n: usize,
    k: usize,
    points: &[usize],
    top: &TopK,
    kind: KeyKind,
    dist: impl Fn(usize, usize, f32) -> f32,
) -> Result<KnnGraph, KnnError> {
    let lists: Vec<Vec<(f32, u32)>> = points
        .iter()
        .enumerate()
        .map(|(s, &i)| {
            let (keys, ids) = top.row(s);
            keys.iter()
                .zip(ids)
                .filter(|&(_, &j)| j != EMPTY && j as usize != i)
                .map(|(&key, &j)| (key, j))
                .take(k)
                .collect()
        })
        .collect();
    let outside: Vec<PointOutside> = points.iter().map(|&i| (i, i..i + 1)).collect();
    graph_of_lists(n, k, &outside, lists, kind, dist)
}

/// For each node of `points`, its `k` nearest rows of `features` under L2 among the nodes
/// `members` other than itself (ranked by the exact kernel's squared distance, ties by
/// the smaller index; distances recomputed directly). The result is a graph over all
/// `features.n` nodes whose directed lists are empty except at `points`, as
/// [`super::knn_outside_l2`]'s. Cost `points.len() · members.len()` dot products, in one
/// pass over the members' rows.
pub fn knn_among_l2(
    features: &FeatureMatrix,
    points: &[usize],
    members: &[usize],
    k: usize,
    options: &ExactOptions,
) -> Result<KnnGraph, KnnError> {
    check(features, options.check_finite)?;
    let n = features.n;
    let points = checked(n, points, members, k)?;
    let isa = pick_isa(options)?;
    // k + 1: a point that is a member is among its own nearest.
    let top = nearest_rows_l2(features, &points, members.len(), |c| members[c], k + 1, isa);
    let row = |i: usize| features.row(i);
    graph_of_rows(n, k, &points, &top, KeyKind::SquaredL2, |i, j, _| kernel::l2_direct(row(i), row(j)))
}

/// [`knn_among_l2`] under any symmetric distance `dist(i, j)` over `n` nodes (ranked by
/// it, ties by the smaller index): `points.len() · members.len()` evaluations.
pub fn knn_among_with<F>(n: usize, points: &[usize], members: &[usize], k: usize, dist: F) -> Result<KnnGraph, KnnError>
where
    F: Fn(usize, usize) -> f32 + Sync,
{
    let points = checked(n, points, members, k)?;
    let rows: Vec<Result<TopK, KnnError>> = points
        .par_iter()
        .map(|&i| {
            let mut top = TopK::new(1, k + 1);
            for &j in members {
                let d = dist(i, j);
                if d.is_nan() {
                    return Err(KnnError::NanDistance(i, j));
                }
                top.push(0, d, j as u32);
            }
            Ok(top)
        })
        .collect();
    let mut top = TopK::new(points.len(), k + 1);
    for (s, row) in rows.into_iter().enumerate() {
        let row = row?;
        let (keys, ids) = row.row(0);
        for (&key, &j) in keys.iter().zip(ids).filter(|&(_, &j)| j != EMPTY) {
            top.push(s, key, j);
        }
    }
    graph_of_rows(n, k, &points, &top, KeyKind::Distance, |_, _, d| d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::hash::uniform;

    /// `n` points in the unit cube of R^5, some rows repeated (exact ties).
    fn cloud(n: usize) -> FeatureMatrix {
        let rows: Vec<Vec<f32>> = (0..n)
            .map(|i| {
                let src = if i % 17 == 5 { i - 5 } else { i };
                (0..5).map(|c| uniform(9, src as u64, c) as f32).collect()
            })
            .collect();
        FeatureMatrix::from_rows(&rows).unwrap()
    }

    /// Brute force: the `k` nearest members of `i` other than `i`, by direct distance,
    /// ties by index.
    fn truth(x: &FeatureMatrix, i: usize, members: &[usize], k: usize) -> Vec<u32> {
        let mut all: Vec<(f32, usize)> =
            members.iter().filter(|&&j| j != i).map(|&j| (kernel::l2_direct(x.row(i), x.row(j)), j)).collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.iter().take(k).map(|&(_, j)| j as u32).collect()
    }

    #[test]
    fn a_subsample_is_seeded_sorted_and_of_the_size_asked() {
        let a = subsample(1000, 100, 3);
        assert_eq!(a.len(), 100);
        assert!(a.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(a, subsample(1000, 100, 3));
        assert_ne!(a, subsample(1000, 100, 4));
        assert_eq!(subsample(50, 100, 3), (0..50).collect::<Vec<_>>());
    }

    #[test]
    fn the_lists_are_the_nearest_members_by_brute_force() {
        let x = cloud(700);
        let members = subsample(700, 150, 1);
        // Points in and out of the subsample, one at the start and one at the end.
        let points = [0, members[3], 111, members[40], 699];
        let l2 = knn_among_l2(&x, &points, &members, 6, &ExactOptions::default()).unwrap();
        let by_dist = knn_among_with(700, &points, &members, 6, |i, j| kernel::l2_direct(x.row(i), x.row(j))).unwrap();
        for i in 0..700 {
            if points.contains(&i) {
                let want = truth(&x, i, &members, 6);
                assert_eq!(l2.knn_ids(i), want, "node {i}, kernel");
                assert_eq!(by_dist.knn_ids(i), want, "node {i}, distance");
                for nb in l2.knn(i) {
                    assert!(members.contains(&(nb.id as usize)) && nb.id as usize != i);
                    let d = kernel::l2_direct(x.row(i), x.row(nb.id as usize));
                    assert!((nb.dist - d).abs() < 1e-6, "node {i}: {} against {d}", nb.dist);
                }
            } else {
                assert!(l2.knn_ids(i).is_empty(), "node {i} was not asked for");
            }
        }
    }

    #[test]
    fn all_nodes_as_members_give_the_exact_graph_s_lists() {
        let x = cloud(300);
        let exact = crate::knn::exact_l2(&x, 5, &ExactOptions::default()).unwrap();
        let all: Vec<usize> = (0..300).collect();
        let points = [2, 5, 77, 299];
        let g = knn_among_l2(&x, &points, &all, 5, &ExactOptions::default()).unwrap();
        for &i in &points {
            assert_eq!(g.knn_ids(i), exact.knn_ids(i), "node {i}");
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        let x = cloud(20);
        assert!(matches!(knn_among_l2(&x, &[1], &[2, 3], 0, &ExactOptions::default()), Err(KnnError::ZeroK)));
        assert!(matches!(knn_among_l2(&x, &[20], &[2, 3], 1, &ExactOptions::default()), Err(KnnError::Insert(_))));
        assert!(matches!(knn_among_with(20, &[1], &[2, 21], 1, |_, _| 0.0), Err(KnnError::Insert(_))));
        assert!(matches!(knn_among_with(20, &[1], &[2], 1, |_, _| f32::NAN), Err(KnnError::NanDistance(1, 2))));
    }
}
