//! Background models per camera: given images of the empty scene, or estimated as the
//! per-pixel, per-channel median over a bounded, deterministic sample of frames.
//!
//! # Sampling
//! [`BackgroundEstimator`] keeps at most `max_samples` frames with a *doubling stride*:
//! it keeps every frame until the buffer is full, then drops every other kept frame and
//! keeps every 2nd frame from then on, then every 4th, ... At any time the kept frames are
//! exactly the pushed frames whose index is a multiple of the current stride, so the sample
//! spans the whole stream seen so far (not only its beginning), is deterministic, and needs
//! no knowledge of the stream length.
//!
//! # Median
//! The estimate is the lower median (element `(n - 1) / 2` of the sorted values) of each
//! channel of each pixel over the kept frames, so it is always a value that was observed.
//! A pixel covered by the robot in fewer than half of the kept frames gets its exact
//! background value. When the link colours are known,
//! [`BackgroundEstimator::finish_excluding`] takes each pixel's median only over the
//! frames where it is not robot-coloured, which also recovers pixels the robot covers in
//! most frames. Pixels the robot covers in *every* kept frame (a static base) have no
//! observable background: they are recorded in the model's *always-robot* mask
//! ([`BackgroundModel::always_robot`]), and the [`Preprocessor`](super::Preprocessor)
//! decides them by link colour instead (list static parts' colours among the link
//! colours for that). Without link colours such pixels become background and are missing
//! from every mask (they carry no configuration information, but the mask is then not
//! the whole robot).
//!
//! Memory is `max_samples × width × height × 3` bytes (the kept frames themselves; 3.8 MB
//! for the default 128 samples at 100×100), which is less than per-pixel 256-bin
//! histograms (15 MB at 100×100 with `u16` counts) and, unlike histograms, lets the
//! stride doubling forget samples. Push frames at the working resolution
//! ([`BackgroundSetEstimator`] resizes for you).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::resize::{resize_area, resize_mask, MaskResize};
use super::{PreprocessError, WorkingSize};
use crate::frame::FrameSet;
use crate::image::RgbImage;
use crate::mask::BitMask;

/// Default bound on the frames a [`BackgroundEstimator`] keeps.
pub const DEFAULT_MAX_SAMPLES: usize = 128;

/// The empty scene as one camera sees it.
///
/// `image` may be at any resolution (the [`Preprocessor`](super::Preprocessor) resizes it
/// to the working resolution once); `source_width × source_height` is the size of the
/// camera images it was made from, which every processed view of that camera must have.
///
/// An estimated model may also carry an *always-robot* mask (same size as `image`): the
/// pixels that showed a link colour in every sampled frame, where the true background
/// was never seen (see [`BackgroundEstimator::always_robot`]). The
/// [`Preprocessor`](super::Preprocessor) decides those pixels by link colour instead of
/// by background difference, and never reports them as obstacle.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct BackgroundModel {
    image: RgbImage,
    source_width: u32,
    source_height: u32,
    #[serde(default)]
    always_robot: Option<BitMask>,
}

impl BackgroundModel {
    /// A model from one image of the empty scene, taken at the camera's resolution.
    #[must_use]
    pub fn from_image(image: RgbImage) -> Self {
        let (source_width, source_height) = (image.width(), image.height());
        Self { image, source_width, source_height, always_robot: None }
    }

    /// A model whose image was already resized (e.g. to the working resolution) from
    /// camera images of `source_width × source_height`.
    #[must_use]
    pub fn from_parts(image: RgbImage, source_width: u32, source_height: u32) -> Self {
        Self { image, source_width, source_height, always_robot: None }
    }

    /// The per-pixel, per-channel lower median of several images of the empty scene
    /// (all of one size); `None` for an empty slice, an error when sizes differ.
    pub fn median_of(images: &[RgbImage]) -> Result<Option<Self>, PreprocessError> {
        let mut est = BackgroundEstimator::new(images.len().max(2));
        for image in images {
            est.push(image)?;
        }
        Ok(est.finish().map(Self::from_image))
    }

