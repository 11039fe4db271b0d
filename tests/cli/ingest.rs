//! Ingest on the bundled simulated recordings: streamed frame sets, background subtraction
//! against the simulator's true robot masks (re-rendered from the recorded joint states).

use vrm_core::preprocess::{BackgroundModel, BackgroundSet, LinkColor, PreprocessConfig, Preprocessor};
use vrm_core::{BitMask, FrameSet};
use vrm_mcap::{FrameSetReader, IngestOptions};
use vrm_sim::Simulator;

use crate::common::repo;

fn read_all(path: &std::path::Path) -> Vec<FrameSet> {
    FrameSetReader::open(path, IngestOptions::default())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .collect::<Result<Vec<_>, _>>()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Mean and minimum IoU of the foreground masks against the true masks, per camera.
fn mask_agreement(
    scenario: &str,
    frames: &[FrameSet],
    config: &PreprocessConfig,
    backgrounds: &BackgroundSet,
) -> Vec<(String, f64, f64)> {
    let sim = Simulator::builtin(scenario).unwrap();
    let pre = Preprocessor::new(config.clone(), backgrounds.clone()).unwrap();
    let cameras = sim.camera_names();
    let mut ious = vec![Vec::new(); cameras.len()];
    for fs in frames {
        let joints = fs.joints.as_ref().expect("simulated frame sets carry joint states");
        assert_eq!(joints.names, sim.joint_names());
        let processed = pre.process(fs).unwrap();
        for (c, camera) in cameras.iter().enumerate() {
            let view = processed.view(camera).expect("every camera in every frame set");
            let truth: BitMask = sim.robot_mask(&joints.positions, c);
            ious[c].push(view.mask.iou(&truth));
        }
    }
    cameras
        .iter()
        .zip(ious)
        .map(|(camera, v)| {
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let min = v.iter().copied().fold(f64::INFINITY, f64::min);
            (camera.clone(), mean, min)
        })
        .collect()
}

fn recorded_background(path: &std::path::Path) -> (PreprocessConfig, BackgroundSet) {
    let frames = read_all(path);
    assert_eq!(frames.len(), 1);
    let mut set = BackgroundSet::new();
    for view in &frames[0].views {
        set.insert(view.camera.clone(), BackgroundModel::from_image(view.image.clone()));
    }
    (PreprocessConfig::default(), set)
}

/// The per-pixel median over the roadmap's own frames. Pixels the robot covers in every
/// frame (around a planar arm's base joint) have no background sample at all, so the
/// estimator is told the link colours: it ignores samples of them, and the preprocessor
/// decides never-uncovered pixels by link colour.
fn median_background(scenario: &str, frames: &[FrameSet]) -> (PreprocessConfig, BackgroundSet) {
    let sim = Simulator::builtin(scenario).unwrap();
    let config = PreprocessConfig {
        links: sim
            .robot_colors()
            .into_iter()
            .enumerate()
            .map(|(i, rgb)| LinkColor { name: format!("link{i}"), rgb })
            .collect(),
        ..PreprocessConfig::default()
    };
    let mut estimator = config.background_estimator();
    for fs in frames {
        estimator.push(fs).unwrap();
    }
    let backgrounds = estimator.finish();
    (config, backgrounds)
}

fn check_masks(scenario: &str, frames: &[FrameSet], background: &std::path::Path) -> Vec<String> {
    let mut failures = Vec::new();
    for (source, (config, backgrounds)) in [
        ("background recording", recorded_background(background)),
        ("per-pixel median", median_background(scenario, frames)),
    ] {
        for (camera, mean, min) in mask_agreement(scenario, frames, &config, &backgrounds) {
            eprintln!("{scenario} {camera} ({source}): mean IoU {mean:.4}, min {min:.4}");
            if mean < 0.95 {
                failures.push(format!("{scenario}/{camera} with the {source}: mean IoU {mean:.4} < 0.95"));
            }
        }
    }
    failures
}

#[test]
fn foreground_masks_match_the_true_robot_masks() {
    let mut failures = Vec::new();
    for scenario in ["planar2", "crs_a465"] {
        let dir = repo().join(format!("recordings/{scenario}"));
        let frames = read_all(&dir.join("roadmap.mcap"));
        assert_eq!(frames.len(), 2000, "{scenario}: every frame set of the sample is complete");
        failures.extend(check_masks(scenario, &frames, &dir.join("background.mcap")));
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn foreground_masks_match_on_every_other_scenario() {
    let dir = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    // (scenario, pixel noise sigma): the last one adds sensor noise to the images.
    for (scenario, noise) in [("planar3", "0"), ("scara", "0"), ("mobile", "0"), ("planar2", "3")] {
        let rec = dir.path().join(format!("{scenario}-{noise}.mcap"));
        let bg = dir.path().join(format!("{scenario}-{noise}-bg.mcap"));
        crate::common::vrm_ok(&[
            "-q",
            "simulate",
            scenario,
            "--samples",
            "300",
            "--seed",
            "5",
            "--noise",
            noise,
            "--out",
            crate::common::arg(&rec),
            "--background",
            crate::common::arg(&bg),
        ]);
        let frames = read_all(&rec);
        assert_eq!(frames.len(), 300);
        failures.extend(check_masks(scenario, &frames, &bg));
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn bundled_recordings_stream_with_joints_and_tracked_points() {
    let frames = read_all(&repo().join("recordings/crs_a465/roadmap.mcap"));
    let sim = Simulator::builtin("crs_a465").unwrap();
    assert_eq!(frames.len(), 2000);
    let mut last = i64::MIN;
    for fs in &frames {
        assert!(fs.time_ns > last, "frame sets come in time order");
        last = fs.time_ns;
        assert_eq!(fs.cameras().collect::<Vec<_>>(), ["front", "side"]);
        for view in &fs.views {
            assert_eq!((view.image.width(), view.image.height()), (100, 100));
            assert!(view.tracked_points.as_ref().is_some_and(|p| !p.is_empty()));
        }
    }
    // The recorded joints re-render to the recorded image exactly (noise-free scenario).
    for fs in frames.iter().step_by(250) {
        let q = &fs.joints.as_ref().unwrap().positions;
        let views = sim.render(q, vrm_sim::Scene::Robot, 0);
        for (rendered, recorded) in views.iter().zip(&fs.views) {
            assert!(rendered.image == recorded.image, "frame at {} ns, camera {}", fs.time_ns, recorded.camera);
        }
    }
}
