//! The simulator: renders frame sets with masks and tracked points, samples
//! configurations, and answers exact collision and gold-standard edge queries.

use std::collections::VecDeque;

use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use vrm_core::{BitMask, FrameSet, JointState, RgbImage, TrackedPoint, View};

use crate::camera::Camera;
use crate::collision::{capsule_hits_solid, shapes_intersect};
use crate::error::SimError;
use crate::look::{render_planar, render_spatial, static_planar, static_spatial, LookFrame, Shader, StaticLook};
use crate::math::{mix_seed, V3};
use crate::motion::Trajectory;
use crate::obstacles::{Obstacle, Shape2, Solid3};
use crate::raster::{cast_bodies, cast_solids, draw_shape, paint_owners};
use crate::robot::{Joint, Pose, Robot};
use crate::scenario::Scenario;
use crate::texture::background;
use crate::truth::{edge_steps, interpolate, tracked_points_2d, tracked_points_3d};

/// What to put in front of the background.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Scene {
    /// The robot alone (the roadmap recording, start and goal images).
    #[default]
    Robot,
    /// The robot and the scenario's obstacles.
    RobotAndObstacles,
}

/// One camera's rendered image with its ground truth.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderedView {
    /// Camera name.
    pub camera: String,
    /// The image (with noise when the scenario has `noise_sigma > 0`).
    pub image: RgbImage,
    /// Pixels that show the robot (exact: pixel centres inside the robot's silhouette,
    /// joint covers included, minus what obstacles hide in a 3-D scene with obstacles and,
    /// under a look, what is below the floor).
    pub robot_mask: BitMask,
    /// Pixels that show an obstacle (empty for [`Scene::Robot`]).
    pub obstacle_mask: BitMask,
    /// Pixels of the floor, background or an obstacle that the robot's cast shadow
    /// darkens: lit if the robot were absent (disjoint from `robot_mask`). Empty for
    /// scenarios without a look.
    pub shadow_mask: BitMask,
    /// The tracked points of every moving link, link-major, as seen by this camera
    /// (none under a look without markers).
    pub tracked_points: Vec<TrackedPoint>,
}

/// One simulated instant: the configuration and one view per camera.
#[derive(Clone, Debug, PartialEq)]
pub struct SimFrame {
    /// Sample index (0-based) within its stream.
    pub index: usize,
    /// The configuration (one value per moving joint).
    pub joints: Vec<f64>,
    /// One view per camera, in camera order.
    pub views: Vec<RenderedView>,
}

impl SimFrame {
    /// The frame as the pipeline's [`FrameSet`], every view stamped `time_ns`. Views
    /// without tracked points (a look without markers) carry none (`None`), as a real
    /// camera's images do.
    #[must_use]
    pub fn to_frame_set(&self, time_ns: i64, joint_names: &[String]) -> FrameSet {
        FrameSet {
            time_ns,
            views: self
                .views
                .iter()
                .map(|v| View {
                    camera: v.camera.clone(),
                    stamp_ns: time_ns,
                    image: v.image.clone(),
                    tracked_points: (!v.tracked_points.is_empty()).then(|| v.tracked_points.clone()),
                })
                .collect(),
            joints: Some(JointState { names: joint_names.to_vec(), positions: self.joints.clone() }),
        }
    }
}

/// Per-camera static layers.
#[derive(Clone, Debug)]
struct Layers {
    background: RgbImage,
    with_obstacles: RgbImage,
    obstacle_mask: BitMask,
    /// 3-D only: obstacle depth per pixel.
    obstacle_depth: Vec<f64>,
    /// With a look: the static views without and with the obstacles.
    look: Option<(StaticLook, StaticLook)>,
}

/// Salt for per-frame noise seeds.
const NOISE_SALT: u64 = 0x6E01_5E5E_ED00_0001;
/// Salt for the query stream.
const QUERY_SALT: u64 = 0x9E5E_0000_0000_0002;
/// Configurations tried when looking for a free one.
const FREE_ATTEMPTS: usize = 10_000;
/// Configurations sampled to check that every camera sees the robot.
pub const VISIBILITY_SAMPLES: usize = 48;

