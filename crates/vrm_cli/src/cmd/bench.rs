//! `vrm bench`: throughput of the pipeline's stages on this machine, measured, not asserted.
//!
//! - `render`: the simulator (images, masks and tracked points of every camera).
//! - `ingest`: a two-camera 100×100 PNG recording (the CRS A465 sample's format) read from
//!   memory: decode + sync + foreground masks, end to end.

use std::io::Cursor;
use std::time::Instant;

use anyhow::Context as _;
use rayon::prelude::*;
use vrm_core::preprocess::{BackgroundModel, BackgroundSet, PreprocessConfig, Preprocessor};
use vrm_core::FrameSet;
use vrm_mcap::writer::{RecordingWriter, WriterOptions};
use vrm_mcap::{FrameSetReader, IngestOptions};
use vrm_sim::Simulator;

use crate::cmd::Context;
use crate::output::{print_json, print_line};

/// Arguments of `vrm bench`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Which stage to measure.
    #[arg(value_enum, default_value_t = Stage::All)]
    pub stage: Stage,
    /// Frame sets per measurement.
    #[arg(long, default_value_t = 4000)]
    pub frames: usize,
    /// Repetitions; the best is reported (least disturbed by other work on the machine).
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Print the results as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// A stage of the pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Stage {
    /// Every stage below.
    All,
    /// Simulated rendering (planar2, crs_a465).
    Render,
    /// Decode + sync + foreground masks of a two-camera PNG recording.
    Ingest,
}

#[derive(Debug, serde::Serialize)]
struct Measurement {
    name: String,
    frames: usize,
    threads: usize,
    best_per_s: f64,
    median_per_s: f64,
}

/// Runs `vrm bench`.
pub fn run(_ctx: &Context, args: &Args) -> anyhow::Result<()> {
    anyhow::ensure!(args.frames > 0, "--frames must be at least 1");
    anyhow::ensure!(args.repeat > 0, "--repeat must be at least 1");
    let mut results = Vec::new();
    if matches!(args.stage, Stage::All | Stage::Render) {
        for scenario in ["planar2", "crs_a465"] {
            let sim = Simulator::builtin(scenario)?;
            for parallel in [false, true] {
                let rates: Vec<f64> = (0..args.repeat)
                    .map(|_| vrm_sim::render_throughput(&sim, args.frames, parallel))
                    .collect();
                results.push(measurement(
                    format!("render {scenario} ({} views)", sim.camera_names().len()),
                    args.frames,
                    if parallel { rayon::current_num_threads() } else { 1 },
                    rates,
                ));
            }
        }
    }
    if matches!(args.stage, Stage::All | Stage::Ingest) {
        let (bytes, backgrounds) = crs_recording(args.frames)?;
        let rates = (0..args.repeat)
            .map(|_| ingest_rate(&bytes, &backgrounds, args.frames))
            .collect::<anyhow::Result<Vec<f64>>>()?;
        results.push(measurement(
            "ingest crs_a465 png 2x100x100 (decode+sync+masks)".into(),
            args.frames,
            rayon::current_num_threads(),
            rates,
        ));
    }
    if args.json {
        return print_json(&results);
    }
    if cfg!(debug_assertions) {
        print_line("(a debug build: `cargo run --release -p vrm_cli -- bench` measures the real speed)")?;
    }
    for m in &results {
        print_line(&format!(
            "{:<52} {:>10.0} frame sets/s (best of {}, median {:.0}; {} frames, {} threads)",
            m.name, m.best_per_s, args.repeat, m.median_per_s, m.frames, m.threads
        ))?;
    }
    Ok(())
}

fn measurement(name: String, frames: usize, threads: usize, mut rates: Vec<f64>) -> Measurement {
    rates.sort_by(f64::total_cmp);
    Measurement {
        name,
        frames,
        threads,
        best_per_s: rates.last().copied().unwrap_or(0.0),
        median_per_s: rates.get(rates.len() / 2).copied().unwrap_or(0.0),
    }
}

/// A CRS A465 recording in memory (PNG, two views) and its backgrounds.
fn crs_recording(frames: usize) -> anyhow::Result<(Vec<u8>, BackgroundSet)> {
    let sim = Simulator::builtin("crs_a465")?;
    let names = sim.joint_names();
    let mut bytes = Vec::new();
    {
        let mut writer = RecordingWriter::new(Cursor::new(&mut bytes), WriterOptions::default())?;
        let all: Vec<_> = sim.frames(frames, 1).collect();
        for chunk in all.chunks(256) {
            let sets: Vec<FrameSet> = chunk
                .iter()
                .map(|f| f.to_frame_set(sim.frame_time_ns(0, f.index), &names))
                .collect();
            writer.write_frame_sets(&sets)?;
        }
        writer.finish()?;
    }
    let mut backgrounds = BackgroundSet::new();
    for view in sim.render_background() {
        backgrounds.insert(view.camera, BackgroundModel::from_image(view.image));
    }
    Ok((bytes, backgrounds))
}

/// Frame sets per second through decode + sync + foreground masks.
fn ingest_rate(bytes: &[u8], backgrounds: &BackgroundSet, frames: usize) -> anyhow::Result<f64> {
    let pre = Preprocessor::new(PreprocessConfig::default(), backgrounds.clone())?;
    let start = Instant::now();
    let reader = FrameSetReader::new(Cursor::new(bytes), "bench.mcap", IngestOptions::default())?;
    let mut batch = Vec::with_capacity(256);
    let mut masked = 0usize;
    let mut flush = |batch: &mut Vec<FrameSet>| -> anyhow::Result<()> {
        let done = batch
            .par_iter()
            .map(|fs| pre.process(fs).map(|p| p.views.len()))
            .collect::<Result<Vec<_>, _>>()?;
        masked += done.len();
        batch.clear();
        Ok(())
    };
    for fs in reader {
        batch.push(fs.context("reading the benchmark recording")?);
        if batch.len() == 256 {
            flush(&mut batch)?;
        }
    }
    flush(&mut batch)?;
    anyhow::ensure!(masked == frames, "benchmark read {masked} of {frames} frame sets");
    Ok(frames as f64 / start.elapsed().as_secs_f64().max(1e-12))
}