    /// The per-pixel, per-channel mean (rounded to nearest) of several images of the
    /// empty scene (all of one size); `None` for an empty slice, an error when sizes differ.
    pub fn mean_of(images: &[RgbImage]) -> Result<Option<Self>, PreprocessError> {
        let Some(first) = images.first() else {
            return Ok(None);
        };
        let mut sum = vec![0u64; first.as_raw().len()];
        for image in images {
            check_size(first, image)?;
            for (s, &v) in sum.iter_mut().zip(image.as_raw()) {
                *s += u64::from(v);
            }
        }
        let n = images.len() as u64;
        let data = sum.iter().map(|&s| ((s + n / 2) / n) as u8).collect();
        let image = RgbImage::from_raw(first.width(), first.height(), data)
            .unwrap_or_else(|_| RgbImage::new(first.width(), first.height()));
        Ok(Some(Self::from_image(image)))
    }

    /// The background image (at whatever resolution it was given).
    #[must_use]
    pub fn image(&self) -> &RgbImage {
        &self.image
    }

    /// `(width, height)` of the camera images the model was made from.
    #[must_use]
    pub fn source_size(&self) -> (u32, u32) {
        (self.source_width, self.source_height)
    }

    /// The same model with its image resized to `width × height` by area averaging.
    #[must_use]
    pub fn resized(&self, width: u32, height: u32) -> Self {
        Self {
            image: resize_area(&self.image, width, height),
            source_width: self.source_width,
            source_height: self.source_height,
            always_robot: self.always_robot.as_ref().map(|m| resize_mask(m, width, height, MaskResize::Majority)),
        }
    }

    /// The same model with an always-robot mask (ignored unless its size is the image's;
    /// an empty mask is dropped).
    #[must_use]
    pub fn with_always_robot(mut self, mask: BitMask) -> Self {
        let fits = mask.width() == self.image.width() && mask.height() == self.image.height();
        self.always_robot = (fits && !mask.is_empty()).then_some(mask);
        self
    }

    /// Pixels where the true background was never seen (robot-coloured in every sample).
    #[must_use]
    pub fn always_robot(&self) -> Option<&BitMask> {
        self.always_robot.as_ref()
    }
}

fn check_size(expected: &RgbImage, actual: &RgbImage) -> Result<(), PreprocessError> {
    if expected.width() != actual.width() || expected.height() != actual.height() {
        return Err(PreprocessError::ImageSize {
            expected_width: expected.width(),
            expected_height: expected.height(),
            width: actual.width(),
            height: actual.height(),
        });
    }
    Ok(())
}

/// Background models keyed by camera name.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct BackgroundSet {
    models: BTreeMap<String, BackgroundModel>,
}

impl BackgroundSet {
    /// An empty set.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds or replaces the model of `camera`.
    pub fn insert(&mut self, camera: impl Into<String>, model: BackgroundModel) {
        self.models.insert(camera.into(), model);
    }

    /// The same set with `camera`'s model added or replaced.
    #[must_use]
    pub fn with(mut self, camera: impl Into<String>, model: BackgroundModel) -> Self {
        self.insert(camera, model);
        self
    }

    /// The model of `camera`.
    #[must_use]
    pub fn get(&self, camera: &str) -> Option<&BackgroundModel> {
        self.models.get(camera)
    }

    /// Camera names, sorted.
    pub fn cameras(&self) -> impl Iterator<Item = &str> {
        self.models.keys().map(String::as_str)
    }

    /// `(camera, model)` pairs, sorted by camera.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &BackgroundModel)> {
        self.models.iter().map(|(k, v)| (k.as_str(), v))
    }

    /// Number of cameras.
    #[must_use]
    pub fn len(&self) -> usize {
        self.models.len()
    }

    /// True when no camera has a model.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.models.is_empty()
    }
}

/// Streaming per-pixel median of a bounded, deterministic sample of frames of one size
/// (see the module docs for the sampling rule).
#[derive(Clone, Debug)]
pub struct BackgroundEstimator {
    max_samples: usize,
    stride: u64,
    pushed: u64,
    width: u32,
    height: u32,
    /// Kept frames, packed RGB, one after the other.
    samples: Vec<u8>,
}

impl BackgroundEstimator {
    /// An estimator keeping at most `max_samples` frames (at least 2).
    #[must_use]
    pub fn new(max_samples: usize) -> Self {
        Self { max_samples: max_samples.max(2), stride: 1, pushed: 0, width: 0, height: 0, samples: Vec::new() }
    }

