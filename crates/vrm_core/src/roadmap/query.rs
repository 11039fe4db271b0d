//! Queries on a roadmap: a query frame set (start, goal, an IK query) featured exactly as
//! the roadmap's own frames were ([`Roadmap::query_features`]), its distance to the
//! nodes and its nearest nodes ([`Roadmap::nearest`]). Failures are [`QueryError`]s.

use rayon::prelude::*;

use super::build::{image_dim, same_views, view_weights, BuildError, RoadmapBuilder};
use crate::features::{image_vector, FeatureForm, RandomProjection, RoadmapMetric, StFeatures, VectorDistance};
use crate::preprocess::ProcessedFrameSet;
use crate::roadmap::{Roadmap, RoadmapFileError};

/// Errors featuring a query frame set; each names the frame (time) or what is missing.
#[derive(Debug, thiserror::Error)]
pub enum QueryError {
    /// The query frame set does not fit the roadmap (views, sizes, joints, feature
    /// values).
    #[error("frame set at {time_ns} ns: {what}")]
    Frame {
        /// The frame set's time.
        time_ns: i64,
        /// What is wrong.
        what: String,
    },
    /// The metric needs data the query does not have, or the roadmap's parameters do
    /// not describe a metric's features.
    #[error("{0}")]
    Invalid(String),
    /// No query frame set was given.
    #[error("no query frame set")]
    Empty,
    /// Feature extraction failed.
    #[error(transparent)]
    Features(#[from] crate::features::FeatureError),
    /// The roadmap's stored foregrounds (a mapped file's colours) fail their checksum.
    #[error(transparent)]
    File(#[from] RoadmapFileError),
}

impl From<BuildError> for QueryError {
    /// Featuring a query runs the builder's featuring: its errors, as query errors.
    fn from(e: BuildError) -> Self {
        match e {
            BuildError::Frame { time_ns, what } => Self::Frame { time_ns, what },
            BuildError::Features(e) => Self::Features(e),
            BuildError::File(e) => Self::File(e),
            BuildError::Invalid(what) => Self::Invalid(what),
            // Not made by featuring (graph, dimension, frame count); kept as their text.
            other @ (BuildError::TooFew(_) | BuildError::Knn(_) | BuildError::Dimension(_)) => {
                Self::Invalid(other.to_string())
            }
        }
    }
}

/// A query frame set (start, goal, an IK query) under the roadmap's metric.
#[derive(Clone, Debug, PartialEq)]
pub enum QueryFeatures {
    /// [`FeatureForm::Vectors`] (`rp-l2`, `itp-l2`, `joint`): the vector the roadmap's
    /// features are rows of.
    Vector(Vec<f32>),
    /// [`FeatureForm::Foregrounds`] (`img-l2`): the foreground image vector (the nodes'
    /// are made from their stores).
    Image(Vec<f32>),
    /// [`FeatureForm::PointSets`] (`st-hausdorff`): the point sets.
    Shapes(StFeatures),
}

/// Up to this many query frame sets are projected with entries generated on the fly.
const QUERIES_ON_THE_FLY: usize = 16;

/// Roadmaps of at least this many nodes locate a query by a beam search on their graph
/// ([`Roadmap::nearest_by_graph`]) rather than by reading every node's features: at
/// 100,000 nodes of 2,000 random projections that scan reads 800 MB per query.
pub const GRAPH_SEARCH_MIN_NODES: usize = 50_000;

/// The beam of [`Roadmap::nearest_all`]'s graph search: the nodes kept as the nearest
/// seen so far (at least `k`).
pub const GRAPH_SEARCH_BEAM: usize = 64;

/// The `k` nearest of `all`, nearest first, ties by index.
fn nearest_first(all: Vec<crate::knn::Neighbor>, k: usize) -> Vec<crate::knn::Neighbor> {
    first_by(all, k, |a, b| a.dist.total_cmp(&b.dist).then(a.id.cmp(&b.id)))
}

/// The `k` first of `all` under `order`, in that order.
fn first_by<T>(mut all: Vec<T>, k: usize, order: impl Fn(&T, &T) -> std::cmp::Ordering) -> Vec<T> {
    if k < all.len() {
        all.select_nth_unstable_by(k, &order);
        all.truncate(k);
    }
    all.sort_by(order);
    all
}
impl Roadmap {
    /// The features of a preprocessed query frame set, extracted exactly as the
    /// roadmap's own frames were. Its cameras and sizes must be the roadmap's.
    pub fn query_features(&self, query: &ProcessedFrameSet) -> Result<QueryFeatures, QueryError> {
        let mut all = self.query_features_all(std::slice::from_ref(query))?;
        all.pop().ok_or(QueryError::Empty)
    }

    /// [`query_features`](Self::query_features) of many queries at once (the random
    /// projection is made once for all of them).
    pub fn query_features_all(&self, queries: &[ProcessedFrameSet]) -> Result<Vec<QueryFeatures>, QueryError> {
        let Some(query) = queries.first() else {
            return Ok(Vec::new());
        };
        let mut one = RoadmapBuilder::new(self.build_options(), self.params.preprocess.clone())?;
        // A few queries touch a few rows of the projection; many are cheaper with it made.
        one.features.projection = self.cached_projection(queries.len() > QUERIES_ON_THE_FLY)?;
        one.push(queries)?;
        if !same_views(one.cameras.as_deref(), &self.params.cameras) {
            let found: Vec<String> = query
                .views
                .iter()
                .map(|v| format!("{} {}x{}", v.camera, v.foreground.width(), v.foreground.height()))
                .collect();
            let want: Vec<String> =
                self.params.cameras.iter().map(|c| format!("{} {}x{}", c.name, c.width, c.height)).collect();
            return Err(QueryError::Frame {
                time_ns: query.time_ns,
                what: format!("views [{}], the roadmap has [{}]", found.join(", "), want.join(", ")),
            });
        }
        Ok(match self.metric().form() {
            FeatureForm::Foregrounds => {
                let x = one.image_features()?;
                (0..x.n).map(|i| QueryFeatures::Image(x.row(i).to_vec())).collect()
            }
            FeatureForm::Vectors(_) => {
                let dim = one.features.dim;
                if dim != self.features.dim {
                    return Err(QueryError::Frame {
                        time_ns: query.time_ns,
                        what: format!("{dim} feature values, the roadmap has {}", self.features.dim),
                    });
                }
                one.features.rows.chunks_exact(dim.max(1)).map(|r| QueryFeatures::Vector(r.to_vec())).collect()
            }
            FeatureForm::PointSets(_) => one.features.point_sets.into_iter().map(QueryFeatures::Shapes).collect(),
        })
    }

    /// The implementation of the roadmap's metric.
    pub(super) fn metric(&self) -> &'static dyn RoadmapMetric {
        self.params.metric.implementation()
    }

    /// The roadmap's random projection (metrics that
    /// [use one](RoadmapMetric::uses_projection); `None` for others). The one the
    /// build made is kept; a loaded roadmap has none, and then `bulk` work (inserting
    /// frames) makes it and keeps it, while a few queries use one that generates its
    /// entries as it goes (the same values, nothing to make first).
    pub(super) fn cached_projection(&self, bulk: bool) -> Result<Option<RandomProjection>, BuildError> {
        if !self.metric().uses_projection() {
            return Ok(None);
        }
        if let Some(rp) = self.projection.0.get() {
            return Ok(Some(rp.clone()));
        }
        let input_dim = image_dim(&self.params.cameras);
        if !bulk {
            return Ok(Some(RandomProjection::on_the_fly(input_dim, &self.params.rp)?));
        }
        let rp = RandomProjection::new(input_dim, &self.params.rp)?;
        // Another thread may have made it meanwhile: the same projection either way.
        let _ = self.projection.0.set(rp.clone());
        Ok(Some(rp))
    }

    /// The vector of node `i` that the query's vector is compared with (`None` for
    /// `st-hausdorff`, which has no vectors).
    #[must_use]
    pub fn node_vector(&self, i: usize) -> Option<Vec<f32>> {
        match self.metric().form() {
            FeatureForm::Foregrounds => {
                let images = self.foregrounds(i);
                let mut out = vec![0.0; images.iter().map(|v| v.as_raw().len()).sum()];
                image_vector(&images, &self.view_weights(), &mut out).ok()?;
                Some(out)
            }
            FeatureForm::PointSets(_) => None,
            FeatureForm::Vectors(_) => (i < self.features.n).then(|| self.features.row(i).to_vec()),
        }
    }

    fn view_weights(&self) -> Vec<f32> {
        view_weights(&self.params.cameras, self.params.view_weighting)
    }

    /// The metric's distance from a query to node `i`.
    #[must_use]
    pub fn query_distance(&self, query: &QueryFeatures, i: usize) -> f32 {
        // 16 partial sums (vectorised; one sequential sum is latency-bound), the same
        // direct distance as the graph's edge weights.
        let l2 = crate::knn::kernel::l2_direct;
        let form = self.metric().form();
        match query {
            QueryFeatures::Vector(q) => match form {
                FeatureForm::Vectors(VectorDistance::Other(d)) => d(q, self.features.row(i)),
                _ => l2(q, self.features.row(i)),
            },
            QueryFeatures::Image(q) => self.node_vector(i).map_or(f32::INFINITY, |x| l2(q, &x)),
            QueryFeatures::Shapes(q) => match form {
                FeatureForm::PointSets(sets) => {
                    self.st.as_ref().and_then(|st| st.get(i)).map_or(f32::INFINITY, |s| (sets.distance)(q, s))
                }
                _ => f32::INFINITY,
            },
        }
    }

    /// The `k` nearest nodes to a query among those `allowed` admits, nearest first
    /// (ties by index).
    #[must_use]
    pub fn nearest(
        &self,
        query: &QueryFeatures,
        k: usize,
        allowed: impl Fn(usize) -> bool + Sync,
    ) -> Vec<crate::knn::Neighbor> {
        self.nearest_all(std::slice::from_ref(query), k, allowed).pop().unwrap_or_default()
    }

    /// [`nearest`](Self::nearest) for many queries. On a roadmap of at least
    /// [`GRAPH_SEARCH_MIN_NODES`] nodes each query is located by a beam search on the graph
    /// ([`nearest_by_graph`](Self::nearest_by_graph): it reads a few thousand nodes'
    /// features, not all of them); on a smaller one, by one pass over every node
    /// ([`nearest_by_scan`](Self::nearest_by_scan), exact).
    #[must_use]
    pub fn nearest_all(
        &self,
        queries: &[QueryFeatures],
        k: usize,
        allowed: impl Fn(usize) -> bool + Sync,
    ) -> Vec<Vec<crate::knn::Neighbor>> {
        if self.len() < GRAPH_SEARCH_MIN_NODES || self.graph().len() != self.len() {
            return self.nearest_by_scan(queries, k, allowed);
        }
        queries.par_iter().map(|q| self.nearest_by_graph(q, k, GRAPH_SEARCH_BEAM, &allowed)).collect()
    }

    /// The exact `k` nearest nodes to each query among those `allowed` admits, nearest
    /// first (ties by index), by one pass over the nodes (each node's features are read
    /// once for all the queries).
    #[must_use]
    pub fn nearest_by_scan(
        &self,
        queries: &[QueryFeatures],
        k: usize,
        allowed: impl Fn(usize) -> bool + Sync,
    ) -> Vec<Vec<crate::knn::Neighbor>> {
        let per_node: Vec<(u32, Vec<f32>)> = (0..self.len())
            .into_par_iter()
            .filter(|&i| allowed(i))
            .map(|i| (i as u32, self.query_distances(queries, i)))
            .collect();
        (0..queries.len())
            .map(|q| {
                let all: Vec<crate::knn::Neighbor> =
                    per_node.iter().map(|(id, d)| crate::knn::Neighbor { id: *id, dist: d[q] }).collect();
                nearest_first(all, k)
            })
            .collect()
    }

    /// The `k` nearest nodes to `query` among those `allowed` admits, nearest first (ties
    /// by index), found by a beam search on the roadmap's graph: the best few of a stride
    /// sample of about `4 √n` nodes are the entry points, then the `beam` nearest nodes
    /// seen so far are expanded, neighbour by neighbour, until the nearest unexpanded one
    /// is farther than all of them (the search of HNSW's layer 0, on the k-NN graph the
    /// roadmap already has). Nodes that `allowed` refuses are walked through but not
    /// returned; when fewer than `k` allowed nodes were seen the beam is doubled, and past
    /// a quarter of the nodes the answer is [`nearest_by_scan`](Self::nearest_by_scan)'s.
    /// Approximate: a node nearer than those returned can be missed where the graph does
    /// not lead to it (the recall is measured by `vrm bench plan`).
    #[must_use]
    pub fn nearest_by_graph(
        &self,
        query: &QueryFeatures,
        k: usize,
        beam: usize,
        allowed: &(impl Fn(usize) -> bool + Sync),
    ) -> Vec<crate::knn::Neighbor> {
        use crate::knn::{beam_search, entry_sample, nearest_entries, sanitized, Neighbor};

        let n = self.len().min(self.graph().len());
        if k == 0 || n == 0 {
            return Vec::new();
        }
        let (sample, stride) = entry_sample(n);
        let mut seeds: Vec<(f32, u32)> = (0..sample)
            .into_par_iter()
            .map(|j| j * stride)
            .map(|i| (sanitized(self.query_distance(query, i)), i as u32))
            .collect();
        let nearest = nearest_entries(&mut seeds);
        let entries = &seeds[..nearest];
        let mut beam = beam.max(k).max(1);
        loop {
            let mut visited = vec![0u64; n.div_ceil(64)];
            let mut found: Vec<Neighbor> = Vec::new();
            for &(d, i) in entries {
                visited[i as usize / 64] |= 1 << (i % 64);
                if allowed(i as usize) {
                    found.push(Neighbor { id: i, dist: d });
                }
            }
            beam_search(
                self.graph(),
                entries,
                beam,
                |v| {
                    let vi = v as usize;
                    if vi >= n {
                        return true;
                    }
                    let (w, b) = (vi / 64, 1u64 << (vi % 64));
                    let was = visited[w] & b != 0;
                    visited[w] |= b;
                    was
                },
                |v| self.query_distance(query, v as usize),
                |v, d| {
                    if allowed(v as usize) {
                        found.push(Neighbor { id: v, dist: sanitized(d) });
                    }
                },
            );
            if found.len() >= k || beam >= n / 4 {
                if found.len() < k {
                    return self.nearest_by_scan(std::slice::from_ref(query), k, allowed).pop().unwrap_or_default();
                }
                return nearest_first(found, k);
            }
            beam *= 2;
        }
    }

    /// The `k` nodes nearest to the joint positions `joints` (the roadmap's joint order,
    /// each joint the short way round) among those `allowed` admits, nearest first (ties by
    /// index); empty when `joints` does not have the roadmap's joints or a node has none.
    #[must_use]
    pub fn nearest_by_joints(&self, joints: &[f64], k: usize, allowed: impl Fn(usize) -> bool + Sync) -> Vec<usize> {
        if joints.len() != self.joint_names.len() || joints.iter().any(|x| !x.is_finite()) {
            return Vec::new();
        }
        let dist: Option<Vec<(f64, usize)>> = (0..self.len())
            .into_par_iter()
            .filter(|&i| allowed(i))
            .map(|i| {
                let q = self.nodes[i].joints.as_deref().filter(|q| q.len() == joints.len())?;
                let d2: f64 =
                    q.iter().zip(joints).map(|(&a, &b)| crate::features::circular_distance(a, b).powi(2)).sum();
                Some((d2, i))
            })
            .collect();
        let Some(dist) = dist else {
            return Vec::new();
        };
        first_by(dist, k, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))).into_iter().map(|(_, i)| i).collect()
    }

    /// The metric's distances from each query to node `i`.
    fn query_distances(&self, queries: &[QueryFeatures], i: usize) -> Vec<f32> {
        if matches!(self.metric().form(), FeatureForm::Foregrounds) {
            // The node's image vector is made once for all queries.
            let x = self.node_vector(i);
            let l2 = crate::knn::kernel::l2_direct;
            return queries
                .iter()
                .map(|q| match (q, &x) {
                    (QueryFeatures::Image(q), Some(x)) => l2(q, x),
                    _ => f32::INFINITY,
                })
                .collect();
        }
        queries.iter().map(|q| self.query_distance(q, i)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::Metric;
    use crate::mask::BitMask;
    use crate::preprocess::{BackgroundSet, PreprocessConfig, ProcessedView};
    use crate::roadmap::BuildOptions;
    use crate::search::incremental::tests::Rng;
    use crate::{JointState, RgbImage};

    /// `n` frame sets of random poses of three joints (one 8×8 view each) built under the
    /// joint metric: a 3-D torus whose k-NN graph the builder makes.
    fn torus(n: usize, rng: &mut Rng) -> Roadmap {
        let frames: Vec<ProcessedFrameSet> = (0..n)
            .map(|i| {
                let q: Vec<f64> = (0..3).map(|_| rng.below(1 << 16) as f64 / 65536.0 * std::f64::consts::TAU).collect();
                ProcessedFrameSet {
                    time_ns: i as i64,
                    views: vec![ProcessedView {
                        camera: "cam".into(),
                        stamp_ns: i as i64,
                        foreground: RgbImage::new(8, 8),
                        mask: BitMask::from_fn(8, 8, |x, y| (y * 8 + x) as usize == i % 64),
                        links: Vec::new(),
                        tracked_points: None,
                    }],
                    joints: Some(JointState { names: vec!["a".into(), "b".into(), "c".into()], positions: q }),
                }
            })
            .collect();
        let options = BuildOptions { metric: Metric::Joint, k: 10, ..BuildOptions::default() };
        let mut b = RoadmapBuilder::new(options, PreprocessConfig::default()).unwrap();
        b.push(&frames).unwrap();
        b.finish("test", "test", BackgroundSet::default()).unwrap().0
    }

    #[test]
    fn graph_search_finds_the_scans_nearest_nodes() {
        let mut rng = Rng(0x6a7f_5eed);
        let r = torus(6000, &mut rng);
        let queries: Vec<QueryFeatures> = (0..60)
            .map(|_| {
                QueryFeatures::Vector(
                    (0..3).map(|_| rng.below(1 << 16) as f32 / 65536.0 * std::f32::consts::TAU).collect(),
                )
            })
            .collect();
        // A slab of the torus is not allowed (the nodes an obstacle removes); a third of
        // the queries lie in it, so their nearest allowed nodes are at its border.
        let allowed = |i: usize| r.features.row(i)[0] > 1.0;
        let k = 10;
        let exact = r.nearest_by_scan(&queries, k, allowed);
        let (mut hits, mut total) = (0, 0);
        for (q, want) in queries.iter().zip(&exact) {
            let got = r.nearest_by_graph(q, k, GRAPH_SEARCH_BEAM, &allowed);
            assert_eq!(got.len(), k);
            assert!(got.iter().all(|g| allowed(g.id as usize)), "a node not allowed was returned");
            assert!(got.windows(2).all(|w| w[0].dist <= w[1].dist), "not nearest first");
            // Each distance is the node's own, as the scan computes it.
            assert!(got.iter().all(|g| g.dist == r.query_distance(q, g.id as usize)));
            hits += got.iter().filter(|g| want.iter().any(|w| w.id == g.id)).count();
            total += k;
            // A beam as wide as the roadmap explores the whole (connected) graph: exact.
            assert_eq!(&r.nearest_by_graph(q, k, r.len(), &allowed), want);
        }
        let recall = hits as f64 / total as f64;
        eprintln!("graph search recall {recall:.4} over {} queries", queries.len());
        assert!(recall >= 0.95, "recall {recall}");
        // Nothing allowed: the search gives up on the graph and the scan finds nothing.
        assert!(r.nearest_by_graph(&queries[0], k, GRAPH_SEARCH_BEAM, &|_| false).is_empty());
    }
}
