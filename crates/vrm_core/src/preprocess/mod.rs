//! Preprocessing: from camera views to working-resolution foreground images and masks.
//!
//! Per view, the [`Preprocessor`]
//! 1. resizes the image to its camera's working resolution by exact area averaging
//!    ([`resize_area`]). By default each camera keeps its own size and aspect ratio and is
//!    never upsampled; a camera whose long side exceeds [`DEFAULT_MAX_SIDE`] (128 px) is
//!    downscaled by the integer factor `f = ceil(long side / 128)` to `(w / f, h / f)`
//!    (640×480 → 128×96, 1280×720 → 128×72, 100×100 stays): [`WorkingSize`]. A fixed size
//!    for every camera (`width`/`height` of [`PreprocessConfig`]) overrides it;
//! 2. compares it with that camera's background model (given images of the empty scene,
//!    or the per-pixel median of sampled frames: [`BackgroundModel`], [`BackgroundSet`],
//!    [`BackgroundEstimator`], [`BackgroundSetEstimator`]);
//! 3. thresholds the colour distance into a [`BitMask`], returns shadows cast on the
//!    background to the background (a darker pixel of the background's chromaticity:
//!    [`ShadowParams`], on by default; the link colours are never shadow) and cleans the
//!    mask up (small components removed, pinholes filled: [`ForegroundParams`]); a JPEG
//!    camera's threshold is raised above the codec's error at its quality and working
//!    resolution ([`PreprocessConfig::jpeg_quality`], [`jpeg_foreground_threshold`]), and
//!    the shadow test's chromaticity tolerance with it;
//! 4. writes the foreground RGB image — a pixel is non-zero iff it belongs to the robot,
//!    as the paper's Visual Roadmap assumes ([`foreground_image`]);
//! 5. optionally splits the mask into one mask per configured link colour
//!    ([`segment_links`]).
//!
//! The per-frame work takes `&self` and keeps its working memory in a thread-local, so
//! callers can run it over frames with rayon ([`Preprocessor::process_all`] does).
//! Obstacle images go through [`Preprocessor::obstacle_mask`], which subtracts at the
//! camera's resolution when it can and downscales conservatively.
//!
//! ```
//! use vrm_core::preprocess::{BackgroundModel, BackgroundSet, PreprocessConfig, Preprocessor};
//! use vrm_core::{FrameSet, RgbImage, View};
//!
//! // The empty scene, and a frame with a 40x80 red "robot" in it, at 200x200.
//! let background = RgbImage::filled(200, 200, [90, 90, 100]);
//! let mut image = background.clone();
//! for y in 40..120 {
//!     for x in 60..100 {
//!         image.put(x, y, [220, 40, 30]);
//!     }
//! }
//! let backgrounds = BackgroundSet::new().with("front", BackgroundModel::from_image(background));
//! let pre = Preprocessor::new(PreprocessConfig::default(), backgrounds)?;
//!
//! let view = View { camera: "front".into(), stamp_ns: 7, image, tracked_points: None };
//! let frames = FrameSet { time_ns: 7, views: vec![view], joints: None };
//! let out = pre.process(&frames)?;
//!
//! let front = &out.views[0];
//! assert_eq!((front.mask.width(), front.mask.height()), (100, 100));
//! assert_eq!(front.mask.count(), 20 * 40); // the rectangle at half resolution
//! assert_eq!(front.foreground.get(0, 0), Some([0, 0, 0]));
//! assert_eq!(front.foreground.get(40, 30), Some([220, 40, 30]));
//! # Ok::<(), vrm_core::preprocess::PreprocessError>(())
//! ```

mod background;
mod codec;
mod mask;
mod resize;
mod segment;
mod shadow;

use std::cell::RefCell;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use background::{
    BackgroundEstimator, BackgroundModel, BackgroundSet, BackgroundSetEstimator, DEFAULT_MAX_SAMPLES,
};
pub use codec::{ijg_luminance_steps, jpeg_foreground_threshold, jpeg_working_error, IJG_LUMINANCE, JPEG_ERROR_MARGIN};
pub use mask::{
    foreground_image, foreground_mask, ColorDistance, ColorOverride, Connectivity, ForegroundOptions, ForegroundParams,
    ForegroundScratch,
};
pub use resize::{resize_area, resize_mask, AreaResizer, MaskResize};
pub use segment::{segment_links, LinkColor};
pub use shadow::{RobotColors, ShadowParams};

use crate::frame::{FrameSet, JointState, TrackedPoint, View};
use crate::image::RgbImage;
use crate::mask::BitMask;

/// Errors of preprocessing.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PreprocessError {
    /// A view's camera has no background model.
    #[error("no background model for camera `{camera}`")]
    MissingBackground {
        /// The camera.
        camera: String,
    },
    /// A view's image size is not its camera's: neither the camera's source size (the size
    /// its background model was made from, or the roadmap's record of it), nor that at a JPEG
    /// DCT scale of 1/2, 1/4 or 1/8, nor the camera's working size.
    #[error(
        "camera `{camera}`: image is {width}x{height}, but the camera's images are \
         {expected_width}x{expected_height} (worked at {working_width}x{working_height})"
    )]
    SizeMismatch {
        /// The camera.
        camera: String,
        /// Width of the camera's images.
        expected_width: u32,
        /// Height of the camera's images.
        expected_height: u32,
        /// The camera's working width.
        working_width: u32,
        /// The camera's working height.
        working_height: u32,
        /// Width of the offending image.
        width: u32,
        /// Height of the offending image.
        height: u32,
    },
    /// Two images (or an image and a mask) that must have one size do not.
    #[error("image is {width}x{height}, expected {expected_width}x{expected_height}")]
    ImageSize {
        /// Expected width.
        expected_width: u32,
        /// Expected height.
        expected_height: u32,
        /// Actual width.
        width: u32,
        /// Actual height.
        height: u32,
    },
    /// The configuration or a background model cannot be used.
    #[error("invalid preprocessing configuration: {0}")]
    InvalidConfig(String),
}

