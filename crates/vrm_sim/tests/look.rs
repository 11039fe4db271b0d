//! The realistic look (`[look]`): shading, cast shadows and their ground truth, checked
//! against independent geometry.
#![allow(clippy::unwrap_used, clippy::panic, reason = "the helpers fail the test that calls them")]

use std::path::Path;

use vrm_core::RgbImage;
use vrm_sim::{Scene, Simulator};

fn write_png(path: &Path, image: &RgbImage) -> Result<(), Box<dyn std::error::Error>> {
    let file = std::fs::File::create(path)?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), image.width(), image.height());
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::High);
    enc.write_header()?.write_image_data(image.as_raw())?;
    Ok(())
}

/// Writes pictures of an industrial_2cam frame (both views, with the obstacle) and the
/// front view of an industrial_3cam frame to `docs/img/`
/// (`cargo test -p vrm_sim --test look -- --ignored`).
#[test]
#[ignore = "writes the documentation's pictures"]
fn write_doc_pictures() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/img");
    std::fs::create_dir_all(&dir).unwrap();
    let sim = Simulator::builtin("industrial_2cam").unwrap();
    for v in sim.render(&[1.3, 0.75, 0.7], Scene::RobotAndObstacles, 1) {
        write_png(&dir.join(format!("industrial_2cam_{}.png", v.camera)), &v.image).unwrap();
    }
    let sim = Simulator::builtin("industrial_3cam").unwrap();
    let front = &sim.render(&[-0.4, 0.6, 0.8], Scene::RobotAndObstacles, 1)[0];
    write_png(&dir.join("industrial_3cam_front.png"), &front.image).unwrap();
}

use vrm_sim::camera::{Camera, PinholeCamera};
use vrm_sim::math::V3;
use vrm_sim::raster::{first_hit, Hit};
use vrm_sim::{Pose, Scenario};

/// A builtin with its pixel noise switched off (exact pixel values).
fn noise_free(name: &str) -> Simulator {
    let mut s = Scenario::builtin(name).unwrap();
    s.noise_sigma = 0.0;
    Simulator::new(s).unwrap()
}

fn pinhole(sim: &Simulator, ci: usize) -> &PinholeCamera {
    match &sim.cameras()[ci] {
        Camera::Pinhole(c) => c,
        Camera::Ortho(_) => panic!("a 3-D scenario has pinhole cameras"),
    }
}

fn bodies(sim: &Simulator, q: &[f64]) -> Vec<vrm_sim::Body3> {
    match sim.pose(q) {
        Pose::Spatial { bodies, .. } => bodies,
        Pose::Planar { .. } => panic!("a 3-D scenario has 3-D bodies"),
    }
}

fn light(sim: &Simulator) -> V3 {
    V3::from_array(sim.scenario().look.as_ref().unwrap().light.direction).normalized()
}

/// The floor point a pixel sees (z = 0 within the floor's extent), by ray-plane
/// intersection.
fn floor_point(sim: &Simulator, cam: &PinholeCamera, x: u32, y: u32) -> Option<V3> {
    let extent = sim.scenario().look.as_ref().unwrap().floor_extent_m;
    let rd = cam.pixel_ray(x, y);
    if rd.z >= 0.0 {
        return None;
    }
    let p = cam.position + rd * (-cam.position.z / rd.z);
    (p.x.abs() <= extent && p.y.abs() <= extent).then_some(p)
}

fn sum(c: [u8; 3]) -> f64 {
    c.iter().map(|&v| f64::from(v)).sum()
}

fn chroma(c: [u8; 3]) -> [f64; 3] {
    let s = sum(c).max(1.0);
    c.map(|v| f64::from(v) / s)
}

