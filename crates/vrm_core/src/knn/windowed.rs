//! k nearest neighbours that leave out each point's own stretch of the recording.
//!
//! The frames of a video are each other's nearest neighbours: a node's `k` nearest are
//! mostly the frames just before and after it, which lie along one curve, so a
//! neighbourhood of them looks one-dimensional whatever the robot's DOF. The intrinsic
//! dimension literature's answer for time series is Theiler's window: leave out the points
//! within a time window of each point. Here the nodes are in recording order and each
//! point leaves out a range of frames: a fixed window, or its own pass of the motion
//! ([`pass_around`]), so that its neighbours are the other passes that come near it.

use std::ops::Range;

use rayon::prelude::*;

use super::topk::EMPTY;
use super::{check, exact, kernel, pick_isa, ExactOptions, KeyKind, KnnError, KnnGraph};
use crate::features::FeatureMatrix;

/// Candidates per neighbour [`knn_across_passes`] sorts first (more when its choice does
/// not complete among them).
const PASSES_POOL: usize = 16;

/// A node and the frames its neighbours are not taken from (a range that holds the node).
pub type PointOutside = (usize, Range<usize>);

/// The frames `i − window ..= i + window` (clipped to `0..n`): Theiler's window.
#[must_use]
pub fn window_around(n: usize, i: usize, window: usize) -> Range<usize> {
    i.saturating_sub(window)..i.saturating_add(window).saturating_add(1).min(n)
}

/// Node `i`'s own pass of a continuous motion: the frames on either side of it up to
/// where the motion comes back towards it, i.e. while `dist(j)` (the distance from `i` to
/// frame `j`) stays above half the largest distance reached since `i` (a pause, noise or
/// a slow turn does not end it; coming back halfway does), and up to the first frame at
/// `reach` or more from it (farther frames are as far as unrelated ones: they are no
/// neighbours to leave out). The range holds `i`.
pub fn pass_around(n: usize, i: usize, reach: f32, dist: impl Fn(usize) -> f32) -> Range<usize> {
    let extent = |step: &dyn Fn(usize) -> Option<usize>| {
        let (mut at, mut far) = (i, 0.0f32);
        while let Some(j) = step(at) {
            let d = dist(j);
            if d < 0.5 * far {
                break;
            }
            far = far.max(d);
            at = j;
            if d >= reach {
                break;
            }
        }
        at
    };
    let first = extent(&|j| j.checked_sub(1));
    let last = extent(&|j| (j + 1 < n).then_some(j + 1));
    first..last + 1
}

fn check_points(n: usize, points: &[PointOutside]) -> Result<Vec<PointOutside>, KnnError> {
    if let Some((bad, _)) = points.iter().find(|(i, _)| *i >= n) {
        return Err(KnnError::Insert(format!("point {bad} of {n} nodes")));
    }
    if let Some((i, r)) = points.iter().find(|(i, r)| !r.contains(i)) {
        return Err(KnnError::Insert(format!("node {i}'s excluded frames {r:?} do not hold it")));
    }
    let mut sorted = points.to_vec();
    sorted.sort_unstable_by_key(|(i, _)| *i);
    sorted.dedup_by_key(|(i, _)| *i);
    Ok(sorted)
}

/// For each node `i` of `points`, its `k` nearest rows of `features` under L2 among the
/// nodes outside its range (ranked and ordered as [`super::exact_l2`] ranks them:
/// `max(0, ‖a‖² + ‖b‖² − 2a·b)`, ties by the smaller index; distances recomputed
/// directly). The result is a graph over all `features.n` nodes whose directed lists are
/// empty except at `points`; its symmetric adjacency joins each listed pair. With the
/// range `i..i + 1` the lists are [`super::exact_l2`]'s up to its cancellation-level ties.
pub fn knn_outside_l2(
    features: &FeatureMatrix,
    points: &[PointOutside],
    k: usize,
    options: &ExactOptions,
) -> Result<KnnGraph, KnnError> {
    knn_across_passes_l2(features, points, k, alone, options)
}

/// [`knn_outside_l2`] under any symmetric distance `dist(i, j)` (ranked by it, ties by
/// the smaller index): `points.len() · n` evaluations, for the metrics whose graph
/// [`super::brute_force`] builds.
pub fn knn_outside_with<F>(n: usize, points: &[PointOutside], k: usize, dist: F) -> Result<KnnGraph, KnnError>
where
    F: Fn(usize, usize) -> f32 + Sync,
{
    knn_across_passes(n, points, k, dist, alone)
}

