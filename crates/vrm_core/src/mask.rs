//! Bit-packed binary masks: the robot's foreground in one view, or an obstacle.

use serde::{Deserialize, Serialize};

/// A binary image packed into `u64` words, row-major; each row starts on a word boundary
/// (`words_per_row = ceil(width / 64)`), bit `x % 64` of word `x / 64` is column `x`.
///
/// Row alignment makes "does this node overlap the obstacle" a word-wise AND restricted
/// to the obstacle's bounding rows and word columns.
#[derive(Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct BitMask {
    width: u32,
    height: u32,
    words_per_row: u32,
    words: Vec<u64>,
}

impl std::fmt::Debug for BitMask {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BitMask")
            .field("width", &self.width)
            .field("height", &self.height)
            .field("count", &self.count())
            .finish()
    }
}

impl BitMask {
    /// An empty (all false) mask.
    #[must_use]
    pub fn new(width: u32, height: u32) -> Self {
        let words_per_row = width.div_ceil(64);
        Self { width, height, words_per_row, words: vec![0; words_per_row as usize * height as usize] }
    }

    /// Builds a mask from a predicate over `(x, y)`.
    pub fn from_fn(width: u32, height: u32, mut f: impl FnMut(u32, u32) -> bool) -> Self {
        let mut mask = Self::new(width, height);
        for y in 0..height {
            for x in 0..width {
                if f(x, y) {
                    mask.set(x, y, true);
                }
            }
        }
        mask
    }

    /// Width in pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Words per row (`ceil(width / 64)`).
    #[must_use]
    pub fn words_per_row(&self) -> u32 {
        self.words_per_row
    }

    /// The packed words, row-major.
    #[must_use]
    pub fn words(&self) -> &[u64] {
        &self.words
    }

    /// The words of row `y`.
    #[must_use]
    pub fn row(&self, y: u32) -> &[u64] {
        let w = self.words_per_row as usize;
        let start = y as usize * w;
        &self.words[start..start + w]
    }

    /// Rebuilds a mask from its words; `None` when the word count does not fit the size
    /// or bits beyond `width` are set.
    #[must_use]
    pub fn from_words(width: u32, height: u32, words: Vec<u64>) -> Option<Self> {
        let words_per_row = width.div_ceil(64);
        if words.len() != words_per_row as usize * height as usize {
            return None;
        }
        let mask = Self { width, height, words_per_row, words };
        let tail = width % 64;
        if tail != 0 && height > 0 {
            let bad = !((1u64 << tail) - 1);
            if (0..height).any(|y| mask.row(y)[words_per_row as usize - 1] & bad != 0) {
                return None;
            }
        }
        Some(mask)
    }

    /// The bit at `(x, y)`; false outside the mask.
    #[must_use]
    pub fn get(&self, x: u32, y: u32) -> bool {
        if x >= self.width || y >= self.height {
            return false;
        }
        let word = self.words[y as usize * self.words_per_row as usize + (x / 64) as usize];
        word >> (x % 64) & 1 == 1
    }

    /// Sets the bit at `(x, y)`; ignored outside the mask.
    pub fn set(&mut self, x: u32, y: u32, value: bool) {
        if x >= self.width || y >= self.height {
            return;
        }
        let word = &mut self.words[y as usize * self.words_per_row as usize + (x / 64) as usize];
        if value {
            *word |= 1 << (x % 64);
        } else {
            *word &= !(1 << (x % 64));
        }
    }

    /// Number of set bits.
    #[must_use]
    pub fn count(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// True when no bit is set.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.words.iter().all(|&w| w == 0)
    }

    /// True when the two masks share a set bit. Masks of different sizes never overlap.
    #[must_use]
    pub fn overlaps(&self, other: &Self) -> bool {
        self.same_size(other) && self.words.iter().zip(&other.words).any(|(a, b)| a & b != 0)
    }

    /// Number of bits set in both masks (0 for masks of different sizes).
    #[must_use]
    pub fn intersection_count(&self, other: &Self) -> usize {
        if !self.same_size(other) {
            return 0;
        }
        self.words.iter().zip(&other.words).map(|(a, b)| (a & b).count_ones() as usize).sum()
    }

    /// Number of bits set in either mask (0 for masks of different sizes).
    #[must_use]
    pub fn union_count(&self, other: &Self) -> usize {
        if !self.same_size(other) {
            return 0;
        }
        self.words.iter().zip(&other.words).map(|(a, b)| (a | b).count_ones() as usize).sum()
    }

    /// Intersection over union; 1.0 for two empty masks, 0.0 for different sizes.
    #[must_use]
    pub fn iou(&self, other: &Self) -> f64 {
        if !self.same_size(other) {
            return 0.0;
        }
        let union = self.union_count(other);
        if union == 0 {
            return 1.0;
        }
        self.intersection_count(other) as f64 / union as f64
    }

    /// The words, row-major, for code in this crate that fills a mask of the right size
    /// in place (so that no fallible construction can stand in an empty mask).
    pub(crate) fn words_mut(&mut self) -> &mut [u64] {
        &mut self.words
    }

    /// Sets this mask to `a | b`, two word slices of this mask's size. Fails (mask
    /// unchanged) when a slice has another length.
    pub fn set_union_of_words(&mut self, a: &[u64], b: &[u64]) -> Result<(), MaskWordsError> {
        if a.len() != self.words.len() || b.len() != self.words.len() {
            return Err(MaskWordsError { expected: self.words.len(), actual: a.len().max(b.len()) });
        }
        for ((w, x), y) in self.words.iter_mut().zip(a).zip(b) {
            *w = x | y;
        }
        Ok(())
    }