#[test]
fn industrial_scenarios_parse_and_their_collision_truth_is_mixed() {
    use rand::SeedableRng;
    for name in ["industrial_2cam", "industrial_3cam"] {
        let sim = Simulator::builtin(name).unwrap();
        assert_eq!(sim.joint_names(), ["waist", "shoulder", "elbow"], "{name}: three of six axes move");
        let look = sim.scenario().look.as_ref().unwrap();
        assert!(!look.markers);
        assert_eq!(sim.link_colors(), vec![look.link_color; 4], "{name}: one colour for every link");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let hits = (0..400).filter(|_| sim.collides(&sim.sample_configuration(&mut rng))).count();
        assert!((20..=300).contains(&hits), "{name}: {hits}/400 configurations collide");
        // Joint states are recorded with every frame.
        let f = sim.frames(1, 3).next().unwrap();
        let set = f.to_frame_set(0, &sim.joint_names());
        assert_eq!(set.joints.unwrap().positions, f.joints);
        assert!(set.views.iter().all(|v| v.tracked_points.is_none()), "{name}: no tracked points");
    }
    let two = Simulator::builtin("industrial_2cam").unwrap();
    assert_eq!(two.camera_names(), ["front", "side"]);
    assert_eq!((two.resolution(0), two.resolution(1)), ((320, 240), (320, 240)));
    assert_eq!(two.scenario().jpeg_quality(), Some(85));
    let three = Simulator::builtin("industrial_3cam").unwrap();
    assert_eq!([three.resolution(0), three.resolution(1), three.resolution(2)], [(160, 120), (128, 96), (96, 96)]);
}

/// A small ball on the elbow axis, just outside the links but inside the elbow's cover,
/// collides with the arm only because of the cover.
#[test]
fn joint_covers_are_part_of_the_collision_geometry() {
    let base = Scenario::builtin("industrial_2cam").unwrap();
    let sim = Simulator::new(base.clone()).unwrap();
    // Upright arm: the elbow at (0, 0, d1 + a2), its axis horizontal.
    let q = [0.0, 0.0, 0.0];
    let fk = sim.forward_kinematics(&q);
    let elbow = V3::from_array(fk[2]);
    let cover = bodies(&sim, &q).into_iter().rev().find(|b| ((b.a + b.b) * 0.5 - elbow).norm() < 1e-9).unwrap();
    let axis = (cover.b - cover.a).normalized();
    // The ball spans 0.085–0.095 m from the elbow along its axis: outside both links
    // (radius 0.06 and 0.05), inside the cover (half axis 0.03 + radius 0.072).
    let c = elbow + axis * 0.09;
    let text = base.toml_text().replacen(
        "[[obstacles]]",
        &format!(
            "[[obstacles]]\nkind = \"sphere\"\ncenter = [{}, {}, {}]\nradius = 0.005\ncolor = [10, 200, 10]\n\n[[obstacles]]",
            c.x, c.y, c.z
        ),
        1,
    );
    let with_covers = Simulator::new(Scenario::from_toml_str(&text, "ball.toml").unwrap()).unwrap();
    assert!(with_covers.collides(&q), "the cover touches the ball");
    let look_start = text.find("[look]").unwrap();
    let look_end = text[look_start..].find("[look.light]").unwrap() + look_start;
    let light_end = text[look_end..].find("ambient").unwrap() + look_end;
    let light_end = text[light_end..].find('\n').map_or(text.len(), |i| i + light_end);
    let bare = format!("{}{}", &text[..look_start], &text[light_end..]);
    let links_only = Simulator::new(Scenario::from_toml_str(&bare, "bare.toml").unwrap()).unwrap();
    assert!(links_only.scenario().look.is_none());
    assert!(!links_only.collides(&q), "the links alone miss the ball");
}