/// A validated scenario ready to render. Cheap to share across threads (`Sync`).
#[derive(Clone, Debug)]
pub struct Simulator {
    scenario: Scenario,
    robot: Robot,
    cameras: Vec<Camera>,
    obstacles: Vec<Obstacle>,
    solids: Vec<Solid3>,
    layers: Vec<Layers>,
    noise: Option<Normal<f64>>,
    shader: Option<Shader>,
    /// With a look and noise: rounded Gaussian samples the noise is drawn from.
    noise_table: Vec<i16>,
    /// 3-D obstacles with their colours (what a look shades and casts shadows with).
    colored_solids: Vec<(Solid3, [u8; 3])>,
}

impl Simulator {
    /// Validates the scenario (values and camera visibility) and precomputes the
    /// backgrounds and obstacle layers.
    ///
    /// # Errors
    /// [`SimError::Invalid`] for a bad value, [`SimError::CameraSeesNothing`] when a
    /// camera sees no robot pixel in any of [`VISIBILITY_SAMPLES`] sampled configurations.
    pub fn new(scenario: Scenario) -> Result<Self, SimError> {
        scenario.validate()?;
        let robot =
            Robot::from_spec(&scenario.robot, scenario.tracked_points_per_link).with_look(scenario.look.as_ref());
        let cameras: Vec<Camera> = scenario.cameras.iter().map(Camera::from_spec).collect();
        let mut obstacles = Vec::with_capacity(scenario.obstacles.len());
        for (i, o) in scenario.obstacles.iter().enumerate() {
            obstacles.push(Obstacle::from_spec(o).ok_or_else(|| SimError::Invalid {
                origin: scenario.origin().to_owned(),
                field: format!("obstacles[{i}]"),
                message: "invalid geometry".into(),
            })?);
        }
        let solids: Vec<Solid3> = obstacles
            .iter()
            .filter_map(|o| match o {
                Obstacle::Spatial { solid, .. } => Some(solid.clone()),
                Obstacle::Planar { .. } => None,
            })
            .collect();
        let colored_solids: Vec<(Solid3, [u8; 3])> = obstacles
            .iter()
            .filter_map(|o| match o {
                Obstacle::Spatial { solid, color } => Some((solid.clone(), *color)),
                Obstacle::Planar { .. } => None,
            })
            .collect();
        let shapes: Vec<(Shape2, [u8; 3])> = obstacles
            .iter()
            .filter_map(|o| match o {
                Obstacle::Planar { shape, color } => Some((shape.clone(), *color)),
                Obstacle::Spatial { .. } => None,
            })
            .collect();
        let shader = scenario.look.as_ref().map(Shader::new);
        let (floor_z, floor_centre) = scenario.robot.floor();
        let mut avoid = scenario.robot.all_colors();
        avoid.extend(scenario.obstacles.iter().map(crate::scenario::ObstacleSpec::color));
        let layers = cameras
            .iter()
            .enumerate()
            .map(|(ci, cam)| {
                if let Some(sh) = &shader {
                    let (plain, with) = match cam {
                        Camera::Ortho(c) => (static_planar(c, sh, &[]), static_planar(c, sh, &shapes)),
                        Camera::Pinhole(c) => (
                            static_spatial(c, sh, floor_z, floor_centre, &[]),
                            static_spatial(c, sh, floor_z, floor_centre, &colored_solids),
                        ),
                    };
                    return Layers {
                        background: plain.image.clone(),
                        with_obstacles: with.image.clone(),
                        obstacle_mask: with.obstacle_mask.clone(),
                        obstacle_depth: Vec::new(),
                        look: Some((plain, with)),
                    };
                }
                let (w, h) = cam.resolution();
                let bg = background(&scenario.background, ci, w, h, &avoid);
                let mut with = bg.clone();
                let mut mask = BitMask::new(w, h);
                let mut depth = Vec::new();
                match cam {
                    Camera::Ortho(c) => {
                        for o in &obstacles {
                            if let Obstacle::Planar { shape, color } = o {
                                draw_shape(c, shape, *color, &mut with, &mut mask);
                            }
                        }
                    }
                    Camera::Pinhole(c) => {
                        let colored: Vec<(Solid3, [u8; 3])> = obstacles
                            .iter()
                            .filter_map(|o| match o {
                                Obstacle::Spatial { solid, color } => Some((solid.clone(), *color)),
                                Obstacle::Planar { .. } => None,
                            })
                            .collect();
                        depth = cast_solids(c, &colored, &mut with, &mut mask);
                    }
                }
                Layers { background: bg, with_obstacles: with, obstacle_mask: mask, obstacle_depth: depth, look: None }
            })
            .collect();
        let noise = if scenario.noise_sigma > 0.0 { Normal::new(0.0, scenario.noise_sigma).ok() } else { None };
        let noise_table = match (&noise, &shader) {
            (Some(normal), Some(_)) => noise_table(normal),
            _ => Vec::new(),
        };
        let sim =
            Self { scenario, robot, cameras, obstacles, solids, layers, noise, shader, noise_table, colored_solids };
        sim.check_cameras_see_robot()?;
        Ok(sim)
    }