    /// ORs `words` (a word slice of this mask's size) into this mask. Fails (mask
    /// unchanged) when the slice has another length.
    pub fn or_words(&mut self, words: &[u64]) -> Result<(), MaskWordsError> {
        if words.len() != self.words.len() {
            return Err(MaskWordsError { expected: self.words.len(), actual: words.len() });
        }
        for (w, x) in self.words.iter_mut().zip(words) {
            *w |= x;
        }
        Ok(())
    }

    /// Sets every bit that is set in `other` (no-op for different sizes).
    pub fn union_with(&mut self, other: &Self) {
        if self.same_size(other) {
            for (a, b) in self.words.iter_mut().zip(&other.words) {
                *a |= b;
            }
        }
    }

    /// The smallest `(x0, y0, x1, y1)` (inclusive) containing every set bit, or `None`.
    #[must_use]
    pub fn bounding_box(&self) -> Option<(u32, u32, u32, u32)> {
        let mut bbox: Option<(u32, u32, u32, u32)> = None;
        for y in 0..self.height {
            for (wi, &word) in self.row(y).iter().enumerate() {
                if word == 0 {
                    continue;
                }
                let base = wi as u32 * 64;
                let lo = base + word.trailing_zeros();
                let hi = base + 63 - word.leading_zeros();
                bbox = Some(match bbox {
                    None => (lo, y, hi, y),
                    Some((x0, y0, x1, _)) => (x0.min(lo), y0, x1.max(hi), y),
                });
            }
        }
        bbox
    }

    /// The mask grown by `r` pixels in every direction (a `(2r+1)²` square): the set of
    /// pixels within Chebyshev distance `r` of a set pixel. Obstacle masks are grown so
    /// that contact closer than the pixel grid can resolve still shows as overlap.
    #[must_use]
    pub fn dilated(&self, r: u32) -> Self {
        if r == 0 || self.is_empty() {
            return self.clone();
        }
        // Horizontal pass on each row's bits, then vertical pass over rows.
        let mut horizontal = Self::new(self.width, self.height);
        for y in 0..self.height {
            for x in 0..self.width {
                if self.get(x, y) {
                    let x0 = x.saturating_sub(r);
                    let x1 = (x + r).min(self.width - 1);
                    for xx in x0..=x1 {
                        horizontal.set(xx, y, true);
                    }
                }
            }
        }
        let mut out = Self::new(self.width, self.height);
        let w = self.words_per_row as usize;
        for y in 0..self.height {
            let y0 = y.saturating_sub(r);
            let y1 = (y + r).min(self.height - 1);
            for yy in y0..=y1 {
                let src = yy as usize * w;
                let dst = y as usize * w;
                for i in 0..w {
                    out.words[dst + i] |= horizontal.words[src + i];
                }
            }
        }
        out
    }

    fn same_size(&self, other: &Self) -> bool {
        self.width == other.width && self.height == other.height
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_get_count_across_word_boundary() {
        let mut m = BitMask::new(100, 3);
        assert_eq!(m.words_per_row(), 2);
        m.set(63, 0, true);
        m.set(64, 0, true);
        m.set(99, 2, true);
        assert!(m.get(63, 0) && m.get(64, 0) && m.get(99, 2));
        assert!(!m.get(62, 0));
        assert_eq!(m.count(), 3);
        assert_eq!(m.bounding_box(), Some((63, 0, 99, 2)));
        m.set(64, 0, false);
        assert_eq!(m.count(), 2);
    }

    #[test]
    fn overlap_and_iou_by_hand() {
        let a = BitMask::from_fn(10, 10, |x, _| x < 5); // 50 bits
        let b = BitMask::from_fn(10, 10, |x, _| x >= 3); // 70 bits
        assert!(a.overlaps(&b));
        assert_eq!(a.intersection_count(&b), 20);
        assert_eq!(a.union_count(&b), 100);
        assert!((a.iou(&b) - 0.2).abs() < 1e-12);
        let c = BitMask::from_fn(10, 10, |x, _| x >= 5);
        assert!(!a.overlaps(&c));
        assert!(!a.overlaps(&BitMask::new(11, 10)));
    }

    #[test]
    fn dilation_by_hand() {
        let mut m = BitMask::new(70, 5);
        m.set(0, 0, true);
        m.set(65, 2, true);
        let d = m.dilated(1);
        // (0,0) grows to its 2x2 corner, (65,2) to a 3x3 square across the word boundary.
        assert_eq!(d.count(), 4 + 9);
        assert!(d.get(1, 1) && !d.get(2, 0) && d.get(64, 1) && d.get(66, 3) && !d.get(67, 2));
        assert_eq!(m.dilated(0), m);
        let big = m.dilated(100);
        assert_eq!(big.count(), 70 * 5);
    }

    #[test]
    fn from_words_rejects_bad_input() {
        let m = BitMask::from_fn(70, 2, |x, y| (x + y) % 3 == 0);
        let again = BitMask::from_words(70, 2, m.words().to_vec()).unwrap();
        assert_eq!(again, m);
        assert!(BitMask::from_words(70, 2, vec![0; 3]).is_none());
        let mut words = vec![0; 4];
        words[1] = 1 << 10; // column 74 of a 70-wide mask
        assert!(BitMask::from_words(70, 2, words).is_none());
    }
}

/// A word slice does not have the length of the mask it is combined with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("mask words: {actual} words given, the mask has {expected}")]
pub struct MaskWordsError {
    /// The mask's word count.
    pub expected: usize,
    /// The slice's length.
    pub actual: usize,
}