/// On the column of the upright arm, a pixel whose surface faces the light is brighter
/// than one facing away; the one facing away shows exactly the ambient part.
#[test]
fn shading_follows_the_surface_normal() {
    let sim = noise_free("industrial_2cam");
    let q = [0.0, 0.0, 0.0];
    let view = &sim.render(&q, Scene::Robot, 0)[0];
    let cam = pinhole(&sim, 0);
    let l = light(&sim);
    let column = &bodies(&sim, &q)[0];
    let look = sim.scenario().look.as_ref().unwrap();
    let (mut best, mut worst) = ((f64::NEG_INFINITY, [0u8; 3]), (f64::INFINITY, [0u8; 3]));
    for y in 0..cam.height {
        for x in 0..cam.width {
            let rd = cam.pixel_ray(x, y);
            if !matches!(first_hit(cam.position, rd, &bodies(&sim, &q), &[]), Some(Hit::Body(0))) {
                continue;
            }
            let t = vrm_sim::obstacles::ray_capsule(cam.position, rd, column.a, column.b, column.r).unwrap();
            let p = cam.position + rd * t;
            if !(0.03..0.2).contains(&p.z) {
                continue;
            }
            assert!(view.robot_mask.get(x, y));
            let n = V3::new(p.x, p.y, 0.0).normalized();
            let ndl = n.dot(l);
            let px = view.image.get(x, y).unwrap();
            if ndl > best.0 {
                best = (ndl, px);
            }
            if ndl < worst.0 {
                worst = (ndl, px);
            }
        }
    }
    assert!(best.0 > 0.3 && worst.0 < -0.1, "the camera sees both sides: {best:?} {worst:?}");
    assert!(sum(best.1) > sum(worst.1) + 60.0, "{best:?} {worst:?}");
    let ambient = look.light.ambient;
    for (k, &c) in look.link_color.iter().enumerate() {
        let want = f64::from(c) * ambient;
        assert!((f64::from(worst.1[k]) - want).abs() <= 1.0, "away from the light: {worst:?}, want {want}");
    }
}

/// The robot's shadow on the floor: exactly the non-robot floor pixels whose ray towards
/// the light meets a robot body, each darker than the lit floor by the ratio of ambient
/// to ambient plus direct light, with the same chromaticity.
#[test]
fn shadow_mask_is_where_the_robot_blocks_the_light() {
    let sim = noise_free("industrial_2cam");
    let look = sim.scenario().look.as_ref().unwrap();
    let l = light(&sim);
    let lit_floor = look.light.ambient + look.light.intensity * l.z;
    let ratio = look.light.ambient / lit_floor;
    let background = sim.render_background();
    for q in [[0.0, 1.2, 0.3], [2.0, -0.9, -0.5], [-1.0, 0.4, 1.1]] {
        let bodies = bodies(&sim, &q);
        let views = sim.render(&q, Scene::Robot, 0);
        let mut shadowed = 0;
        for (ci, (view, bg)) in views.iter().zip(&background).enumerate() {
            let cam = pinhole(&sim, ci);
            assert!(!view.shadow_mask.overlaps(&view.robot_mask));
            for y in 0..cam.height {
                for x in 0..cam.width {
                    if view.robot_mask.get(x, y) {
                        continue;
                    }
                    let in_shadow = view.shadow_mask.get(x, y);
                    let Some(p) = floor_point(&sim, cam, x, y) else {
                        assert!(!in_shadow, "the backdrop takes no shadow");
                        continue;
                    };
                    let blocked = first_hit(p + V3::new(0.0, 0.0, 1e-7), l, &bodies, &[]).is_some();
                    assert_eq!(in_shadow, blocked, "{q:?} camera {ci} pixel {x},{y}");
                    let (px, lit) = (view.image.get(x, y).unwrap(), bg.image.get(x, y).unwrap());
                    if !in_shadow {
                        assert_eq!(px, lit, "outside robot and shadow the background is unchanged");
                        continue;
                    }
                    shadowed += 1;
                    assert!(sum(px) < sum(lit) * 0.7, "{px:?} vs lit {lit:?}");
                    for k in 0..3 {
                        let want = f64::from(lit[k]) * ratio;
                        assert!((f64::from(px[k]) - want).abs() <= 1.5, "{px:?} vs lit {lit:?} x {ratio}");
                        assert!((chroma(px)[k] - chroma(lit)[k]).abs() < 0.02, "{px:?} vs {lit:?}");
                    }
                }
            }
        }
        assert!(shadowed > 200, "{q:?}: {shadowed} shadow pixels");
    }
}

