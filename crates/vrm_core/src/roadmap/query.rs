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

    /// [`nearest`](Self::nearest) for many queries in one pass over the nodes (each
    /// node's vector is read once for all of them).
    #[must_use]
    pub fn nearest_all(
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
                let mut all: Vec<crate::knn::Neighbor> =
                    per_node.iter().map(|(id, d)| crate::knn::Neighbor { id: *id, dist: d[q] }).collect();
                let order = |a: &crate::knn::Neighbor, b: &crate::knn::Neighbor| {
                    a.dist.total_cmp(&b.dist).then(a.id.cmp(&b.id))
                };
                if k < all.len() {
                    all.select_nth_unstable_by(k, order);
                    all.truncate(k);
                }
                all.sort_by(order);
                all
            })
            .collect()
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
        let Some(mut dist) = dist else {
            return Vec::new();
        };
        let order = |a: &(f64, usize), b: &(f64, usize)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
        if k < dist.len() {
            dist.select_nth_unstable_by(k, order);
            dist.truncate(k);
        }
        dist.sort_by(order);
        dist.into_iter().map(|(_, i)| i).collect()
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
