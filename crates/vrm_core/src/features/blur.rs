//! Smooth image vectors: foregrounds blurred by a Gaussian and sampled on a grid of the
//! blur's own scale.
//!
//! Images of a moving silhouette are not a differentiable function of the joints (an
//! edge crossing a pixel changes it by a step; the L2 distance grows as the square root
//! of the motion, Donoho & Grimes 2005), so neither a local PCA (the intrinsic dimension,
//! [`crate::dimension`]) nor an affine chart (visual IK, [`crate::ik`]) sees a tangent
//! plane in raw or block-averaged pixels. Blurred by a Gaussian of a few pixels, the
//! images are smooth at the scale of the roadmap's sample spacing. Sampling the blurred
//! image every `σ` pixels keeps what the blur left (a Gaussian of width `σ` passes little
//! above `1 / (2σ)` cycles a pixel) at `1 / σ²` of the pixels.

use crate::image::RgbImage;

/// The Gaussian blur of `image` (σ = `sigma` pixels, borders extended) sampled at the
/// pixels `(s/2 + i s, s/2 + j s)`, `s = max(1, round(sigma))`: row-major, RGB
/// interleaved, `0..=255`. Only the sampled rows and columns are computed.
#[must_use]
pub fn blurred_samples(image: &RgbImage, sigma: f64) -> Vec<f32> {
    let (w, h) = (image.width() as usize, image.height() as usize);
    if w == 0 || h == 0 {
        return Vec::new();
    }
    let sigma = if sigma.is_finite() { sigma.max(0.0) } else { 0.0 };
    let step = (sigma.round() as usize).max(1);
    let radius = (3.0 * sigma).ceil() as usize;
    let kernel: Vec<f32> = if sigma > 0.0 {
        let k: Vec<f64> = (0..=2 * radius)
            .map(|i| {
                let d = i as f64 - radius as f64;
                (-(d * d) / (2.0 * sigma * sigma)).exp()
            })
            .collect();
        let total: f64 = k.iter().sum();
        k.iter().map(|v| (v / total) as f32).collect()
    } else {
        vec![1.0]
    };
    let xs: Vec<usize> = (step / 2..w).step_by(step).collect();
    let ys: Vec<usize> = (step / 2..h).step_by(step).collect();
    // One line (a row, or a column of the first pass), extended at both ends by the
    // border values, convolved at the sampled positions.
    let mut padded = vec![0.0f32; w.max(h) + 2 * radius];
    let mut convolve = |line: &mut dyn Iterator<Item = f32>, len: usize, at: &[usize], out: &mut Vec<f32>| {
        for (i, v) in line.enumerate() {
            padded[radius + i] = v;
        }
        let (first, last) = (padded[radius], padded[radius + len - 1]);
        padded[..radius].fill(first);
        padded[radius + len..len + 2 * radius].fill(last);
        for &p in at {
            out.push(padded[p..p + kernel.len()].iter().zip(&kernel).map(|(a, b)| a * b).sum());
        }
    };
    let raw = image.as_raw();
    let mut out = vec![0.0f32; ys.len() * xs.len() * 3];
    let mut rows = Vec::with_capacity(h * xs.len());
    let mut column = Vec::with_capacity(ys.len());
    for c in 0..3 {
        // The first pass along every row, at the sampled columns: `rows[y * xs + xi]`.
        rows.clear();
        for y in 0..h {
            convolve(
                &mut raw[y * w * 3..(y + 1) * w * 3].iter().skip(c).step_by(3).map(|&v| f32::from(v)),
                w,
                &xs,
                &mut rows,
            );
        }
        // The second pass down each sampled column, at the sampled rows.
        for xi in 0..xs.len() {
            column.clear();
            convolve(&mut (0..h).map(|y| rows[y * xs.len() + xi]), h, &ys, &mut column);
            for (yi, v) in column.iter().enumerate() {
                out[(yi * xs.len() + xi) * 3 + c] = *v;
            }
        }
    }
    out
}

/// The blurred vector of a frame set's foregrounds: each view blurred with σ = `fraction`
/// of its longer side ([`blurred_samples`]), the views concatenated in order.
#[must_use]
pub fn blurred_vector(foregrounds: &[RgbImage], fraction: f64) -> Vec<f32> {
    foregrounds.iter().flat_map(|im| blurred_samples(im, fraction * f64::from(im.width().max(im.height())))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: u32, h: u32, f: impl Fn(u32, u32, usize) -> u8) -> RgbImage {
        let mut data = Vec::with_capacity((w * h * 3) as usize);
        for y in 0..h {
            for x in 0..w {
                for c in 0..3 {
                    data.push(f(x, y, c));
                }
            }
        }
        RgbImage::from_raw(w, h, data).unwrap()
    }

    #[test]
    fn blurred_samples_agree_with_a_direct_two_dimensional_gaussian() {
        let im = image(23, 17, |x, y, c| ((x * 37 + y * 11 + c as u32 * 101) % 256) as u8);
        for sigma in [0.0, 1.0, 2.6, 4.0] {
            let got = blurred_samples(&im, sigma);
            let step = (sigma.round() as u32).max(1);
            let r = (3.0 * sigma).ceil() as i64;
            let g = |d: i64| {
                if sigma > 0.0 {
                    (-(d * d) as f64 / (2.0 * sigma * sigma)).exp()
                } else {
                    f64::from(u8::from(d == 0))
                }
            };
            let norm: f64 = (-r..=r).map(g).sum::<f64>().powi(2);
            let mut want = Vec::new();
            for y in (step / 2..17).step_by(step as usize) {
                for x in (step / 2..23).step_by(step as usize) {
                    for c in 0..3 {
                        let mut acc = 0.0;
                        for dy in -r..=r {
                            for dx in -r..=r {
                                let xx = (i64::from(x) + dx).clamp(0, 22) as u32;
                                let yy = (i64::from(y) + dy).clamp(0, 16) as u32;
                                acc += g(dx) * g(dy) * f64::from(im.get(xx, yy).unwrap()[c]);
                            }
                        }
                        want.push(acc / norm);
                    }
                }
            }
            assert_eq!(got.len(), want.len(), "sigma {sigma}");
            for (a, b) in got.iter().zip(&want) {
                assert!((f64::from(*a) - b).abs() < 1e-3, "sigma {sigma}: {a} against {b}");
            }
        }
        // A constant image stays constant; an empty one has no samples.
        let flat = blurred_samples(&image(9, 9, |_, _, _| 77), 2.0);
        assert_eq!(flat.len(), 4 * 4 * 3, "samples at 1, 3, 5, 7 of 9");
        assert!(flat.iter().all(|v| (v - 77.0).abs() < 1e-3), "{flat:?}");
        assert!(blurred_samples(&image(0, 0, |_, _, _| 0), 2.0).is_empty());
    }

    #[test]
    fn blurred_vectors_scale_the_blur_with_each_view() {
        let small = image(20, 10, |x, _, _| if x < 10 { 200 } else { 0 });
        let large = image(40, 20, |x, _, _| if x < 20 { 200 } else { 0 });
        // σ = 0.1 of the long side: 2 px and 4 px, sampled every 2 and 4 px: 10×5 and 10×5.
        let v = blurred_vector(&[small.clone(), large.clone()], 0.1);
        assert_eq!(v.len(), 2 * 10 * 5 * 3);
        assert_eq!(&v[..150], blurred_samples(&small, 2.0).as_slice());
        assert_eq!(&v[150..], blurred_samples(&large, 4.0).as_slice());
    }
}