/// The obstacles' shadows fall on the floor in the obstacle scene (not in the robot
/// alone scene), and the robot's shadow mask stays off the robot with obstacles too.
#[test]
fn obstacles_cast_shadows_and_masks_stay_disjoint() {
    for name in ["industrial_2cam", "industrial_3cam"] {
        let sim = noise_free(name);
        let l = light(&sim);
        let solids: Vec<_> = sim
            .obstacles()
            .iter()
            .filter_map(|o| match o {
                vrm_sim::obstacles::Obstacle::Spatial { solid, .. } => Some(solid.clone()),
                vrm_sim::obstacles::Obstacle::Planar { .. } => None,
            })
            .collect();
        let (bg, ob) = (sim.render_background(), sim.render_obstacles());
        let mut shadow = 0;
        for (ci, (b, o)) in bg.iter().zip(&ob).enumerate() {
            let cam = pinhole(&sim, ci);
            for y in 0..cam.height {
                for x in 0..cam.width {
                    if o.obstacle_mask.get(x, y) {
                        continue;
                    }
                    let differs = b.image.get(x, y) != o.image.get(x, y);
                    let blocked = floor_point(&sim, cam, x, y)
                        .is_some_and(|p| first_hit(p + V3::new(0.0, 0.0, 1e-7), l, &[], &solids).is_some());
                    assert_eq!(differs, blocked, "{name} camera {ci} pixel {x},{y}");
                    shadow += usize::from(blocked);
                }
            }
        }
        assert!(shadow > 50, "{name}: {shadow} pixels of obstacle shadow");
        for (i, q) in sim.sample_configurations(10, 4).iter().enumerate() {
            for v in sim.render(q, Scene::RobotAndObstacles, i as u64) {
                assert!(!v.shadow_mask.overlaps(&v.robot_mask), "{name}");
                assert!(!v.obstacle_mask.overlaps(&v.robot_mask), "{name}");
                assert!(v.tracked_points.is_empty(), "no markers, no tracked points");
            }
        }
    }
}

#[test]
fn looks_render_deterministically() {
    for name in ["industrial_2cam", "industrial_3cam"] {
        let a: Vec<_> = Simulator::builtin(name).unwrap().frames(3, 5).collect();
        let b: Vec<_> = Simulator::builtin(name).unwrap().frames(3, 5).collect();
        assert_eq!(a, b, "{name}: same seed, same bytes");
        let c: Vec<_> = Simulator::builtin(name).unwrap().frames(3, 6).collect();
        assert_ne!(a[0].views[0].image, c[0].views[0].image, "{name}: another seed, other frames");
    }
}

#[test]
fn scenarios_without_a_look_have_no_shadow_mask() {
    for name in Scenario::builtin_names() {
        let sim = Simulator::builtin(name).unwrap();
        if sim.scenario().look.is_some() {
            continue;
        }
        let q = sim.mid_configuration();
        for v in sim.render(&q, Scene::RobotAndObstacles, 0) {
            assert!(v.shadow_mask.is_empty(), "{name}");
        }
    }
}

