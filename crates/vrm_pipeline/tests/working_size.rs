//! Working resolution from the camera, end to end on simulated JPEG
//! recordings: each camera at its native size and aspect (long side capped at 128), cameras
//! of different sizes in one roadmap, images of another size than the roadmap's camera
//! refused with the camera and both sizes named, and roadmaps written before native sizes
//! existed (a fixed 100×100 in their HEAD) still meaning a fixed size.
#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions: a failure is a panic

use std::path::Path;

use vrm_core::preprocess::{resize_mask, MaskResize, PreprocessConfig};
use vrm_core::roadmap::{file, BuildOptions, Roadmap, FORMAT_VERSION};
use vrm_core::{BitMask, FrameSet, View};
use vrm_mcap::writer::{ImageFormat, RecordingWriter, WriterOptions};
use vrm_mcap::IngestOptions;
use vrm_pipeline::{
    build_roadmap, link_colors, Background, BuildConfig, McapSource, NoObserver, PlanService, ServiceOptions,
};
use vrm_sim::{CameraSpec, Scenario, SimFrame, Simulator};

/// JPEG quality of the recordings.
const QUALITY: u8 = 90;

/// `scenario` with its cameras at `sizes` (in camera order).
fn simulator(scenario: &str, sizes: &[(u32, u32)]) -> Simulator {
    let mut s = Scenario::resolve(scenario).unwrap();
    assert_eq!(s.cameras.len(), sizes.len());
    for (c, &(w, h)) in s.cameras.iter_mut().zip(sizes) {
        match c {
            CameraSpec::Orthographic(o) => (o.width, o.height) = (w, h),
            CameraSpec::Perspective(p) => (p.width, p.height) = (w, h),
        }
    }
    Simulator::new(s).unwrap()
}

fn write_jpeg(path: &Path, sets: &[FrameSet]) {
    write_jpeg_at(path, sets, QUALITY);
}

fn write_jpeg_at(path: &Path, sets: &[FrameSet], quality: u8) {
    let file = std::fs::File::create(path).unwrap();
    let options =
        WriterOptions { image_format: ImageFormat::FoxgloveCompressedJpeg(quality), ..WriterOptions::default() };
    let mut w = RecordingWriter::new(std::io::BufWriter::new(file), options).unwrap();
    w.write_frame_sets(sets).unwrap();
    w.finish().unwrap();
}

fn scene(sim: &Simulator, views: Vec<vrm_sim::RenderedView>) -> FrameSet {
    let _ = sim;
    let views = views.into_iter().map(|v| View { camera: v.camera, stamp_ns: 0, image: v.image, tracked_points: None });
    FrameSet { time_ns: 0, views: views.collect(), joints: None }
}

/// A JPEG recording of `n` poses and one of the empty scene, in `dir`; the poses' frames.
fn recording(sim: &Simulator, dir: &Path, n: usize) -> (std::path::PathBuf, std::path::PathBuf, Vec<SimFrame>) {
    recording_at(sim, dir, n, QUALITY)
}

/// [`recording`] at JPEG `quality`.
fn recording_at(
    sim: &Simulator,
    dir: &Path,
    n: usize,
    quality: u8,
) -> (std::path::PathBuf, std::path::PathBuf, Vec<SimFrame>) {
    let names = sim.joint_names();
    let frames: Vec<SimFrame> = sim.frames(n, 11).collect();
    let sets: Vec<FrameSet> = frames.iter().map(|f| f.to_frame_set(sim.frame_time_ns(0, f.index), &names)).collect();
    let (rec, bg) = (dir.join("rec.mcap"), dir.join("bg.mcap"));
    write_jpeg_at(&rec, &sets, quality);
    write_jpeg_at(&bg, &[scene(sim, sim.render_background())], quality);
    (rec, bg, frames)
}

