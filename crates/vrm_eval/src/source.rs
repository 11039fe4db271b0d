//! The simulator as a pipeline source, for what measures the method (`vrm eval`,
//! `vrm bench plan`): roadmaps and obstacle scenes made in memory by the same flow as
//! `vrm simulate --background --obstacles` followed by `vrm build --background` and
//! `vrm plan --obstacles`, without the files.

use std::collections::BTreeMap;

use vrm_core::preprocess::{BackgroundModel, BackgroundSet, PreprocessConfig, ShadowParams};
use vrm_core::roadmap::{BuildOptions, Roadmap};
use vrm_core::{FrameSet, RgbImage, View};
use vrm_mcap::decode::{decode_compressed_scaled, JpegTarget};
use vrm_mcap::writer::encode_jpeg;
use vrm_pipeline::{
    build_roadmap, link_colors, Background, BuildConfig, FrameSetSource, SourceError, SourceInfo, SourceProgress, BATCH,
};
use vrm_sim::Simulator;

use crate::{EvalError, Progress};

/// How the simulated cameras' images reach the pipeline.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Codec {
    /// As rendered (what a PNG or raw recording carries).
    #[default]
    Rendered,
    /// Through a JPEG encode at `quality` and the decode `vrm build` does for the default
    /// preprocessing (at a DCT scale where the camera's working size allows), as a recording
    /// of `vrm simulate --image-format jpeg --jpeg-quality Q` is read.
    Jpeg {
        /// JPEG quality, 1-100.
        quality: u8,
    },
}

impl Codec {
    /// `image` as the pipeline receives it from a camera named `camera`.
    pub fn image(self, camera: &str, image: RgbImage) -> Result<RgbImage, EvalError> {
        Ok(self.image_and_quality(camera, image)?.0)
    }

    /// [`image`](Self::image), and the JPEG quality the decoder estimates from the encoded
    /// image's tables (as a recording's reader does); `None` when rendered.
    pub fn image_and_quality(self, camera: &str, image: RgbImage) -> Result<(RgbImage, Option<u8>), EvalError> {
        match self {
            Codec::Rendered => Ok((image, None)),
            Codec::Jpeg { quality } => {
                let bytes = encode_jpeg(&image, quality)
                    .map_err(|source| EvalError::Encode { camera: camera.to_owned(), source })?;
                let target = JpegTarget { working_size: PreprocessConfig::default().working_size(), oversampling: 1 };
                let decoded = decode_compressed_scaled("jpeg", &bytes, Some(target))
                    .map_err(|source| EvalError::Decode { camera: camera.to_owned(), source })?;
                Ok((decoded.image, decoded.jpeg_quality))
            }
        }
    }

    /// Every view of `frame_set` through [`image`](Self::image).
    pub fn frame_set(self, frame_set: FrameSet) -> Result<FrameSet, EvalError> {
        self.frame_set_and_quality(frame_set, &mut BTreeMap::new())
    }

    /// [`frame_set`](Self::frame_set), keeping the lowest JPEG quality per camera in
    /// `quality`.
    pub fn frame_set_and_quality(
        self,
        mut frame_set: FrameSet,
        quality: &mut BTreeMap<String, u8>,
    ) -> Result<FrameSet, EvalError> {
        for view in &mut frame_set.views {
            let image = std::mem::replace(&mut view.image, RgbImage::new(0, 0));
            let (image, q) = self.image_and_quality(&view.camera, image)?;
            view.image = image;
            if let Some(q) = q {
                vrm_mcap::jpeg::keep_lowest_quality(quality, &view.camera, q);
            }
        }
        Ok(frame_set)
    }

    /// A short description (`rendered`, `jpeg q75`).
    pub fn describe(self) -> String {
        match self {
            Codec::Rendered => "rendered".into(),
            Codec::Jpeg { quality } => format!("jpeg q{quality}"),
        }
    }
}

/// `samples` simulated frame sets of stream `seed`, as a source that declares the
/// robot's colours (as a simulated recording's metadata does).
pub struct SimSource<'a> {
    sim: &'a Simulator,
    frames: vrm_sim::Frames<'a>,
    joint_names: Vec<String>,
    info: SourceInfo,
    delivered: u64,
    codec: Codec,
    jpeg_quality: BTreeMap<String, u8>,
}

