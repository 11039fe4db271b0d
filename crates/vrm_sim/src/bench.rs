//! Throughput measurement for `vrm bench` and the divan benchmark.

use std::time::Instant;

use rayon::prelude::*;

use crate::sim::Simulator;

/// Renders `frames` frame sets (images, masks and tracked points of every camera) of the
/// robot at random configurations and returns frame sets per second; `parallel` renders
/// them with rayon. Configurations are sampled before the clock starts.
#[must_use]
pub fn render_throughput(sim: &Simulator, frames: usize, parallel: bool) -> f64 {
    let qs = sim.sample_configurations(frames.max(1), 0xBE4C);
    let start = Instant::now();
    let pixels: usize = if parallel {
        qs.into_par_iter().enumerate().map(|(i, q)| sim.render_frame(i, q, 1).views.len()).sum()
    } else {
        qs.into_iter().enumerate().map(|(i, q)| sim.render_frame(i, q, 1).views.len()).sum()
    };
    std::hint::black_box(pixels);
    frames.max(1) as f64 / start.elapsed().as_secs_f64().max(1e-12)
}
