//! Ground truth of the simulator checked against hand computations and independent
//! pixel-level facts.

use std::f64::consts::{FRAC_PI_2, PI};

use vrm_sim::{ObstacleSpec, Pose, Scenario, Scene, SimError, Simulator};

fn close(a: [f64; 3], b: [f64; 3]) -> bool {
    a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-9)
}

fn assert_points(got: &[[f64; 3]], want: &[[f64; 3]]) {
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert!(close(*g, *w), "got {got:?}\nwant {want:?}");
    }
}

#[test]
fn crs_forward_kinematics_by_hand() {
    let sim = Simulator::builtin("crs_a465").unwrap();
    assert_eq!(sim.joint_names(), ["waist", "shoulder", "elbow"]);
    // q = 0: straight up. Base, shoulder (d1), elbow (+a2), wrist centre (+d4),
    // flange (+d6), tool tip (+0.06).
    let fk = sim.forward_kinematics(&[0.0, 0.0, 0.0]);
    assert_points(
        &fk,
        &[
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.330],
            [0.0, 0.0, 0.635],
            [0.0, 0.0, 0.965],
            [0.0, 0.0, 1.041],
            [0.0, 0.0, 1.101],
        ],
    );
    // Shoulder +90 degrees: the whole arm horizontal along +x at shoulder height.
    let fk = sim.forward_kinematics(&[0.0, FRAC_PI_2, 0.0]);
    assert_points(
        &fk[1..],
        &[[0.0, 0.0, 0.330], [0.305, 0.0, 0.330], [0.635, 0.0, 0.330], [0.711, 0.0, 0.330], [0.771, 0.0, 0.330]],
    );
    // Waist +90 degrees turns that about +z onto +y.
    let fk = sim.forward_kinematics(&[FRAC_PI_2, FRAC_PI_2, 0.0]);
    assert_points(&fk[2..4], &[[0.0, 0.305, 0.330], [0.0, 0.635, 0.330]]);
    // Elbow +90 degrees with the upper arm vertical: the forearm points along +x.
    let fk = sim.forward_kinematics(&[0.0, 0.0, FRAC_PI_2]);
    assert_points(&fk[2..5], &[[0.0, 0.0, 0.635], [0.330, 0.0, 0.635], [0.406, 0.0, 0.635]]);
    // Shoulder 30, elbow -30: the forearm is vertical again, offset by a2 sin 30.
    let s = 30f64.to_radians();
    let fk = sim.forward_kinematics(&[0.0, s, -s]);
    let e = [0.305 * s.sin(), 0.0, 0.330 + 0.305 * s.cos()];
    assert_points(&fk[2..4], &[e, [e[0], 0.0, e[2] + 0.330]]);
}

#[test]
fn crs_fixed_wrist_pitch_bends_the_flange() {
    let text = Scenario::builtin("crs_a465").unwrap().toml_text().to_owned();
    let text = text.replacen(
        "name = \"wrist_pitch\"\nlimits_deg = [-105.0, 105.0]\nfixed_deg = 0.0",
        "name = \"wrist_pitch\"\nlimits_deg = [-105.0, 105.0]\nfixed_deg = 90.0",
        1,
    );
    let sim = Simulator::new(Scenario::from_toml_str(&text, "pitch.toml").unwrap()).unwrap();
    let fk = sim.forward_kinematics(&[0.0, 0.0, 0.0]);
    let (w, f) = (fk[3], fk[4]);
    assert!(close(w, [0.0, 0.0, 0.965]));
    // The flange is d6 from the wrist centre, perpendicular to the vertical forearm.
    assert!((f[2] - w[2]).abs() < 1e-9);
    assert!(((f[0] - w[0]).hypot(f[1] - w[1]) - 0.076).abs() < 1e-9, "{fk:?}");
}

