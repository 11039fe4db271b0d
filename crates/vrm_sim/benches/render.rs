//! Rendering throughput (100×100 unless the scenario says otherwise): one frame set = every camera's image, robot mask,
//! obstacle mask and tracked points.
//!
//! `cargo bench -p vrm_sim` — single-thread figures are `*_frame` (time per frame set),
//! rayon figures are `*_batch_parallel` (items/s over a batch of 256 frame sets).

use divan::{counter::ItemsCount, Bencher};
use rayon::prelude::*;
use vrm_sim::{Scene, Simulator};

fn main() {
    divan::main();
}

const BATCH: usize = 256;

#[allow(clippy::panic, reason = "a benchmark cannot run without its scenario")]
fn sim(name: &str) -> Simulator {
    match Simulator::builtin(name) {
        Ok(s) => s,
        Err(e) => panic!("builtin scenario {name}: {e}"),
    }
}

fn single(bencher: Bencher, name: &str) {
    let sim = sim(name);
    let qs = sim.sample_configurations(1024, 1);
    let mut i = 0;
    bencher.counter(ItemsCount::new(1usize)).bench_local(|| {
        i = (i + 1) % qs.len();
        sim.render(&qs[i], Scene::Robot, i as u64)
    });
}

fn parallel(bencher: Bencher, name: &str) {
    let sim = sim(name);
    let qs = sim.sample_configurations(BATCH, 2);
    bencher.counter(ItemsCount::new(BATCH)).bench_local(|| {
        qs.par_iter().enumerate().map(|(i, q)| sim.render(q, Scene::Robot, i as u64)).collect::<Vec<_>>()
    });
}

#[divan::bench]
fn planar2_frame(bencher: Bencher) {
    single(bencher, "planar2");
}

#[divan::bench]
fn planar2_batch_parallel(bencher: Bencher) {
    parallel(bencher, "planar2");
}

#[divan::bench]
fn crs_a465_two_view_frame(bencher: Bencher) {
    single(bencher, "crs_a465");
}

#[divan::bench]
fn crs_a465_two_view_batch_parallel(bencher: Bencher) {
    parallel(bencher, "crs_a465");
}

/// The realistic look: two shaded 320×240 views with cast shadows.
#[divan::bench]
fn industrial_2cam_frame(bencher: Bencher) {
    single(bencher, "industrial_2cam");
}

/// The same without pixel noise: the cost of shading and shadows alone.
#[divan::bench]
#[allow(clippy::panic, reason = "a benchmark cannot run without its scenario")]
fn industrial_2cam_noise_free_frame(bencher: Bencher) {
    let mut scenario = match vrm_sim::Scenario::builtin("industrial_2cam") {
        Ok(s) => s,
        Err(e) => panic!("builtin scenario industrial_2cam: {e}"),
    };
    scenario.noise_sigma = 0.0;
    let sim = match Simulator::new(scenario) {
        Ok(s) => s,
        Err(e) => panic!("industrial_2cam without noise: {e}"),
    };
    let qs = sim.sample_configurations(1024, 1);
    let mut i = 0;
    bencher.counter(ItemsCount::new(1usize)).bench_local(|| {
        i = (i + 1) % qs.len();
        sim.render(&qs[i], Scene::Robot, i as u64)
    });
}

#[divan::bench]
fn industrial_2cam_batch_parallel(bencher: Bencher) {
    parallel(bencher, "industrial_2cam");
}

#[divan::bench]
fn industrial_3cam_frame(bencher: Bencher) {
    single(bencher, "industrial_3cam");
}

#[divan::bench]
fn planar3_frame(bencher: Bencher) {
    single(bencher, "planar3");
}

#[divan::bench]
fn mobile_frame(bencher: Bencher) {
    single(bencher, "mobile");
}

/// The `frames` iterator end to end (sampling + rayon batches), per frame set.
#[divan::bench(args = ["planar2", "crs_a465"])]
fn frames_iterator(bencher: Bencher, name: &str) {
    let sim = sim(name);
    bencher.counter(ItemsCount::new(BATCH)).bench_local(|| sim.frames(BATCH, 3).count());
}