/// Robot and obstacles shadow each other: obstacle pixels in the robot's shadow mask are
/// points whose light ray meets the robot, and robot pixels whose light ray meets an
/// obstacle show only the ambient part of the link colour.
#[test]
fn robot_and_obstacles_shadow_each_other() {
    let sim = noise_free("industrial_2cam");
    let look = sim.scenario().look.as_ref().unwrap();
    let l = light(&sim);
    let solids: Vec<_> = sim
        .obstacles()
        .iter()
        .filter_map(|o| match o {
            vrm_sim::obstacles::Obstacle::Spatial { solid, .. } => Some(solid.clone()),
            vrm_sim::obstacles::Obstacle::Planar { .. } => None,
        })
        .collect();
    let ambient = look.link_color.map(|c| f64::from(c) * look.light.ambient);
    let (mut on_obstacle, mut robot_in_shade) = (0, 0);
    for (i, q) in sim.sample_configurations(60, 8).iter().enumerate() {
        let bodies = bodies(&sim, q);
        for (ci, v) in sim.render(q, Scene::RobotAndObstacles, i as u64).iter().enumerate() {
            let cam = pinhole(&sim, ci);
            for y in 0..cam.height {
                for x in 0..cam.width {
                    let rd = cam.pixel_ray(x, y);
                    if v.obstacle_mask.get(x, y) && v.shadow_mask.get(x, y) {
                        let t = solids.iter().filter_map(|s| s.ray(cam.position, rd)).fold(f64::INFINITY, f64::min);
                        let p = cam.position + rd * t;
                        // Off the surface a little, towards the light.
                        assert!(first_hit(p + l * 1e-6, l, &bodies, &[]).is_some(), "{q:?} camera {ci} {x},{y}");
                        on_obstacle += 1;
                    }
                    if v.robot_mask.get(x, y) {
                        let Some(Hit::Body(k)) = first_hit(cam.position, rd, &bodies, &solids) else { continue };
                        let b = &bodies[k];
                        if b.color != look.link_color {
                            continue;
                        }
                        let t = vrm_sim::obstacles::ray_capsule(cam.position, rd, b.a, b.b, b.r).unwrap();
                        let p = cam.position + rd * t;
                        // A surface facing the light (normal from the axis) that an obstacle hides
                        // from it.
                        let axis = b.b - b.a;
                        let along = ((p - b.a).dot(axis) / axis.norm2()).clamp(0.0, 1.0);
                        let faces = (p - (b.a + axis * along)).dot(l) > 0.0;
                        if faces && solids.iter().any(|s| s.ray(p + l * 1e-6, l).is_some()) {
                            let px = v.image.get(x, y).unwrap();
                            for k in 0..3 {
                                assert!((f64::from(px[k]) - ambient[k]).abs() <= 1.0, "{px:?} vs {ambient:?}");
                            }
                            robot_in_shade += 1;
                        }
                    }
                }
            }
        }
    }
    assert!(on_obstacle > 0, "no pose of 60 shadows the obstacle");
    assert!(robot_in_shade > 0, "no pose of 60 puts a link in the obstacle's shadow");
}

/// planar2 with a look: links shaded as half-cylinders, a drop shadow offset towards the
/// light's horizontal opposite, masks disjoint.
#[test]
fn planar_look_shades_links_and_drops_a_shadow() {
    let text = Scenario::builtin("planar2").unwrap().toml_text().to_owned()
        + "\n[look]\nfloor = \"checker\"\nfloor_tile_m = 0.2\nlink_color = [150, 190, 225]\n\
           joint_cover_color = [240, 130, 30]\nheight_m = 0.06\n\n[look.light]\ndirection = [0.5, -0.3, 1.0]\n";
    let sim = Simulator::new(Scenario::from_toml_str(&text, "planar_look.toml").unwrap()).unwrap();
    let look = sim.scenario().look.as_ref().unwrap();
    let l = light(&sim);
    let off = vrm_sim::math::V2::new(l.x, l.y) * (look.height_m / l.z);
    let Camera::Ortho(cam) = &sim.cameras()[0] else { panic!("planar scenes have orthographic cameras") };
    let q = [0.3, 1.1];
    let Pose::Planar { bodies, .. } = sim.pose(&q) else { panic!("planar pose") };
    let v = &sim.render(&q, Scene::Robot, 0)[0];
    let bg = &sim.render_background()[0];
    assert!(!v.shadow_mask.is_empty());
    assert!(!v.shadow_mask.overlaps(&v.robot_mask));
    assert!(v.tracked_points.is_empty());
    for y in 0..cam.height {
        for x in 0..cam.width {
            let p = cam.unproject(f64::from(x) + 0.5, f64::from(y) + 0.5);
            let robot = bodies.iter().any(|b| b.shape.contains(p));
            assert_eq!(v.robot_mask.get(x, y), robot);
            let shadow = !robot && bodies.iter().any(|b| b.shape.contains(p + off));
            assert_eq!(v.shadow_mask.get(x, y), shadow, "{x},{y}");
            if shadow {
                assert!(sum(v.image.get(x, y).unwrap()) < sum(bg.image.get(x, y).unwrap()) * 0.7);
            }
        }
    }
    // Across the first link: the side whose normal leans towards the light is brighter
    // than the other.
    let vrm_sim::obstacles::Shape2::Capsule { a, b, r } = bodies[0].shape else { panic!("links are capsules") };
    let mid = (a + b) * 0.5;
    let dir = (b - a) * (1.0 / (b - a).norm());
    let side = vrm_sim::math::V2::new(-dir.y, dir.x);
    let towards = if side.dot(vrm_sim::math::V2::new(l.x, l.y)) > 0.0 { side } else { side * -1.0 };
    let pixel = |p: vrm_sim::math::V2| {
        let (u, w) = cam.project(p);
        v.image.get(u as u32, w as u32).unwrap()
    };
    let (lit, dark) = (pixel(mid + towards * (0.6 * r)), pixel(mid - towards * (0.6 * r)));
    assert!(sum(lit) > sum(dark) + 20.0, "{lit:?} {dark:?}");
}

