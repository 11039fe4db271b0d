//! Link segmentation by configured link colours: one mask per link.
//!
//! Each foreground pixel is assigned to the configured link colour nearest to it in
//! Euclidean RGB distance, provided that distance is at most the tolerance; otherwise
//! (shading far from every link colour, blended colours at link boundaries after
//! downscaling) it stays unassigned. Ties go to the link listed first. Link masks are
//! therefore disjoint subsets of the foreground mask. No clean-up is applied to them.

use serde::{Deserialize, Serialize};

use super::PreprocessError;
use crate::image::RgbImage;
use crate::mask::BitMask;

/// A robot link and the colour it shows in the images.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkColor {
    /// Link name, e.g. the URDF link name.
    pub name: String,
    /// The link's colour.
    pub rgb: [u8; 3],
}

/// One mask per entry of `links` (same order): the pixels of `mask` whose colour in
/// `image` is nearest to that link's colour, within `tolerance` (Euclidean, inclusive).
/// `image` and `mask` must have the same size.
pub fn segment_links(
    image: &RgbImage,
    mask: &BitMask,
    links: &[LinkColor],
    tolerance: u16,
) -> Result<Vec<BitMask>, PreprocessError> {
    let (w, h) = (image.width(), image.height());
    if mask.width() != w || mask.height() != h {
        return Err(PreprocessError::ImageSize {
            expected_width: w,
            expected_height: h,
            width: mask.width(),
            height: mask.height(),
        });
    }
    let wpr = mask.words_per_row() as usize;
    let mut words = vec![vec![0u64; wpr * h as usize]; links.len()];
    if links.is_empty() || w == 0 {
        return Ok(links.iter().map(|_| BitMask::new(w, h)).collect());
    }
    let tol2 = u32::from(tolerance) * u32::from(tolerance);
    let raw = image.as_raw();
    let row_len = w as usize * 3;
    for y in 0..h as usize {
        let row = &raw[y * row_len..(y + 1) * row_len];
        for (wi, &word) in mask.row(y as u32).iter().enumerate() {
            let mut bits = word;
            while bits != 0 {
                let bit = bits.trailing_zeros();
                bits &= bits - 1;
                let x = wi * 64 + bit as usize;
                let p = &row[x * 3..x * 3 + 3];
                let mut best: Option<(usize, u32)> = None;
                for (li, link) in links.iter().enumerate() {
                    let d: u32 = p
                        .iter()
                        .zip(link.rgb)
                        .map(|(&a, b)| {
                            let d = u32::from(a.abs_diff(b));
                            d * d
                        })
                        .sum();
                    if d <= tol2 && best.is_none_or(|(_, bd)| d < bd) {
                        best = Some((li, d));
                    }
                }
                if let Some((li, _)) = best {
                    words[li][y * wpr + wi] |= 1 << bit;
                }
            }
        }
    }
    Ok(words
        .into_iter()
        .map(|ws| {
            // Filled in place: the words were laid out for exactly this size.
            let mut mask = BitMask::new(w, h);
            mask.words_mut().copy_from_slice(&ws);
            mask
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preprocess::mask::tests::{add_noise, textured, XorShift};
    use crate::preprocess::mask::{foreground_mask, ForegroundOptions, ForegroundScratch};

    fn links() -> Vec<LinkColor> {
        vec![
            LinkColor { name: "upper".into(), rgb: [220, 40, 30] },
            LinkColor { name: "fore".into(), rgb: [30, 60, 230] },
        ]
    }

    #[test]
    fn two_links_give_the_drawn_shapes() {
        let bg = textured(100, 100);
        let upper = BitMask::from_fn(100, 100, |x, y| (10..60).contains(&x) && (45..55).contains(&y));
        let fore = BitMask::from_fn(100, 100, |x, y| {
            let (dx, dy) = (f64::from(x) - 70.0, f64::from(y) - 40.0);
            dx * dx + dy * dy <= 144.0 && !upper.get(x, y)
        });
        let mut img = bg.clone();
        for y in 0..100 {
            for x in 0..100 {
                if upper.get(x, y) {
                    img.put(x, y, [220, 40, 30]);
                } else if fore.get(x, y) {
                    img.put(x, y, [30, 60, 230]);
                }
            }
        }
        let mut noisy = img.clone();
        add_noise(&mut noisy, 3.0, &mut XorShift(7));
        for frame in [&img, &noisy] {
            let mask =
                foreground_mask(frame, &bg, &ForegroundOptions::default(), &mut ForegroundScratch::default()).unwrap();
            let mut both = upper.clone();
            both.union_with(&fore);
            assert_eq!(mask, both);
            let parts = segment_links(frame, &mask, &links(), 60).unwrap();
            assert_eq!(parts.len(), 2);
            assert_eq!(parts[0], upper);
            assert_eq!(parts[1], fore);
        }
    }

    #[test]
    fn nearest_within_tolerance_else_unassigned() {
        let mut img = RgbImage::new(4, 1);
        img.put(0, 0, [200, 40, 30]); // 20 from upper
        img.put(1, 0, [125, 50, 130]); // between both, far from each
        img.put(2, 0, [30, 60, 200]); // 30 from fore
        img.put(3, 0, [30, 60, 230]); // fore, but not in the mask
        let mask = BitMask::from_fn(4, 1, |x, _| x < 3);
        let parts = segment_links(&img, &mask, &links(), 30).unwrap();
        assert_eq!(parts[0], BitMask::from_fn(4, 1, |x, _| x == 0));
        assert_eq!(parts[1], BitMask::from_fn(4, 1, |x, _| x == 2));
        let tight = segment_links(&img, &mask, &links(), 29).unwrap();
        assert_eq!(tight[1].count(), 0);
        assert!(segment_links(&img, &BitMask::new(4, 2), &links(), 30).is_err());
        assert!(segment_links(&img, &mask, &[], 30).unwrap().is_empty());
    }
}