#[test]
fn planar_forward_kinematics_by_hand() {
    let sim = Simulator::builtin("planar2").unwrap();
    let fk = sim.forward_kinematics(&[FRAC_PI_2, -FRAC_PI_2]);
    assert_points(&fk, &[[0.0, 0.0, 0.0], [0.0, 0.45, 0.0], [0.35, 0.45, 0.0]]);
    let fk = sim.forward_kinematics(&[PI / 6.0, PI / 3.0]);
    let tip = [0.45 * (PI / 6.0).cos(), 0.45 * (PI / 6.0).sin() + 0.35, 0.0];
    assert!(close(fk[2], tip), "{fk:?}");
    let sim = Simulator::builtin("planar3").unwrap();
    let fk = sim.forward_kinematics(&[0.0, PI, PI]);
    assert_points(&fk, &[[0.0; 3], [0.35, 0.0, 0.0], [0.05, 0.0, 0.0], [0.30, 0.0, 0.0]]);
    let sim = Simulator::builtin("mobile").unwrap();
    let fk = sim.forward_kinematics(&[0.2, -0.1, FRAC_PI_2]);
    assert_points(&fk, &[[0.2, -0.1, 0.0], [0.2, 0.05, 0.0]]);
}

#[test]
fn planar_projection_of_the_tip_by_hand() {
    // Camera: 100 px over 2 m centred at the origin, rows go down. The tip of planar2 at
    // q = (0, 0) is (0.80, 0) -> u = 50 + 0.8 / 0.02 = 90, v = 50.
    let sim = Simulator::builtin("planar2").unwrap();
    let views = sim.render(&[0.0, 0.0], Scene::Robot, 0);
    let tp = &views[0].tracked_points;
    // Link 1, point 3 of 4 sits at 7/8 of the 0.35 m link: x = 0.45 + 0.30625.
    let last = tp[7];
    assert_eq!(last.link, 1);
    assert!((f64::from(last.u) - (50.0 + (0.45 + 0.35 * 0.875) / 0.02)).abs() < 1e-4);
    assert!((f64::from(last.v) - 50.0).abs() < 1e-4);
    // The pixel containing the tip is red/blue robot, the one just beyond the round end
    // (x = 0.84 + 1 px) is background.
    let mask = &views[0].robot_mask;
    assert!(mask.get(91, 50) && !mask.get(93, 50));
}

#[test]
fn tracked_points_land_on_their_links() {
    for name in Scenario::builtin_names() {
        let sim = Simulator::builtin(name).unwrap();
        if sim.scenario().look.as_ref().is_some_and(|l| !l.markers) {
            // A look without markers has no tracked points.
            assert!(sim.frames(3, 3).all(|f| f.views.iter().all(|v| v.tracked_points.is_empty())), "{name}");
            continue;
        }
        let (mut visible, mut total) = (0usize, 0usize);
        for frame in sim.frames(60, 3) {
            // Colours of each link's bodies (a link may have a marker of its own colour).
            let link_colors = |link: u16| -> Vec<[u8; 3]> {
                match sim.pose(&frame.joints) {
                    Pose::Planar { bodies, .. } => {
                        bodies.iter().filter(|b| b.link == Some(link)).map(|b| b.color).collect()
                    }
                    Pose::Spatial { bodies, .. } => {
                        bodies.iter().filter(|b| b.link == Some(link)).map(|b| b.color).collect()
                    }
                }
            };
            for view in &frame.views {
                for p in &view.tracked_points {
                    total += 1;
                    let (w, h) = (view.image.width(), view.image.height());
                    // Every point lies in the image: the cameras see the whole workspace.
                    assert!(p.u >= 0.0 && p.v >= 0.0 && p.u < w as f32 && p.v < h as f32, "{name} {p:?}");
                    if p.visible {
                        visible += 1;
                        let px = view.image.get(p.u.floor() as u32, p.v.floor() as u32).unwrap();
                        assert!(link_colors(p.link).contains(&px), "{name} camera {} {p:?}: {px:?}", view.camera);
                    }
                }
            }
        }
        let frac = visible as f64 / total as f64;
        assert!(frac > 0.6, "{name}: only {frac} of tracked points visible");
    }
}