/// A node's own "pass" when every node may be chosen: itself.
fn alone(j: usize) -> Range<usize> {
    j..j + 1
}

/// The checks of every search here: `k ≥ 1`, ids that fit `u32` for `rows` rows, and
/// `points` within the `n` nodes, each range holding its node (sorted, one per node).
fn checked(n: usize, rows: usize, points: &[PointOutside], k: usize) -> Result<Vec<PointOutside>, KnnError> {
    if k == 0 {
        return Err(KnnError::ZeroK);
    }
    if rows >= u32::MAX as usize {
        return Err(KnnError::TooManyPoints(n));
    }
    check_points(n, points)
}

/// The graph over `n` nodes whose directed lists are `lists` (key, node; nearest first)
/// at `points` and empty elsewhere, each entry's distance `dist(i, j, key)`.
pub(super) fn graph_of_lists(
    n: usize,
    k: usize,
    points: &[PointOutside],
    lists: Vec<Vec<(f32, u32)>>,
    kind: KeyKind,
    dist: impl Fn(usize, usize, f32) -> f32,
) -> Result<KnnGraph, KnnError> {
    let mut keys = vec![f32::INFINITY; n * k];
    let mut ids = vec![EMPTY; n * k];
    let mut dists = vec![f32::INFINITY; n * k];
    for ((i, _), list) in points.iter().zip(lists) {
        for (t, (key, j)) in list.into_iter().enumerate() {
            keys[i * k + t] = key;
            ids[i * k + t] = j;
            dists[i * k + t] = dist(*i, j as usize, key);
        }
    }
    KnnGraph::from_directed(n, k, kind, keys, ids, dists)
}

/// For each node `i` of `points`, its `k` nearest nodes under `dist` outside its range,
/// at most one from each pass of the motion: a node within `pass(j)` of an already chosen
/// `j` is passed over (ranked by `dist`, ties by the smaller index). A node's nearest
/// frames on another pass lie along that pass's curve, so `k` of them read one direction
/// however many the configuration space has; one from each of `k` passes reads the
/// directions the passes come from. `points.len() · n` evaluations of `dist` and one
/// `pass` a chosen neighbour.
pub fn knn_across_passes<F, P>(
    n: usize,
    points: &[PointOutside],
    k: usize,
    dist: F,
    pass: P,
) -> Result<KnnGraph, KnnError>
where
    F: Fn(usize, usize) -> f32 + Sync,
    P: Fn(usize) -> Range<usize> + Sync,
{
    let points = checked(n, n, points, k)?;
    let lists: Vec<Vec<(f32, u32)>> = points
        .par_iter()
        .map(|(i, own)| {
            let mut order = Vec::with_capacity(n);
            for j in (0..n).filter(|j| !own.contains(j)) {
                let d = dist(*i, j);
                if d.is_nan() {
                    return Err(KnnError::NanDistance(*i, j));
                }
                order.push((d, j as u32));
            }
            Ok(nearest_across_passes(&mut order, k, &pass))
        })
        .collect::<Result<_, _>>()?;
    graph_of_lists(n, k, &points, lists, KeyKind::Distance, |_, _, d| d)
}

/// The greedy choice of [`knn_across_passes`] among `candidates` (distance or key, node):
/// nearest first, passing over a node within the pass of one already chosen. It reads the
/// candidates nearest first, so the nearest `pool` of them, sorted, give the same choice
/// as all of them whenever it completes within them (widened fourfold until it does).
/// `candidates` is reordered.
fn nearest_across_passes(
    candidates: &mut [(f32, u32)],
    k: usize,
    pass: &(impl Fn(usize) -> Range<usize> + ?Sized),
) -> Vec<(f32, u32)> {
    let by_distance = |a: &(f32, u32), b: &(f32, u32)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
    let mut pool = (PASSES_POOL * k).min(candidates.len());
    loop {
        if pool < candidates.len() {
            candidates.select_nth_unstable_by(pool, by_distance);
        }
        candidates[..pool].sort_unstable_by(by_distance);
        let mut taken: Vec<Range<usize>> = Vec::with_capacity(k);
        let mut list = Vec::with_capacity(k);
        for &(d, j) in &candidates[..pool] {
            if list.len() == k {
                break;
            }
            if taken.iter().any(|r| r.contains(&(j as usize))) {
                continue;
            }
            taken.push(pass(j as usize));
            list.push((d, j));
        }
        if list.len() == k || pool == candidates.len() {
            return list;
        }
        pool = pool.saturating_mul(4).min(candidates.len());
    }
}

