//! Our area resize against the `fast_image_resize` crate: a hand-written kernel is kept
//! only where a benchmark shows the crate slower in a hot path.
//!
//! For each case (a camera size and the working size the preprocessing gives it), the time
//! per image of
//! - `vrm_core::preprocess::AreaResizer` (exact area average; one resizer, output and row
//!   buffer reused, as the preprocessor keeps them per thread), and `resize_area` (the
//!   same, its weights and output made per call), and
//! - `fast_image_resize` 6.2 with its box convolution (`ResizeAlg::Convolution(Box)`, the
//!   area average; one `Resizer` reused, the source borrowed, the destination reused),
//!
//! the best of 7 rounds over 200 images (one thread), and the largest per-channel difference
//! between the two outputs (ours is exact to rounding; the crate rounds its fixed-point
//! weights).
//!
//! `cargo bench -p vrm_core --bench resize_crates`. The figures are in docs/performance.md
//! ("Area resize against `fast_image_resize`"): ours is faster and exact on the native
//! integer factors; the crate is faster on fixed non-integer sizes but no area average
//! there, so vrm keeps its own kernel.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::time::Instant;

use fast_image_resize::images::{Image, ImageRef};
use fast_image_resize::{FilterType, PixelType, ResizeAlg, ResizeOptions, Resizer};
use vrm_core::features::hash::uniform;
use vrm_core::preprocess::{resize_area, AreaResizer, PreprocessConfig};
use vrm_core::RgbImage;

/// A tiled background with a few thick strokes over it (the kind of image the cameras give).
fn image(i: usize, w: u32, h: u32) -> RgbImage {
    let mut img = RgbImage::new(w, h);
    let tile = (w / 12).max(2);
    let strokes: Vec<[f32; 4]> = (0..3)
        .map(|s| {
            let u = |k: u64| uniform(7, (i * 3 + s) as u64, k) as f32;
            [u(0) * w as f32, u(1) * h as f32, u(2) * w as f32, u(3) * h as f32]
        })
        .collect();
    let r = 0.04 * w.max(h) as f32;
    for y in 0..h {
        for x in 0..w {
            let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
            let on = strokes.iter().any(|&[ax, ay, bx, by]| {
                let (dx, dy) = (bx - ax, by - ay);
                let t = (((px - ax) * dx + (py - ay) * dy) / (dx * dx + dy * dy).max(1e-6)).clamp(0.0, 1.0);
                (px - ax - t * dx).hypot(py - ay - t * dy) <= r
            });
            let c = if on {
                [210, 60, 40]
            } else if (x / tile + y / tile).is_multiple_of(2) {
                [90, 110, 95]
            } else {
                [150, 140, 120]
            };
            img.put(x, y, c);
        }
    }
    img
}

/// `(width, height)`, pixels.
type Size = (u32, u32);

/// Best seconds per image of `f` over 7 rounds of `images`.
fn best_per_image(images: &[RgbImage], mut f: impl FnMut(&RgbImage)) -> f64 {
    (0..7)
        .map(|_| {
            let t = Instant::now();
            for img in images {
                f(img);
            }
            t.elapsed().as_secs_f64() / images.len() as f64
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let native = PreprocessConfig::default();
    let cases: [(Size, Size, &str); 5] = [
        ((640, 480), native.working_size_for(640, 480), "640x480 camera, native (factor 5)"),
        ((1280, 720), native.working_size_for(1280, 720), "1280x720 camera, native (factor 10)"),
        ((256, 192), native.working_size_for(256, 192), "256x192 camera, native (factor 2)"),
        ((96, 96), (100, 100), "96x96 camera at a fixed 100x100 (the old default)"),
        ((128, 96), (100, 100), "128x96 camera at a fixed 100x100"),
    ];
    println!(
        "| case | ours, reused resizer (µs/image) | ours, resize_area per call | fast_image_resize box (µs/image) | ours / crate | largest difference |"
    );
    println!("|---|---|---|---|---|---|");
    for ((sw, sh), (ww, wh), what) in cases {
        let images: Vec<RgbImage> = (0..200).map(|i| image(i, sw, sh)).collect();
        let ours_call_t = best_per_image(&images, |img| {
            std::hint::black_box(resize_area(img, ww, wh));
        });
        let ours_resizer = AreaResizer::new(sw, sh, ww, wh);
        let (mut ours_out, mut row) = (RgbImage::new(ww, wh), Vec::new());
        let ours_t = best_per_image(&images, |img| {
            ours_resizer.resize_into(img, &mut ours_out, &mut row);
            std::hint::black_box(ours_out.as_raw());
        });
        let mut resizer = Resizer::new();
        let options = ResizeOptions::new().resize_alg(ResizeAlg::Convolution(FilterType::Box));
        let mut dst = Image::new(ww, wh, PixelType::U8x3);
        let theirs_t = best_per_image(&images, |img| {
            let src = ImageRef::new(sw, sh, img.as_raw(), PixelType::U8x3).unwrap();
            resizer.resize(&src, &mut dst, &options).unwrap();
            std::hint::black_box(dst.buffer());
        });
        let mut diff = 0u8;
        for img in images.iter().take(20) {
            let ours = resize_area(img, ww, wh);
            let src = ImageRef::new(sw, sh, img.as_raw(), PixelType::U8x3).unwrap();
            resizer.resize(&src, &mut dst, &options).unwrap();
            for (a, b) in ours.as_raw().iter().zip(dst.buffer()) {
                diff = diff.max(a.abs_diff(*b));
            }
        }
        println!(
            "| {what} → {ww}x{wh} | {:.1} | {:.1} | {:.1} | {:.2} | {diff} |",
            ours_t * 1e6,
            ours_call_t * 1e6,
            theirs_t * 1e6,
            ours_t / theirs_t.max(1e-12),
        );
    }
}