#[test]
fn crs_occlusion_hides_points() {
    // Arm tilted towards the front camera (at +x): the forearm and wrist hide the upper
    // arm from the front, while the side camera (at -y) sees it all.
    let sim = Simulator::builtin("crs_a465").unwrap();
    let views = sim.render(&[0.0, 80f64.to_radians(), 20f64.to_radians()], Scene::Robot, 0);
    let (front, side) = (&views[0], &views[1]);
    assert!(front.tracked_points.iter().any(|p| !p.visible && p.link == 1));
    // (The first upper-arm point, 38 mm from the shoulder, is inside the column's round
    // top and hidden by it.)
    let side_arm: Vec<_> = side.tracked_points[5..12].iter().collect();
    assert!(side_arm.iter().all(|p| p.visible && (p.link == 1 || p.link == 2)), "{side_arm:?}");
    assert!(!side.tracked_points[4].visible);
}

#[allow(clippy::unwrap_used, reason = "test helper")]
fn with_obstacles(name: &str, obstacles: Vec<ObstacleSpec>) -> Simulator {
    let mut s = Scenario::builtin(name).unwrap();
    s.obstacles = obstacles;
    Simulator::new(s).unwrap()
}

const YELLOW: [u8; 3] = [240, 200, 20];

#[test]
fn planar_collision_by_hand() {
    let sim = with_obstacles("planar2", vec![ObstacleSpec::Disc { center: [0.3, 0.0], radius: 0.05, color: YELLOW }]);
    assert!(sim.collides(&[0.0, 0.0])); // link 1 passes through the disc centre
    assert!(sim.collides(&[0.0, 2.5])); // still link 1
    assert!(!sim.collides(&[PI, 0.0])); // pointing away
    assert!(!sim.collides(&[FRAC_PI_2, 0.0]));
    // Link 1 at angle a passes the centre at distance 0.3 sin a; radii 0.04 + 0.05.
    let a = (0.09f64 / 0.3).asin();
    assert!(sim.collides(&[a - 1e-6, PI / 2.0]));
    assert!(!sim.collides(&[a + 1e-6, PI / 2.0]));
    // Link 2 alone: link 1 up, link 2 folded to sweep the disc at (0.3, 0)? Put a polygon.
    let sim = with_obstacles(
        "planar2",
        vec![ObstacleSpec::Polygon { vertices: vec![[0.1, 0.4], [0.2, 0.4], [0.2, 0.5], [0.1, 0.5]], color: YELLOW }],
    );
    assert!(sim.collides(&[FRAC_PI_2, -FRAC_PI_2])); // link 2 along y = 0.45 from x = 0
    assert!(!sim.collides(&[FRAC_PI_2, FRAC_PI_2])); // link 2 towards -x
    assert!(!sim.collides(&[-FRAC_PI_2, 0.0]));
}

#[test]
fn crs_collision_by_hand() {
    let sphere = ObstacleSpec::Sphere { center: [0.0, 0.0, 0.8], radius: 0.05, color: YELLOW };
    let sim = with_obstacles("crs_a465", vec![sphere]);
    assert!(sim.collides(&[0.0, 0.0, 0.0])); // the vertical forearm passes through it
    assert!(!sim.collides(&[0.0, FRAC_PI_2, 0.0])); // arm horizontal at z = 0.33
                                                    // Sphere beside the vertical arm: axis distance 0.15, radii 0.042 + 0.05 = 0.092.
    let beside = |d: f64| ObstacleSpec::Sphere { center: [d, 0.0, 0.8], radius: 0.05, color: YELLOW };
    assert!(with_obstacles("crs_a465", vec![beside(0.091)]).collides(&[0.0; 3]));
    assert!(!with_obstacles("crs_a465", vec![beside(0.093)]).collides(&[0.0; 3]));
    // A box on the +x side at shoulder height is hit by the horizontal arm only.
    let bx = ObstacleSpec::Box { center: [0.5, 0.0, 0.33], size: [0.1, 0.1, 0.1], yaw_deg: 30.0, color: YELLOW };
    let sim = with_obstacles("crs_a465", vec![bx]);
    assert!(sim.collides(&[0.0, FRAC_PI_2, 0.0]));
    assert!(!sim.collides(&[0.0, 0.0, 0.0]));
    assert!(!sim.collides(&[PI * 0.9, FRAC_PI_2, 0.0]));
    // A box above the horizontal arm: the upper arm (r = 0.05) at z = 0.33, box bottom at
    // z = 0.33 + 0.05 + 0.01 clears it; 0.01 lower it touches.
    let above = |gap: f64| ObstacleSpec::Box {
        center: [0.2, 0.0, 0.33 + 0.05 + gap + 0.05],
        size: [0.1, 0.1, 0.1],
        yaw_deg: 0.0,
        color: YELLOW,
    };
    let q = [0.0, FRAC_PI_2, 0.0];
    assert!(!with_obstacles("crs_a465", vec![above(0.01)]).collides(&q));
    assert!(with_obstacles("crs_a465", vec![above(-0.001)]).collides(&q));
    // A cylinder standing at +y is hit when the waist turns the horizontal arm onto it.
    let cyl = ObstacleSpec::Cylinder { center: [0.0, 0.5], radius: 0.05, z_min: 0.0, z_max: 0.4, color: YELLOW };
    let sim = with_obstacles("crs_a465", vec![cyl]);
    assert!(sim.collides(&[FRAC_PI_2, FRAC_PI_2, 0.0]));
    assert!(!sim.collides(&[0.0, FRAC_PI_2, 0.0]));
}

