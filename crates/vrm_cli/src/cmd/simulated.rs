//! Roadmaps and obstacle scenes made in memory from a simulator, for the commands that
//! measure the method (`vrm eval`, `vrm bench plan`): the same pipeline as
//! `vrm simulate --background --obstacles` followed by `vrm build --background` and
//! `vrm plan --obstacles`, without the files.

use anyhow::Context as _;
use rayon::prelude::*;
use vrm_core::preprocess::{BackgroundModel, BackgroundSet, PreprocessConfig, Preprocessor};
use vrm_core::roadmap::{BuildOptions, Roadmap, RoadmapBuilder};
use vrm_core::BitMask;
use vrm_sim::Simulator;

use crate::cmd::pipeline::{self, BATCH};

/// The roadmap of `samples` simulated frame sets (stream `seed`), with the simulator's
/// empty scene as the background and its robot colours declared (as a simulated
/// recording's metadata declares them), and the preprocessor its queries go through.
pub fn roadmap(
    quiet: bool,
    sim: &Simulator,
    samples: usize,
    seed: u64,
    options: BuildOptions,
) -> anyhow::Result<(Roadmap, Preprocessor)> {
    let config = PreprocessConfig { links: pipeline::link_colors(sim.robot_colors()), ..PreprocessConfig::default() };
    let backgrounds = backgrounds(sim);
    let pre = Preprocessor::new(config.clone(), backgrounds.clone())?;
    let mut builder = RoadmapBuilder::new(options, config)?;
    let joint_names = sim.joint_names();
    let bar = crate::progress::bar(quiet, samples as u64, "simulating");
    let mut frames = sim.frames(samples, seed).batch_size(BATCH);
    loop {
        let batch: Vec<_> = frames.by_ref().take(BATCH).collect();
        if batch.is_empty() {
            break;
        }
        let processed = batch
            .par_iter()
            .map(|f| {
                let fs = f.to_frame_set(sim.frame_time_ns(0, f.index), &joint_names);
                pre.process(&fs).with_context(|| format!("simulated frame {}", f.index))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        builder.push(&processed)?;
        bar.inc(batch.len() as u64);
    }
    bar.finish_and_clear();
    let spinner = crate::progress::spinner(quiet, "k-NN graph");
    let (mut roadmap, _) = builder.finish(&format!("simulated {}", sim.scenario().name), "simulated empty scene")?;
    spinner.finish_and_clear();
    roadmap.backgrounds = backgrounds;
    Ok((roadmap, pre))
}

/// The background model of every camera: its image of the empty scene.
pub fn backgrounds(sim: &Simulator) -> BackgroundSet {
    let mut set = BackgroundSet::new();
    for view in sim.render_background() {
        set.insert(view.camera, BackgroundModel::from_image(view.image));
    }
    set
}

/// The scenario's obstacles as `vrm plan` sees them: each camera's obstacle image
/// through background subtraction, grown by `margin_px`.
pub fn obstacle_masks(sim: &Simulator, pre: &Preprocessor, margin_px: u32) -> anyhow::Result<Vec<BitMask>> {
    sim.render_obstacles()
        .into_iter()
        .map(|view| {
            pre.obstacle_mask(&view.camera, &view.image)
                .map(|m| m.dilated(margin_px))
                .with_context(|| format!("obstacle image of camera {}", view.camera))
        })
        .collect()
}