/// The default cap on a camera's working long side, pixels (see [`WorkingSize::Native`]).
pub const DEFAULT_MAX_SIDE: u32 = 128;

/// How a camera's working resolution follows from the size of its images.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WorkingSize {
    /// Every camera at `width × height` (aspect ratio not kept; may upsample).
    Fixed {
        /// Working width, pixels.
        width: u32,
        /// Working height, pixels.
        height: u32,
    },
    /// Each camera at its own size and aspect ratio, never upsampled: a `w × h` camera whose
    /// long side `L` exceeds `max_side` is downscaled by the integer factor
    /// `f = ceil(L / max_side)` to `(w / f, h / f)` (rounded down, at least 1 pixel).
    Native {
        /// The largest working long side, pixels.
        max_side: u32,
    },
}

impl WorkingSize {
    /// The working size of a camera whose images are `width × height`.
    ///
    /// Native sizes are idempotent: the working size of a working size is itself.
    ///
    /// ```
    /// use vrm_core::preprocess::WorkingSize;
    /// let native = WorkingSize::Native { max_side: 128 };
    /// assert_eq!(native.for_source(640, 480), (128, 96));
    /// assert_eq!(native.for_source(1280, 720), (128, 72));
    /// assert_eq!(native.for_source(100, 100), (100, 100));
    /// assert_eq!(native.for_source(129, 40), (64, 20));
    /// assert_eq!(WorkingSize::Fixed { width: 100, height: 100 }.for_source(640, 480), (100, 100));
    /// ```
    #[must_use]
    pub fn for_source(self, width: u32, height: u32) -> (u32, u32) {
        match self {
            Self::Fixed { width, height } => (width, height),
            Self::Native { max_side } => {
                let f = width.max(height).div_ceil(max_side.max(1)).max(1);
                ((width / f).max(1), (height / f).max(1))
            }
        }
    }
}

/// Preprocessing parameters. Every field has a default, so a config file needs only the
/// fields it changes (unknown fields are rejected).
///
/// The working resolution: by default (`width` and `height` absent) each camera is worked at
/// its native size capped at `max_side` ([`WorkingSize::Native`]); with both set, every camera
/// at `width × height` ([`WorkingSize::Fixed`]). Roadmaps written before native sizes existed
/// store `"width":100,"height":100` and so still mean a fixed 100×100.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PreprocessConfig {
    /// Fixed working width of every camera, pixels; default none (native).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub width: Option<u32>,
    /// Fixed working height of every camera, pixels; default none (native).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub height: Option<u32>,
    /// Largest working long side of a camera at its native size, pixels; default
    /// [`DEFAULT_MAX_SIDE`] (128). Unused with a fixed `width`/`height`.
    pub max_side: u32,
    /// Foreground threshold and clean-up; defaults in [`ForegroundParams`].
    pub foreground: ForegroundParams,
    /// Link colours for link segmentation; default none (no link masks).
    pub links: Vec<LinkColor>,
    /// Largest Euclidean RGB distance from a link colour for a pixel to be assigned to
    /// that link; default 60.
    pub link_tolerance: u16,
    /// Frames a background estimator keeps per camera; default
    /// [`DEFAULT_MAX_SAMPLES`] (128).
    pub background_samples: usize,
    /// Per camera, the JPEG quality of its images (IJG scale 1–100, as estimated from their
    /// quantisation tables; `vrm build` records it); default none (lossless images). A JPEG
    /// camera's foreground threshold is raised above the codec's error at its working
    /// resolution ([`jpeg_foreground_threshold`]; [`threshold_for`](Self::threshold_for)).
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub jpeg_quality: std::collections::BTreeMap<String, u8>,
}

impl Default for PreprocessConfig {
    fn default() -> Self {
        Self {
            width: None,
            height: None,
            max_side: DEFAULT_MAX_SIDE,
            foreground: ForegroundParams::default(),
            links: Vec::new(),
            link_tolerance: 60,
            background_samples: DEFAULT_MAX_SAMPLES,
            jpeg_quality: std::collections::BTreeMap::new(),
        }
    }
}

impl PreprocessConfig {
    /// The default configuration with every camera at a fixed `width × height`.
    #[must_use]
    pub fn fixed(width: u32, height: u32) -> Self {
        Self { width: Some(width), height: Some(height), ..Self::default() }
    }

    /// How working sizes follow from camera sizes (fixed when `width` is set; call
    /// [`validate`](Self::validate) first for a config that may set only one of them).
    #[must_use]
    pub fn working_size(&self) -> WorkingSize {
        match (self.width, self.height) {
            (Some(width), Some(height)) => WorkingSize::Fixed { width, height },
            (Some(width), None) => WorkingSize::Fixed { width, height: width },
            (None, Some(height)) => WorkingSize::Fixed { width: height, height },
            (None, None) => WorkingSize::Native { max_side: self.max_side },
        }
    }

    /// The working size of a camera whose images are `width × height`.
    #[must_use]
    pub fn working_size_for(&self, width: u32, height: u32) -> (u32, u32) {
        self.working_size().for_source(width, height)
    }

    /// The foreground threshold of `camera` when its `source`-sized images are compared with
    /// the background at `working` size: `foreground.threshold`, raised for a JPEG camera
    /// (see [`jpeg_quality`](Self::jpeg_quality)) by the factor the images are averaged by.
    #[must_use]
    pub fn threshold_for(&self, camera: &str, source: (u32, u32), working: (u32, u32)) -> u16 {
        let configured = self.foreground.threshold;
        let Some(&quality) = self.jpeg_quality.get(camera) else {
            return configured;
        };
        let ratio = |s: u32, w: u32| f64::from(s) / f64::from(w.max(1));
        let factor = ratio(source.0, working.0).min(ratio(source.1, working.1));
        jpeg_foreground_threshold(quality, factor, configured)
    }

