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
#[derive(Clone, Debug, PartialEq)]
pub struct Roadmap {
    /// How it was built.
    pub params: BuildParams,
    /// Joint names, when the recording had joint states.
    pub joint_names: Vec<String>,
    /// The nodes, in recording order.
    pub nodes: Vec<Node>,
    /// Per view, every node's foreground.
    pub views: Vec<ViewStore>,
    /// Per view, every node's tracked points, when the recording had them.
    pub tracked: Option<Vec<TrackedStore>>,
    /// The metric's vectors (`rp-l2`, `joint`, `itp-l2`; the embedding for
    /// `st-hausdorff`); empty for `img-l2`, whose vectors are the foregrounds themselves.
    pub features: FeatureMatrix,
    /// Shi-Tomasi point sets per node (`st-hausdorff`).
    pub st: Option<Vec<StFeatures>>,
    /// The symmetric k-NN graph.
    pub graph: KnnGraph,
    /// The estimated number of degrees of freedom.
    pub dimension: Option<DimensionEstimate>,
    /// The background model of every camera, so that query images (start, goal,
    /// obstacles, IK) are preprocessed exactly as the roadmap's frames were.
    pub backgrounds: BackgroundSet,
    /// The `rp-l2` projection, made once on the first query and kept (it is a function
    /// of the parameters, so it is neither saved nor compared).
    pub(crate) projection: ProjectionCache,
}

/// A lazily made random projection; every cache equals every other.
#[derive(Clone, Debug, Default)]
pub(crate) struct ProjectionCache(pub(crate) std::sync::OnceLock<crate::features::RandomProjection>);

impl PartialEq for ProjectionCache {
    fn eq(&self, _other: &Self) -> bool {
        true
    }
}

impl Roadmap {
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