    /// Builds the simulator of a builtin scenario.
    ///
    /// # Errors
    /// As [`Scenario::builtin`] and [`Simulator::new`].
    pub fn builtin(name: &str) -> Result<Self, SimError> {
        Self::new(Scenario::builtin(name)?)
    }

    fn check_cameras_see_robot(&self) -> Result<(), SimError> {
        let mut rng = ChaCha8Rng::seed_from_u64(0x5EE5_0B07);
        let mut seen = vec![false; self.cameras.len()];
        let mut configs: Vec<Vec<f64>> = vec![self.mid_configuration()];
        configs.extend((1..VISIBILITY_SAMPLES).map(|_| self.sample_configuration(&mut rng)));
        for q in &configs {
            for (ci, s) in seen.iter_mut().enumerate() {
                if !*s {
                    *s = !self.robot_mask(q, ci).is_empty();
                }
            }
            if seen.iter().all(|s| *s) {
                return Ok(());
            }
        }
        let ci = seen.iter().position(|s| !*s).unwrap_or(0);
        Err(SimError::CameraSeesNothing {
            origin: self.scenario.origin().to_owned(),
            camera: self.scenario.cameras[ci].name().to_owned(),
            samples: configs.len(),
        })
    }

    /// The configuration in the middle of every joint's range (0 for rotating joints).
    #[must_use]
    pub fn mid_configuration(&self) -> Vec<f64> {
        self.robot
            .joints()
            .iter()
            .map(|j| match j.kind {
                crate::robot::JointKind::Continuous => 0.0,
                _ => {
                    let (lo, hi) = j.kind.range();
                    0.5 * (lo + hi)
                }
            })
            .collect()
    }

    /// The scenario.
    #[must_use]
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The robot model.
    #[must_use]
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The cameras, in view order.
    #[must_use]
    pub fn cameras(&self) -> &[Camera] {
        &self.cameras
    }

    /// The obstacles.
    #[must_use]
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// Camera names, in view order.
    #[must_use]
    pub fn camera_names(&self) -> Vec<String> {
        self.scenario.cameras.iter().map(|c| c.name().to_owned()).collect()
    }

    /// Names of the moving joints, in configuration order.
    #[must_use]
    pub fn joint_names(&self) -> Vec<String> {
        self.robot.joints().iter().map(|j| j.name.clone()).collect()
    }

    /// The moving joints (name, kind and limits).
    #[must_use]
    pub fn joints(&self) -> &[Joint] {
        self.robot.joints()
    }

    /// Number of moving joints (the configuration's length).
    #[must_use]
    pub fn dof(&self) -> usize {
        self.robot.joints().len()
    }

    /// Colour of each moving link, by link index (the `link` of tracked points).
    #[must_use]
    pub fn link_colors(&self) -> Vec<[u8; 3]> {
        self.scenario.drawn_link_colors()
    }

    /// Every colour the robot is drawn with: the moving links' colours (in link order)
    /// followed by those of static parts such as a SCARA's base disc. Background
    /// estimation needs all of them to keep never-uncovered robot pixels out of the
    /// background.
    #[must_use]
    pub fn robot_colors(&self) -> Vec<[u8; 3]> {
        self.scenario.drawn_robot_colors()
    }

    /// `(width, height)` of camera `camera`; `(0, 0)` for an unknown index.
    #[must_use]
    pub fn resolution(&self, camera: usize) -> (u32, u32) {
        self.cameras.get(camera).map_or((0, 0), Camera::resolution)
    }

