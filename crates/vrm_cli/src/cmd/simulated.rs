//! The simulator as a pipeline source, for the commands that measure the method
//! (`vrm eval`, `vrm bench plan`): roadmaps and obstacle scenes made in memory by the
//! same flow as `vrm simulate --background --obstacles` followed by
//! `vrm build --background` and `vrm plan --obstacles`, without the files.

use std::sync::Arc;

use vrm_core::preprocess::{BackgroundModel, BackgroundSet, PreprocessConfig};
use vrm_core::roadmap::{BuildOptions, Roadmap};
use vrm_core::{FrameSet, View};
use vrm_pipeline::{
    build_roadmap, link_colors, Background, BuildConfig, FrameSetSource, Observers, SourceError, SourceInfo,
    SourceProgress, BATCH,
};
use vrm_sim::Simulator;

use crate::progress::ProgressObserver;

/// `samples` simulated frame sets of stream `seed`, as a source that declares the
/// robot's colours (as a simulated recording's metadata does).
pub struct SimSource<'a> {
    sim: &'a Simulator,
    frames: vrm_sim::Frames<'a>,
    joint_names: Vec<String>,
    info: SourceInfo,
    delivered: u64,
}

impl<'a> SimSource<'a> {
    /// The source of `samples` frame sets of `sim` from `seed`.
    pub fn new(sim: &'a Simulator, samples: usize, seed: u64) -> Self {
        let info = SourceInfo {
            name: format!("simulated {}", sim.scenario().name),
            cameras: sim.camera_names(),
            joint_names: sim.joint_names(),
            link_colors: link_colors(sim.robot_colors()),
            expected_frame_sets: Some(samples as u64),
        };
        Self {
            sim,
            frames: sim.frames(samples, seed).batch_size(BATCH),
            joint_names: sim.joint_names(),
            info,
            delivered: 0,
        }
    }
}

impl FrameSetSource for SimSource<'_> {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn next_frame_set(&mut self) -> Option<Result<FrameSet, SourceError>> {
        let frame = self.frames.next()?;
        self.delivered += 1;
        Some(Ok(frame.to_frame_set(self.sim.frame_time_ns(0, frame.index), &self.joint_names)))
    }

    fn progress(&self) -> SourceProgress {
        SourceProgress { frame_sets: self.delivered, bytes_read: 0, total_bytes: None }
    }
}

/// The roadmap of `samples` simulated frame sets (stream `seed`), with the simulator's
/// empty scene as the background and its robot colours declared.
pub fn roadmap(
    quiet: bool,
    sim: &Simulator,
    samples: usize,
    seed: u64,
    options: BuildOptions,
) -> anyhow::Result<Roadmap> {
    let mut source = SimSource::new(sim, samples, seed);
    let config = BuildConfig {
        options,
        preprocess: PreprocessConfig { links: source.info().link_colors.clone(), ..PreprocessConfig::default() },
    };
    let background = Background::Models { models: backgrounds(sim), description: "simulated empty scene".into() };
    let observers = Observers::new().with(Arc::new(ProgressObserver::new(quiet, None, Some(samples as u64))));
    Ok(build_roadmap(&mut source, background, &config, &observers)?.roadmap)
}

/// The background model of every camera: its image of the empty scene.
pub fn backgrounds(sim: &Simulator) -> BackgroundSet {
    let mut set = BackgroundSet::new();
    for view in sim.render_background() {
        set.insert(view.camera, BackgroundModel::from_image(view.image));
    }
    set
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