/// Builds `rec` with `preprocess` (and the simulator's link colours), the background the
/// median of `bg`, both read for that preprocessing, as `vrm build` does.
fn build(sim: &Simulator, rec: &Path, bg: &Path, preprocess: PreprocessConfig) -> Roadmap {
    let ingest = IngestOptions::default().for_preprocess(&preprocess);
    let preprocess = PreprocessConfig { links: link_colors(sim.robot_colors()), ..preprocess };
    let config = BuildConfig { options: BuildOptions { k: 8, ..BuildOptions::default() }, preprocess };
    let mut bg_source = McapSource::open(bg, McapSource::query_options(ingest.clone())).unwrap();
    let models = vrm_pipeline::median_background(&mut bg_source).unwrap();
    let background = Background::Models { models, description: "recording bg.mcap".into() };
    let mut source = McapSource::open(rec, ingest).unwrap();
    build_roadmap(&mut source, background, &config, &NoObserver).unwrap().roadmap
}

/// Mean and smallest IoU of view `c`'s node masks against the simulator's robot masks,
/// averaged (majority) to the view's size.
fn mask_iou(roadmap: &Roadmap, frames: &[SimFrame], c: usize) -> (f64, f64) {
    assert_eq!(roadmap.len(), frames.len());
    let (w, h) = (roadmap.params().cameras[c].width, roadmap.params().cameras[c].height);
    let ious: Vec<f64> = frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let truth = &f.views[c].robot_mask;
            let truth = if (truth.width(), truth.height()) == (w, h) {
                truth.clone()
            } else {
                resize_mask(truth, w, h, MaskResize::Majority)
            };
            roadmap.views()[c].mask(i).unwrap().iou(&truth)
        })
        .collect();
    (ious.iter().sum::<f64>() / ious.len() as f64, ious.iter().copied().fold(f64::INFINITY, f64::min))
}

fn cameras(roadmap: &Roadmap) -> Vec<(String, u32, u32, Option<[u32; 2]>)> {
    roadmap.params().cameras.iter().map(|c| (c.name.clone(), c.width, c.height, c.source_size)).collect()
}

#[test]
fn a_jpeg_4_3_recording_builds_at_its_native_aspect() {
    let sim = simulator("planar2", &[(128, 96)]);
    let dir = tempfile::tempdir().unwrap();
    let (rec, bg, frames) = recording(&sim, dir.path(), 120);
    let roadmap = build(&sim, &rec, &bg, PreprocessConfig::default());
    assert_eq!(cameras(&roadmap), [("top".to_string(), 128, 96, Some([128, 96]))]);
    let (mean, min) = mask_iou(&roadmap, &frames, 0);
    eprintln!("planar2 128x96 JPEG q{QUALITY}, native: mask IoU vs truth mean {mean:.4}, min {min:.4}");
    assert!(mean >= 0.9 && min >= 0.75, "mean {mean}, min {min}");
    // `--resolution 100x100` still overrides: every camera at a fixed size (aspect lost).
    let fixed = build(&sim, &rec, &bg, PreprocessConfig::fixed(100, 100));
    assert_eq!(cameras(&fixed), [("top".to_string(), 100, 100, Some([128, 96]))]);
    let (fixed_mean, _) = mask_iou(&fixed, &frames, 0);
    eprintln!("the same at a fixed 100x100: mean IoU {fixed_mean:.4}");
}