    /// Checks the parameters (both or neither of `width` and `height`, a non-zero working
    /// resolution, at least 2 background samples).
    pub fn validate(&self) -> Result<(), PreprocessError> {
        match (self.width, self.height) {
            (Some(w), Some(h)) if w == 0 || h == 0 => {
                return Err(PreprocessError::InvalidConfig(format!(
                    "working resolution must be non-zero, got {w}x{h}"
                )));
            }
            (Some(_), None) | (None, Some(_)) => {
                return Err(PreprocessError::InvalidConfig(
                    "a fixed working resolution needs both width and height".into(),
                ));
            }
            (None, None) if self.max_side == 0 => {
                return Err(PreprocessError::InvalidConfig("max_side must be non-zero".into()));
            }
            _ => {}
        }
        if self.background_samples < 2 {
            return Err(PreprocessError::InvalidConfig(format!(
                "background_samples must be at least 2, got {}",
                self.background_samples
            )));
        }
        Ok(())
    }

    /// A per-camera background estimator at this working resolution (each camera's from its
    /// first image), keeping `background_samples` frames and ignoring samples within
    /// `link_tolerance` of a configured link colour (see
    /// [`BackgroundEstimator::finish_excluding`]).
    #[must_use]
    pub fn background_estimator(&self) -> BackgroundSetEstimator {
        let colors = self.links.iter().map(|l| l.rgb).collect();
        BackgroundSetEstimator::with_working_size(self.working_size(), self.background_samples)
            .excluding(colors, self.link_tolerance)
    }
}

/// One view after preprocessing, at the working resolution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessedView {
    /// Camera name.
    pub camera: String,
    /// Header stamp of the source image, nanoseconds.
    pub stamp_ns: i64,
    /// Foreground RGB: the resized image on the mask (black lifted to `[1, 1, 1]`),
    /// zero elsewhere.
    pub foreground: RgbImage,
    /// Foreground (robot) mask.
    pub mask: BitMask,
    /// One mask per configured link colour, in configuration order; empty when no link
    /// colours are configured.
    pub links: Vec<BitMask>,
    /// Tracked points rescaled to the working resolution (`u * working_width / image_width`,
    /// same for `v`), when the source view had them.
    pub tracked_points: Option<Vec<TrackedPoint>>,
}

/// A frame set after preprocessing: views in the source's camera order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessedFrameSet {
    /// The frame set's time, nanoseconds.
    pub time_ns: i64,
    /// Processed views, in the source frame set's order.
    pub views: Vec<ProcessedView>,
    /// Joint state, copied from the source.
    pub joints: Option<JointState>,
}

impl ProcessedFrameSet {
    /// The processed view of the named camera.
    #[must_use]
    pub fn view(&self, camera: &str) -> Option<&ProcessedView> {
        self.views.iter().find(|v| v.camera == camera)
    }

    /// Camera names in view order.
    pub fn cameras(&self) -> impl Iterator<Item = &str> {
        self.views.iter().map(|v| v.camera.as_str())
    }
}

/// A camera's background as the preprocessor uses it.
#[derive(Debug, Clone)]
struct CameraBackground {
    /// The camera's images are this size (the model's source size, or the roadmap's record).
    source: (u32, u32),
    /// The camera's working size.
    size: (u32, u32),
    /// At the working resolution.
    working: RgbImage,
    /// As given (kept when larger than the working resolution, for obstacle masks).
    model: BackgroundModel,
    /// The model's always-robot pixels at the working resolution.
    always_robot: Option<BitMask>,
    /// Foreground parameters at the working resolution (the threshold is the camera's:
    /// [`PreprocessConfig::threshold_for`]).
    foreground: ForegroundParams,
    /// The same at the model's own resolution (obstacle images of that size are
    /// subtracted there).
    foreground_full: ForegroundParams,
}

/// A thread's working memory: nothing is allocated per view once it has seen one view of
/// each size (the foreground image, which the result owns, aside).
#[derive(Debug)]
struct Scratch {
    foreground: ForegroundScratch,
    /// The last resize's weights, and its output and row buffers.
    resizer: Option<AreaResizer>,
    resized: RgbImage,
    row: Vec<u32>,
}

impl Default for Scratch {
    fn default() -> Self {
        Self { foreground: ForegroundScratch::default(), resizer: None, resized: RgbImage::new(0, 0), row: Vec::new() }
    }
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// Turns frame sets into working-resolution foreground images and masks (see the module
/// docs). `Send + Sync`: share one across threads.
#[derive(Debug, Clone)]
pub struct Preprocessor {
    config: PreprocessConfig,
    link_colors: Vec<[u8; 3]>,
    backgrounds: std::collections::BTreeMap<String, CameraBackground>,
}

impl Preprocessor {
    /// A preprocessor with one background model per camera; the models are resized to
    /// each camera's working resolution (from the model's source size) here, once.
    pub fn new(config: PreprocessConfig, backgrounds: BackgroundSet) -> Result<Self, PreprocessError> {
        Self::with_camera_sizes(config, backgrounds, &std::collections::BTreeMap::new())
    }