/// [`knn_across_passes`] under L2 on `features` (ranked as [`super::exact_l2`] ranks,
/// distances recomputed directly): each point's nearest candidates by the blocked GEMM
/// kernel, its own range's length plus 16 a neighbour of them, and a scan of
/// every node for a point whose choice does not complete among them.
pub fn knn_across_passes_l2<P>(
    features: &FeatureMatrix,
    points: &[PointOutside],
    k: usize,
    pass: P,
    options: &ExactOptions,
) -> Result<KnnGraph, KnnError>
where
    P: Fn(usize) -> Range<usize> + Sync,
{
    if k == 0 {
        return Err(KnnError::ZeroK);
    }
    check(features, options.check_finite)?;
    let (n, dim) = (features.n, features.dim);
    let points = checked(n, n + points.len(), points, k)?;
    let isa = pick_isa(options)?;
    // The points' rows again after the matrix: the kernel's lists of new rows against all.
    let tail: Vec<f32> = points.iter().flat_map(|(i, _)| features.row(*i).iter().copied()).collect();
    let longest = points.iter().map(|(_, r)| r.len()).max().unwrap_or(0);
    let pool = (PASSES_POOL * k + longest).min(n + points.len() - 1).max(1);
    let mut prepared = exact::Prepared::split(&features.data, &tail, n, dim, isa, options.skip_zero_blocks);
    prepared.prepack();
    let top = exact::insert(&prepared, pool, n);
    let row = |i: usize| features.row(i);
    let lists: Vec<Vec<(f32, u32)>> = points
        .par_iter()
        .enumerate()
        .map(|(t, (i, own))| {
            let (keys, ids) = top.row(n + t);
            let mut candidates: Vec<(f32, u32)> = keys
                .iter()
                .zip(ids)
                .filter(|&(_, &j)| j != EMPTY && (j as usize) < n && !own.contains(&(j as usize)))
                .map(|(&key, &j)| (key, j))
                .collect();
            let mut list = nearest_across_passes(&mut candidates, k, &pass);
            if list.len() < k {
                // The kernel's candidates ran out: every node outside the range.
                let norms = &prepared.norms;
                let mut all: Vec<(f32, u32)> = (0..n)
                    .filter(|j| !own.contains(j))
                    .map(|j| ((norms[*i] + norms[j] - 2.0 * kernel::dot(isa, row(*i), row(j))).max(0.0), j as u32))
                    .collect();
                list = nearest_across_passes(&mut all, k, &pass);
            }
            list
        })
        .collect();
    graph_of_lists(n, k, &points, lists, KeyKind::SquaredL2, |i, j, _| kernel::l2_direct(row(i), row(j)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::knn::exact_l2;

    fn alone(points: &[usize]) -> Vec<PointOutside> {
        points.iter().map(|&i| (i, i..i + 1)).collect()
    }

    fn windows(points: &[usize], window: usize) -> Vec<PointOutside> {
        points.iter().map(|&i| (i, window_around(80, i, window))).collect()
    }

    /// Points along a curve, visited twice: frames 0..40 go out along `t`, 40..80 come
    /// back along the same curve shifted by `gap` in a second coordinate.
    fn two_passes(gap: f32) -> FeatureMatrix {
        let mut data = Vec::new();
        for i in 0..80 {
            let (t, side) = if i < 40 { (i as f32, 0.0) } else { ((79 - i) as f32, gap) };
            data.extend([t, side, 0.5 * t]);
        }
        FeatureMatrix::new(80, 3, data).unwrap()
    }

    #[test]
    fn no_window_is_the_exact_graph_s_lists() {
        let x = two_passes(0.3);
        let exact = exact_l2(&x, 4, &ExactOptions::default()).unwrap();
        let points = [0, 7, 39, 40, 63, 79];
        let w = knn_outside_l2(&x, &alone(&points), 4, &ExactOptions::default()).unwrap();
        for i in 0..80 {
            if points.contains(&i) {
                assert_eq!(w.knn_ids(i), exact.knn_ids(i), "node {i}");
                let d: Vec<f32> = w.knn(i).map(|nb| nb.dist).collect();
                let e: Vec<f32> = exact.knn(i).map(|nb| nb.dist).collect();
                assert_eq!(d, e, "node {i}");
            } else {
                assert!(w.knn_ids(i).is_empty(), "node {i} was not asked for");
            }
        }
    }

    #[test]
    fn a_window_leaves_out_the_point_s_own_frames_and_finds_the_other_pass() {
        let x = two_passes(2.0);
        // Frame 10 is at t = 10 on the first pass; its own neighbours 9 and 11 are √1.25
        // away, the second pass at t = 10 (frame 69) is 2 away.
        let mut plain = knn_outside_l2(&x, &alone(&[10]), 2, &ExactOptions::default()).unwrap().knn_ids(10).to_vec();
        plain.sort_unstable();
        assert_eq!(plain, [9, 11]);
        let w = knn_outside_l2(&x, &[(10, window_around(80, 10, 5))], 3, &ExactOptions::default()).unwrap();
        // Beyond ±5 frames the nearest are the other pass's frames at t = 10, then 9 and 11.
        let ids = w.knn_ids(10);
        assert_eq!(ids[0], 69);
        let mut rest = ids[1..].to_vec();
        rest.sort_unstable();
        assert_eq!(rest, [68, 70]);
        let d: Vec<f32> = w.knn(10).map(|nb| nb.dist).collect();
        assert!((d[0] - 2.0).abs() < 1e-6, "{d:?}");
        assert!((d[1] - 5.25f32.sqrt()).abs() < 1e-6, "{d:?}");
        assert!((d[2] - 5.25f32.sqrt()).abs() < 1e-6, "{d:?}");
        // The adjacency joins the listed pairs both ways.
        assert!(w.neighbors(69).contains(&10));
    }

    #[test]
    fn any_distance_gives_the_same_lists_as_l2_when_it_is_l2() {
        let x = two_passes(2.0);
        let l2 = |i: usize, j: usize| kernel::l2_direct(x.row(i), x.row(j));
        let points = [3, 10, 50];
        let by_l2 = knn_outside_l2(&x, &windows(&points, 5), 3, &ExactOptions::default()).unwrap();
        let by_fn = knn_outside_with(80, &windows(&points, 5), 3, l2).unwrap();
        for &i in &points {
            let mut a = by_l2.knn_ids(i).to_vec();
            let mut b = by_fn.knn_ids(i).to_vec();
            a.sort_unstable();
            b.sort_unstable();
            assert_eq!(a, b, "node {i}");
        }
        assert!(knn_outside_with(80, &[(80, 80..81)], 3, l2).is_err());
    }

    /// A point moving about a plane in straight runs between random targets, `step` a
    /// frame, embedded linearly in four dimensions: a video of a 2-DOF motion.
    fn video_of_a_plane(frames: usize, step: f32) -> FeatureMatrix {
        let mut state = 12345u64;
        let mut uniform = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        let (mut p, mut target) = ([0.5f32, 0.5], [uniform(), uniform()]);
        let mut data = Vec::with_capacity(frames * 4);
        for _ in 0..frames {
            let (du, dv) = (target[0] - p[0], target[1] - p[1]);
            let left = (du * du + dv * dv).sqrt();
            if left <= step {
                p = target;
                target = [uniform(), uniform()];
            } else {
                p = [p[0] + step * du / left, p[1] + step * dv / left];
            }
            data.extend([p[0], p[1], p[0] + p[1], p[0] - p[1]]);
        }
        FeatureMatrix::new(frames, 4, data).unwrap()
    }

    #[test]
    fn a_pass_ends_where_the_motion_comes_back_halfway() {
        let x = two_passes(2.0);
        let x = &x;
        let d = |i: usize| move |j: usize| kernel::l2_direct(x.row(i), x.row(j));
        let pass = pass_around(80, 10, f32::INFINITY, d(10));
        // Out to t = 39 and back to t = 24, where the way back is half as far from t = 10.
        assert_eq!(pass.start, 0);
        assert!(pass.contains(&40) && !pass.contains(&69), "{pass:?}");
        let far = kernel::l2_direct(x.row(10), x.row(39));
        assert!(d(10)(pass.end - 1) >= 0.5 * far && d(10)(pass.end) < 0.5 * far, "{pass:?}");
        // A pause (the same frame again and again) does not end a pass.
        let mut data = Vec::new();
        for t in [0.0f32, 1.0, 2.0, 2.0, 2.0, 2.0, 3.0, 4.0, 0.5] {
            data.extend([t, 0.0]);
        }
        let paused = FeatureMatrix::new(9, 2, data).unwrap();
        let pass = pass_around(9, 0, f32::INFINITY, |j| kernel::l2_direct(paused.row(0), paused.row(j)));
        assert_eq!(pass, 0..8);
        // It ends at the first frame `reach` away.
        let pass = pass_around(9, 0, 2.0, |j| kernel::l2_direct(paused.row(0), paused.row(j)));
        assert_eq!(pass, 0..3);
        assert_eq!(window_around(9, 1, 3), 0..5);
        assert_eq!(window_around(9, 7, 3), 4..9);
    }

    #[test]
    fn leaving_out_its_own_pass_gives_a_video_of_a_plane_its_two_dimensions() {
        use crate::dimension::{estimate_dof, local_pca_scree, sample_points, DofRule, ScreeOptions};
        let x = video_of_a_plane(4000, 0.002);
        let graph = exact_l2(&x, 10, &ExactOptions::default()).unwrap();
        // Nearly every list is the point's own stretch of the motion.
        let share = graph.index_window_share(10).unwrap();
        assert!(share > 0.9, "{share}");
        let options = ScreeOptions { samples: 300, ..ScreeOptions::default() };
        let rule = DofRule::default();
        let along = local_pca_scree(&x, &graph, &options).unwrap();
        assert_eq!(estimate_dof(&along, rule), 1, "{along:?}");
        let points: Vec<PointOutside> = sample_points(x.n, &options)
            .into_iter()
            .map(|i| (i, pass_around(x.n, i, f32::INFINITY, |j| kernel::l2_direct(x.row(i), x.row(j)))))
            .collect();
        let hoods = knn_outside_l2(&x, &points, 10, &ExactOptions::default()).unwrap();
        let across = local_pca_scree(&x, &hoods, &options).unwrap();
        assert_eq!(estimate_dof(&across, rule), 2, "{across:?}");
        assert_eq!(across.used, 300);
    }

    #[test]
    fn one_neighbour_a_pass_takes_no_two_from_one_pass() {
        use crate::dimension::{estimate_dof, local_pca_scree, sample_points, DofRule, ScreeOptions};
        let x = video_of_a_plane(4000, 0.01);
        let x = &x;
        let d = |i: usize, j: usize| kernel::l2_direct(x.row(i), x.row(j));
        let pass = |i: usize| pass_around(x.n, i, f32::INFINITY, |j| d(i, j));
        let options = ScreeOptions { samples: 300, ..ScreeOptions::default() };
        let points: Vec<PointOutside> = sample_points(x.n, &options).into_iter().map(|i| (i, pass(i))).collect();
        let hoods = knn_across_passes(x.n, &points, 10, d, pass).unwrap();
        // No two of a point's neighbours are on one pass, and none on its own.
        for (i, own) in &points {
            let ids = hoods.knn_ids(*i);
            assert_eq!(ids.len(), 10);
            for (a, &j) in ids.iter().enumerate() {
                assert!(!own.contains(&(j as usize)));
                for &m in &ids[..a] {
                    assert!(!pass(m as usize).contains(&(j as usize)), "{i}: {m} and {j}");
                }
            }
        }
        // The same choice as the greedy one over every candidate sorted.
        for (i, own) in &points {
            let mut all: Vec<(f32, usize)> = (0..x.n).filter(|j| !own.contains(j)).map(|j| (d(*i, j), j)).collect();
            all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let mut taken: Vec<Range<usize>> = Vec::new();
            let mut want = Vec::new();
            for (_, j) in all {
                if want.len() < 10 && !taken.iter().any(|r| r.contains(&j)) {
                    taken.push(pass(j));
                    want.push(j as u32);
                }
            }
            assert_eq!(hoods.knn_ids(*i), want.as_slice(), "point {i}");
        }
        // The kernel's candidates give the same choice (and a pool too small for some
        // points falls back to the scan).
        let by_kernel = knn_across_passes_l2(x, &points, 10, pass, &ExactOptions::default()).unwrap();
        for (i, _) in &points {
            assert_eq!(by_kernel.knn_ids(*i), hoods.knn_ids(*i), "point {i}");
        }
        let across = local_pca_scree(x, &hoods, &options).unwrap();
        assert_eq!(estimate_dof(&across, DofRule::default()), 2, "{across:?}");
    }

    #[test]
    fn bad_points_and_k_are_errors() {
        let x = two_passes(0.3);
        assert!(matches!(knn_outside_l2(&x, &[(80, 80..81)], 2, &ExactOptions::default()), Err(KnnError::Insert(_))));
        assert!(matches!(knn_outside_l2(&x, &[(1, 1..2)], 0, &ExactOptions::default()), Err(KnnError::ZeroK)));
        let mut nan = x.clone();
        nan.data[5] = f32::NAN;
        assert!(matches!(
            knn_outside_l2(&nan, &[(1, 1..2)], 2, &ExactOptions::default()),
            Err(KnnError::NotFinite { .. })
        ));
    }
}