    /// Time of sample `index` in a recording starting at `start_ns`.
    #[must_use]
    pub fn frame_time_ns(&self, start_ns: i64, index: usize) -> i64 {
        start_ns.saturating_add(self.scenario.frame_interval_ns().saturating_mul(index as i64))
    }

    /// A configuration drawn uniformly within the joint limits (`[-π, π)` for fully
    /// rotating joints). For the CRS A465 with `keep_above_floor`, configurations with a
    /// link below the floor are redrawn (uniform over the valid part; after 10,000
    /// rejections the last draw is returned rather than looping forever).
    pub fn sample_configuration(&self, rng: &mut impl Rng) -> Vec<f64> {
        let mut tries = 0;
        loop {
            tries += 1;
            let q: Vec<f64> = self
                .robot
                .joints()
                .iter()
                .map(|j| {
                    let (lo, hi) = j.kind.range();
                    if hi > lo {
                        lo + (hi - lo) * rng.random::<f64>()
                    } else {
                        lo
                    }
                })
                .collect();
            if tries >= FREE_ATTEMPTS || self.robot.above_floor(&q) {
                return q;
            }
        }
    }

    /// A configuration sampled like [`Simulator::sample_configuration`] that does not
    /// collide with the scenario's obstacles; `None` after 10,000 failed attempts.
    pub fn sample_free_configuration(&self, rng: &mut impl Rng) -> Option<Vec<f64>> {
        (0..FREE_ATTEMPTS).map(|_| self.sample_configuration(rng)).find(|q| !self.collides(q))
    }

    /// Key points of the kinematic chain in world coordinates (see
    /// [`Robot::joint_positions`]): planar arms base, joints and tip; mobile centre and
    /// front; CRS base, shoulder, elbow, wrist centre, flange, tool tip.
    #[must_use]
    pub fn forward_kinematics(&self, q: &[f64]) -> Vec<[f64; 3]> {
        self.robot.joint_positions(q).into_iter().map(V3::to_array).collect()
    }

    /// The robot's bodies and tracked points at `q`.
    #[must_use]
    pub fn pose(&self, q: &[f64]) -> Pose {
        self.robot.pose(q)
    }

    /// True when the robot at `q` meets an obstacle (exact geometry, touching counts).
    #[must_use]
    pub fn collides(&self, q: &[f64]) -> bool {
        if self.obstacles.is_empty() {
            return false;
        }
        self.pose_collides(&self.robot.pose(q))
    }

    fn pose_collides(&self, pose: &Pose) -> bool {
        match pose {
            Pose::Planar { bodies, .. } => bodies.iter().any(|b| {
                self.obstacles.iter().any(|o| match o {
                    Obstacle::Planar { shape, .. } => shapes_intersect(&b.shape, shape),
                    Obstacle::Spatial { .. } => false,
                })
            }),
            Pose::Spatial { bodies, .. } => {
                bodies.iter().any(|b| self.solids.iter().any(|s| capsule_hits_solid(b.a, b.b, b.r, s)))
            }
        }
    }

    /// The paper's gold-standard local planner: the edge `a`–`b` is safe when every pose
    /// interpolated in joint space (shortest way round for fully rotating joints,
    /// linearly otherwise) at steps of at most `resolution` (joint units: radians, and
    /// metres for the mobile robot's x and y; the paper uses 1° = 0.01745) is collision
    /// free, both ends included.
    #[must_use]
    pub fn edge_is_safe(&self, a: &[f64], b: &[f64], resolution: f64) -> bool {
        self.first_collision_on_edge(a, b, resolution).is_none()
    }

    /// The fraction `t ∈ [0, 1]` of the first colliding pose on the edge, if any.
    #[must_use]
    pub fn first_collision_on_edge(&self, a: &[f64], b: &[f64], resolution: f64) -> Option<f64> {
        let joints = self.robot.joints();
        let n = edge_steps(joints, a, b, resolution);
        (0..=n).map(|i| i as f64 / n as f64).find(|&t| self.collides(&interpolate(joints, a, b, t)))
    }

    /// The configuration a fraction `t` of the way from `a` to `b` (as the edge check
    /// interpolates).
    #[must_use]
    pub fn interpolate(&self, a: &[f64], b: &[f64], t: f64) -> Vec<f64> {
        interpolate(self.robot.joints(), a, b, t)
    }