    /// [`new`](Self::new), with the size of each camera's images where it is known apart from
    /// the background models (a roadmap records it: `CameraView::source_size`). A camera's
    /// working size follows from that size, and its images must have it (or a JPEG DCT scale
    /// of it, or the working size itself).
    pub fn with_camera_sizes(
        config: PreprocessConfig,
        backgrounds: BackgroundSet,
        camera_sizes: &std::collections::BTreeMap<String, (u32, u32)>,
    ) -> Result<Self, PreprocessError> {
        config.validate()?;
        let mut map = std::collections::BTreeMap::new();
        for (camera, model) in backgrounds.iter() {
            let (sw, sh) = camera_sizes.get(camera).copied().unwrap_or_else(|| model.source_size());
            let img = model.image();
            if sw == 0 || sh == 0 || img.width() == 0 || img.height() == 0 {
                return Err(PreprocessError::InvalidConfig(format!(
                    "background model of camera `{camera}` is empty ({}x{} from {sw}x{sh} images)",
                    img.width(),
                    img.height()
                )));
            }
            let (ww, wh) = config.working_size_for(sw, sh);
            let working = resize_area(img, ww, wh);
            let always_robot = model.always_robot().map(|m| resize_mask(m, ww, wh, MaskResize::Majority));
            let params = |working| ForegroundParams {
                threshold: config.threshold_for(camera, (sw, sh), working),
                ..config.foreground
            };
            map.insert(
                camera.to_owned(),
                CameraBackground {
                    source: (sw, sh),
                    size: (ww, wh),
                    working,
                    model: model.clone(),
                    always_robot,
                    foreground: params((ww, wh)),
                    foreground_full: params((img.width(), img.height())),
                },
            );
        }
        let link_colors = config.links.iter().map(|l| l.rgb).collect();
        Ok(Self { config, link_colors, backgrounds: map })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &PreprocessConfig {
        &self.config
    }

    /// The working size `(width, height)` of `camera`.
    #[must_use]
    pub fn working_size(&self, camera: &str) -> Option<(u32, u32)> {
        self.backgrounds.get(camera).map(|b| b.size)
    }

    /// The size `(width, height)` of `camera`'s images, as this preprocessor expects them.
    #[must_use]
    pub fn source_size(&self, camera: &str) -> Option<(u32, u32)> {
        self.backgrounds.get(camera).map(|b| b.source)
    }

    /// The foreground threshold of `camera` at its working resolution (the configured one,
    /// raised for a JPEG camera: [`PreprocessConfig::threshold_for`]).
    #[must_use]
    pub fn foreground_threshold(&self, camera: &str) -> Option<u16> {
        self.backgrounds.get(camera).map(|b| b.foreground.threshold)
    }

    /// The background of `camera` at the working resolution.
    #[must_use]
    pub fn working_background(&self, camera: &str) -> Option<&RgbImage> {
        self.backgrounds.get(camera).map(|b| &b.working)
    }

    /// Cameras with a background model, sorted.
    pub fn cameras(&self) -> impl Iterator<Item = &str> {
        self.backgrounds.keys().map(String::as_str)
    }

    /// Processes every view of a frame set, keeping the camera order.
    pub fn process(&self, frames: &FrameSet) -> Result<ProcessedFrameSet, PreprocessError> {
        let views = frames.views.iter().map(|v| self.process_view(v)).collect::<Result<Vec<_>, _>>()?;
        Ok(ProcessedFrameSet { time_ns: frames.time_ns, views, joints: frames.joints.clone() })
    }

    /// Processes many frame sets in parallel (rayon); the first error wins.
    pub fn process_all(&self, frames: &[FrameSet]) -> Result<Vec<ProcessedFrameSet>, PreprocessError> {
        frames.par_iter().map(|f| self.process(f)).collect()
    }

    /// Processes one view.
    pub fn process_view(&self, view: &View) -> Result<ProcessedView, PreprocessError> {
        let bg = self.background(&view.camera, &view.image)?;
        let options = ForegroundOptions {
            params: bg.foreground,
            color_override: self.color_override(bg),
            robot_colors: self.robot_colors(),
        };
        let (mask, foreground, links) = self.with_working_image(bg.size, &view.image, |small, s| {
            let mask = foreground_mask(small, &bg.working, &options, s)?;
            let foreground = foreground_image(small, &mask)?;
            let links = if self.config.links.is_empty() {
                Vec::new()
            } else {
                segment_links(small, &mask, &self.config.links, self.config.link_tolerance)?
            };
            Ok::<_, PreprocessError>((mask, foreground, links))
        })?;
        let (sx, sy) = (bg.size.0 as f32 / view.image.width() as f32, bg.size.1 as f32 / view.image.height() as f32);
        let tracked_points = view
            .tracked_points
            .as_ref()
            .map(|pts| pts.iter().map(|p| TrackedPoint { u: p.u * sx, v: p.v * sy, ..*p }).collect());
        Ok(ProcessedView {
            camera: view.camera.clone(),
            stamp_ns: view.stamp_ns,
            foreground,
            mask,
            links,
            tracked_points,
        })
    }

    /// The foreground mask of `image` (a camera image of `camera`) at the working
    /// resolution: the same as [`ProcessedView::mask`].
    pub fn foreground_mask(&self, camera: &str, image: &RgbImage) -> Result<BitMask, PreprocessError> {
        let bg = self.background(camera, image)?;
        let options = ForegroundOptions {
            params: bg.foreground,
            color_override: self.color_override(bg),
            robot_colors: self.robot_colors(),
        };
        self.with_working_image(bg.size, image, |small, s| foreground_mask(small, &bg.working, &options, s))
    }

    /// The link colours, which are never shadow, when configured.
    fn robot_colors(&self) -> Option<RobotColors<'_>> {
        (!self.link_colors.is_empty())
            .then(|| RobotColors { colors: &self.link_colors, tolerance: self.config.link_tolerance })
    }

    /// Always-robot pixels are decided by link colour, when both are known.
    fn color_override<'a>(&'a self, bg: &'a CameraBackground) -> Option<ColorOverride<'a>> {
        match (&bg.always_robot, self.link_colors.is_empty()) {
            (Some(pixels), false) => {
                Some(ColorOverride { pixels, colors: &self.link_colors, tolerance: self.config.link_tolerance })
            }
            _ => None,
        }
    }

