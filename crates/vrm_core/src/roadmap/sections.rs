//! The roadmap as the sections of a roadmap [`file`](super::file): encoding and decoding
//! them, and saving, loading and opening (memory-mapped, checked) a roadmap file.

use std::path::Path;
use std::sync::Arc;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::model::{BuildParams, DimensionEstimate, Node, Roadmap, RoadmapParts, FORMAT_VERSION};
use super::store::{TrackedStore, ViewStore};
use crate::features::{FeatureData, FeatureForm, FeatureMatrix, SharedBytes, StFeatures};
use crate::knn::{KeyKind, KnnGraph};
use crate::preprocess::{BackgroundModel, BackgroundSet};
use crate::roadmap::codec::{self, DecodeError, Decoder, Encoder, Piece, PieceEncoder};
use crate::roadmap::file::{self, MappedFile, RoadmapFileError, Section};
use crate::{BitMask, RgbImage};

/// A section's tag and the pieces it is written from.
type SectionPieces<'a> = ([u8; 4], Vec<Piece<'a>>);

/// The JSON header section.
#[derive(Serialize, Deserialize)]
struct Header {
    params: BuildParams,
    joint_names: Vec<String>,
    dimension: Option<DimensionEstimate>,
    nodes: usize,
}

impl Roadmap {
    /// Encodes the roadmap as file sections (an error only if its header does not encode as
    /// JSON).
    pub fn to_sections(&self) -> Result<Vec<Section>, serde_json::Error> {
        Ok(self
            .section_pieces()?
            .into_iter()
            .map(|(tag, pieces)| Section { tag, data: codec::concat(&pieces) })
            .collect())
    }

    /// Every section as the pieces it is written from: the views' masks and colours and the
    /// features borrowed where they lie, everything else encoded.
    fn section_pieces(&self) -> Result<Vec<SectionPieces<'_>>, serde_json::Error> {
        let mut sections =
            self.small_sections()?.into_iter().map(|s| (s.tag, vec![Piece::Owned(s.data)])).collect::<Vec<_>>();
        let mut e = PieceEncoder::new();
        e.small().len(self.views.len());
        for v in &self.views {
            v.encode(&mut e);
        }
        // VIEW follows NODE, the second section.
        sections.insert(2, (*b"VIEW", e.finish()));
        // The features, the largest section, go last.
        let mut e = PieceEncoder::new();
        e.small().len(self.features.n);
        e.small().len(self.features.dim);
        e.f32s(&self.features.data);
        sections.push((*b"FEAT", e.finish()));
        Ok(sections)
    }

    /// The sections but the views and the features, encoded.
    fn small_sections(&self) -> Result<Vec<Section>, serde_json::Error> {
        let header = Header {
            params: self.params.clone(),
            joint_names: self.joint_names.clone(),
            dimension: self.dimension.clone(),
            nodes: self.nodes.len(),
        };
        let mut sections = vec![Section { tag: *b"HEAD", data: serde_json::to_vec(&header)? }];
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
        Ok(sections)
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
        let content = |tag: &str, source: Box<dyn std::error::Error + Send + Sync>| RoadmapFileError::SectionContent {
            path: path.to_path_buf(),
            tag: tag.to_string(),
            source,
        };
        let de = |tag: &'static str| move |e: DecodeError| content(tag, Box::new(e));

        let header: Header = serde_json::from_slice(need(b"HEAD")?).map_err(|e| content("HEAD", Box::new(e)))?;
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
            if (v.width(), v.height()) != (c.width, c.height) {
                return Err(err(
                    "VIEW",
                    format!(
                        "camera {}: {}x{} masks for a {}x{} camera",
                        c.name,
                        v.width(),
                        v.height(),
                        c.width,
                        c.height
                    ),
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
        let features = FeatureMatrix::from_data(fn_, dim, data).map_err(|e| content("FEAT", Box::new(e)))?;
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
        let graph = KnnGraph::from_directed(gn, k, kind, keys, ids, dist).map_err(|e| content("GRPH", Box::new(e)))?;

        // Every section was checked against the node count above; the parts are checked
        // together once more, so that no use of a loaded roadmap needs to.
        Self::from_parts(RoadmapParts {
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
        })
        .map_err(|e| err("HEAD", e.0))
    }

    /// Writes the roadmap to `path` atomically. The bytes are those of
    /// [`to_sections`](Self::to_sections), but the features are encoded as they are
    /// written, not copied first.
    pub fn save(&self, path: &Path) -> Result<(), RoadmapFileError> {
        // Colours still in a mapped file are checked first: never re-checksum damage.
        self.check()?;
        let sections =
            self.section_pieces().map_err(|source| RoadmapFileError::Header { path: path.to_path_buf(), source })?;
        let bodies: Vec<([u8; 4], file::Body<'_>)> =
            sections.iter().map(|(tag, pieces)| (*tag, file::Body::Pieces(pieces))).collect();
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
    use crate::features::Metric;
    use crate::preprocess::PreprocessConfig;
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
    fn from_parts_refuses_parts_that_describe_other_nodes() {
        let r = sample();
        assert_eq!(Roadmap::from_parts(r.clone().into_parts()).unwrap(), r);
        let refused = |change: &dyn Fn(&mut RoadmapParts)| {
            let mut parts = r.clone().into_parts();
            change(&mut parts);
            Roadmap::from_parts(parts).unwrap_err().to_string()
        };
        assert!(refused(&|p| drop(p.nodes.pop())).contains("for 299 nodes"));
        assert!(refused(&|p| drop(p.views.pop())).contains("1 view stores for 2 cameras"));
        assert!(refused(&|p| p.views[0] = ViewStore::new(70, 50)).contains("camera a"));
        assert!(refused(&|p| p.features = FeatureMatrix::zeros(3, 1)).contains("3 feature rows"));
        assert!(refused(&|p| p.st = Some(Vec::new())).contains("0 point-set samples"));
        assert!(refused(&|p| p.joint_names.clear()).contains("node 0: joint positions"));
    }

    #[test]
    fn loaded_roadmaps_equal_the_saved_one_and_damage_names_the_section() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.vrm");
        let r = sample();
        r.save(&path).unwrap();
        let loaded = Roadmap::load(&path).unwrap();
        assert_eq!(loaded, r);
        // The save streams the views and the features from where they lie; its bytes are
        // those of the sections encoded in memory.
        assert_eq!(std::fs::read(&path).unwrap(), file::encode(FORMAT_VERSION, &r.to_sections().unwrap()));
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
