//! The roadmap itself: nodes, per-view foregrounds (bit-packed masks and the colours
//! under them), the metric's features, the k-NN graph and the build parameters; and its
//! encoding as the sections of a roadmap [`file`](super::file).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::features::{FeatureMatrix, Metric, RpConfig, ShiTomasiParams, StFeatures, ViewWeighting};
use crate::knn::{KeyKind, KnnGraph};
use crate::preprocess::{BackgroundModel, BackgroundSet, PreprocessConfig};
use crate::roadmap::codec::{DecodeError, Decoder, Encoder};
use crate::roadmap::file::{self, RoadmapFileError, Section};
use crate::{BitMask, RgbImage, TrackedPoint};

/// The roadmap file format this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// One camera of the roadmap, at the working resolution.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CameraView {
    /// Camera name.
    pub name: String,
    /// Working width, pixels.
    pub width: u32,
    /// Working height, pixels.
    pub height: u32,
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
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ViewStore {
    width: u32,
    height: u32,
    words_per_mask: usize,
    masks: Vec<u64>,
    color_offsets: Vec<u64>,
    colors: Vec<u8>,
}

impl ViewStore {
    /// An empty store for `width × height` images.
    #[must_use]
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            words_per_mask: BitMask::new(width, height).words().len(),
            masks: Vec::new(),
            color_offsets: vec![0],
            colors: Vec::new(),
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
        &self.masks
    }

    /// Appends a node's foreground image and mask; `None` when the sizes do not fit.
    #[must_use]
    pub fn push(&mut self, foreground: &RgbImage, mask: &BitMask) -> Option<()> {
        if (foreground.width(), foreground.height()) != (self.width, self.height)
            || (mask.width(), mask.height()) != (self.width, self.height)
        {
            return None;
        }
        self.masks.extend_from_slice(mask.words());
        let raw = foreground.as_raw();
        for y in 0..self.height {
            for (wi, &word) in mask.row(y).iter().enumerate() {
                let mut bits = word;
                while bits != 0 {
                    let x = wi as u32 * 64 + bits.trailing_zeros();
                    bits &= bits - 1;
                    let p = (y as usize * self.width as usize + x as usize) * 3;
                    self.colors.extend_from_slice(&raw[p..p + 3]);
                }
            }
        }
        self.color_offsets.push(self.colors.len() as u64);
        Some(())
    }

    /// The mask words of node `i`.
    #[must_use]
    pub fn mask_words(&self, i: usize) -> &[u64] {
        &self.masks[i * self.words_per_mask..(i + 1) * self.words_per_mask]
    }

    /// The mask of node `i` (`None` out of range).
    #[must_use]
    pub fn mask(&self, i: usize) -> Option<BitMask> {
        let words = self.masks.get(i * self.words_per_mask..(i + 1) * self.words_per_mask)?;
        let mut mask = BitMask::new(self.width, self.height);
        mask.words_mut().copy_from_slice(words);
        Some(mask)
    }

    /// The foreground image of node `i` (zero off the mask).
    #[must_use]
    pub fn foreground(&self, i: usize) -> RgbImage {
        let mut img = RgbImage::new(self.width, self.height);
        let start = self.color_offsets[i] as usize;
        let colors = &self.colors[start..self.color_offsets[i + 1] as usize];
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

    /// Appends every node of `other` (a store of the same size).
    #[must_use]
    pub fn append(&mut self, other: &Self) -> Option<()> {
        if (other.width, other.height) != (self.width, self.height) {
            return None;
        }
        let base = self.colors.len() as u64;
        self.masks.extend_from_slice(&other.masks);
        self.colors.extend_from_slice(&other.colors);
        self.color_offsets.extend(other.color_offsets.iter().skip(1).map(|o| o + base));
        Some(())
    }

    fn encode(&self, e: &mut Encoder) {
        e.u32(self.width);
        e.u32(self.height);
        e.u64s(&self.masks);
        e.u64s(&self.color_offsets);
        e.bytes(&self.colors);
    }

    fn decode(d: &mut Decoder<'_>, n: usize) -> Result<Self, String> {
        let width = d.u32("view width").map_err(|e| e.to_string())?;
        let height = d.u32("view height").map_err(|e| e.to_string())?;
        let masks = d.u64s("masks").map_err(|e| e.to_string())?;
        let color_offsets = d.u64s("colour offsets").map_err(|e| e.to_string())?;
        let colors = d.bytes("colours").map_err(|e| e.to_string())?.to_vec();
        let store = Self {
            width,
            height,
            words_per_mask: BitMask::new(width, height).words().len(),
            masks,
            color_offsets,
            colors,
        };
        if store.masks.len() != n * store.words_per_mask || store.color_offsets.len() != n + 1 {
            return Err(format!("{width}x{height} view does not hold {n} nodes"));
        }
        // Offsets must rise, end at the colour count and match each mask's pixel count.
        for i in 0..n {
            let (a, b) = (store.color_offsets[i], store.color_offsets[i + 1]);
            let pixels: u64 = store.mask_words(i).iter().map(|w| u64::from(w.count_ones())).sum();
            if b < a || b - a != 3 * pixels {
                return Err(format!("node {i}: colours do not match its mask"));
            }
            if BitMask::from_words(width, height, store.mask_words(i).to_vec()).is_none() {
                return Err(format!("node {i}: mask has bits outside the image"));
            }
        }
        if store.color_offsets.last().copied() != Some(store.colors.len() as u64) {
            return Err("colour offsets do not end at the colour count".into());
        }
        Ok(store)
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

/// The Visual Roadmap: see the [module docs](self).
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

    /// The foreground images of node `i`, one per view.
    #[must_use]
    pub fn foregrounds(&self, i: usize) -> Vec<RgbImage> {
        self.views.iter().map(|v| v.foreground(i)).collect()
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
        let err = |tag: &str, what: String| RoadmapFileError::Section {
            path: path.to_path_buf(),
            tag: tag.to_string(),
            what,
        };
        let find = |tag: &[u8; 4]| sections.iter().find(|s| &s.tag == tag).map(|s| s.data.as_slice());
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
            let v = ViewStore::decode(&mut d, n).map_err(|e| err("VIEW", format!("camera {}: {e}", c.name)))?;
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
        let data = d.f32s("values").map_err(de("FEAT"))?;
        let features = FeatureMatrix::new(fn_, dim, data).map_err(|e| err("FEAT", e.to_string()))?;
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

    /// Reads a roadmap file, checking its version and checksum.
    pub fn load(path: &Path) -> Result<Self, RoadmapFileError> {
        let sections = file::read(path, FORMAT_VERSION)?;
        Self::from_sections(path, &sections)
    }
}
