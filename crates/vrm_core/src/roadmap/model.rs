//! The roadmap itself: nodes, per-view foregrounds ([`ViewStore`]s), the metric's
//! features, the k-NN graph and the build parameters. Its file encoding is in
//! [`sections`](super::sections), the stores in [`store`](super::store).

use serde::{Deserialize, Serialize};

pub use super::store::{TrackedStore, ViewStore};
use crate::features::{FeatureMatrix, Metric, RpConfig, ShiTomasiParams, StFeatures, ViewWeighting};
use crate::knn::KnnGraph;
use crate::preprocess::{BackgroundSet, PreprocessConfig, Preprocessor};
use crate::roadmap::file::RoadmapFileError;
use crate::RgbImage;

/// The roadmap file format this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// One camera of the roadmap: its working resolution and the size of its images.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CameraView {
    /// Camera name.
    pub name: String,
    /// Working width, pixels.
    pub width: u32,
    /// Working height, pixels.
    pub height: u32,
    /// `[width, height]` of the camera's images (as encoded in the recording, before any
    /// reduced-scale JPEG decoding); absent in roadmaps written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source_size: Option<[u32; 2]>,
}

/// Everything that decided how the roadmap was built.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BuildParams {
    /// The metric of the k-NN graph.
    pub metric: Metric,
    /// Neighbours per node (before symmetrisation).
    pub k: usize,
    /// The views, in order (the joint manifold concatenates them).
    pub cameras: Vec<CameraView>,
    /// How frames were preprocessed.
    pub preprocess: PreprocessConfig,
    /// How views are weighed in the image metrics.
    pub view_weighting: ViewWeighting,
    /// The random projection (`rp-l2`).
    pub rp: RpConfig,
    /// Shi-Tomasi parameters (`st-hausdorff`).
    pub shi_tomasi: ShiTomasiParams,
    /// Candidates per node for `st-hausdorff` (0 = exact brute force).
    pub st_candidates: usize,
    /// Whether the L2 graph is NN-descent's approximation.
    #[serde(default)]
    pub approximate: bool,
    /// The recording the roadmap was built from.
    pub source: String,
    /// Where the background came from (`recording <path>`, `median`, ...).
    pub background: String,
    /// The program that built it.
    pub generator: String,
}

/// The estimated number of degrees of freedom and the scree it was read from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DimensionEstimate {
    /// Averaged local-PCA residual variance fraction for d = 1, 2, ...
    pub residual: Vec<f64>,
    /// The estimated number of degrees of freedom.
    pub estimated_dof: usize,
    /// Neighbourhoods averaged.
    pub neighborhoods: usize,
    /// Levina–Bickel's maximum-likelihood dimension on the same points and neighbours
    /// ([`crate::dimension::mle_dimension`]), the threshold-free second opinion; absent in
    /// roadmaps written before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mle: Option<f64>,
    /// The blur the scree was taken at (σ as a fraction of each view's longer side, see
    /// [`crate::roadmap::BuildOptions::dimension_blurs`]); absent for the metric's own
    /// vectors and in roadmaps written before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub blur: Option<f64>,
    /// The estimate at every blur tried (empty when one was: the widest that counts, which
    /// decides), all of them when [`crate::roadmap::BuildOptions::dimension_uncounted`]
    /// asks for them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub scales: Vec<DimensionScale>,
    /// How far the robot's outline moves between a sampled node and its neighbours, as a
    /// fraction of each view's longer side (see
    /// [`crate::roadmap::BuildOptions::dimension_blurs`]); absent for non-image metrics and
    /// in roadmaps written before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub neighbour_shift: Option<f64>,
    /// The frames each neighbourhood left out, on average, when the estimate took each
    /// point's neighbours outside its own stretch of the recording
    /// ([`crate::roadmap::DimensionWindow`]: a video); absent when they were the graph's own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left_out_frames: Option<f64>,
    /// The size of the random subsample the neighbourhoods were drawn from, on a roadmap
    /// denser than the estimate's reference
    /// ([`crate::roadmap::BuildOptions::dimension_reference_nodes`]); absent when they were
    /// the graph's own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub neighbours_among: Option<usize>,
}