    /// The obstacle mask of an obstacle image of `camera` (the scene with the obstacle
    /// and without the robot) at the working resolution.
    ///
    /// When the camera's background model is at the camera's resolution, the
    /// subtraction runs there and the mask is downscaled with [`MaskResize::Any`], so a
    /// working-resolution pixel is an obstacle when any part of it is — conservative for
    /// collision checking. Otherwise (e.g. an estimated background, kept only at the
    /// working resolution) it is computed at the working resolution. Pixels of the
    /// model's always-robot mask are never obstacle: their background is unknown and the
    /// robot occupies them anyway. Shadows cast by the obstacles are not obstacle unless
    /// [`ShadowParams::obstacles`] is off (see there for obstacles that look like a shadow).
    pub fn obstacle_mask(&self, camera: &str, image: &RgbImage) -> Result<BitMask, PreprocessError> {
        let bg = self.background(camera, image)?;
        let full = bg.model.image();
        // The shadow test runs on obstacle images unless `ShadowParams::obstacles` is off.
        let for_obstacles = |mut params: ForegroundParams| {
            params.shadow.enabled &= params.shadow.obstacles;
            ForegroundOptions::from(params)
        };
        let mut mask = if full.width() == image.width() && full.height() == image.height() {
            let options = for_obstacles(bg.foreground_full);
            let m = with_scratch(|s| foreground_mask(image, full, &options, &mut s.foreground))?;
            resize_mask(&m, bg.size.0, bg.size.1, MaskResize::Any)
        } else {
            let options = for_obstacles(bg.foreground);
            self.with_working_image(bg.size, image, |small, s| foreground_mask(small, &bg.working, &options, s))?
        };
        if let Some(always) = &bg.always_robot {
            if (always.width(), always.height()) == (mask.width(), mask.height()) {
                // Same size, same word layout: clear the always-robot pixels word by word.
                for (m, &a) in mask.words_mut().iter_mut().zip(always.words()) {
                    *m &= !a;
                }
            } else {
                mask = BitMask::from_fn(mask.width(), mask.height(), |x, y| mask.get(x, y) && !always.get(x, y));
            }
        }
        Ok(mask)
    }

    fn background(&self, camera: &str, image: &RgbImage) -> Result<&CameraBackground, PreprocessError> {
        let bg = self
            .backgrounds
            .get(camera)
            .ok_or_else(|| PreprocessError::MissingBackground { camera: camera.to_owned() })?;
        let size = (image.width(), image.height());
        let fits =
            size == bg.size || same_camera_size(size, bg.source) || same_camera_size(size, bg.model.source_size());
        if !fits {
            return Err(PreprocessError::SizeMismatch {
                camera: camera.to_owned(),
                expected_width: bg.source.0,
                expected_height: bg.source.1,
                working_width: bg.size.0,
                working_height: bg.size.1,
                width: image.width(),
                height: image.height(),
            });
        }
        Ok(bg)
    }

    /// Runs `f` with `image` at the working resolution `(w, h)` — `image` itself when it has
    /// that size (no resize, no copy), else resized into this thread's buffer by its cached
    /// [`AreaResizer`] — and this thread's foreground scratch.
    fn with_working_image<T>(
        &self,
        (w, h): (u32, u32),
        image: &RgbImage,
        f: impl FnOnce(&RgbImage, &mut ForegroundScratch) -> T,
    ) -> T {
        with_scratch(|s| {
            if (image.width(), image.height()) == (w, h) {
                return f(image, &mut s.foreground);
            }
            let source = (image.width(), image.height());
            let resizer = match s.resizer.take() {
                Some(r) if r.source_size() == source && r.output_size() == (w, h) => r,
                _ => AreaResizer::new(source.0, source.1, w, h),
            };
            resizer.resize_into(image, &mut s.resized, &mut s.row);
            s.resizer = Some(resizer);
            f(&s.resized, &mut s.foreground)
        })
    }
}

/// True when sizes `a` and `b` are equal, or one is the other scaled by 1/2, 1/4 or 1/8 with
/// sizes rounded up: a JPEG decoded at a DCT scale (as `vrm_mcap` does for a working size)
/// still matches a background model made from full-size images of that camera, and the
/// other way round.
fn same_camera_size(a: (u32, u32), b: (u32, u32)) -> bool {
    let scaled = |s: (u32, u32), d: u32| (s.0.div_ceil(d), s.1.div_ceil(d));
    a == b || [2, 4, 8].into_iter().any(|d| scaled(a, d) == b || scaled(b, d) == a)
}

/// Runs `f` with this thread's scratch memory (a fresh one if it is already in use).
fn with_scratch<T>(f: impl FnOnce(&mut Scratch) -> T) -> T {
    SCRATCH.with(|cell| match cell.try_borrow_mut() {
        Ok(mut s) => f(&mut s),
        Err(_) => f(&mut Scratch::default()),
    })
}

#[cfg(test)]
mod tests {
    use super::mask::tests::{add_noise, shape, textured, XorShift, ROBOT};
    use super::*;

    fn view(camera: &str, image: RgbImage) -> View {
        View { camera: camera.into(), stamp_ns: 5, image, tracked_points: None }
    }

    /// The shape of the mask tests at 3x scale, drawn on a textured 300x300 background.
    fn scene300() -> (RgbImage, RgbImage, BitMask) {
        let bg = textured(300, 300);
        let truth = BitMask::from_fn(300, 300, |x, y| shape(x / 3, y / 3) && shape((x + 1) / 3, (y + 1) / 3));
        let mut img = bg.clone();
        for y in 0..300 {
            for x in 0..300 {
                if truth.get(x, y) {
                    img.put(x, y, ROBOT);
                }
            }
        }
        (bg, img, truth)
    }

    #[test]
    fn downscaled_pipeline_iou() {
        let (bg, img, truth300) = scene300();
        let set = BackgroundSet::new().with("cam", BackgroundModel::from_image(bg.clone()));
        let pre = Preprocessor::new(PreprocessConfig::default(), set).unwrap();
        let maj = resize_mask(&truth300, 100, 100, MaskResize::Majority);
        let any = resize_mask(&truth300, 100, 100, MaskResize::Any);
        let clean = pre.foreground_mask("cam", &img).unwrap();
        let mut rng = XorShift(99);
        let mut noisy = img.clone();
        add_noise(&mut noisy, 3.0, &mut rng);
        let mut noisy_bg = bg.clone();
        add_noise(&mut noisy_bg, 3.0, &mut rng);
        let set = BackgroundSet::new().with("cam", BackgroundModel::from_image(noisy_bg));
        let pre_noisy = Preprocessor::new(PreprocessConfig::default(), set).unwrap();
        let noisy_mask = pre_noisy.foreground_mask("cam", &noisy).unwrap();
        let ious = [clean.iou(&maj), clean.iou(&any), noisy_mask.iou(&maj), noisy_mask.iou(&any)];
        println!(
            "300->100 pipeline IoU: clean vs majority {:.4}, vs any {:.4}; sigma 3 vs majority {:.4}, vs any {:.4}",
            ious[0], ious[1], ious[2], ious[3]
        );
        // Blended boundary pixels are foreground when the robot covers roughly >15% of them:
        // between the majority and any-coverage truths.
        assert!(maj.intersection_count(&clean) == maj.count());
        assert!(any.intersection_count(&clean) == clean.count());
        assert!(ious.iter().all(|&v| v >= 0.9), "{ious:?}");
        // Obstacle masks are conservative: they contain every covered pixel.
        let obstacle = pre.obstacle_mask("cam", &img).unwrap();
        assert_eq!(obstacle, any);
    }

