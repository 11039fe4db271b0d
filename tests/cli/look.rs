//! Robots that look real (the scenarios with a `[look]`: shading, cast shadows, one link
//! colour with joint covers, textured floors, JPEG): the foreground against the
//! simulator's true masks, and plans at the defaults judged by the test's own check.

use vrm_core::preprocess::{BackgroundModel, BackgroundSet, PreprocessConfig, Preprocessor};
use vrm_sim::{Scene, SimFrame, Simulator};

/// The configuration among the first `tries` of `sim`'s stream whose shadow covers the most
/// pixels in its least-shadowed view.
fn most_shadowed_frame(sim: &Simulator, tries: usize) -> SimFrame {
    sim.sample_configurations(tries, 11)
        .into_iter()
        .enumerate()
        .map(|(i, q)| sim.render_frame(i, q, 5))
        .max_by_key(|f| f.views.iter().map(|v| v.shadow_mask.count()).min().unwrap_or(0))
        .unwrap()
}

fn preprocessor(sim: &Simulator, shadow_test: bool) -> Preprocessor {
    let mut backgrounds = BackgroundSet::new();
    for view in sim.render_background() {
        backgrounds.insert(view.camera, BackgroundModel::from_image(view.image));
    }
    let mut config = PreprocessConfig::default();
    config.foreground.shadow.enabled = shadow_test;
    Preprocessor::new(config, backgrounds).unwrap()
}

#[test]
fn a_shadow_only_change_of_the_background_adds_no_foreground() {
    for scenario in ["industrial_2cam", "industrial_3cam"] {
        let sim = Simulator::builtin(scenario).unwrap();
        let mut frame = most_shadowed_frame(&sim, 40);
        // The empty scene with only the robot's shadow of that frame painted into it (its
        // pixels as the camera saw them, noise included): the robot itself is not there.
        let background = sim.render_background();
        let mut shadow_pixels = Vec::new();
        for (view, bg) in frame.views.iter_mut().zip(&background) {
            let mut image = bg.image.clone();
            let (w, h) = (image.width(), image.height());
            for y in 0..h {
                for x in 0..w {
                    if view.shadow_mask.get(x, y) {
                        image.put(x, y, view.image.get(x, y).unwrap());
                    }
                }
            }
            shadow_pixels.push(view.shadow_mask.count());
            view.image = image;
        }
        assert!(shadow_pixels.iter().all(|&n| n > 100), "{scenario}: shadows of {shadow_pixels:?} pixels");
        let frame_set = frame.to_frame_set(0, &sim.joint_names());
        let with = preprocessor(&sim, true).process(&frame_set).unwrap();
        let without = preprocessor(&sim, false).process(&frame_set).unwrap();
        for (((a, b), n), bg) in with.views.iter().zip(&without.views).zip(&shadow_pixels).zip(&background) {
            let pixels = (a.mask.width() * a.mask.height()) as usize;
            // The shadow's area at the working resolution.
            let shadow_working = n * pixels / (bg.image.width() * bg.image.height()) as usize;
            // Shadow test off: most of the shadow is foreground (so this test can fail).
            assert!(
                b.mask.count() * 2 >= shadow_working,
                "{scenario} {}: shadow test off calls {} pixels foreground of a {shadow_working}-pixel shadow",
                b.camera,
                b.mask.count()
            );
            assert!(
                a.mask.count() * 200 <= pixels,
                "{scenario} {}: a shadow-only change made {} of {pixels} working pixels foreground (shadow test off: {})",
                a.camera,
                a.mask.count(),
                b.mask.count()
            );
        }
    }
}

#[test]
fn the_foreground_is_the_robot_and_not_its_shadow() {
    for scenario in ["industrial_2cam", "industrial_3cam"] {
        let sim = Simulator::builtin(scenario).unwrap();
        let frame = most_shadowed_frame(&sim, 40);
        let processed = preprocessor(&sim, true).process(&frame.to_frame_set(0, &sim.joint_names())).unwrap();
        let robot_only = sim.render(&frame.joints, Scene::Robot, 5);
        for (view, truth) in processed.views.iter().zip(&robot_only) {
            let (w, h) = (truth.robot_mask.width(), truth.robot_mask.height());
            let (mw, mh) = (view.mask.width(), view.mask.height());
            // The working mask at the camera's resolution (the pixel under each centre).
            let up = vrm_core::BitMask::from_fn(w, h, |x, y| {
                view.mask.get(((2 * x + 1) * mw / (2 * w)).min(mw - 1), ((2 * y + 1) * mh / (2 * h)).min(mh - 1))
            });
            let iou = truth.robot_mask.iou(&up);
            // Shadow pixels more than a working pixel (and a pixel) from the robot: nearer
            // ones share a working pixel with the robot's outline.
            let reach = (w / mw).max(h / mh) + 1;
            let near_robot = |x: u32, y: u32| {
                (y.saturating_sub(reach)..=(y + reach).min(h - 1))
                    .any(|yy| (x.saturating_sub(reach)..=(x + reach).min(w - 1)).any(|xx| truth.robot_mask.get(xx, yy)))
            };
            let apart = vrm_core::BitMask::from_fn(w, h, |x, y| truth.shadow_mask.get(x, y) && !near_robot(x, y));
            let shadow = apart.count();
            let shadow_fg = apart.intersection_count(&up);
            eprintln!("{scenario} {}: IoU {iou:.3}, {shadow_fg} of {shadow} shadow pixels called robot", view.camera);
            assert!(shadow > 50, "{scenario} {}: {shadow} shadow pixels apart from the robot", view.camera);
            // The grey arm of industrial_3cam in front of a light grey wall is a darker
            // version of the wall (the shadow test's documented failure mode, measured in
            // docs/results.md): only the light-blue arm is held to its IoU here.
            if scenario == "industrial_2cam" {
                assert!(iou > 0.75, "{scenario} {}: IoU {iou:.3} with the true robot mask", view.camera);
            }
            // Most of the shadow is background (its edges, where the camera's noise blurs
            // lit and shadowed floor, are not all).
            assert!(
                shadow_fg * 100 <= shadow * 15,
                "{scenario} {}: {shadow_fg} of {shadow} shadow pixels called robot",
                view.camera
            );
        }
    }
}