#[test]
fn bad_looks_are_named() {
    let base = Scenario::builtin("industrial_2cam").unwrap().toml_text().to_owned();
    let err = |text: &str| Scenario::from_toml_str(text, "l.toml").unwrap_err().to_string();
    let e = err(&base.replacen("direction = [0.55, -0.35, 1.0]", "direction = [0.55, -0.35, -1.0]", 1));
    assert!(e.contains("look.light.direction") && e.contains("up"), "{e}");
    let e = err(&base.replacen("jpeg_quality = 85", "jpeg_quality = 0", 1));
    assert!(e.contains("look.jpeg_quality"), "{e}");
    let e = err(&base.replacen("floor = \"checker\"", "floor = \"marble\"", 1));
    assert!(e.contains("marble"), "{e}");
    let e = err(&base.replacen("floor_tile_m = 0.30", "floor_tile_m = 0.30\nshadows = true", 1));
    assert!(e.contains("shadows"), "{e}");
    let e = err(&base.replacen("floor_tile_m = 0.30", "floor_tile_m = -1.0", 1));
    assert!(e.contains("look.floor_tile_m"), "{e}");
    let e = err(&base.replacen("color = [205, 175, 95]", "color = [240, 130, 30]", 1));
    assert!(e.contains("obstacles[0].color"), "an obstacle in the cover colour: {e}");
}

/// A look's pixel noise has the scenario's standard deviation and no bias.
#[test]
fn look_noise_has_the_scenarios_sigma() {
    let noisy = Simulator::builtin("industrial_2cam").unwrap();
    let sigma = noisy.scenario().noise_sigma;
    assert!(sigma > 0.0);
    let clean = noise_free("industrial_2cam");
    let q = [0.4, 0.3, 0.5];
    let (a, b) = (noisy.render(&q, Scene::Robot, 3), clean.render(&q, Scene::Robot, 3));
    let (mut n, mut s1, mut s2) = (0.0, 0.0, 0.0);
    for (va, vb) in a.iter().zip(&b) {
        for (&x, &y) in va.image.as_raw().iter().zip(vb.image.as_raw()) {
            if (10..=245).contains(&y) {
                let d = f64::from(x) - f64::from(y);
                n += 1.0;
                s1 += d;
                s2 += d * d;
            }
        }
    }
    let mean = s1 / n;
    let sd = (s2 / n - mean * mean).sqrt();
    // Rounding to whole levels adds a variance of about 1/12.
    let want = (sigma * sigma + 1.0 / 12.0).sqrt();
    assert!(mean.abs() < 0.05, "mean {mean}");
    assert!((sd - want).abs() < 0.05 * want, "sd {sd}, want {want}");
    assert_ne!(a[0].image, noisy.render(&q, Scene::Robot, 4)[0].image, "another seed, other noise");
}