/// A camera at JPEG quality 75 (its ringing passes the default threshold of 20): the build
/// finds the quality in the images' tables, records it, and raises the camera's threshold
/// above the codec's error, so its masks lose the halo; the roadmap's own preprocessor (what
/// queries and obstacle images go through) thresholds alike.
#[test]
fn a_low_quality_jpeg_camera_gets_a_threshold_above_its_codec_error() {
    let sim = simulator("planar2", &[(128, 96)]);
    let dir = tempfile::tempdir().unwrap();
    let (rec, bg, frames) = recording_at(&sim, dir.path(), 120, 75);
    let roadmap = build(&sim, &rec, &bg, PreprocessConfig::default());
    let pre = &roadmap.params().preprocess;
    assert_eq!(pre.jpeg_quality.iter().map(|(c, &q)| (c.as_str(), q)).collect::<Vec<_>>(), [("top", 75)]);
    assert_eq!(pre.threshold_for("top", (128, 96), (128, 96)), 39);
    // The same recording with the threshold left at 20 (a configured quality is kept:
    // quality 100 raises nothing).
    let mut unraised = PreprocessConfig::default();
    unraised.jpeg_quality.insert("top".into(), 100);
    let before = build(&sim, &rec, &bg, unraised);
    assert_eq!(before.params().preprocess.threshold_for("top", (128, 96), (128, 96)), 20);
    let ((mean, min), (mean_before, min_before)) = (mask_iou(&roadmap, &frames, 0), mask_iou(&before, &frames, 0));
    let pixels = |r: &Roadmap| (0..r.len()).map(|i| r.views()[0].mask(i).unwrap().count()).sum::<usize>();
    let truth: usize = frames.iter().map(|f| f.views[0].robot_mask.count()).sum();
    eprintln!(
        "planar2 128x96 JPEG q75: mask IoU vs truth, threshold 39: mean {mean:.4} min {min:.4}, {} px; \
         threshold 20: mean {mean_before:.4} min {min_before:.4}, {} px; truth {truth} px",
        pixels(&roadmap),
        pixels(&before)
    );
    assert!(mean > mean_before + 0.02, "raised {mean} against {mean_before}");
    assert!(pixels(&before) > truth * 11 / 10, "the halo at 20: {} px against {truth}", pixels(&before));
    assert!(pixels(&roadmap) < pixels(&before), "the halo is gone");
    // Through the file, node images give the node's own masks again.
    let path = dir.path().join("roadmap.vrm");
    roadmap.save(&path).unwrap();
    let loaded = Roadmap::load(&path).unwrap();
    assert_eq!(loaded.params().preprocess.jpeg_quality, roadmap.params().preprocess.jpeg_quality);
    let pre = loaded.preprocessor().unwrap();
    let query = McapSource::query_options(IngestOptions::default().for_preprocess(&loaded.params().preprocess));
    for i in [0, 7, 50] {
        let fs = McapSource::read_nth(&rec, i, query.clone()).unwrap();
        let mask = pre.foreground_mask("top", &fs.views[0].image).unwrap();
        assert_eq!(Some(mask), loaded.views()[0].mask(i), "node {i}");
    }
}

/// The threshold follows each camera's averaging: at quality 75 a 640×480 camera worked at
/// 128×96 averages 5×5 pixels and keeps 20, a 100×100 camera worked as it is gets 39; the
/// nodes were thresholded as the roadmap's own preprocessor thresholds queries.
#[test]
fn a_jpeg_camera_averaged_down_keeps_the_default_threshold() {
    let sim = simulator("crs_a465", &[(640, 480), (100, 100)]);
    let dir = tempfile::tempdir().unwrap();
    let (rec, bg, _) = recording_at(&sim, dir.path(), 30, 75);
    let roadmap = build(&sim, &rec, &bg, PreprocessConfig::default());
    let pre = roadmap.preprocessor().unwrap();
    assert_eq!((pre.foreground_threshold("front"), pre.foreground_threshold("side")), (Some(20), Some(39)));
    let mut query = McapSource::query_options(IngestOptions::default().for_preprocess(&roadmap.params().preprocess));
    query.decode.camera_source_size = roadmap.camera_sizes();
    for i in [0, 11, 29] {
        let fs = McapSource::read_nth(&rec, i, query.clone()).unwrap();
        for (v, camera) in ["front", "side"].into_iter().enumerate() {
            let mask = pre.foreground_mask(camera, &fs.views[v].image).unwrap();
            assert_eq!(Some(mask), roadmap.views()[v].mask(i), "node {i} camera {camera}");
        }
    }
}

