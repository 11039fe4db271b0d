//! The roadmap itself: nodes, per-view foregrounds (bit-packed masks and the colours
//! under them), the metric's features, the k-NN graph and the build parameters; and its
//! encoding as the sections of a roadmap [`file`](super::file).

use std::path::Path;
use std::sync::{Arc, OnceLock};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::features::{
    FeatureData, FeatureForm, FeatureMatrix, Metric, RpConfig, SharedBytes, ShiTomasiParams, StFeatures, ViewWeighting,
};
use crate::knn::{KeyKind, KnnGraph};
use crate::preprocess::{BackgroundModel, BackgroundSet, PreprocessConfig, Preprocessor};
use crate::roadmap::codec::{DecodeError, Decoder, Encoder};
use crate::roadmap::file::{self, MappedFile, RoadmapFileError, Section};
use crate::{BitMask, RgbImage, TrackedPoint};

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

/// The foreground of every node in one view: bit-packed masks (one after another) and the
/// RGB of the mask pixels in raster order, so that each foreground image is exact and
/// costs its mask plus 3 bytes per robot pixel.
///
/// A store read by [`Roadmap::load`] or [`Roadmap::open`] uses the file's bytes in place
/// (memory-mapped): its masks were checked against their checksums on loading; after
/// `open`, its colours (which planning does not read) are checked on first use. [`try_foreground`](Self::try_foreground)
/// reports colours that fail their check as the error naming the file and section;
/// [`foreground`](Self::foreground), which cannot fail, then gives the mask's pixels
/// black. Changing a store ([`push`](Self::push), [`append`](Self::append)) copies it
/// into memory first.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ViewStore {
    width: u32,
    height: u32,
    words_per_mask: usize,
    masks: Words,
    color_offsets: Vec<u64>,
    colors: Colors,
}

/// Mask words, in memory or in place in a mapped roadmap file (8-byte aligned there).
#[derive(Clone)]
enum Words {
    Owned(Vec<u64>),
    Mapped(Arc<MappedFile>, std::ops::Range<usize>),
}

impl Words {
    fn get(&self) -> &[u64] {
        match self {
            Self::Owned(v) => v,
            // The range was checked to be 8-byte aligned and a multiple of 8 long.
            Self::Mapped(f, r) => bytemuck::try_cast_slice(f.bytes(r.clone())).unwrap_or_default(),
        }
    }

    fn owned(&mut self) -> &mut Vec<u64> {
        if let Self::Mapped(..) = self {
            *self = Self::Owned(self.get().to_vec());
        }
        match self {
            Self::Owned(v) => v,
            Self::Mapped(..) => {
                *self = Self::Owned(Vec::new());
                self.owned()
            }
        }
    }
}

impl PartialEq for Words {
    fn eq(&self, other: &Self) -> bool {
        self.get() == other.get()
    }
}

impl Eq for Words {}

impl std::fmt::Debug for Words {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} mask words{}", self.get().len(), if matches!(self, Self::Mapped(..)) { " (mapped)" } else { "" })
    }
}

/// Colour bytes, in memory or in place in a mapped roadmap file, checked on first use.
#[derive(Clone)]
enum Colors {
    Owned(Vec<u8>),
    Mapped {
        file: Arc<MappedFile>,
        /// The section and the bytes in it.
        tag: [u8; 4],
        in_section: std::ops::Range<usize>,
        /// The bytes in the file.
        at: std::ops::Range<usize>,
        /// Whether they match their checksums, once checked.
        good: Arc<OnceLock<bool>>,
    },
}

impl Colors {
    /// The bytes, unchecked.
    fn raw(&self) -> &[u8] {
        match self {
            Self::Owned(v) => v,
            Self::Mapped { file, at, .. } => file.bytes(at.clone()),
        }
    }

    /// The bytes, checked; the error names the file and section.
    fn checked(&self) -> Result<&[u8], RoadmapFileError> {
        match self {
            Self::Owned(v) => Ok(v),
            Self::Mapped { file, tag, in_section, at, good } => {
                if *good.get_or_init(|| file.check(*tag, in_section.clone()).is_ok()) {
                    Ok(file.bytes(at.clone()))
                } else {
                    file.check(*tag, in_section.clone())?;
                    // Checked bad once, checked good now: cannot happen for a read-only map.
                    Ok(file.bytes(at.clone()))
                }
            }
        }
    }

    fn len(&self) -> usize {
        self.raw().len()
    }

    fn owned(&mut self) -> Result<&mut Vec<u8>, RoadmapFileError> {
        if let Self::Mapped { .. } = self {
            *self = Self::Owned(self.checked()?.to_vec());
        }
        match self {
            Self::Owned(v) => Ok(v),
            Self::Mapped { .. } => {
                *self = Self::Owned(Vec::new());
                self.owned()
            }
        }
    }
}