/// The DOF estimate at one blur of [`DimensionEstimate::scales`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DimensionScale {
    /// σ as a fraction of each view's longer side (`None`: the metric's own vectors).
    pub blur: Option<f64>,
    /// The DOF this scree reads.
    pub estimated_dof: usize,
    /// Its residual variance fractions for d = 1, 2, ...
    pub residual: Vec<f64>,
    /// Whether it counted (a blur wider than the cap of
    /// [`crate::roadmap::BuildOptions::dimension_blur_cap`] neighbour shifts does not);
    /// true in roadmaps written before the cap.
    #[serde(default = "counted_by_default")]
    pub counted: bool,
}

fn counted_by_default() -> bool {
    true
}

/// A roadmap node: one frame set of the recording.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Node {
    /// The frame set's time, ns.
    pub time_ns: i64,
    /// Joint positions, when the recording had joint states.
    pub joints: Option<Vec<f64>>,
}

/// The Visual Roadmap: see the [module docs](crate::roadmap).
///
/// Its parts are read through accessors and never changed from outside: a roadmap is
/// made by the builder, read from a file or put together by [`from_parts`](Self::from_parts),
/// each of which checks that the parts describe the same nodes (every view store, tracked
/// store, feature row and point set has one entry per node, views match the cameras,
/// the graph has the nodes), so no use needs to check it again.
#[derive(Clone, Debug, PartialEq)]
pub struct Roadmap {
    pub(super) params: BuildParams,
    pub(super) joint_names: Vec<String>,
    pub(super) nodes: Vec<Node>,
    pub(super) views: Vec<ViewStore>,
    pub(super) tracked: Option<Vec<TrackedStore>>,
    pub(super) features: FeatureMatrix,
    pub(super) st: Option<Vec<StFeatures>>,
    pub(super) graph: KnnGraph,
    pub(super) dimension: Option<DimensionEstimate>,
    pub(super) backgrounds: BackgroundSet,
    /// The `rp-l2` projection, made once on the first query and kept (it is a function
    /// of the parameters, so it is neither saved nor compared).
    pub(super) projection: ProjectionCache,
    /// The feature rows' squared norms for insertion into an L2 graph, made on the first
    /// insertion and extended by each (not saved, not compared).
    pub(super) norms: NormCache,
}

/// The parts of a [`Roadmap`], for [`Roadmap::from_parts`] (which checks them) and
/// [`Roadmap::into_parts`].
#[derive(Clone, Debug, PartialEq)]
pub struct RoadmapParts {
    /// How it was built.
    pub params: BuildParams,
    /// Joint names, when the recording had joint states.
    pub joint_names: Vec<String>,
    /// The nodes, in recording order.
    pub nodes: Vec<Node>,
    /// Per view (camera), every node's foreground.
    pub views: Vec<ViewStore>,
    /// Per view, every node's tracked points, when the recording had them.
    pub tracked: Option<Vec<TrackedStore>>,
    /// The metric's vectors, one row per node (`rp-l2`, `joint`, `itp-l2`; the embedding
    /// for `st-hausdorff`); empty for `img-l2`, whose vectors are the foregrounds.
    pub features: FeatureMatrix,
    /// Shi-Tomasi point sets per node (`st-hausdorff`).
    pub st: Option<Vec<StFeatures>>,
    /// The symmetric k-NN graph of the nodes.
    pub graph: KnnGraph,
    /// The estimated number of degrees of freedom.
    pub dimension: Option<DimensionEstimate>,
    /// The background model of every camera.
    pub backgrounds: BackgroundSet,
}

/// Parts that do not describe one roadmap (see [`Roadmap::from_parts`]).
#[derive(Debug, thiserror::Error)]
#[error("inconsistent roadmap: {0}")]
pub struct InconsistentRoadmap(pub String);

/// A lazily made random projection; every cache equals every other.
#[derive(Clone, Debug, Default)]
pub(crate) struct ProjectionCache(pub(crate) std::sync::OnceLock<crate::features::RandomProjection>);