/// Without a decal the fixed, bent wrist tells apart the configurations
/// `(waist, shoulder, elbow)` and `(waist + 180°, -shoulder, -elbow)`, which put column,
/// upper arm and forearm in the same place: the tool tip is elsewhere.
#[test]
fn the_bent_wrist_breaks_the_mirror_symmetry() {
    use std::f64::consts::PI;
    for name in ["industrial_2cam", "industrial_3cam"] {
        let sim = Simulator::builtin(name).unwrap();
        for q in sim.sample_configurations(50, 12) {
            let w = if q[0] > 0.0 { q[0] - PI } else { q[0] + PI };
            let m = [w, -q[1], -q[2]];
            let (a, b) = (sim.forward_kinematics(&q), sim.forward_kinematics(&m));
            let d = |i: usize| {
                ((a[i][0] - b[i][0]).powi(2) + (a[i][1] - b[i][1]).powi(2) + (a[i][2] - b[i][2]).powi(2)).sqrt()
            };
            assert!(d(3) < 1e-9, "{name}: the wrist centre is the same");
            assert!(d(5) > 0.05, "{name} {q:?}: tool tips {} m apart", d(5));
        }
    }
}

/// Every camera of the industrial scenarios sees the whole arm in every sampled pose: no
/// robot pixel on the image border.
#[test]
fn industrial_cameras_see_the_whole_arm() {
    for name in ["industrial_2cam", "industrial_3cam"] {
        let sim = Simulator::builtin(name).unwrap();
        for (i, q) in sim.sample_configurations(200, 2).iter().enumerate() {
            for v in sim.render(q, Scene::Robot, i as u64) {
                let m = &v.robot_mask;
                let (w, h) = (m.width(), m.height());
                let edge =
                    (0..w).any(|x| m.get(x, 0) || m.get(x, h - 1)) || (0..h).any(|y| m.get(0, y) || m.get(w - 1, y));
                assert!(!m.is_empty() && !edge, "{name} camera {} at {q:?}", v.camera);
            }
        }
    }
}

/// A look that keeps markers keeps the decal and the tracked points: every visible point
/// falls on a robot pixel of its own link.
#[test]
fn a_look_with_markers_keeps_decal_and_tracked_points() {
    let text = Scenario::builtin("crs_a465").unwrap().toml_text().to_owned()
        + "\n[look]\nfloor = \"checker\"\nlink_color = [150, 190, 225]\njoint_cover_color = [240, 130, 30]\nmarkers = true\n";
    let sim = Simulator::new(Scenario::from_toml_str(&text, "markers.toml").unwrap()).unwrap();
    assert!(sim.robot_colors().contains(&[200, 60, 200]), "the decal keeps its colour");
    let (mut visible, mut total) = (0, 0);
    for f in sim.frames(10, 4) {
        let pose = bodies(&sim, &f.joints);
        assert!(pose.iter().any(|b| b.color == [200, 60, 200]));
        for (ci, v) in f.views.iter().enumerate() {
            let cam = pinhole(&sim, ci);
            assert_eq!(v.tracked_points.len(), 4 * 4 + 4, "four links and the decal, four points each");
            for p in v.tracked_points.iter().filter(|p| p.visible) {
                let (x, y) = (p.u.floor() as u32, p.v.floor() as u32);
                assert!(v.robot_mask.get(x, y));
                let hit = first_hit(cam.position, cam.pixel_ray(x, y), &pose, &[]);
                assert!(matches!(hit, Some(Hit::Body(k)) if pose[k].link == Some(p.link)), "{p:?}");
                visible += 1;
            }
            total += v.tracked_points.len();
        }
    }
    assert!(visible * 2 > total, "{visible} of {total} visible");
}