    /// The robot's mask alone in camera `camera` (no image, no noise).
    #[must_use]
    pub fn robot_mask(&self, q: &[f64], camera: usize) -> BitMask {
        let pose = self.robot.pose(q);
        self.render_camera(&pose, camera, Scene::Robot, None).robot_mask
    }

    /// Renders every camera at `q`. `noise_seed` seeds the pixel noise (unused when the
    /// scenario has no noise); each camera derives its own stream from it.
    #[must_use]
    pub fn render(&self, q: &[f64], scene: Scene, noise_seed: u64) -> Vec<RenderedView> {
        let pose = self.robot.pose(q);
        (0..self.cameras.len())
            .map(|ci| self.render_camera(&pose, ci, scene, Some(mix_seed(noise_seed, ci as u64))))
            .collect()
    }

    /// The empty scene (background only, noise free, empty masks, no tracked points).
    #[must_use]
    pub fn render_background(&self) -> Vec<RenderedView> {
        self.static_views(false)
    }

    /// The obstacles without the robot (noise free), with each camera's obstacle mask.
    #[must_use]
    pub fn render_obstacles(&self) -> Vec<RenderedView> {
        self.static_views(true)
    }

    fn static_views(&self, obstacles: bool) -> Vec<RenderedView> {
        self.cameras
            .iter()
            .zip(&self.layers)
            .zip(self.camera_names())
            .map(|((cam, layer), name)| {
                let (w, h) = cam.resolution();
                RenderedView {
                    camera: name,
                    image: if obstacles { layer.with_obstacles.clone() } else { layer.background.clone() },
                    robot_mask: BitMask::new(w, h),
                    obstacle_mask: if obstacles { layer.obstacle_mask.clone() } else { BitMask::new(w, h) },
                    shadow_mask: BitMask::new(w, h),
                    tracked_points: Vec::new(),
                }
            })
            .collect()
    }

    fn render_camera(&self, pose: &Pose, ci: usize, scene: Scene, noise_seed: Option<u64>) -> RenderedView {
        let cam = &self.cameras[ci];
        let layer = &self.layers[ci];
        let (w, h) = cam.resolution();
        let with_obstacles = scene == Scene::RobotAndObstacles;
        if let (Some(shader), Some((plain, with))) = (&self.shader, &layer.look) {
            let st = if with_obstacles { with } else { plain };
            let solids: &[(Solid3, [u8; 3])] = if with_obstacles { &self.colored_solids } else { &[] };
            let markers = self.scenario.look.as_ref().is_some_and(|l| l.markers);
            let (frame, tracked_points) = match (cam, pose) {
                (Camera::Ortho(c), Pose::Planar { bodies, points }) => {
                    let f = render_planar(c, shader, st, bodies);
                    let tp = if markers { tracked_points_2d(c, bodies, points) } else { Vec::new() };
                    (f, tp)
                }
                (Camera::Pinhole(c), Pose::Spatial { bodies, points }) => {
                    let f = render_spatial(c, shader, st, bodies, solids, self.scenario.robot.floor().0);
                    let plain_solids: &[Solid3] = if with_obstacles { &self.solids } else { &[] };
                    let tp =
                        if markers { tracked_points_3d(c, bodies, plain_solids, &f.owner, points) } else { Vec::new() };
                    (f, tp)
                }
                // Validation pairs planar robots with orthographic cameras and 3-D robots
                // with pinhole cameras.
                _ => (
                    LookFrame {
                        image: st.image.clone(),
                        robot_mask: BitMask::new(w, h),
                        shadow_mask: BitMask::new(w, h),
                        owner: Vec::new(),
                    },
                    Vec::new(),
                ),
            };
            let LookFrame { mut image, robot_mask, shadow_mask, .. } = frame;
            let obstacle_mask =
                if with_obstacles { minus(&layer.obstacle_mask, &robot_mask) } else { BitMask::new(w, h) };
            if let (false, Some(seed)) = (self.noise_table.is_empty(), noise_seed) {
                add_table_noise(&mut image, &self.noise_table, seed);
            }
            return RenderedView {
                camera: self.scenario.cameras[ci].name().to_owned(),
                image,
                robot_mask,
                obstacle_mask,
                shadow_mask,
                tracked_points,
            };
        }
        let mut image = if with_obstacles { layer.with_obstacles.clone() } else { layer.background.clone() };
        let mut robot_mask = BitMask::new(w, h);
        let tracked_points = match (cam, pose) {
            (Camera::Ortho(c), Pose::Planar { bodies, points }) => {
                for b in bodies {
                    draw_shape(c, &b.shape, b.color, &mut image, &mut robot_mask);
                }
                tracked_points_2d(c, bodies, points)
            }
            (Camera::Pinhole(c), Pose::Spatial { bodies, points }) => {
                let n = w as usize * h as usize;
                let mut depth = if with_obstacles { layer.obstacle_depth.clone() } else { vec![f64::INFINITY; n] };
                let mut owner = vec![0u16; n];
                cast_bodies(c, bodies, &mut depth, &mut owner);
                paint_owners(w, bodies, &owner, &mut image, &mut robot_mask);
                let solids: &[Solid3] = if with_obstacles { &self.solids } else { &[] };
                tracked_points_3d(c, bodies, solids, &owner, points)
            }
            // Validation pairs planar robots with orthographic cameras and 3-D robots with
            // pinhole cameras, so these arms are not reached.
            _ => Vec::new(),
        };
        let obstacle_mask = if with_obstacles {
            let mut m = layer.obstacle_mask.clone();
            for y in 0..h {
                for x in 0..w {
                    if robot_mask.get(x, y) {
                        m.set(x, y, false);
                    }
                }
            }
            m
        } else {
            BitMask::new(w, h)
        };
        if let (Some(normal), Some(seed)) = (&self.noise, noise_seed) {
            add_noise(&mut image, normal, seed);
        }
        RenderedView {
            camera: self.scenario.cameras[ci].name().to_owned(),
            image,
            robot_mask,
            obstacle_mask,
            shadow_mask: BitMask::new(w, h),
            tracked_points,
        }
    }

