//! Per-view stores of every node: the foregrounds ([`ViewStore`]: bit-packed masks and the
//! colours under them, in memory or in place in a mapped roadmap file) and the tracked
//! points ([`TrackedStore`]), with their encoding in the file's `VIEW` and `TRCK` sections.

use std::sync::{Arc, OnceLock};

use rayon::prelude::*;

use crate::features::MaskedColors;
use crate::roadmap::codec::{Decoder, Encoder, PieceEncoder};
use crate::roadmap::file::{MappedFile, RoadmapFileError};
#[cfg(doc)]
use crate::roadmap::Roadmap;
use crate::{BitMask, RgbImage, TrackedPoint};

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

    /// Node `i`'s foreground as the store keeps it, its mask and its mask pixels' colours
    /// (`None` out of range); for a store read from a roadmap file whose colours fail their
    /// checksum, the error naming the file and section.
    pub fn try_masked_colors(&self, i: usize) -> Result<Option<MaskedColors<'_>>, RoadmapFileError> {
        let all = self.colors.checked()?;
        let (Some(&start), Some(&end)) = (self.color_offsets.get(i), self.color_offsets.get(i + 1)) else {
            return Ok(None);
        };
        let Some(mask) = self.masks.get().get(i * self.words_per_mask..(i + 1) * self.words_per_mask) else {
            return Ok(None);
        };
        let colors = all.get(start as usize..end as usize).unwrap_or_default();
        Ok(Some(MaskedColors { width: self.width, height: self.height, mask, colors }))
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

    /// Whether the masks or colours are read in place from a mapped file (the first
    /// [`append`](Self::append) copies them into memory).
    #[must_use]
    pub fn is_mapped(&self) -> bool {
        matches!(self.masks, Words::Mapped(..)) || matches!(self.colors, Colors::Mapped { .. })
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

    /// Encodes the view, its masks and colours borrowed (the largest part of a roadmap file).
    pub(super) fn encode<'a>(&'a self, e: &mut PieceEncoder<'a>) {
        e.small().u32(self.width);
        e.small().u32(self.height);
        e.u64s(self.masks.get());
        e.small().u64s(&self.color_offsets);
        e.bytes(self.colors.raw());
    }

    /// Reads one view of the `VIEW` section; with `mapped` (the file, the section's tag
    /// and where it starts in the file), the masks and colours stay in the file (masks
    /// copied only when not 8-byte aligned there). Also returns where the colours lie in
    /// the section.
    pub(super) fn decode(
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

    pub(super) fn encode(&self, e: &mut Encoder) {
        e.u64s(&self.offsets);
        e.u32s(&self.points.iter().map(|p| u32::from(p.link) | u32::from(p.visible) << 16).collect::<Vec<_>>());
        e.f32s(&self.points.iter().map(|p| p.u).collect::<Vec<_>>());
        e.f32s(&self.points.iter().map(|p| p.v).collect::<Vec<_>>());
    }

    pub(super) fn decode(d: &mut Decoder<'_>, n: usize) -> Result<Self, String> {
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