    #[test]
    fn process_keeps_camera_order_and_fields() {
        let bg = textured(100, 100);
        let truth = BitMask::from_fn(100, 100, shape);
        let mut img = bg.clone();
        for y in 0..100 {
            for x in 0..100 {
                if truth.get(x, y) {
                    img.put(x, y, ROBOT);
                }
            }
        }
        let big_bg = textured(200, 100);
        let set = BackgroundSet::new()
            .with("zeta", BackgroundModel::from_image(bg.clone()))
            .with("alpha", BackgroundModel::from_image(big_bg.clone()));
        let config = PreprocessConfig {
            links: vec![LinkColor { name: "arm".into(), rgb: ROBOT }],
            ..PreprocessConfig::default()
        };
        let pre = Preprocessor::new(config, set).unwrap();
        let mut v0 = view("zeta", img.clone());
        v0.tracked_points = Some(vec![TrackedPoint { link: 1, u: 50.0, v: 20.0, visible: true }]);
        let mut v1 = view("alpha", big_bg.clone());
        v1.tracked_points = Some(vec![TrackedPoint { link: 0, u: 150.0, v: 20.0, visible: false }]);
        let joints = Some(JointState { names: vec!["j".into()], positions: vec![0.5] });
        let frames = FrameSet { time_ns: 11, views: vec![v0, v1], joints: joints.clone() };
        let out = pre.process(&frames).unwrap();
        assert_eq!(out.cameras().collect::<Vec<_>>(), ["zeta", "alpha"]);
        assert_eq!(out.time_ns, 11);
        assert_eq!(out.joints, joints);
        let z = out.view("zeta").unwrap();
        assert_eq!(z.mask, truth);
        assert_eq!(z.links, vec![truth.clone()]);
        assert_eq!(z.foreground, foreground_image(&img, &truth).unwrap());
        assert_eq!(z.tracked_points.as_ref().unwrap()[0], TrackedPoint { link: 1, u: 50.0, v: 20.0, visible: true });
        let a = out.view("alpha").unwrap();
        assert!(a.mask.is_empty());
        // A 200x100 camera beside a 100x100 one: worked at 100x50 (aspect kept, long side
        // capped at 128 by the factor 2), its tracked points scaled by 1/2 both ways.
        assert_eq!(pre.working_size("alpha"), Some((100, 50)));
        assert_eq!(a.foreground, RgbImage::new(100, 50));
        assert_eq!(a.links, vec![BitMask::new(100, 50)]);
        assert_eq!(a.tracked_points.as_ref().unwrap()[0], TrackedPoint { link: 0, u: 75.0, v: 10.0, visible: false });
        // Parallel processing gives the same result.
        let all = pre.process_all(&[frames.clone(), frames]).unwrap();
        assert_eq!(all[0], out);
        assert_eq!(all[1], out);
    }

    #[test]
    fn errors_name_the_camera() {
        let set = BackgroundSet::new().with("left", BackgroundModel::from_image(RgbImage::new(64, 48)));
        let pre = Preprocessor::new(PreprocessConfig::default(), set).unwrap();
        let frames = FrameSet {
            time_ns: 0,
            views: vec![view("left", RgbImage::new(64, 48)), view("right", RgbImage::new(64, 48))],
            joints: None,
        };
        let err = pre.process(&frames).unwrap_err();
        assert_eq!(err, PreprocessError::MissingBackground { camera: "right".into() });
        assert_eq!(err.to_string(), "no background model for camera `right`");
        let err = pre.process_view(&view("left", RgbImage::new(640, 480))).unwrap_err().to_string();
        assert_eq!(err, "camera `left`: image is 640x480, but the camera's images are 64x48 (worked at 64x48)");
        assert!(pre.obstacle_mask("left", &RgbImage::new(1, 1)).unwrap_err().to_string().contains("`left`"));
        // Invalid configurations and empty backgrounds.
        let zero = PreprocessConfig::fixed(0, 100);
        assert!(Preprocessor::new(zero, BackgroundSet::new()).unwrap_err().to_string().contains("0x100"));
        let half = PreprocessConfig { width: Some(100), ..PreprocessConfig::default() };
        assert!(Preprocessor::new(half, BackgroundSet::new())
            .unwrap_err()
            .to_string()
            .contains("both width and height"));
        let no_side = PreprocessConfig { max_side: 0, ..PreprocessConfig::default() };
        assert!(Preprocessor::new(no_side, BackgroundSet::new()).unwrap_err().to_string().contains("max_side"));
        let empty = BackgroundSet::new().with("void", BackgroundModel::from_image(RgbImage::new(0, 0)));
        let err = Preprocessor::new(PreprocessConfig::default(), empty).unwrap_err().to_string();
        assert!(err.contains("`void`"), "{err}");
    }

    #[test]
    fn estimated_background_end_to_end() {
        // Estimate the background from frames where a blob moves, then segment a new frame.
        let (w, h) = (200, 200);
        let bg = textured(w, h);
        let config = PreprocessConfig::default();
        let mut est = config.background_estimator();
        for f in 0..40u32 {
            let mut img = bg.clone();
            for y in 0..30 {
                for x in 0..30 {
                    img.put((f * 5 + x) % w, (f * 3 + y) % h, ROBOT);
                }
            }
            let frames = FrameSet { time_ns: i64::from(f), views: vec![view("cam", img)], joints: None };
            est.push(&frames).unwrap();
        }
        let set = est.finish();
        let pre = Preprocessor::new(config, set).unwrap();
        assert_eq!(pre.working_background("cam"), Some(&resize_area(&bg, 100, 100)));
        let mut img = bg.clone();
        for y in 50..90 {
            for x in 20..120 {
                img.put(x, y, [10, 220, 240]);
            }
        }
        let m = pre.foreground_mask("cam", &img).unwrap();
        assert_eq!(m, BitMask::from_fn(100, 100, |x, y| (10..60).contains(&x) && (25..45).contains(&y)));
        // The obstacle path falls back to the working resolution for estimated models.
        assert_eq!(pre.obstacle_mask("cam", &img).unwrap(), m);
    }