#[test]
fn gold_standard_edge_check() {
    let deg = 1f64.to_radians();
    let sim = with_obstacles("planar2", vec![ObstacleSpec::Disc { center: [0.6, 0.0], radius: 0.05, color: YELLOW }]);
    let (a, b) = ([-0.5, 0.0], [0.5, 0.0]);
    assert!(!sim.collides(&a) && !sim.collides(&b));
    assert!(!sim.edge_is_safe(&a, &b, deg), "the edge sweeps through the disc");
    let t = sim.first_collision_on_edge(&a, &b, deg).unwrap();
    assert!(t > 0.3 && t < 0.5, "{t}");
    assert!(sim.edge_is_safe(&[0.5, 0.0], &[2.0, 0.3], deg));
    // Fully rotating joints go the short way round (through pi, away from the disc).
    let (a, b) = ([PI - 0.3, 0.0], [-PI + 0.3, 0.0]);
    assert!(sim.edge_is_safe(&a, &b, deg));
    let mid = sim.interpolate(&a, &b, 0.5);
    assert!((mid[0].abs() - PI).abs() < 1e-9, "{mid:?}");
    // Joints with limits interpolate linearly: from -100 to +100 degrees through 0.
    let sim = with_obstacles("scara", vec![ObstacleSpec::Disc { center: [0.3, 0.0], radius: 0.03, color: YELLOW }]);
    let (a, b) = ([-100f64.to_radians(), 0.0], [100f64.to_radians(), 0.0]);
    assert!(!sim.collides(&a) && !sim.collides(&b));
    assert!(!sim.edge_is_safe(&a, &b, deg));
    // A coarse resolution can step over a thin obstacle; the 1 degree one does not.
    let sim = with_obstacles("planar2", vec![ObstacleSpec::Disc { center: [0.79, 0.0], radius: 0.002, color: YELLOW }]);
    let (a, b) = ([-0.2, 0.0], [0.2, 0.0]);
    assert!(!sim.edge_is_safe(&a, &b, deg));
    // Stepping the whole 0.4 rad at once checks only the two free ends and misses the
    // disc between them, which the pose half-way hits.
    assert!(sim.collides(&[0.0, 0.0]));
    assert!(sim.edge_is_safe(&a, &b, 0.4 + 1e-9));
}