impl PartialEq for Colors {
    fn eq(&self, other: &Self) -> bool {
        self.raw() == other.raw()
    }
}

impl Eq for Colors {}

impl std::fmt::Debug for Colors {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} colour bytes{}", self.len(), if matches!(self, Self::Mapped { .. }) { " (mapped)" } else { "" })
    }
}

impl ViewStore {
    /// An empty store for `width × height` images.
    #[must_use]
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            words_per_mask: BitMask::new(width, height).words().len(),
            masks: Words::Owned(Vec::new()),
            color_offsets: vec![0],
            colors: Colors::Owned(Vec::new()),
        }
    }

    /// Width of the view.
    #[must_use]
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height of the view.
    #[must_use]
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Number of nodes stored.
    #[must_use]
    pub fn len(&self) -> usize {
        self.color_offsets.len() - 1
    }

    /// True when no node is stored.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Words of one mask.
    #[must_use]
    pub fn words_per_mask(&self) -> usize {
        self.words_per_mask
    }

    /// Every mask's words, node after node (for O(n) collision sweeps).
    #[must_use]
    pub fn all_mask_words(&self) -> &[u64] {
        self.masks.get()
    }

    /// Appends a node's foreground image and mask; `None` when the sizes do not fit.
    #[must_use]
    pub fn push(&mut self, foreground: &RgbImage, mask: &BitMask) -> Option<()> {
        if (foreground.width(), foreground.height()) != (self.width, self.height)
            || (mask.width(), mask.height()) != (self.width, self.height)
        {
            return None;
        }
        let colors = self.colors.owned().ok()?;
        self.masks.owned().extend_from_slice(mask.words());
        let raw = foreground.as_raw();
        for y in 0..self.height {
            for (wi, &word) in mask.row(y).iter().enumerate() {
                let mut bits = word;
                while bits != 0 {
                    let x = wi as u32 * 64 + bits.trailing_zeros();
                    bits &= bits - 1;
                    let p = (y as usize * self.width as usize + x as usize) * 3;
                    colors.extend_from_slice(&raw[p..p + 3]);
                }
            }
        }
        self.color_offsets.push(colors.len() as u64);
        Some(())
    }

    /// The mask words of node `i`.
    #[must_use]
    pub fn mask_words(&self, i: usize) -> &[u64] {
        &self.masks.get()[i * self.words_per_mask..(i + 1) * self.words_per_mask]
    }

    /// The mask of node `i` (`None` out of range).
    #[must_use]
    pub fn mask(&self, i: usize) -> Option<BitMask> {
        let words = self.masks.get().get(i * self.words_per_mask..(i + 1) * self.words_per_mask)?;
        let mut mask = BitMask::new(self.width, self.height);
        mask.words_mut().copy_from_slice(words);
        Some(mask)
    }

    /// The foreground image of node `i` (zero off the mask); for a store whose colours
    /// fail their checksum (see the [type docs](Self)), the mask's pixels are black.
    #[must_use]
    pub fn foreground(&self, i: usize) -> RgbImage {
        self.paint(i, self.colors.checked().unwrap_or_default())
    }

    /// The foreground image of node `i`; for a store read from a roadmap file whose
    /// colours fail their checksum, the error naming the file and section.
    pub fn try_foreground(&self, i: usize) -> Result<RgbImage, RoadmapFileError> {
        Ok(self.paint(i, self.colors.checked()?))
    }

    /// Checks the colours against their checksums (a no-op for a store in memory).
    pub fn check_colors(&self) -> Result<(), RoadmapFileError> {
        self.colors.checked().map(|_| ())
    }

    fn paint(&self, i: usize, all: &[u8]) -> RgbImage {
        let mut img = RgbImage::new(self.width, self.height);
        let (Some(&start), Some(&end)) = (self.color_offsets.get(i), self.color_offsets.get(i + 1)) else {
            return img;
        };
        let colors = all.get(start as usize..end as usize).unwrap_or_default();
        let Some(mask) = self.mask(i) else {
            return img;
        };
        let mut c = 0;
        let w = self.width as usize;
        let raw = img.as_raw_mut();
        for y in 0..self.height {
            for (wi, &word) in mask.row(y).iter().enumerate() {
                let mut bits = word;
                while bits != 0 {
                    let x = wi * 64 + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    let p = (y as usize * w + x) * 3;
                    if let Some(rgb) = colors.get(c..c + 3) {
                        raw[p..p + 3].copy_from_slice(rgb);
                    }
                    c += 3;
                }
            }
        }
        img
    }

    /// Appends every node of `other` (a store of the same size); `None` when the sizes
    /// differ or either store's colours fail their checksum ([`check_colors`](Self::check_colors)
    /// names the error).
    #[must_use]
    pub fn append(&mut self, other: &Self) -> Option<()> {
        if (other.width, other.height) != (self.width, self.height) {
            return None;
        }
        let theirs = other.colors.checked().ok()?;
        let colors = self.colors.owned().ok()?;
        let base = colors.len() as u64;
        colors.extend_from_slice(theirs);
        self.masks.owned().extend_from_slice(other.masks.get());
        self.color_offsets.extend(other.color_offsets.iter().skip(1).map(|o| o + base));
        Some(())
    }

    fn encode(&self, e: &mut Encoder) {
        e.u32(self.width);
        e.u32(self.height);
        e.u64s(self.masks.get());
        e.u64s(&self.color_offsets);
        e.bytes(self.colors.raw());
    }

    /// Reads one view of the `VIEW` section; with `mapped` (the file, the section's tag
    /// and where it starts in the file), the masks and colours stay in the file (masks
    /// copied only when not 8-byte aligned there). Also returns where the colours lie in
    /// the section.
    fn decode(
        d: &mut Decoder<'_>,
        n: usize,
        mapped: Option<(&Arc<MappedFile>, [u8; 4], usize)>,
    ) -> Result<(Self, std::ops::Range<usize>), String> {
        let width = d.u32("view width").map_err(|e| e.to_string())?;
        let height = d.u32("view height").map_err(|e| e.to_string())?;
        let masks_at = d.position() + 8;
        let raw_masks = d.raw_values(8, "masks").map_err(|e| e.to_string())?;
        let color_offsets = d.u64s("colour offsets").map_err(|e| e.to_string())?;
        let colors_at = d.position() + 8;
        let raw_colors = d.bytes("colours").map_err(|e| e.to_string())?;
        let in_section = colors_at..colors_at + raw_colors.len();
        let copy = || raw_masks.chunks_exact(8).map(|c| u64::from_le_bytes(c.try_into().unwrap_or_default())).collect();
        let (masks, colors) = match mapped {
            Some((file, tag, start)) => {
                let at = start + masks_at..start + masks_at + raw_masks.len();
                let masks = if bytemuck::try_cast_slice::<u8, u64>(file.bytes(at.clone())).is_ok() {
                    Words::Mapped(Arc::clone(file), at)
                } else {
                    Words::Owned(copy())
                };
                let colors = Colors::Mapped {
                    file: Arc::clone(file),
                    tag,
                    in_section: in_section.clone(),
                    at: start + in_section.start..start + in_section.end,
                    good: Arc::new(OnceLock::new()),
                };
                (masks, colors)
            }
            None => (Words::Owned(copy()), Colors::Owned(raw_colors.to_vec())),
        };
        let store = Self {
            width,
            height,
            words_per_mask: BitMask::new(width, height).words().len(),
            masks,
            color_offsets,
            colors,
        };
        store.validate(n)?;
        Ok((store, in_section))
    }

    /// Checks that the store holds `n` nodes whose colour offsets rise, end at the colour
    /// count and match each mask's pixel count, and whose masks have no bit outside the
    /// image (in parallel over the nodes, without copying a mask).
    fn validate(&self, n: usize) -> Result<(), String> {
        let (width, height) = (self.width, self.height);
        let words = self.masks.get();
        if words.len() != n * self.words_per_mask || self.color_offsets.len() != n + 1 {
            return Err(format!("{width}x{height} view does not hold {n} nodes"));
        }
        let per_row = width.div_ceil(64) as usize;
        let tail = width % 64;
        let outside = if tail == 0 { 0 } else { !((1u64 << tail) - 1) };
        let bad = (0..n).into_par_iter().find_first(|&i| {
            let mask = &words[i * self.words_per_mask..(i + 1) * self.words_per_mask];
            let (a, b) = (self.color_offsets[i], self.color_offsets[i + 1]);
            let pixels: u64 = mask.iter().map(|w| u64::from(w.count_ones())).sum();
            let stray =
                per_row > 0 && outside != 0 && mask.chunks_exact(per_row).any(|row| row[per_row - 1] & outside != 0);
            b < a || b - a != 3 * pixels || stray
        });
        if let Some(i) = bad {
            let mask = &words[i * self.words_per_mask..(i + 1) * self.words_per_mask];
            return Err(if BitMask::from_words(width, height, mask.to_vec()).is_none() {
                format!("node {i}: mask has bits outside the image")
            } else {
                format!("node {i}: colours do not match its mask")
            });
        }
        if self.color_offsets.last().copied() != Some(self.colors.len() as u64) {
            return Err("colour offsets do not end at the colour count".into());
        }
        Ok(())
    }
}