    /// Offers one frame. Fails (and ignores the frame) when its size differs from the
    /// first frame's.
    pub fn push(&mut self, image: &RgbImage) -> Result<(), PreprocessError> {
        if self.pushed == 0 {
            self.width = image.width();
            self.height = image.height();
        } else if image.width() != self.width || image.height() != self.height {
            return Err(PreprocessError::ImageSize {
                expected_width: self.width,
                expected_height: self.height,
                width: image.width(),
                height: image.height(),
            });
        }
        let index = self.pushed;
        self.pushed += 1;
        if !index.is_multiple_of(self.stride) {
            return Ok(());
        }
        let frame_len = image.as_raw().len();
        if frame_len > 0 && self.samples.len() / frame_len >= self.max_samples {
            // Keep the samples whose frame index is a multiple of twice the stride: those
            // at even positions.
            let kept = self.samples.len() / frame_len;
            let mut write = 0;
            for pos in (0..kept).step_by(2) {
                self.samples.copy_within(pos * frame_len..(pos + 1) * frame_len, write * frame_len);
                write += 1;
            }
            self.samples.truncate(write * frame_len);
            self.stride *= 2;
            if !index.is_multiple_of(self.stride) {
                return Ok(());
            }
        }
        if self.samples.capacity() == 0 {
            self.samples.reserve_exact(frame_len * self.max_samples);
        }
        self.samples.extend_from_slice(image.as_raw());
        Ok(())
    }

    /// Number of frames offered so far.
    #[must_use]
    pub fn pushed(&self) -> u64 {
        self.pushed
    }

    /// Number of frames kept (at most `max_samples`).
    #[must_use]
    pub fn kept(&self) -> usize {
        let frame_len = self.width as usize * self.height as usize * 3;
        if frame_len == 0 {
            return usize::from(self.pushed > 0);
        }
        self.samples.len() / frame_len
    }

    /// Current stride: kept frames are those whose index is a multiple of it.
    #[must_use]
    pub fn stride(&self) -> u64 {
        self.stride
    }

    /// The per-pixel, per-channel lower median of the kept frames; `None` when no frame
    /// was pushed.
    #[must_use]
    pub fn finish(&self) -> Option<RgbImage> {
        if self.pushed == 0 {
            return None;
        }
        let frame_len = self.width as usize * self.height as usize * 3;
        let n = self.kept();
        let mut data = vec![0u8; frame_len];
        let mut column = vec![0u8; n];
        for (c, out) in data.iter_mut().enumerate() {
            for (k, v) in column.iter_mut().enumerate() {
                *v = self.samples[k * frame_len + c];
            }
            let (_, median, _) = column.select_nth_unstable((n - 1) / 2);
            *out = *median;
        }
        RgbImage::from_raw(self.width, self.height, data).ok()
    }

    /// Like [`finish`](Self::finish), but each pixel's median is taken only over the kept
    /// frames in which its colour is farther than `tolerance` (Euclidean RGB) from every
    /// colour in `robot_colors` — the known link colours. Pixels the robot covers in most
    /// frames then still get the true background, as long as it is visible in at least
    /// one kept frame; a pixel that shows a robot colour in every kept frame falls back to
    /// the plain median (and is in [`always_robot`](Self::always_robot)). With no colours
    /// this is [`finish`](Self::finish).
    #[must_use]
    pub fn finish_excluding(&self, robot_colors: &[[u8; 3]], tolerance: u16) -> Option<RgbImage> {
        if robot_colors.is_empty() {
            return self.finish();
        }
        self.excluding(robot_colors, tolerance).map(|(image, _)| image)
    }

    /// The pixels that are within `tolerance` of one of `robot_colors` in every kept
    /// frame: where the background was never seen. `None` when no frame was pushed.
    #[must_use]
    pub fn always_robot(&self, robot_colors: &[[u8; 3]], tolerance: u16) -> Option<BitMask> {
        if robot_colors.is_empty() {
            return (self.pushed > 0).then(|| BitMask::new(self.width, self.height));
        }
        self.excluding(robot_colors, tolerance).map(|(_, mask)| mask)
    }