/// Lazily computed squared row norms ([`crate::knn::row_norms`]); every cache equals
/// every other.
#[derive(Clone, Debug, Default)]
pub(crate) struct NormCache(pub(crate) Option<Vec<f32>>);

impl PartialEq for NormCache {
    fn eq(&self, _other: &Self) -> bool {
        true
    }
}

impl PartialEq for ProjectionCache {
    fn eq(&self, _other: &Self) -> bool {
        true
    }
}

impl Roadmap {
    /// A roadmap of `parts`, checked: one entry per node in every view store, tracked
    /// store, feature matrix (or none at all) and point-set list, and in the graph; views
    /// of the cameras' sizes; joint positions of the joint names' count.
    pub fn from_parts(parts: RoadmapParts) -> Result<Self, InconsistentRoadmap> {
        check_parts(&parts)?;
        Ok(Self::assemble(parts))
    }

    /// The roadmap of `parts` as they are (no projection made yet); callers check them.
    fn assemble(parts: RoadmapParts) -> Self {
        let RoadmapParts { params, joint_names, nodes, views, tracked, features, st, graph, dimension, backgrounds } =
            parts;
        Self {
            params,
            joint_names,
            nodes,
            views,
            tracked,
            features,
            st,
            graph,
            dimension,
            backgrounds,
            projection: ProjectionCache::default(),
            norms: NormCache::default(),
        }
    }

    /// The roadmap's parts (to change some and put them together again with
    /// [`from_parts`](Self::from_parts)).
    #[must_use]
    pub fn into_parts(self) -> RoadmapParts {
        let Self { params, joint_names, nodes, views, tracked, features, st, graph, dimension, backgrounds, .. } = self;
        RoadmapParts { params, joint_names, nodes, views, tracked, features, st, graph, dimension, backgrounds }
    }

    /// How it was built.
    #[must_use]
    pub fn params(&self) -> &BuildParams {
        &self.params
    }

    /// Joint names, when the recording had joint states (else empty).
    #[must_use]
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// The nodes, in recording order.
    #[must_use]
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// Per view (camera, in [`BuildParams::cameras`] order), every node's foreground.
    #[must_use]
    pub fn views(&self) -> &[ViewStore] {
        &self.views
    }

    /// Per view, every node's tracked points, when the recording had them.
    #[must_use]
    pub fn tracked(&self) -> Option<&[TrackedStore]> {
        self.tracked.as_deref()
    }

    /// The metric's vectors, one row per node (`rp-l2`, `joint`, `itp-l2`; the embedding
    /// for `st-hausdorff`); empty for `img-l2`, whose vectors are the foregrounds
    /// themselves.
    #[must_use]
    pub fn features(&self) -> &FeatureMatrix {
        &self.features
    }

    /// Shi-Tomasi point sets per node (`st-hausdorff`).
    #[must_use]
    pub fn st(&self) -> Option<&[StFeatures]> {
        self.st.as_deref()
    }

    /// The symmetric k-NN graph of the nodes.
    #[must_use]
    pub fn graph(&self) -> &KnnGraph {
        &self.graph
    }

    /// The estimated number of degrees of freedom and its scree.
    #[must_use]
    pub fn dimension(&self) -> Option<&DimensionEstimate> {
        self.dimension.as_ref()
    }

    /// The background model of every camera, so that query images (start, goal,
    /// obstacles, IK) are preprocessed exactly as the roadmap's frames were.
    #[must_use]
    pub fn backgrounds(&self) -> &BackgroundSet {
        &self.backgrounds
    }

    /// Records the size of `camera`'s images as encoded in the recording (see
    /// [`CameraView::source_size`]); false when the roadmap has no such camera.
    pub fn set_source_size(&mut self, camera: &str, size: [u32; 2]) -> bool {
        match self.params.cameras.iter_mut().find(|c| c.name == camera) {
            Some(c) => {
                c.source_size = Some(size);
                true
            }
            None => false,
        }
    }