/// Tracked points of every node in one view.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrackedStore {
    offsets: Vec<u64>,
    points: Vec<TrackedPoint>,
}

impl TrackedStore {
    /// An empty store.
    #[must_use]
    pub fn new() -> Self {
        Self { offsets: vec![0], points: Vec::new() }
    }

    /// Appends one node's points.
    pub fn push(&mut self, points: &[TrackedPoint]) {
        self.points.extend_from_slice(points);
        self.offsets.push(self.points.len() as u64);
    }

    /// Number of nodes stored.
    #[must_use]
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// True when no node is stored.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The points of node `i`.
    #[must_use]
    pub fn points(&self, i: usize) -> &[TrackedPoint] {
        &self.points[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    /// Appends every node of `other`.
    pub fn append(&mut self, other: &Self) {
        let base = self.points.len() as u64;
        self.points.extend_from_slice(&other.points);
        self.offsets.extend(other.offsets.iter().skip(1).map(|o| o + base));
    }

    fn encode(&self, e: &mut Encoder) {
        e.u64s(&self.offsets);
        e.u32s(&self.points.iter().map(|p| u32::from(p.link) | u32::from(p.visible) << 16).collect::<Vec<_>>());
        e.f32s(&self.points.iter().map(|p| p.u).collect::<Vec<_>>());
        e.f32s(&self.points.iter().map(|p| p.v).collect::<Vec<_>>());
    }

    fn decode(d: &mut Decoder<'_>, n: usize) -> Result<Self, String> {
        let offsets = d.u64s("offsets").map_err(|e| e.to_string())?;
        let tags = d.u32s("links").map_err(|e| e.to_string())?;
        let u = d.f32s("u").map_err(|e| e.to_string())?;
        let v = d.f32s("v").map_err(|e| e.to_string())?;
        if offsets.len() != n + 1
            || tags.len() != u.len()
            || u.len() != v.len()
            || offsets.first() != Some(&0)
            || offsets.windows(2).any(|w| w[1] < w[0])
            || offsets.last().copied() != Some(u.len() as u64)
        {
            return Err(format!("tracked points do not describe {n} nodes"));
        }
        let points = tags
            .iter()
            .zip(u.iter().zip(&v))
            .map(|(&t, (&u, &v))| TrackedPoint { link: (t & 0xffff) as u16, u, v, visible: t >> 16 & 1 == 1 })
            .collect();
        Ok(Self { offsets, points })
    }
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

/// The JSON header section.
#[derive(Serialize, Deserialize)]
struct Header {
    params: BuildParams,
    joint_names: Vec<String>,
    dimension: Option<DimensionEstimate>,
    nodes: usize,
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

    /// Encodes the roadmap as file sections.
    #[must_use]
    pub fn to_sections(&self) -> Vec<Section> {
        self.sections_but_features(true)
    }

    /// Every section; the features (`FEAT`, the largest) only when `with_features`.
    fn sections_but_features(&self, with_features: bool) -> Vec<Section> {
        let header = Header {
            params: self.params.clone(),
            joint_names: self.joint_names.clone(),
            dimension: self.dimension.clone(),
            nodes: self.nodes.len(),
        };
        let mut sections = vec![Section { tag: *b"HEAD", data: serde_json::to_vec(&header).unwrap_or_default() }];
        let mut e = Encoder::new();
        e.i64s(&self.nodes.iter().map(|n| n.time_ns).collect::<Vec<_>>());
        let dof = self.joint_names.len();
        let has = self.nodes.iter().all(|n| n.joints.as_ref().is_some_and(|j| j.len() == dof));
        e.u8(u8::from(has && dof > 0));
        if has && dof > 0 {
            let flat: Vec<f64> = self.nodes.iter().flat_map(|n| n.joints.iter().flatten().copied()).collect();
            e.f64s(&flat);
        }
        sections.push(Section { tag: *b"NODE", data: e.finish() });
        let mut e = Encoder::new();
        e.len(self.views.len());
        for v in &self.views {
            v.encode(&mut e);
        }
        sections.push(Section { tag: *b"VIEW", data: e.finish() });
        if let Some(tracked) = &self.tracked {
            let mut e = Encoder::new();
            e.len(tracked.len());
            for t in tracked {
                t.encode(&mut e);
            }
            sections.push(Section { tag: *b"TRCK", data: e.finish() });
        }
        if let Some(st) = &self.st {
            let mut e = Encoder::new();
            e.len(st.len());
            for s in st {
                e.len(s.sets.len());
                for set in &s.sets {
                    e.f32s(&set.iter().flatten().copied().collect::<Vec<_>>());
                }
                e.f32s(&s.penalties);
            }
            sections.push(Section { tag: *b"STFT", data: e.finish() });
        }
        let mut e = Encoder::new();
        e.len(self.backgrounds.len());
        for (camera, model) in self.backgrounds.iter() {
            let img = model.image();
            let (sw, sh) = model.source_size();
            e.bytes(camera.as_bytes());
            e.u32(img.width());
            e.u32(img.height());
            e.u32(sw);
            e.u32(sh);
            e.bytes(img.as_raw());
            e.u64s(model.always_robot().map_or(&[][..], BitMask::words));
        }
        sections.push(Section { tag: *b"BGND", data: e.finish() });
        let mut e = Encoder::new();
        let (keys, ids, dist) = self.graph.directed_parts();
        e.len(self.graph.len());
        e.len(self.graph.k());
        e.u8(match self.graph.key_kind() {
            KeyKind::SquaredL2 => 0,
            KeyKind::Distance => 1,
        });
        e.f32s(keys);
        e.u32s(ids);
        e.f32s(dist);
        sections.push(Section { tag: *b"GRPH", data: e.finish() });
        // The features, the largest section, go last (`save` streams them).
        if with_features {
            let mut e = Encoder::new();
            e.len(self.features.n);
            e.len(self.features.dim);
            e.f32s(&self.features.data);
            sections.push(Section { tag: *b"FEAT", data: e.finish() });
        }
        sections
    }

    /// Decodes a roadmap from file sections; `path` names the file in errors.
    pub fn from_sections(path: &Path, sections: &[Section]) -> Result<Self, RoadmapFileError> {
        let find = |tag: &[u8; 4]| sections.iter().find(|s| &s.tag == tag).map(|s| s.data.as_slice());
        Self::decode(path, &find, None)
    }

    /// Decodes a roadmap from its sections' bytes (`find`); with `mapped`, the views'
    /// masks and colours stay in the mapped file.
    fn decode<'a>(
        path: &Path,
        find: &dyn Fn(&[u8; 4]) -> Option<&'a [u8]>,
        mapped: Option<&Arc<MappedFile>>,
    ) -> Result<Self, RoadmapFileError> {
        let err = |tag: &str, what: String| RoadmapFileError::Section {
            path: path.to_path_buf(),
            tag: tag.to_string(),
            what,
        };
        let need = |tag: &[u8; 4]| find(tag).ok_or_else(|| err(&file::tag_name(*tag), "missing".into()));
        let de = |tag: &'static str| move |e: DecodeError| err(tag, e.to_string());

        let header: Header = serde_json::from_slice(need(b"HEAD")?).map_err(|e| err("HEAD", e.to_string()))?;
        let n = header.nodes;

        let mut d = Decoder::new(need(b"NODE")?);
        let times = d.i64s("times").map_err(de("NODE"))?;
        if times.len() != n {
            return Err(err("NODE", format!("{} times for {n} nodes", times.len())));
        }
        let dof = header.joint_names.len();
        let joints = if d.u8("joints flag").map_err(de("NODE"))? == 1 {
            let flat = d.f64s("joints").map_err(de("NODE"))?;
            if flat.len() != n * dof || dof == 0 {
                return Err(err("NODE", format!("{} joint values for {n} nodes of {dof} joints", flat.len())));
            }
            Some(flat)
        } else {
            None
        };
        let nodes = times
            .iter()
            .enumerate()
            .map(|(i, &time_ns)| Node { time_ns, joints: joints.as_ref().map(|j| j[i * dof..(i + 1) * dof].to_vec()) })
            .collect();

        let mut d = Decoder::new(need(b"VIEW")?);
        let count = d.len("views").map_err(de("VIEW"))?;
        if count != header.params.cameras.len() {
            return Err(err("VIEW", format!("{count} views for {} cameras", header.params.cameras.len())));
        }
        let mut views = Vec::with_capacity(count);
        for c in &header.params.cameras {
            let at = mapped.and_then(|f| Some((f, *b"VIEW", f.section_start(*b"VIEW")?)));
            let (v, _) =
                ViewStore::decode(&mut d, n, at).map_err(|e| err("VIEW", format!("camera {}: {e}", c.name)))?;
            if (v.width, v.height) != (c.width, c.height) {
                return Err(err(
                    "VIEW",
                    format!("camera {}: {}x{} masks for a {}x{} camera", c.name, v.width, v.height, c.width, c.height),
                ));
            }
            views.push(v);
        }

        let tracked = match find(b"TRCK") {
            None => None,
            Some(data) => {
                let mut d = Decoder::new(data);
                let count = d.len("views").map_err(de("TRCK"))?;
                if count != views.len() {
                    return Err(err("TRCK", format!("{count} views, expected {}", views.len())));
                }
                let mut stores = Vec::with_capacity(count);
                for _ in 0..count {
                    stores.push(TrackedStore::decode(&mut d, n).map_err(|e| err("TRCK", e))?);
                }
                Some(stores)
            }
        };

        let mut d = Decoder::new(need(b"FEAT")?);
        let fn_ = d.len("rows").map_err(de("FEAT"))?;
        let dim = d.len("dim").map_err(de("FEAT"))?;
        let values_at = d.position() + 8;
        let raw = d.raw_values(4, "values").map_err(de("FEAT"))?;
        // The largest section: read in place from a mapped file (checked on opening),
        // else copied in parallel pieces.
        let shared = mapped.and_then(|f| {
            let start = f.section_start(*b"FEAT")? + values_at;
            FeatureData::shared(Arc::clone(f) as Arc<dyn SharedBytes>, start..start + raw.len())
        });
        let data = match shared {
            Some(data) => data,
            None => {
                let mut data = vec![0f32; raw.len() / 4];
                data.par_chunks_mut(1 << 16).zip(raw.par_chunks(4 << 16)).for_each(|(o, i)| {
                    for (v, c) in o.iter_mut().zip(i.chunks_exact(4)) {
                        *v = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
                    }
                });
                FeatureData::from(data)
            }
        };
        let features = FeatureMatrix::from_data(fn_, dim, data).map_err(|e| err("FEAT", e.to_string()))?;
        if fn_ != n && !(fn_ == 0 && dim == 0) {
            return Err(err("FEAT", format!("{fn_} feature rows for {n} nodes")));
        }

        let st = match find(b"STFT") {
            None => None,
            Some(data) => {
                let mut d = Decoder::new(data);
                let count = d.len("samples").map_err(de("STFT"))?;
                if count != n {
                    return Err(err("STFT", format!("{count} samples for {n} nodes")));
                }
                let mut all = Vec::with_capacity(count);
                for _ in 0..count {
                    let sets_n = d.len("sets").map_err(de("STFT"))?;
                    let mut sets = Vec::with_capacity(sets_n.min(1024));
                    for _ in 0..sets_n {
                        let flat = d.f32s("points").map_err(de("STFT"))?;
                        sets.push(flat.chunks_exact(2).map(|c| [c[0], c[1]]).collect());
                    }
                    let penalties = d.f32s("penalties").map_err(de("STFT"))?;
                    all.push(StFeatures { sets, penalties });
                }
                Some(all)
            }
        };

        let mut backgrounds = BackgroundSet::new();
        if let Some(data) = find(b"BGND") {
            let mut d = Decoder::new(data);
            let count = d.len("cameras").map_err(de("BGND"))?;
            for _ in 0..count {
                let name = String::from_utf8(d.bytes("camera").map_err(de("BGND"))?.to_vec())
                    .map_err(|_| err("BGND", "camera name is not UTF-8".into()))?;
                let (w, h) = (d.u32("width").map_err(de("BGND"))?, d.u32("height").map_err(de("BGND"))?);
                let (sw, sh) =
                    (d.u32("source width").map_err(de("BGND"))?, d.u32("source height").map_err(de("BGND"))?);
                let raw = d.bytes("image").map_err(de("BGND"))?.to_vec();
                let image = RgbImage::from_raw(w, h, raw).map_err(|e| err("BGND", format!("camera {name}: {e}")))?;
                let words = d.u64s("always-robot mask").map_err(de("BGND"))?;
                let mut model = BackgroundModel::from_parts(image, sw, sh);
                if !words.is_empty() {
                    let mask = BitMask::from_words(w, h, words)
                        .ok_or_else(|| err("BGND", format!("camera {name}: always-robot mask does not fit {w}x{h}")))?;
                    model = model.with_always_robot(mask);
                }
                backgrounds.insert(name, model);
            }
        }

        let mut d = Decoder::new(need(b"GRPH")?);
        let gn = d.len("nodes").map_err(de("GRPH"))?;
        let k = d.len("k").map_err(de("GRPH"))?;
        let kind = match d.u8("key kind").map_err(de("GRPH"))? {
            0 => KeyKind::SquaredL2,
            1 => KeyKind::Distance,
            other => return Err(err("GRPH", format!("unknown key kind {other}"))),
        };
        let keys = d.f32s("keys").map_err(de("GRPH"))?;
        let ids = d.u32s("ids").map_err(de("GRPH"))?;
        let dist = d.f32s("distances").map_err(de("GRPH"))?;
        if gn != n {
            return Err(err("GRPH", format!("graph of {gn} nodes for {n} nodes")));
        }
        let graph = KnnGraph::from_directed(gn, k, kind, keys, ids, dist).map_err(|e| err("GRPH", e.to_string()))?;

        Ok(Self {
            params: header.params,
            joint_names: header.joint_names,
            nodes,
            views,
            tracked,
            features,
            st,
            graph,
            dimension: header.dimension,
            backgrounds,
            projection: ProjectionCache::default(),
        })
    }

    /// Writes the roadmap to `path` atomically. The bytes are those of
    /// [`to_sections`](Self::to_sections), but the features are encoded as they are
    /// written, not copied first.
    pub fn save(&self, path: &Path) -> Result<(), RoadmapFileError> {
        // Colours still in a mapped file are checked first: never re-checksum damage.
        self.check()?;
        let sections = self.sections_but_features(false);
        let mut bodies: Vec<([u8; 4], file::Body<'_>)> =
            sections.iter().map(|s| (s.tag, file::Body::Bytes(&s.data))).collect();
        // FEAT goes last, where to_sections puts it.
        bodies.push((
            *b"FEAT",
            file::Body::Matrix { rows: self.features.n, dim: self.features.dim, values: &self.features.data },
        ));
        file::write_bodies(path, FORMAT_VERSION, &bodies)
    }

    /// Reads a roadmap file, checking its version and every checksum. The file is
    /// memory-mapped and checked in parallel pieces; the views' masks and colours are
    /// used in place, not copied (see [`ViewStore`]).
    pub fn load(path: &Path) -> Result<Self, RoadmapFileError> {
        Self::load_checking(path, true)
    }

    /// Reads a roadmap file as [`load`](Self::load) does, but leaves the views' colours
    /// (which planning does not read; most of the file for image roadmaps) to be checked
    /// on first use: [`ViewStore::try_foreground`] and [`check`](Self::check) report
    /// damage there as the error naming the file and section (`img-l2` roadmaps, whose
    /// metric's vectors the colours are, are checked whole).
    pub fn open(path: &Path) -> Result<Self, RoadmapFileError> {
        Self::load_checking(path, false)
    }

    fn load_checking(path: &Path, all_colors: bool) -> Result<Self, RoadmapFileError> {
        let file = MappedFile::open(path, FORMAT_VERSION)?;
        let header: Option<Header> = file.checked(*b"HEAD")?.and_then(|h| serde_json::from_slice(h).ok());
        let colors_now = all_colors
            || header
                .as_ref()
                .is_none_or(|h| matches!(h.params.metric.implementation().form(), FeatureForm::Foregrounds));
        // Every section but the views' colours is checked now, all pieces in parallel.
        let mut ranges: Vec<([u8; 4], std::ops::Range<usize>)> =
            file.tags().into_iter().filter(|t| t != b"VIEW" && t != b"HEAD").map(|t| (t, 0..usize::MAX)).collect();
        if let Some(view) = file.unchecked(*b"VIEW") {
            match color_ranges(view).filter(|_| !colors_now) {
                Some(colors) => {
                    let mut at = 0;
                    for c in colors {
                        ranges.push((*b"VIEW", at..c.start));
                        at = c.end;
                    }
                    ranges.push((*b"VIEW", at..view.len()));
                }
                None => ranges.push((*b"VIEW", 0..view.len())),
            }
        }
        file.check_many(&ranges)?;
        let find = |tag: &[u8; 4]| file.unchecked(*tag);
        Self::decode(path, &find, Some(&file))
    }

    /// Checks what [`open`](Self::open) left to check on first use (the views'
    /// colours); the error names the file and section. A no-op for a roadmap in memory.
    pub fn check(&self) -> Result<(), RoadmapFileError> {
        self.views.iter().try_for_each(ViewStore::check_colors)
    }
}

/// Where each view's colours lie in the `VIEW` section, read from its (unchecked) length
/// fields; `None` when they do not describe the section.
fn color_ranges(view: &[u8]) -> Option<Vec<std::ops::Range<usize>>> {
    let mut d = Decoder::new(view);
    let count = d.len("views").ok()?;
    let mut out = Vec::with_capacity(count.min(64));
    for _ in 0..count {
        d.u32("width").ok()?;
        d.u32("height").ok()?;
        d.raw_values(8, "masks").ok()?;
        d.raw_values(8, "colour offsets").ok()?;
        let at = d.position() + 8;
        let colors = d.bytes("colours").ok()?;
        out.push(at..at + colors.len());
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preprocess::{ProcessedFrameSet, ProcessedView};
    use crate::roadmap::{BuildOptions, RoadmapBuilder};
    use crate::JointState;

    /// 300 nodes, two 70×50 views (masks not a whole number of words per row), each mask
    /// a 30×20 block whose place depends on the node, coloured by position (each view's
    /// colours span several checksummed pieces).
    fn sample() -> Roadmap {
        let frame = |i: usize| ProcessedFrameSet {
            time_ns: i as i64,
            views: ["a", "b"]
                .iter()
                .enumerate()
                .map(|(v, cam)| {
                    let (x0, y0) = (((i * 7 + v * 13) % 40) as u32, ((i * 3 + v) % 30) as u32);
                    let mask =
                        BitMask::from_fn(70, 50, |x, y| (x0..x0 + 30).contains(&x) && (y0..y0 + 20).contains(&y));
                    let mut fg = RgbImage::new(70, 50);
                    for y in 0..50 {
                        for x in 0..70 {
                            if mask.get(x, y) {
                                fg.put(x, y, [x as u8 * 3, y as u8 * 5, (i % 251) as u8]);
                            }
                        }
                    }
                    ProcessedView {
                        camera: (*cam).into(),
                        stamp_ns: i as i64,
                        foreground: fg,
                        mask,
                        links: Vec::new(),
                        tracked_points: None,
                    }
                })
                .collect(),
            joints: Some(JointState { names: vec!["j".into()], positions: vec![i as f64 * 0.01] }),
        };
        let options = BuildOptions { metric: Metric::Joint, k: 4, ..BuildOptions::default() };
        let mut b = RoadmapBuilder::new(options, PreprocessConfig::default()).unwrap();
        b.push(&(0..300).map(frame).collect::<Vec<_>>()).unwrap();
        b.finish("test", "test", Default::default()).unwrap().0
    }

    fn section_range(bytes: &[u8], tag: &[u8; 4]) -> std::ops::Range<usize> {
        let count = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
        (0..count)
            .map(|i| 16 + 24 * i)
            .find(|&e| &bytes[e..e + 4] == tag)
            .map(|e| {
                let off = u64::from_le_bytes(bytes[e + 8..e + 16].try_into().unwrap()) as usize;
                let len = u64::from_le_bytes(bytes[e + 16..e + 24].try_into().unwrap()) as usize;
                off..off + len
            })
            .unwrap()
    }

    #[test]
    fn loaded_roadmaps_equal_the_saved_one_and_damage_names_the_section() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.vrm");
        let r = sample();
        r.save(&path).unwrap();
        let loaded = Roadmap::load(&path).unwrap();
        assert_eq!(loaded, r);
        // The features are read in place from the mapped file, not copied; growing the
        // roadmap copies them first.
        assert!(loaded.features.n > 0 && loaded.features.data.is_shared(), "{:?}", loaded.features.data);
        assert!(!r.features.data.is_shared());
        let mut changed = loaded.features.clone();
        changed.push_row(&vec![0.5; changed.dim]).unwrap();
        assert!(!changed.data.is_shared() && changed.n == r.features.n + 1);
        assert_eq!(changed.row(3), r.features.row(3));
        assert_eq!(Roadmap::open(&path).unwrap(), r);
        assert_eq!(Roadmap::from_sections(&path, &file::read(&path, FORMAT_VERSION).unwrap()).unwrap(), r);
        for i in [0, 17, 299] {
            assert_eq!(loaded.views[1].foreground(i), r.views[1].foreground(i));
            assert_eq!(loaded.views[0].mask(i), r.views[0].mask(i));
        }
        // Saving the loaded roadmap writes the same bytes; so does a loaded, grown one's
        // copy of the first part (push copies the mapped store into memory).
        let again = dir.path().join("again.vrm");
        loaded.save(&again).unwrap();
        assert_eq!(std::fs::read(&again).unwrap(), std::fs::read(&path).unwrap());
        let mut grown = loaded.views[0].clone();
        grown.push(&r.views[0].foreground(3), &r.views[0].mask(3).unwrap()).unwrap();
        assert_eq!((grown.len(), grown.foreground(300)), (301, r.views[0].foreground(3)));

        let good = std::fs::read(&path).unwrap();
        let view = section_range(&good, b"VIEW");
        let colors = color_ranges(&good[view.clone()]).unwrap();
        let damaged = |at: usize, name: &str| {
            let mut b = good.clone();
            b[at] ^= 0x20;
            let p = dir.path().join(name);
            std::fs::write(&p, &b).unwrap();
            p
        };
        // A colour byte of view 1: `load` refuses the file; `open` reads it and reports
        // the damage when the colours are used.
        let p = damaged(view.start + (colors[1].start + colors[1].end) / 2, "colours.vrm");
        let msg = Roadmap::load(&p).unwrap_err().to_string();
        assert!(msg.contains("colours.vrm") && msg.contains("section VIEW") && msg.contains("corrupted"), "{msg}");
        let opened = Roadmap::open(&p).unwrap();
        let msg = opened.check().unwrap_err().to_string();
        assert!(msg.contains("colours.vrm") && msg.contains("section VIEW") && msg.contains("corrupted"), "{msg}");
        assert!(opened.views[1].try_foreground(0).is_err());
        assert!(opened.views[0].try_foreground(0).is_ok());
        let black = opened.views[1].foreground(0);
        assert!(black.as_raw().iter().all(|&c| c == 0));
        assert!(opened.save(&dir.path().join("resaved.vrm")).is_err());
        assert_eq!(opened.views[1].mask(0), r.views[1].mask(0));
        // A mask byte, a feature byte, a graph byte: refused by both, naming the section.
        for (at, tag) in [
            (view.start + 40, "VIEW"),
            (section_range(&good, b"FEAT").start + 30, "FEAT"),
            (section_range(&good, b"GRPH").end - 3, "GRPH"),
        ] {
            let p = damaged(at, "other.vrm");
            for result in [Roadmap::load(&p), Roadmap::open(&p)] {
                let msg = result.unwrap_err().to_string();
                assert!(msg.contains("other.vrm") && msg.contains(&format!("section {tag}")), "{msg}");
            }
        }
    }
}
