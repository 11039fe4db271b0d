//! # vrm_sim — simulated robots seen by cameras, with ground truth
//!
//! Renders the images a Visual Roadmap is built from: a robot in random poses seen by
//! fixed cameras over a static textured background, with the exact robot mask of every
//! view, the tracked points of every link, the joint angles, an exact geometric collision
//! test against obstacles and the paper's gold-standard edge check.
//!
//! Robots ([`RobotSpec`]): a planar arm with N revolute links, a SCARA, a mobile robot
//! (x, y, heading) and the CRS A465 (3-D, six revolute joints from its DH lengths, the
//! first three moving by default; with other DH lengths and fixed wrist angles it stands
//! for other six-axis industrial arms). Scenarios are TOML files
//! (`recordings/scenarios/*.toml`, also compiled in: [`Scenario::builtin`]).
//!
//! Key types:
//! - [`Scenario`]: robot, cameras, background, noise, obstacles (serde, from TOML).
//! - [`Simulator`]: validates a scenario and renders [`SimFrame`]s of
//!   [`RenderedView`]s (image, robot mask, obstacle mask, [`vrm_core::TrackedPoint`]s);
//!   [`Simulator::collides`] and [`Simulator::edge_is_safe`] are the ground truth.
//! - [`JointGrid`]: a reference planner on the true geometry (a joint-space grid whose
//!   free cells are labelled by connected component), to judge plans made from images.
//! - [`SimError`]: every failure, naming the file, field or camera.
//!
//! A scenario's optional `[look]` ([`LookSpec`], rendered by [`look`]) makes the images
//! what real cameras see: a directional light with Lambert and Blinn-Phong shading from
//! per-pixel normals of the exact geometry, cast shadows of robot and obstacles on the
//! floor and on each other, a world-space textured floor under a backdrop, every link in
//! one colour with joint covers in another, and no markers or tracked points;
//! [`RenderedView::shadow_mask`] is the ground truth of the robot's shadow. Scenarios
//! without a look render exactly as they always did. The builtins `industrial_2cam` and
//! `industrial_3cam` have looks.
//!
//! Rendering has no anti-aliasing (a pixel is inside a shape iff its centre is), so
//! masks are exact; 2-D scenes use per-pixel inside tests in each shape's bounding box,
//! 3-D scenes ray cast every pixel of each capsule's projected bounding box with a depth
//! test. Everything is deterministic in the seed, whatever the thread count.
//!
//! ```
//! use vrm_sim::{Scenario, Scene, Simulator};
//!
//! let sim = Simulator::new(Scenario::builtin("planar2")?)?;
//! assert_eq!(sim.camera_names(), ["top"]);
//! assert_eq!(sim.joint_names(), ["j1", "j2"]);
//!
//! // Five random frames of the robot alone, deterministic in the seed.
//! let frames: Vec<_> = sim.frames(5, 42).collect();
//! assert_eq!(frames.len(), 5);
//! let view = &frames[0].views[0];
//! assert!(!view.robot_mask.is_empty());
//! assert_eq!(view.tracked_points.len(), 2 * 4);
//!
//! // Ground truth: exact collision and the gold-standard edge check at 1 degree.
//! let q = &frames[0].joints;
//! let _ = sim.collides(q);
//! let _ = sim.edge_is_safe(q, &frames[1].joints, 1f64.to_radians());
//!
//! // The obstacle image of the sample obstacle recording, and a frame set for the pipeline.
//! let obstacles = sim.render_obstacles();
//! assert!(!obstacles[0].obstacle_mask.is_empty());
//! let with = sim.render(q, Scene::RobotAndObstacles, 0);
//! assert_eq!(with.len(), 1);
//! let set = frames[0].to_frame_set(0, &sim.joint_names());
//! assert_eq!(set.views[0].camera, "top");
//! # Ok::<(), vrm_sim::SimError>(())
//! ```

pub mod bench;
pub mod camera;
pub mod collision;
pub mod error;
pub mod look;
pub mod math;
pub mod motion;
pub mod obstacles;
pub mod raster;
pub mod reference;
pub mod robot;
pub mod scenario;
pub mod sim;
pub mod texture;
pub mod truth;

pub use bench::render_throughput;
pub use error::SimError;
pub use motion::MotionSpec;
pub use reference::JointGrid;
pub use robot::{Body2, Body3, Joint, JointKind, Pose, Robot};
pub use scenario::{CameraSpec, FloorKind, LightSpec, LookSpec, ObstacleSpec, RobotSpec, Scenario};
pub use sim::{check_samples, Frames, RenderedView, Scene, SimFrame, Simulator};