    /// Number of nodes.
    #[must_use]
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True when the roadmap has no node.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The recorded image size of each camera that has one (see [`CameraView::source_size`]).
    #[must_use]
    pub fn camera_sizes(&self) -> std::collections::BTreeMap<String, (u32, u32)> {
        self.params.cameras.iter().filter_map(|c| c.source_size.map(|[w, h]| (c.name.clone(), (w, h)))).collect()
    }

    /// The preprocessor of this roadmap's cameras: its preprocessing parameters and
    /// backgrounds, each camera's images expected at their recorded size (see
    /// [`Preprocessor::with_camera_sizes`]).
    /// A camera whose working size so derived is not its views' size is an error naming it.
    pub fn preprocessor(&self) -> Result<Preprocessor, crate::preprocess::PreprocessError> {
        let pre = Preprocessor::with_camera_sizes(
            self.params.preprocess.clone(),
            self.backgrounds.clone(),
            &self.camera_sizes(),
        )?;
        for c in &self.params.cameras {
            if let Some((w, h)) = pre.working_size(&c.name) {
                if (w, h) != (c.width, c.height) {
                    return Err(crate::preprocess::PreprocessError::InvalidConfig(format!(
                        "camera `{}`: its views are {}x{}, but its background and image size give a \
                         working size of {w}x{h}",
                        c.name, c.width, c.height
                    )));
                }
            }
        }
        Ok(pre)
    }

    /// The foreground images of node `i`, one per view (black where a mapped store's
    /// colours fail their checksum; see [`try_foregrounds`](Self::try_foregrounds)).
    #[must_use]
    pub fn foregrounds(&self, i: usize) -> Vec<RgbImage> {
        self.views.iter().map(|v| v.foreground(i)).collect()
    }

    /// The foreground images of node `i`, one per view; for a roadmap read by
    /// [`open`](Self::open) whose colours fail their checksum, the error naming the file
    /// and section.
    pub fn try_foregrounds(&self, i: usize) -> Result<Vec<RgbImage>, RoadmapFileError> {
        self.views.iter().map(|v| v.try_foreground(i)).collect()
    }
}

/// The checks of [`Roadmap::from_parts`].
fn check_parts(p: &RoadmapParts) -> Result<(), InconsistentRoadmap> {
    let n = p.nodes.len();
    let bad = |what: String| Err(InconsistentRoadmap(what));
    if p.views.len() != p.params.cameras.len() {
        return bad(format!("{} view stores for {} cameras", p.views.len(), p.params.cameras.len()));
    }
    for (v, c) in p.views.iter().zip(&p.params.cameras) {
        if (v.width(), v.height()) != (c.width, c.height) || v.len() != n {
            return bad(format!(
                "camera {}: a store of {} {}x{} foregrounds for {n} nodes of {}x{}",
                c.name,
                v.len(),
                v.width(),
                v.height(),
                c.width,
                c.height
            ));
        }
    }
    if let Some(tracked) = &p.tracked {
        if tracked.len() != p.views.len() || tracked.iter().any(|t| t.len() != n) {
            return bad(format!("tracked points of {} views do not describe {n} nodes", tracked.len()));
        }
    }
    if p.features.n != n && !(p.features.n == 0 && p.features.dim == 0) {
        return bad(format!("{} feature rows for {n} nodes", p.features.n));
    }
    if let Some(st) = &p.st {
        if st.len() != n {
            return bad(format!("{} point-set samples for {n} nodes", st.len()));
        }
    }
    if p.graph.len() != n {
        return bad(format!("a graph of {} nodes for {n} nodes", p.graph.len()));
    }
    let dof = p.joint_names.len();
    if let Some(i) = p.nodes.iter().position(|node| node.joints.as_ref().is_some_and(|j| j.len() != dof)) {
        return bad(format!("node {i}: joint positions for other than {dof} joints"));
    }
    Ok(())
}

#[cfg(test)]
impl Roadmap {
    /// Tests only: changes the parts in place, unchecked (tests of the guards that
    /// planning keeps make roadmaps whose parts disagree).
    pub(crate) fn with_parts_unchecked(&mut self, change: impl FnOnce(&mut RoadmapParts)) {
        let mut parts = self.clone().into_parts();
        change(&mut parts);
        *self = Self::assemble(parts);
    }
}