    /// The noise seed of frame `index` of the stream with `seed`.
    #[must_use]
    pub fn frame_noise_seed(seed: u64, index: usize) -> u64 {
        mix_seed(seed ^ NOISE_SALT, index as u64)
    }

    /// Renders sample `index` at `q` with the robot only, as [`Simulator::frames`] does.
    #[must_use]
    pub fn render_frame(&self, index: usize, q: Vec<f64>, seed: u64) -> SimFrame {
        let views = self.render(&q, Scene::Robot, Self::frame_noise_seed(seed, index));
        SimFrame { index, joints: q, views }
    }

    /// The first `samples` configurations of the stream `seed` (ChaCha8 seeded with
    /// `seed`, sampled in order), independent of rendering and thread count.
    #[must_use]
    pub fn sample_configurations(&self, samples: usize, seed: u64) -> Vec<Vec<f64>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..samples).map(|_| self.sample_configuration(&mut rng)).collect()
    }

    /// `samples` frames of the robot alone, in index order, at configurations the
    /// scenario's [`crate::MotionSpec`] makes (random ones, or a video's). Configurations come
    /// from a ChaCha8 stream seeded with `seed` and frame `i`'s noise from `(seed, i)`, so
    /// the frames depend only on the seed; rendering runs in rayon batches of 64.
    #[must_use]
    pub fn frames(&self, samples: usize, seed: u64) -> Frames<'_> {
        Frames {
            sim: self,
            rng: ChaCha8Rng::seed_from_u64(seed),
            motion: Trajectory::new(self.scenario.motion.clone()),
            seed,
            next: 0,
            total: samples,
            ready: VecDeque::new(),
            batch: 64,
        }
    }

    /// `count` collision-free configurations (against the scenario's obstacles) rendered
    /// with the robot alone, for start and goal images: consecutive pairs `(0, 1)`,
    /// `(2, 3)`, ... make start/goal queries. Deterministic in `seed`, and a stream
    /// different from [`Simulator::frames`] with the same seed.
    ///
    /// # Errors
    /// [`SimError::NoFreeConfiguration`] when 10,000 samples in a row collide.
    pub fn queries(&self, count: usize, seed: u64) -> Result<Vec<SimFrame>, SimError> {
        let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, QUERY_SALT));
        let mut qs = Vec::with_capacity(count);
        for _ in 0..count {
            qs.push(self.sample_free_configuration(&mut rng).ok_or_else(|| SimError::NoFreeConfiguration {
                origin: self.scenario.origin().to_owned(),
                attempts: FREE_ATTEMPTS,
            })?);
        }
        let qseed = mix_seed(seed, QUERY_SALT);
        Ok(qs.into_par_iter().enumerate().map(|(i, q)| self.render_frame(i, q, qseed)).collect())
    }
}