    fn excluding(&self, robot_colors: &[[u8; 3]], tolerance: u16) -> Option<(RgbImage, BitMask)> {
        if self.pushed == 0 {
            return None;
        }
        let width = self.width as usize;
        let frame_len = width * self.height as usize * 3;
        let n = self.kept();
        let mut data = vec![0u8; frame_len];
        let mut always = BitMask::new(self.width, self.height);
        let mut columns = [vec![0u8; n], vec![0u8; n], vec![0u8; n]];
        for (p, out) in data.chunks_exact_mut(3).enumerate() {
            let mut m = 0;
            for k in 0..n {
                let px = &self.samples[k * frame_len + 3 * p..k * frame_len + 3 * p + 3];
                if !is_robot_colored(px, robot_colors, tolerance) {
                    for (col, &v) in columns.iter_mut().zip(px) {
                        col[m] = v;
                    }
                    m += 1;
                }
            }
            if m == 0 {
                // Robot-coloured in every frame: the plain median.
                always.set((p % width) as u32, (p / width) as u32, true);
                for k in 0..n {
                    let px = &self.samples[k * frame_len + 3 * p..k * frame_len + 3 * p + 3];
                    for (col, &v) in columns.iter_mut().zip(px) {
                        col[k] = v;
                    }
                }
                m = n;
            }
            for (o, col) in out.iter_mut().zip(columns.iter_mut()) {
                let (_, median, _) = col[..m].select_nth_unstable((m - 1) / 2);
                *o = *median;
            }
        }
        let image = RgbImage::from_raw(self.width, self.height, data).ok()?;
        Some((image, always))
    }
}

/// True when `px` is within `tolerance` (Euclidean RGB, inclusive) of one of `colors`.
pub(crate) fn is_robot_colored(px: &[u8], colors: &[[u8; 3]], tolerance: u16) -> bool {
    let tol2 = u32::from(tolerance) * u32::from(tolerance);
    colors.iter().any(|c| {
        let d: u32 = px.iter().zip(c).map(|(&a, &b)| u32::from(a.abs_diff(b)).pow(2)).sum();
        d <= tol2
    })
}

/// One [`BackgroundEstimator`] per camera, fed whole frame sets: each view is resized to
/// its camera's working resolution (from the camera's first image, see [`WorkingSize`])
/// before it is sampled, and the camera's source image size is remembered so that later
/// views of another size are rejected.
#[derive(Clone, Debug)]
pub struct BackgroundSetEstimator {
    working: WorkingSize,
    max_samples: usize,
    robot_colors: Vec<[u8; 3]>,
    tolerance: u16,
    cameras: BTreeMap<String, (u32, u32, BackgroundEstimator)>,
}

impl BackgroundSetEstimator {
    /// Estimators at working resolution `width × height`, each keeping at most
    /// `max_samples` frames.
    #[must_use]
    pub fn new(width: u32, height: u32, max_samples: usize) -> Self {
        Self::with_working_size(WorkingSize::Fixed { width, height }, max_samples)
    }

    /// Estimators at each camera's working resolution as `working` gives it for the camera's
    /// first image, each keeping at most `max_samples` frames.
    #[must_use]
    pub fn with_working_size(working: WorkingSize, max_samples: usize) -> Self {
        Self { working, max_samples, robot_colors: Vec::new(), tolerance: 0, cameras: BTreeMap::new() }
    }

    /// The same estimator, ignoring samples within `tolerance` of any of `robot_colors`
    /// (see [`BackgroundEstimator::finish_excluding`]).
    #[must_use]
    pub fn excluding(mut self, robot_colors: Vec<[u8; 3]>, tolerance: u16) -> Self {
        self.robot_colors = robot_colors;
        self.tolerance = tolerance;
        self
    }