impl<'a> SimSource<'a> {
    /// The source of `samples` frame sets of `sim` from `seed`.
    pub fn new(sim: &'a Simulator, samples: usize, seed: u64) -> Self {
        let info = SourceInfo {
            name: format!("simulated {}", sim.scenario().name),
            cameras: sim.camera_names(),
            joint_names: sim.joint_names(),
            // A scenario with a look records as a camera does: no colours declared.
            link_colors: if sim.scenario().look.is_none() { link_colors(sim.robot_colors()) } else { Vec::new() },
            expected_frame_sets: Some(samples as u64),
        };
        Self {
            sim,
            frames: sim.frames(samples, seed).batch_size(BATCH),
            joint_names: sim.joint_names(),
            info,
            delivered: 0,
            codec: Codec::Rendered,
            jpeg_quality: BTreeMap::new(),
        }
    }

    /// The same source with its images through `codec`.
    #[must_use]
    pub fn with_codec(mut self, codec: Codec) -> Self {
        self.codec = codec;
        self
    }
}

impl FrameSetSource for SimSource<'_> {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn next_frame_set(&mut self) -> Option<Result<FrameSet, SourceError>> {
        let frame = self.frames.next()?;
        self.delivered += 1;
        let frame_set = frame.to_frame_set(self.sim.frame_time_ns(0, frame.index), &self.joint_names);
        Some(
            self.codec
                .frame_set_and_quality(frame_set, &mut self.jpeg_quality)
                .map_err(|e| SourceError::new(format!("{}, frame set {}", self.info.name, frame.index), e)),
        )
    }

    fn progress(&self) -> SourceProgress {
        SourceProgress { frame_sets: self.delivered, bytes_read: 0, total_bytes: None }
    }

    fn camera_jpeg_quality(&self) -> BTreeMap<String, u8> {
        self.jpeg_quality.clone()
    }

    /// The rendered size of each camera (a JPEG camera's images reach the pipeline at its
    /// working size, as a recording's reader decodes them).
    fn camera_sizes(&self) -> BTreeMap<String, (u32, u32)> {
        self.sim.camera_names().into_iter().enumerate().map(|(c, name)| (name, self.sim.resolution(c))).collect()
    }
}

/// The roadmap of `samples` simulated frame sets (stream `seed`), with the simulator's
/// empty scene as the background and its robot colours declared; the build's progress to
/// `progress`.
pub fn roadmap(
    progress: &dyn Progress,
    sim: &Simulator,
    samples: usize,
    seed: u64,
    options: BuildOptions,
) -> Result<Roadmap, EvalError> {
    roadmap_through(progress, sim, samples, seed, options, Codec::Rendered, ShadowParams::default())
}

/// [`roadmap`], every image (frames and background) through `codec`, the foreground's
/// shadow test set to `shadow`.
pub fn roadmap_through(
    progress: &dyn Progress,
    sim: &Simulator,
    samples: usize,
    seed: u64,
    options: BuildOptions,
    codec: Codec,
    shadow: ShadowParams,
) -> Result<Roadmap, EvalError> {
    let mut source = SimSource::new(sim, samples, seed).with_codec(codec);
    let mut preprocess = PreprocessConfig { links: source.info().link_colors.clone(), ..PreprocessConfig::default() };
    preprocess.foreground.shadow = shadow;
    let config = BuildConfig { options, preprocess };
    let background =
        Background::Models { models: backgrounds(sim, codec)?, description: "simulated empty scene".into() };
    let observers = progress.build(samples as u64);
    Ok(build_roadmap(&mut source, background, &config, &observers)?.roadmap)
}

/// The background model of every camera: its image of the empty scene, through `codec`.
pub fn backgrounds(sim: &Simulator, codec: Codec) -> Result<BackgroundSet, EvalError> {
    let mut set = BackgroundSet::new();
    for view in sim.render_background() {
        let image = codec.image(&view.camera, view.image)?;
        set.insert(view.camera, BackgroundModel::from_image(image));
    }
    Ok(set)
}

/// The scenario's obstacles as the cameras see them (without the robot): the frame set
/// `vrm plan --obstacles` reads from `vrm simulate --obstacles`.
pub fn obstacle_scene(sim: &Simulator) -> FrameSet {
    let views = sim
        .render_obstacles()
        .into_iter()
        .map(|v| View { camera: v.camera, stamp_ns: 0, image: v.image, tracked_points: None })
        .collect();
    FrameSet { time_ns: 0, views, joints: None }
}