#[test]
fn free_samples_and_queries() {
    use rand::SeedableRng;
    for name in Scenario::builtin_names() {
        let sim = Simulator::builtin(name).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut hits = 0;
        for _ in 0..400 {
            let q = sim.sample_configuration(&mut rng);
            assert_eq!(q.len(), sim.dof());
            for (v, j) in q.iter().zip(sim.joints()) {
                let (lo, hi) = j.kind.range();
                assert!(*v >= lo && *v <= hi);
            }
            hits += usize::from(sim.collides(&q));
        }
        // The sample obstacles block part, but not all, of the free space.
        assert!(hits > 8 && hits < 360, "{name}: {hits}/400 colliding");
        let q = sim.sample_free_configuration(&mut rng).unwrap();
        assert!(!sim.collides(&q));
        let queries = sim.queries(4, 9).unwrap();
        assert_eq!(queries, sim.queries(4, 9).unwrap());
        assert_eq!(queries.len(), 4, "{name}");
        assert!(queries.iter().all(|f| !sim.collides(&f.joints)));
        assert!(queries.iter().all(|f| f.views.iter().all(|v| v.obstacle_mask.is_empty())));
    }
}

#[test]
fn determinism_same_seed_same_frames() {
    let mut s = Scenario::builtin("planar3").unwrap();
    s.noise_sigma = 4.0;
    let sim = Simulator::new(s).unwrap();
    let a: Vec<_> = sim.frames(70, 11).collect();
    let b: Vec<_> = sim.frames(70, 11).batch_size(1).collect();
    assert_eq!(a, b);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let c: Vec<_> = pool.install(|| sim.frames(70, 11).collect());
    assert_eq!(a, c, "independent of the thread count");
    let d: Vec<_> = sim.frames(70, 12).collect();
    assert_ne!(a[0].joints, d[0].joints);
    assert_ne!(a[0].views[0].image, d[0].views[0].image);
    // The first frames of a longer stream are the frames of a shorter one.
    let e: Vec<_> = sim.frames(5, 11).collect();
    assert_eq!(e[..], a[..5]);
    // Noise is on, seeded per frame: the same pose in two frames gets different noise.
    let q = a[0].joints.clone();
    let f0 = sim.render_frame(0, q.clone(), 11);
    let f1 = sim.render_frame(1, q, 11);
    assert_eq!(f0, a[0]);
    assert_ne!(f0.views[0].image, f1.views[0].image);
    assert_eq!(f0.views[0].robot_mask, f1.views[0].robot_mask);
    let crs = Simulator::builtin("crs_a465").unwrap();
    let x: Vec<_> = crs.frames(10, 1).collect();
    assert_eq!(x, crs.frames(10, 1).collect::<Vec<_>>());
}

#[test]
fn every_builtin_renders_exact_masks() {
    for name in Scenario::builtin_names() {
        let sim = Simulator::builtin(name).unwrap();
        if sim.scenario().look.is_some() {
            // Shadows and pixel noise change pixels outside the masks: tests/look.rs
            // checks what a look's pixels and masks must be.
            continue;
        }
        let background = sim.render_background();
        let obstacles = sim.render_obstacles();
        assert_eq!(background.len(), sim.camera_names().len());
        for (bg, ob) in background.iter().zip(&obstacles) {
            assert!(bg.robot_mask.is_empty() && bg.obstacle_mask.is_empty());
            assert!(!ob.obstacle_mask.is_empty(), "{name}/{}: obstacles not seen", ob.camera);
            assert!(ob.robot_mask.is_empty());
            let (w, h) = (bg.image.width(), bg.image.height());
            for y in 0..h {
                for x in 0..w {
                    let differs = bg.image.get(x, y) != ob.image.get(x, y);
                    assert_eq!(differs, ob.obstacle_mask.get(x, y), "{name} obstacle mask at {x},{y}");
                }
            }
        }
        for frame in sim.frames(20, 2) {
            for (view, bg) in frame.views.iter().zip(&background) {
                assert_eq!(view.camera, bg.camera);
                assert!(!view.robot_mask.is_empty(), "{name}/{}", view.camera);
                let (w, h) = (bg.image.width(), bg.image.height());
                for y in 0..h {
                    for x in 0..w {
                        let differs = bg.image.get(x, y) != view.image.get(x, y);
                        assert_eq!(differs, view.robot_mask.get(x, y), "{name}/{} at {x},{y}", view.camera);
                    }
                }
            }
            // With obstacles: each pixel is background, robot or obstacle, never both.
            let with = sim.render(&frame.joints, Scene::RobotAndObstacles, 0);
            for (v, ob) in with.iter().zip(&obstacles) {
                assert!(!v.robot_mask.overlaps(&v.obstacle_mask));
                let mut union = v.robot_mask.clone();
                union.union_with(&v.obstacle_mask);
                let mut expect = ob.obstacle_mask.clone();
                expect.union_with(&v.robot_mask);
                if !sim.scenario().robot.is_spatial() {
                    assert_eq!(union, expect, "2-D: the robot is drawn over the obstacles");
                }
            }
        }
    }
}