/// Checks a requested sample count.
///
/// # Errors
/// [`SimError::ZeroSamples`] for 0.
pub fn check_samples(samples: usize) -> Result<usize, SimError> {
    if samples == 0 {
        Err(SimError::ZeroSamples)
    } else {
        Ok(samples)
    }
}

/// The pixels of `a` that are not in `b` (same size).
fn minus(a: &BitMask, b: &BitMask) -> BitMask {
    BitMask::from_fn(a.width(), a.height(), |x, y| a.get(x, y) && !b.get(x, y))
}

/// Entries of a look's noise table (indexed by 16 random bits).
const NOISE_TABLE_LEN: usize = 1 << 16;

/// 65,536 draws of the scenario's Gaussian, rounded to 8-bit levels (a fixed stream).
fn noise_table(normal: &Normal<f64>) -> Vec<i16> {
    let mut rng = ChaCha8Rng::seed_from_u64(0x7AB1_E000_0000_0003);
    (0..NOISE_TABLE_LEN).map(|_| normal.sample(&mut rng).round().clamp(-255.0, 255.0) as i16).collect()
}

/// Pixel noise of a look: each byte gets a draw from `table` picked by 16 bits of a
/// ChaCha8 stream seeded with `seed`. Pixels are whole levels, so adding a rounded draw
/// is adding the draw and rounding; this is the Gaussian's distribution up to the
/// table's sampling error at a few times less cost than sampling it per byte.
fn add_table_noise(image: &mut RgbImage, table: &[i16], seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mask = table.len().saturating_sub(1);
    for chunk in image.as_raw_mut().chunks_mut(4) {
        let r = rng.next_u64();
        for (k, b) in chunk.iter_mut().enumerate() {
            let n = table.get((r >> (16 * k)) as usize & mask).copied().unwrap_or(0);
            *b = (i16::from(*b) + n).clamp(0, 255) as u8;
        }
    }
}

fn add_noise(image: &mut RgbImage, normal: &Normal<f64>, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for b in image.as_raw_mut() {
        let v = f64::from(*b) + normal.sample(&mut rng);
        *b = v.round().clamp(0.0, 255.0) as u8;
    }
}

/// Iterator over simulated frames (see [`Simulator::frames`]).
#[derive(Debug)]
pub struct Frames<'a> {
    sim: &'a Simulator,
    rng: ChaCha8Rng,
    motion: Trajectory,
    seed: u64,
    next: usize,
    total: usize,
    ready: VecDeque<SimFrame>,
    batch: usize,
}

impl Frames<'_> {
    /// Sets how many frames are rendered in parallel at a time (default 64).
    #[must_use]
    pub fn batch_size(mut self, batch: usize) -> Self {
        self.batch = batch.max(1);
        self
    }
}

impl Iterator for Frames<'_> {
    type Item = SimFrame;

    fn next(&mut self) -> Option<SimFrame> {
        if self.ready.is_empty() && self.next < self.total {
            let n = self.batch.min(self.total - self.next);
            let start = self.next;
            let qs: Vec<(usize, Vec<f64>)> =
                (0..n).map(|k| (start + k, self.motion.next_pose(self.sim, &mut self.rng))).collect();
            self.next += n;
            let sim = self.sim;
            let seed = self.seed;
            let frames: Vec<SimFrame> = qs.into_par_iter().map(|(i, q)| sim.render_frame(i, q, seed)).collect();
            self.ready.extend(frames);
        }
        self.ready.pop_front()
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.total - self.next + self.ready.len();
        (left, Some(left))
    }
}

impl ExactSizeIterator for Frames<'_> {}

/// Every planar obstacle shape (for tests and callers that draw them).
#[must_use]
pub fn planar_shapes(obstacles: &[Obstacle]) -> Vec<&Shape2> {
    obstacles
        .iter()
        .filter_map(|o| match o {
            Obstacle::Planar { shape, .. } => Some(shape),
            Obstacle::Spatial { .. } => None,
        })
        .collect()
}