    #[test]
    fn always_covered_base_is_kept_by_link_colour() {
        // A static base (a link colour) covers a block in every frame; a blob of another
        // link colour moves. The plain median would absorb the base into the background.
        let bg = textured(100, 100);
        let base = [35u8, 35, 40];
        let arm = [230u8, 120, 30];
        let in_base = |x: u32, y: u32| (45..55).contains(&x) && (80..95).contains(&y);
        let config = PreprocessConfig {
            links: vec![LinkColor { name: "base".into(), rgb: base }, LinkColor { name: "arm".into(), rgb: arm }],
            link_tolerance: 30,
            ..PreprocessConfig::default()
        };
        let mut est = config.background_estimator();
        for f in 0..30u32 {
            let mut img = bg.clone();
            for y in 0..100 {
                for x in 0..100 {
                    if in_base(x, y) {
                        img.put(x, y, base);
                    } else if (f * 3..f * 3 + 12).contains(&x) && (20..40).contains(&y) {
                        img.put(x, y, arm);
                    }
                }
            }
            let frames = FrameSet { time_ns: 0, views: vec![view("cam", img)], joints: None };
            est.push(&frames).unwrap();
        }
        let set = est.finish();
        let model = set.get("cam").unwrap();
        assert_eq!(model.always_robot(), Some(&BitMask::from_fn(100, 100, in_base)));
        let pre = Preprocessor::new(config, set).unwrap();
        // A new frame: base plus the arm somewhere else.
        let in_arm = |x: u32, y: u32| (60..90).contains(&x) && (50..58).contains(&y);
        let mut img = bg.clone();
        for y in 0..100 {
            for x in 0..100 {
                if in_base(x, y) {
                    img.put(x, y, base);
                } else if in_arm(x, y) {
                    img.put(x, y, arm);
                }
            }
        }
        let out = pre.process_view(&view("cam", img)).unwrap();
        assert_eq!(out.mask, BitMask::from_fn(100, 100, |x, y| in_base(x, y) || in_arm(x, y)));
        assert_eq!(out.links[0], BitMask::from_fn(100, 100, in_base));
        assert_eq!(out.links[1], BitMask::from_fn(100, 100, in_arm));
        // An obstacle image (no robot) shows the true background at the base: not an
        // obstacle there, but the real obstacle is found.
        let mut obstacle = bg.clone();
        for y in 5..15 {
            for x in 5..15 {
                obstacle.put(x, y, [250, 250, 250]);
            }
        }
        let m = pre.obstacle_mask("cam", &obstacle).unwrap();
        assert_eq!(m, BitMask::from_fn(100, 100, |x, y| (5..15).contains(&x) && (5..15).contains(&y)));
    }

    #[test]
    fn dct_scaled_images_match_a_full_size_background_and_back() {
        assert!(same_camera_size((640, 480), (160, 120)));
        assert!(same_camera_size((81, 61), (645, 485)));
        assert!(!same_camera_size((640, 480), (100, 100)));
        // A half-size image of a 200x200 camera (with a 40x80 block) against the full-size
        // background, and a full-size one against a half-size background: the same mask.
        let bg = textured(200, 200);
        let mut img = bg.clone();
        for y in 40..120 {
            for x in 60..100 {
                img.put(x, y, ROBOT);
            }
        }
        let half = |i: &RgbImage| resize_area(i, 100, 100);
        let full_bg = Preprocessor::new(
            PreprocessConfig::default(),
            BackgroundSet::new().with("cam", BackgroundModel::from_image(bg.clone())),
        )
        .unwrap();
        let half_bg = Preprocessor::new(
            PreprocessConfig::default(),
            BackgroundSet::new().with("cam", BackgroundModel::from_image(half(&bg))),
        )
        .unwrap();
        let want = BitMask::from_fn(100, 100, |x, y| (30..50).contains(&x) && (20..60).contains(&y));
        assert_eq!(full_bg.foreground_mask("cam", &half(&img)).unwrap(), want);
        assert_eq!(half_bg.foreground_mask("cam", &img).unwrap(), want);
        assert_eq!(full_bg.obstacle_mask("cam", &half(&img)).unwrap(), want);
        let other = RgbImage::new(150, 150);
        assert!(matches!(full_bg.foreground_mask("cam", &other), Err(PreprocessError::SizeMismatch { .. })));
    }