#[test]
fn frame_set_conversion() {
    let sim = Simulator::builtin("crs_a465").unwrap();
    let frame = sim.frames(1, 0).next().unwrap();
    let t = sim.frame_time_ns(1_000, 3);
    assert_eq!(t, 1_000 + 3 * 100_000_000);
    let set = frame.to_frame_set(t, &sim.joint_names());
    assert_eq!(set.cameras().collect::<Vec<_>>(), ["front", "side"]);
    assert_eq!(set.views[1].stamp_ns, t);
    assert_eq!(set.joints.as_ref().unwrap().positions, frame.joints);
    // Four points on each of the four links, and four on the upper arm's marker.
    assert_eq!(set.views[0].tracked_points.as_ref().unwrap().len(), 20);
}

#[test]
fn camera_that_sees_nothing_is_named() {
    let text = Scenario::builtin("crs_a465").unwrap().toml_text().to_owned();
    let bad = text.replacen(
        "position = [0.3, -2.8, 1.0]\nlook_at = [0.0, 0.0, 0.42]",
        "position = [0.3, -2.8, 1.0]\nlook_at = [0.3, -6.0, 1.0]",
        1,
    );
    assert_ne!(bad, text);
    let err = Simulator::new(Scenario::from_toml_str(&bad, "away.toml").unwrap()).unwrap_err();
    assert!(matches!(err, SimError::CameraSeesNothing { .. }));
    let msg = err.to_string();
    assert!(msg.contains("away.toml") && msg.contains("`side`") && msg.contains("sees nothing"), "{msg}");

    let text = Scenario::builtin("planar2").unwrap().toml_text().to_owned();
    let bad = text.replacen("center = [0.0, 0.0]\nview_width_m = 2.0", "center = [5.0, 5.0]\nview_width_m = 2.0", 1);
    assert_ne!(bad, text);
    let msg = Simulator::new(Scenario::from_toml_str(&bad, "far.toml").unwrap()).unwrap_err().to_string();
    assert!(msg.contains("far.toml") && msg.contains("`top`"), "{msg}");
}

