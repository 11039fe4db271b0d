//! Static background textures, one per camera.
//!
//! The textures are piecewise constant: square tiles (or stripes) of muted palette
//! colours, some tiles split into two vertical halves. Every row of a tile is identical
//! and every run inside a tile is uniform, so PNG's Up/Sub filters turn nearly everything
//! into zeros and a 100×100 frame compresses to a few hundred bytes, while background
//! subtraction still has to deal with a non-uniform background. Palette colours are kept
//! far (L1 distance ≥ 90) from every robot and obstacle colour.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vrm_core::RgbImage;

use crate::math::mix_seed;
use crate::scenario::{BackgroundKind, BackgroundSpec};

fn l1(a: [u8; 3], b: [u8; 3]) -> u32 {
    a.iter().zip(&b).map(|(x, y)| u32::from(x.abs_diff(*y))).sum()
}

/// The palette of a camera's background: muted colours far from `avoid`.
#[must_use]
pub fn palette(spec: &BackgroundSpec, camera: usize, avoid: &[[u8; 3]]) -> Vec<[u8; 3]> {
    let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(spec.seed, camera as u64 + 1));
    let mut out: Vec<[u8; 3]> = Vec::with_capacity(spec.palette_size);
    let mut attempts = 0;
    while out.len() < spec.palette_size {
        attempts += 1;
        let g: i32 = rng.random_range(75..=185);
        let mut c = [0u8; 3];
        for ch in &mut c {
            *ch = (g + rng.random_range(-18..=18)).clamp(0, 255) as u8;
        }
        let far_from_robot = avoid.iter().all(|a| l1(*a, c) >= 90);
        let distinct = out.iter().all(|o| l1(*o, c) >= 24);
        if (far_from_robot && distinct) || attempts > 10_000 {
            out.push(c);
        }
    }
    out
}

/// Renders the background of camera number `camera` at `width × height`.
#[must_use]
pub fn background(spec: &BackgroundSpec, camera: usize, width: u32, height: u32, avoid: &[[u8; 3]]) -> RgbImage {
    if spec.kind == BackgroundKind::Flat {
        return RgbImage::filled(width, height, spec.color);
    }
    let pal = palette(spec, camera, avoid);
    let tile = spec.tile_px.max(1);
    let seed = mix_seed(spec.seed, 0xB6_u64 + camera as u64);
    let pick = |tx: u32, ty: u32, salt: u64| -> [u8; 3] {
        let h = mix_seed(seed, (u64::from(tx) << 32 | u64::from(ty)) ^ salt.rotate_left(17));
        pal[(h % pal.len() as u64) as usize]
    };
    let mut img = RgbImage::new(width, height);
    let w = width as usize;
    let data = img.as_raw_mut();
    for y in 0..height {
        let ty = y / tile;
        let row = &mut data[y as usize * w * 3..(y as usize + 1) * w * 3];
        for x in 0..width {
            let tx = x / tile;
            let c = match spec.kind {
                BackgroundKind::Stripes => pick(tx, 0, 0),
                _ => {
                    let split = mix_seed(seed, u64::from(tx) * 7919 + u64::from(ty) * 104_729).is_multiple_of(3);
                    if split && x % tile >= tile / 2 {
                        pick(tx, ty, 1)
                    } else {
                        pick(tx, ty, 0)
                    }
                }
            };
            row[x as usize * 3..x as usize * 3 + 3].copy_from_slice(&c);
        }
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_are_textured_deterministic_and_far_from_robot() {
        let spec = BackgroundSpec::default();
        let avoid = [[220, 50, 50], [40, 90, 220]];
        let a = background(&spec, 0, 100, 100, &avoid);
        let b = background(&spec, 0, 100, 100, &avoid);
        assert_eq!(a, b);
        let c = background(&spec, 1, 100, 100, &avoid);
        assert_ne!(a, c, "each camera has its own texture");
        let mut colors = std::collections::HashSet::new();
        for y in 0..100 {
            for x in 0..100 {
                let p = a.get(x, y).unwrap();
                assert!(avoid.iter().all(|r| l1(*r, p) >= 90));
                colors.insert(p);
            }
        }
        assert!(colors.len() >= 3, "not a flat background: {colors:?}");
        // Rows inside a tile are identical (PNG friendliness).
        let raw = a.as_raw();
        assert_eq!(raw[0..300], raw[300..600]);
    }
}