    #[test]
    fn config_defaults_and_partial_deserialization() {
        use serde::de::value::{Error, MapDeserializer};
        let c = PreprocessConfig::default();
        assert_eq!((c.width, c.height, c.max_side, c.link_tolerance, c.background_samples), (None, None, 128, 60, 128));
        assert_eq!(c.working_size(), WorkingSize::Native { max_side: 128 });
        // A config written before native sizes (a roadmap's HEAD: `params.preprocess`) keeps
        // its fixed size; the default writes no width/height; unknown fields are rejected.
        let old: PreprocessConfig = serde_json::from_str(
            r#"{"width":100,"height":100,"foreground":{"threshold":20,"min_component":5,"max_hole":5,
                "distance":"max_channel","connectivity":"eight"},"links":[],"link_tolerance":60,
                "background_samples":128}"#,
        )
        .unwrap();
        // Written before the shadow test: it stays off for that roadmap.
        let mut want = PreprocessConfig::fixed(100, 100);
        want.foreground.shadow = ShadowParams::off();
        assert_eq!(old, want);
        assert_eq!(old.working_size(), WorkingSize::Fixed { width: 100, height: 100 });
        assert_eq!(old.working_size_for(640, 480), (100, 100));
        let json = serde_json::to_string(&c).unwrap();
        assert!(json.starts_with(r#"{"max_side":128,"#), "{json}");
        assert_eq!(serde_json::from_str::<PreprocessConfig>(&json).unwrap(), c);
        let fixed = serde_json::to_string(&PreprocessConfig::fixed(64, 48)).unwrap();
        assert!(fixed.starts_with(r#"{"width":64,"height":48,"max_side":128,"#), "{fixed}");
        assert!(serde_json::from_str::<PreprocessConfig>(r#"{"widht":100}"#).is_err());
        let f = ForegroundParams::default();
        assert_eq!((f.threshold, f.min_component, f.max_hole), (20, 5, 5));
        assert_eq!((f.distance, f.connectivity), (ColorDistance::MaxChannel, Connectivity::Eight));
        let partial: ForegroundParams = ForegroundParams::deserialize(MapDeserializer::<_, Error>::new(
            [("threshold", 30u32), ("max_hole", 0)].into_iter(),
        ))
        .unwrap();
        assert_eq!(partial, ForegroundParams { threshold: 30, max_hole: 0, shadow: ShadowParams::off(), ..f });
        let typo = ForegroundParams::deserialize(MapDeserializer::<_, Error>::new([("treshold", 30u32)].into_iter()));
        assert!(typo.is_err());
    }

    fn assert_send_sync<T: Send + Sync>() {}

    #[test]
    fn preprocessor_is_send_sync() {
        assert_send_sync::<Preprocessor>();
        assert_send_sync::<ProcessedFrameSet>();
        assert_send_sync::<BackgroundSetEstimator>();
    }

    /// Throughput probe (not a benchmark; prints, asserts nothing about time):
    /// `cargo test --release -p vrm_core preprocess::tests::throughput_probe -- --ignored --nocapture`
    #[test]
    #[ignore = "timing probe; run explicitly"]
    fn throughput_probe() {
        use std::time::Instant;
        let mut rng = XorShift(1234);
        let bg = textured(100, 100);
        let truth = BitMask::from_fn(100, 100, shape);
        let frames: Vec<FrameSet> = (0..256)
            .map(|i| {
                let mut img = bg.clone();
                for y in 0..100 {
                    for x in 0..100 {
                        if truth.get((x + i) % 100, y) {
                            img.put(x, y, ROBOT);
                        }
                    }
                }
                add_noise(&mut img, 3.0, &mut rng);
                FrameSet { time_ns: i64::from(i), views: vec![view("a", img.clone()), view("b", img)], joints: None }
            })
            .collect();
        let set = BackgroundSet::new()
            .with("a", BackgroundModel::from_image(bg.clone()))
            .with("b", BackgroundModel::from_image(bg.clone()));
        let pre = Preprocessor::new(PreprocessConfig::default(), set.clone()).unwrap();
        let views = (frames.len() * 2) as f64;
        // Best of several batches: robust to other processes sharing the cores.
        let best = |f: &mut dyn FnMut()| {
            (0..15)
                .map(|_| {
                    let t = Instant::now();
                    f();
                    t.elapsed().as_secs_f64() * 1e6 / views
                })
                .fold(f64::INFINITY, f64::min)
        };
        let us = best(&mut || {
            for f in &frames {
                std::hint::black_box(pre.process(f).unwrap());
            }
        });
        println!(
            "100x100 process (mask + foreground RGB), 1 thread: {us:.2} us/view ({:.0} two-view sets/s)",
            1e6 / (2.0 * us)
        );
        let us = best(&mut || {
            std::hint::black_box(pre.process_all(&frames).unwrap());
        });
        println!(
            "100x100 process_all, rayon ({} threads): {us:.2} us/view ({:.0} two-view sets/s)",
            rayon::current_num_threads(),
            1e6 / (2.0 * us)
        );
        let mut scratch = ForegroundScratch::default();
        let stages = [
            ("threshold only", ForegroundParams { min_component: 0, max_hole: 0, ..Default::default() }),
            ("threshold + small components", ForegroundParams { max_hole: 0, ..Default::default() }),
            ("threshold + components + holes", ForegroundParams::default()),
            ("euclidean, full clean-up", ForegroundParams { distance: ColorDistance::Euclidean, ..Default::default() }),
            ("full clean-up, shadow test off", ForegroundParams { shadow: ShadowParams::off(), ..Default::default() }),
        ];
        for (name, params) in stages {
            let us = best(&mut || {
                for f in &frames {
                    for v in &f.views {
                        let options = ForegroundOptions::from(params);
                        std::hint::black_box(foreground_mask(&v.image, &bg, &options, &mut scratch).unwrap());
                    }
                }
            });
            println!("  foreground_mask, {name}: {us:.2} us/view");
        }
        let links = PreprocessConfig {
            links: vec![LinkColor { name: "a".into(), rgb: ROBOT }, LinkColor { name: "b".into(), rgb: [30, 60, 230] }],
            ..PreprocessConfig::default()
        };
        let pre_links = Preprocessor::new(links, set).unwrap();
        let us = best(&mut || {
            for f in &frames {
                std::hint::black_box(pre_links.process(f).unwrap());
            }
        });
        println!("100x100 process with 2 link masks, 1 thread: {us:.2} us/view");
        // Resize from 640x480.
        let big = textured(640, 480);
        let n = 200;
        let t = Instant::now();
        for _ in 0..n {
            std::hint::black_box(resize_area(&big, 100, 100));
        }
        let us = t.elapsed().as_secs_f64() * 1e6 / f64::from(n);
        println!("resize_area 640x480 -> 100x100: {us:.1} us");
        let big_set = BackgroundSet::new().with("a", BackgroundModel::from_image(big.clone()));
        let pre_big = Preprocessor::new(PreprocessConfig::default(), big_set).unwrap();
        let v = view("a", big);
        let t = Instant::now();
        for _ in 0..n {
            std::hint::black_box(pre_big.process_view(&v).unwrap());
        }
        let us = t.elapsed().as_secs_f64() * 1e6 / f64::from(n);
        println!("process_view 640x480 -> 100x100: {us:.1} us/view");
    }
}