    /// Offers every view of a frame set. A view whose size differs from that camera's
    /// first view is an error naming the camera (the other views are still sampled).
    pub fn push(&mut self, frames: &FrameSet) -> Result<(), PreprocessError> {
        let mut first_error = None;
        for view in &frames.views {
            let (w, h) = (view.image.width(), view.image.height());
            let entry = self
                .cameras
                .entry(view.camera.clone())
                .or_insert_with(|| (w, h, BackgroundEstimator::new(self.max_samples)));
            if (entry.0, entry.1) != (w, h) {
                let (working_width, working_height) = self.working.for_source(entry.0, entry.1);
                first_error.get_or_insert(PreprocessError::SizeMismatch {
                    camera: view.camera.clone(),
                    expected_width: entry.0,
                    expected_height: entry.1,
                    working_width,
                    working_height,
                    width: w,
                    height: h,
                });
                continue;
            }
            // Skip the resize for frames the stride will not keep.
            let est = &mut entry.2;
            if !est.pushed.is_multiple_of(est.stride) {
                est.pushed += 1;
                continue;
            }
            let (ww, wh) = self.working.for_source(w, h);
            let small = resize_area(&view.image, ww, wh);
            est.push(&small)?;
        }
        first_error.map_or(Ok(()), Err)
    }