/// crs_a465 with a 640×480 `front` camera and a 100×100 `side` camera: one roadmap, each
/// camera at its own working size; the file keeps both sizes; obstacle and query images of
/// another size are errors naming the camera and both sizes.
#[test]
fn cameras_of_different_sizes_and_images_of_the_wrong_size() {
    let sim = simulator("crs_a465", &[(640, 480), (100, 100)]);
    let dir = tempfile::tempdir().unwrap();
    let (rec, bg, frames) = recording(&sim, dir.path(), 60);
    let roadmap = build(&sim, &rec, &bg, PreprocessConfig::default());
    let want = [("front".to_string(), 128, 96, Some([640, 480])), ("side".to_string(), 100, 100, Some([100, 100]))];
    assert_eq!(cameras(&roadmap), want);
    let ious: Vec<(f64, f64)> = (0..want.len()).map(|c| mask_iou(&roadmap, &frames, c)).collect();
    for (camera, (mean, min)) in want.iter().zip(&ious) {
        eprintln!("crs_a465 camera {camera:?}: mask IoU vs truth mean {mean:.4}, min {min:.4}");
    }
    // Measured: front 0.83 (min 0.79), side 0.98 (min 0.95). A working pixel of the 640x480
    // camera averages 5x5 source pixels, and on the arm's edges the foreground threshold takes
    // pixels the robot covers only partly, which the majority-resized truth leaves out (the
    // same drop as planar2's 0.95 native against 0.86 at a fixed 100x100).
    for ((camera, &(mean, min)), floor) in want.iter().zip(&ious).zip([0.78, 0.9]) {
        assert!(mean >= floor && min >= 0.6, "camera {camera:?}: mean {mean}, min {min}");
    }
    // Through the file: sizes kept, and the service's preprocessor works each camera at
    // its own size.
    let path = dir.path().join("roadmap.vrm");
    roadmap.save(&path).unwrap();
    let service = PlanService::open(&path, ServiceOptions::default()).unwrap();
    service.with_state(|s| {
        assert_eq!(cameras(s.roadmap()), want);
        assert_eq!(s.preprocessor().working_size("front"), Some((128, 96)));
        assert_eq!(s.preprocessor().working_size("side"), Some((100, 100)));
    });
    // The obstacle scene at the cameras' sizes (JPEG, read as `vrm plan` reads it) is fine.
    let mut query_ingest =
        McapSource::query_options(IngestOptions::default().for_preprocess(&roadmap.params().preprocess));
    query_ingest.decode.camera_source_size = roadmap.camera_sizes();
    let obstacles = dir.path().join("obstacles.mcap");
    write_jpeg(&obstacles, &[scene(&sim, sim.render_obstacles())]);
    let obstacle_scene = McapSource::read_nth(&obstacles, 0, query_ingest.clone()).unwrap();
    service.set_obstacles(&obstacle_scene, "obstacles.mcap").unwrap();
    let masks = service.with_state(|s| s.obstacle_masks(&obstacle_scene, "obstacles.mcap")).unwrap();
    let sizes: Vec<(u32, u32)> = masks.iter().map(|m| (m.width(), m.height())).collect();
    assert_eq!(sizes, [(128, 96), (100, 100)]);
    assert!(masks.iter().all(|m| m.count() > 0), "the scenario's obstacles are seen by both cameras");
    let free = service.with_state(|s| s.checker().free_count());
    assert!(free > 0 && free < 60, "some nodes, not all, collide: {free} of 60 free");
    // A 480x360 front image (neither the camera's 640x480, nor a JPEG DCT scale of it such
    // as 320x240, which a scaled decode gives, nor its working 128x96): refused by the service, naming the camera and both sizes ...
    let small = simulator("crs_a465", &[(480, 360), (100, 100)]);
    let wrong = scene(&small, small.render_obstacles());
    let err = anyhow_chain(&service.set_obstacles(&wrong, "wrong.mcap").unwrap_err());
    assert!(
        err.contains("camera `front`: image is 480x360, but the camera's images are 640x480 (worked at 128x96)"),
        "{err}"
    );
    // ... as a start pose too,
    let start = scene(&small, small.render(&frames[0].joints, vrm_sim::Scene::Robot, 0));
    let goal = scene(&sim, sim.render(&frames[1].joints, vrm_sim::Scene::Robot, 0));
    let query = vrm_pipeline::PlanQuery::new(vrm_pipeline::Pose::Images(start), vrm_pipeline::Pose::Images(goal));
    let err = anyhow_chain(&service.plan(&query).unwrap_err());
    assert!(err.contains("camera `front`: image is 480x360, but the camera's images are 640x480"), "{err}");
    // ... and by the reader of a query recording, on the encoded size (not silently
    // decoded to fit).
    let wrong_file = dir.path().join("wrong.mcap");
    write_jpeg(&wrong_file, &[wrong]);
    let err = anyhow_chain(&McapSource::read_nth(&wrong_file, 0, query_ingest).unwrap_err());
    assert!(err.contains("camera `front` image is 480x360, but the camera is 640x480 (worked at 128x96)"), "{err}");
}