#[test]
fn loading_errors() {
    let err = Scenario::builtin("nope").unwrap_err().to_string();
    assert!(err.contains("nope") && err.contains("planar2, planar3, scara, mobile, crs_a465"), "{err}");
    let err = Scenario::load(std::path::Path::new("/nonexistent/x.toml")).unwrap_err().to_string();
    assert!(err.contains("/nonexistent/x.toml"), "{err}");
    let dir = std::env::temp_dir().join(format!("vrm_sim_test_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("broken.toml");
    std::fs::write(&path, "name = \"broken\"\n\n[robot\nkind = \"planar\"\n").unwrap();
    let err = Scenario::load(&path).unwrap_err().to_string();
    assert!(err.contains("broken.toml") && err.contains("line 3"), "{err}");
    let good = dir.join("planar2.toml");
    std::fs::write(&good, Scenario::builtin("planar2").unwrap().toml_text()).unwrap();
    let s = Scenario::resolve(good.to_str().unwrap()).unwrap();
    assert_eq!(s.name, "planar2");
    assert_eq!(Scenario::resolve("scara").unwrap().name, "scara");
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(matches!(vrm_sim::check_samples(0), Err(SimError::ZeroSamples)));
    // Obstacles must not share a robot colour, and must suit the scene.
    let mut s = Scenario::builtin("planar2").unwrap();
    s.obstacles = vec![ObstacleSpec::Disc { center: [0.5, 0.5], radius: 0.1, color: [220, 50, 50] }];
    assert!(s.validate().unwrap_err().to_string().contains("obstacles[0].color"));
    s.obstacles = vec![ObstacleSpec::Sphere { center: [0.5, 0.5, 0.0], radius: 0.1, color: YELLOW }];
    assert!(s.validate().unwrap_err().to_string().contains("obstacles[0].kind"));
}

#[test]
fn throughput_helper_runs() {
    let sim = Simulator::builtin("planar2").unwrap();
    assert!(vrm_sim::render_throughput(&sim, 10, false) > 0.0);
}

#[test]
fn resolution_is_configurable() {
    for name in ["planar2", "crs_a465"] {
        let mut s = Scenario::builtin(name).unwrap();
        s.set_resolution(64, 48);
        let sim = Simulator::new(s).unwrap();
        assert_eq!(sim.resolution(0), (64, 48));
        let f = sim.frames(3, 1).next().unwrap();
        for v in &f.views {
            assert_eq!((v.image.width(), v.image.height()), (64, 48));
            assert_eq!((v.robot_mask.width(), v.robot_mask.height()), (64, 48));
            assert!(!v.robot_mask.is_empty());
        }
    }
}

/// The bounding-box-restricted renderer agrees with brute force per pixel: every pixel
/// centre tested against every body (2-D) or every ray cast against every capsule (3-D).
#[test]
fn culled_rendering_matches_brute_force() {
    use vrm_sim::camera::Camera;
    use vrm_sim::raster::{first_hit, top_body_at, Hit};
    use vrm_sim::Pose;
    for name in Scenario::builtin_names() {
        let sim = Simulator::builtin(name).unwrap();
        for frame in sim.frames(12, 21) {
            let pose = sim.pose(&frame.joints);
            for (view, cam) in frame.views.iter().zip(sim.cameras()) {
                let (w, h) = cam.resolution();
                for y in 0..h {
                    for x in 0..w {
                        let expect: Option<[u8; 3]> = match (cam, &pose) {
                            (Camera::Ortho(c), Pose::Planar { bodies, .. }) => {
                                let p = c.unproject(f64::from(x) + 0.5, f64::from(y) + 0.5);
                                top_body_at(bodies, p).map(|i| bodies[i].color)
                            }
                            (Camera::Pinhole(c), Pose::Spatial { bodies, .. }) => {
                                let rd = c.pixel_ray(x, y);
                                match first_hit(c.position, rd, bodies, &[]) {
                                    // A look's floor (z = 0 here) hides what is below it.
                                    Some(Hit::Body(i)) if sim.scenario().look.is_some() => {
                                        let b = &bodies[i];
                                        let t = vrm_sim::obstacles::ray_capsule(c.position, rd, b.a, b.b, b.r).unwrap();
                                        (c.position.z + t * rd.z >= 0.0).then_some(b.color)
                                    }
                                    Some(Hit::Body(i)) => Some(bodies[i].color),
                                    _ => None,
                                }
                            }
                            _ => unreachable!(),
                        };
                        assert_eq!(view.robot_mask.get(x, y), expect.is_some(), "{name} {x},{y}");
                        // A look shades the bodies: only the mask is exact there.
                        if let (Some(c), None) = (expect, &sim.scenario().look) {
                            assert_eq!(view.image.get(x, y), Some(c));
                        }
                    }
                }
            }
        }
    }
}

/// A pose by hand: the CRS arm straight up is seen by the front camera (at +x, looking
/// at the arm) as a vertical bar through the image centre column.
#[test]
fn crs_upright_arm_by_hand() {
    use vrm_sim::camera::Camera;
    let sim = Simulator::builtin("crs_a465").unwrap();
    let views = sim.render(&[0.0, 0.0, 0.0], Scene::Robot, 0);
    let Camera::Pinhole(front) = &sim.cameras()[0] else { panic!() };
    let colors = sim.link_colors();
    for (z, link) in [(0.2, 0usize), (0.48, 1), (0.8, 2), (1.05, 3)] {
        let (u, v, _) = front.project(vrm_sim::math::V3::new(0.0, 0.0, z)).unwrap();
        assert!((u - 50.0).abs() < 1e-9, "on the optical axis' vertical plane");
        assert_eq!(views[0].image.get(u as u32, v as u32), Some(colors[link]), "z = {z}");
    }
    // Above the tool tip (1.101 + 0.032) there is no robot.
    let (u, v, _) = front.project(vrm_sim::math::V3::new(0.0, 0.0, 1.2)).unwrap();
    assert!(!views[0].robot_mask.get(u as u32, v as u32));
    // Width of the column in pixels: diameter 0.14 m at depth about 2.8 m.
    let (_, vc, depth) = front.project(vrm_sim::math::V3::new(0.0, 0.0, 0.15)).unwrap();
    let row = vc as u32;
    let width = (0..100).filter(|&x| views[0].robot_mask.get(x, row)).count() as f64;
    let expect = 0.14 * front.focal_px / depth;
    assert!((width - expect).abs() <= 1.5, "{width} vs {expect}");
}

#[test]
fn obstacle_layers_match_brute_force() {
    use vrm_sim::camera::Camera;
    use vrm_sim::obstacles::Obstacle;
    for name in Scenario::builtin_names() {
        let sim = Simulator::builtin(name).unwrap();
        let views = sim.render_obstacles();
        for (view, cam) in views.iter().zip(sim.cameras()) {
            let (w, h) = cam.resolution();
            for y in 0..h {
                for x in 0..w {
                    let hit = sim.obstacles().iter().any(|o| match (o, cam) {
                        (Obstacle::Planar { shape, .. }, Camera::Ortho(c)) => {
                            shape.contains(c.unproject(f64::from(x) + 0.5, f64::from(y) + 0.5))
                        }
                        (Obstacle::Spatial { solid, .. }, Camera::Pinhole(c)) => {
                            solid.ray(c.position, c.pixel_ray(x, y)).is_some()
                        }
                        _ => false,
                    });
                    assert_eq!(view.obstacle_mask.get(x, y), hit, "{name}/{} {x},{y}", view.camera);
                }
            }
        }
    }
}

#[test]
fn variants_mobile_without_rotation_and_crs_six_dof() {
    let text = Scenario::builtin("mobile").unwrap().toml_text().to_owned();
    let t = text.replacen("rotates = true", "rotates = false\nheading_deg = 90.0", 1).replacen(
        "joint_names = [\"x\", \"y\", \"theta\"]\n",
        "",
        1,
    );
    let sim = Simulator::new(Scenario::from_toml_str(&t, "m.toml").unwrap()).unwrap();
    assert_eq!(sim.joint_names(), ["x", "y"]);
    // Heading fixed at 90 degrees: the front is +y of the centre.
    let fk = sim.forward_kinematics(&[0.1, 0.2]);
    assert!(close(fk[1], [0.1, 0.35, 0.0]), "{fk:?}");
    // Translation only: the body's link-1 marker points move with x and y alone.
    let a = sim.render(&[0.0, 0.0], Scene::Robot, 0);
    let b = sim.render(&[0.24, 0.0], Scene::Robot, 0);
    let du = b[0].tracked_points[4].u - a[0].tracked_points[4].u;
    assert!((f64::from(du) - 10.0).abs() < 1e-4, "0.24 m at 0.024 m/px is 10 px: {du}");

    let text = Scenario::builtin("crs_a465").unwrap().toml_text().to_owned();
    let t = text.replace("fixed_deg = 0.0\n", "");
    let sim = Simulator::new(Scenario::from_toml_str(&t, "six.toml").unwrap()).unwrap();
    assert_eq!(sim.dof(), 6);
    let q = [0.0, FRAC_PI_2, 0.0, 0.0, FRAC_PI_2, 0.0];
    // Arm horizontal along +x, wrist pitched 90 degrees: the flange is d6 off the forearm
    // axis, perpendicular to it (vertical), the wrist centre unchanged.
    let fk = sim.forward_kinematics(&q);
    assert!(close(fk[3], [0.635, 0.0, 0.330]));
    assert!((fk[4][0] - 0.635).abs() < 1e-9 && ((fk[4][2] - 0.330).abs() - 0.076).abs() < 1e-9, "{fk:?}");
    assert_eq!(sim.frames(3, 0).count(), 3);
}