    /// The estimated background of every camera seen so far.
    #[must_use]
    pub fn finish(&self) -> BackgroundSet {
        let mut set = BackgroundSet::new();
        for (camera, (w, h, est)) in &self.cameras {
            if self.robot_colors.is_empty() {
                if let Some(image) = est.finish() {
                    set.insert(camera.clone(), BackgroundModel::from_parts(image, *w, *h));
                }
            } else if let Some((image, always)) = est.excluding(&self.robot_colors, self.tolerance) {
                let model = BackgroundModel::from_parts(image, *w, *h).with_always_robot(always);
                set.insert(camera.clone(), model);
            }
        }
        set
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::View;

    /// A textured background: tiles and stripes.
    fn background(w: u32, h: u32) -> RgbImage {
        let mut img = RgbImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let tile = ((x / 4 + y / 4) % 2) as u8;
                img.put(x, y, [40 + 100 * tile, (x * 7 % 256) as u8, (y * 13 % 200) as u8]);
            }
        }
        img
    }

    #[test]
    fn median_recovers_background_under_moving_blob() {
        let (w, h) = (24, 16);
        let bg = background(w, h);
        let mut est = BackgroundEstimator::new(64);
        // A 6x6 blob of varying colour sweeps across: each pixel is covered in at most 6
        // of the 24 frames, a minority.
        let frames = 24;
        let mut covered = vec![0u32; (w * h) as usize];
        for f in 0..frames {
            let mut img = bg.clone();
            let (bx, by) = (f, (f * 5) % (h - 6));
            for y in by..by + 6 {
                for x in bx..(bx + 6).min(w) {
                    img.put(x, y, [255, (f * 10) as u8, 3]);
                    covered[(y * w + x) as usize] += 1;
                }
            }
            est.push(&img).unwrap();
        }
        assert!(covered.iter().all(|&c| 2 * c < frames), "blob must be a minority");
        assert!(covered.iter().any(|&c| c > 0));
        assert_eq!(est.kept(), 24);
        assert_eq!(est.finish().unwrap(), bg);
    }

    #[test]
    fn doubling_stride_keeps_multiples_and_median_by_hand() {
        let mut est = BackgroundEstimator::new(4);
        for i in 0..10u8 {
            est.push(&RgbImage::filled(2, 1, [i, 10 * i, 255 - i])).unwrap();
        }
        // Kept: 0,1,2,3 -> (full at 4) 0,2,4 -> 0,2,4,6 -> (full at 8) 0,4,8.
        assert_eq!(est.pushed(), 10);
        assert_eq!(est.stride(), 4);
        assert_eq!(est.kept(), 3);
        assert_eq!(est.finish().unwrap(), RgbImage::filled(2, 1, [4, 40, 251]));
        // Lower median of an even count: {0, 1, 2, 3} -> 1.
        let mut est = BackgroundEstimator::new(8);
        for i in 0..4u8 {
            est.push(&RgbImage::filled(1, 1, [i; 3])).unwrap();
        }
        assert_eq!(est.finish().unwrap(), RgbImage::filled(1, 1, [1; 3]));
        assert!(BackgroundEstimator::new(8).finish().is_none());
    }

    #[test]
    fn excluding_robot_colours_recovers_mostly_covered_pixels() {
        let bg = background(8, 4);
        let robot = [[230u8, 120, 30], [40, 90, 220]];
        let mut est = BackgroundEstimator::new(16);
        for f in 0..10u32 {
            let mut img = bg.clone();
            // Column 0 is covered in 7 of 10 frames (by either link), column 1 always.
            for y in 0..4 {
                if f < 7 {
                    img.put(0, y, robot[(f % 2) as usize]);
                }
                img.put(1, y, robot[0]);
            }
            est.push(&img).unwrap();
        }
        let plain = est.finish().unwrap();
        assert_ne!(plain.get(0, 0), bg.get(0, 0), "plain median is fooled at column 0");
        let ex = est.finish_excluding(&robot, 30).unwrap();
        for y in 0..4 {
            for x in 0..8 {
                let want = if x == 1 { Some(robot[0]) } else { bg.get(x, y) };
                assert_eq!(ex.get(x, y), want, "({x}, {y})");
            }
        }
        assert_eq!(est.finish_excluding(&[], 30), est.finish());
        let always = est.always_robot(&robot, 30).unwrap();
        assert_eq!(always, BitMask::from_fn(8, 4, |x, _| x == 1));
        let model = BackgroundModel::from_image(ex).with_always_robot(always.clone());
        assert_eq!(model.always_robot(), Some(&always));
        assert_eq!(model.resized(16, 8).always_robot().map(BitMask::count), Some(16));
        let dropped = BackgroundModel::from_image(bg).with_always_robot(BitMask::new(8, 4));
        assert!(dropped.always_robot().is_none());
    }

    #[test]
    fn estimator_rejects_size_change() {
        let mut est = BackgroundEstimator::new(8);
        est.push(&RgbImage::new(4, 4)).unwrap();
        let err = est.push(&RgbImage::new(4, 5)).unwrap_err();
        assert!(err.to_string().contains("4x5") && err.to_string().contains("4x4"), "{err}");
        assert_eq!(est.pushed(), 1);
    }

    #[test]
    fn median_and_mean_of_given_images() {
        let imgs: Vec<_> = [10u8, 200, 12, 11, 13].iter().map(|&v| RgbImage::filled(3, 2, [v, v / 2, 1])).collect();
        let med = BackgroundModel::median_of(&imgs).unwrap().unwrap();
        assert_eq!(med.image(), &RgbImage::filled(3, 2, [12, 6, 1]));
        assert_eq!(med.source_size(), (3, 2));
        let mean = BackgroundModel::mean_of(&imgs).unwrap().unwrap();
        // (10+200+12+11+13)/5 = 49.2 -> 49; (5+100+6+5+6)/5 = 24.4 -> 24.
        assert_eq!(mean.image(), &RgbImage::filled(3, 2, [49, 24, 1]));
        assert!(BackgroundModel::median_of(&[]).unwrap().is_none());
        assert!(BackgroundModel::mean_of(&[RgbImage::new(1, 1), RgbImage::new(2, 1)]).is_err());
    }

    #[test]
    fn set_estimator_resizes_and_names_camera_on_size_change() {
        let bg = RgbImage::filled(8, 8, [30, 60, 90]);
        let mut est = BackgroundSetEstimator::new(4, 4, 16);
        for t in 0..5 {
            let mut img = bg.clone();
            img.put(t, 0, [255, 255, 255]);
            let frames = FrameSet {
                time_ns: i64::from(t),
                views: vec![
                    View { camera: "left".into(), stamp_ns: 0, image: img, tracked_points: None },
                    View {
                        camera: "right".into(),
                        stamp_ns: 0,
                        image: RgbImage::filled(6, 3, [1, 2, 3]),
                        tracked_points: None,
                    },
                ],
                joints: None,
            };
            est.push(&frames).unwrap();
        }
        let set = est.finish();
        assert_eq!(set.cameras().collect::<Vec<_>>(), ["left", "right"]);
        let left = set.get("left").unwrap();
        assert_eq!(left.image(), &RgbImage::filled(4, 4, [30, 60, 90]));
        assert_eq!(left.source_size(), (8, 8));
        assert_eq!(set.get("right").unwrap().source_size(), (6, 3));
        let bad = FrameSet {
            time_ns: 9,
            views: vec![View { camera: "right".into(), stamp_ns: 0, image: RgbImage::new(6, 4), tracked_points: None }],
            joints: None,
        };
        let err = est.push(&bad).unwrap_err().to_string();
        assert!(err.contains("`right`") && err.contains("6x4") && err.contains("6x3"), "{err}");
    }
}