/// Every message of an error's chain, joined.
fn anyhow_chain(e: &dyn std::error::Error) -> String {
    let mut out = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        out.push_str(": ");
        out.push_str(&s.to_string());
        source = s.source();
    }
    out
}

/// A roadmap file written before native sizes existed: its HEAD has `"width":100,"height":100`
/// and neither `max_side`, nor the cameras' JPEG quality, nor their `source_size`. It loads as the fixed 100×100 it
/// meant (a 128×96 camera still worked at 100×100), and answers queries.
#[test]
fn an_old_fixed_size_head_still_means_fixed() {
    let sim = simulator("planar2", &[(128, 96)]);
    let dir = tempfile::tempdir().unwrap();
    let (rec, bg, _) = recording(&sim, dir.path(), 80);
    let roadmap = build(&sim, &rec, &bg, PreprocessConfig::fixed(100, 100));
    let path = dir.path().join("new.vrm");
    roadmap.save(&path).unwrap();
    // Rewrite the HEAD as the previous format wrote it.
    let mut sections = file::read(&path, FORMAT_VERSION).unwrap();
    let head = sections.iter_mut().find(|s| &s.tag == b"HEAD").unwrap();
    let mut json: serde_json::Value = serde_json::from_slice(&head.data).unwrap();
    let params = json.get_mut("params").unwrap();
    let preprocess = params.get_mut("preprocess").unwrap().as_object_mut().unwrap();
    assert_eq!((preprocess["width"].as_u64(), preprocess["height"].as_u64()), (Some(100), Some(100)));
    assert!(preprocess.remove("max_side").is_some());
    // Nor the JPEG quality of its cameras (a roadmap without it thresholds at the default).
    assert_eq!(preprocess.remove("jpeg_quality"), Some(serde_json::json!({ "top": QUALITY })));
    for c in params.get_mut("cameras").unwrap().as_array_mut().unwrap() {
        assert!(c.as_object_mut().unwrap().remove("source_size").is_some());
    }
    head.data = serde_json::to_vec(&json).unwrap();
    let old = dir.path().join("old.vrm");
    file::write(&old, FORMAT_VERSION, &sections).unwrap();

    let loaded = Roadmap::load(&old).unwrap();
    let want = PreprocessConfig { links: link_colors(sim.robot_colors()), ..PreprocessConfig::fixed(100, 100) };
    assert_eq!(loaded.params().preprocess, want);
    assert_eq!(cameras(&loaded), [("top".to_string(), 100, 100, None)]);
    assert_eq!(loaded.views(), roadmap.views());
    let service = PlanService::open(&old, ServiceOptions::default()).unwrap();
    // A query read as `vrm ik` reads it (the roadmap's working size), located at 100x100.
    let ingest = McapSource::query_options(IngestOptions::default().for_preprocess(&loaded.params().preprocess));
    let queries = McapSource::read_all(&rec, ingest).unwrap();
    let processed = service.with_state(|s| s.preprocess(&queries[..2], &["q0".into(), "q1".into()])).unwrap();
    let mask: &BitMask = &processed[0].views[0].mask;
    assert_eq!((mask.width(), mask.height()), (100, 100));
    let located = service.locate(&queries[..2], 1, "rec.mcap").unwrap();
    assert_eq!(located.len(), 2);
}
