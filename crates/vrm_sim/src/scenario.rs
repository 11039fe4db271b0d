//! Scenario files: the robot, cameras, background, noise and obstacles of a simulation,
//! as TOML (see `recordings/scenarios/*.toml`).
//!
//! Angles are in degrees in the file (fields end in `_deg`) and in radians everywhere
//! else; lengths are metres; colours are `[r, g, b]` bytes. Unknown fields are errors.
//!
//! ```toml
//! name = "planar2"                 # required
//! description = "..."              # optional
//! noise_sigma = 0.0                # Gaussian pixel noise, 8-bit levels (default 0 = off)
//! frame_interval_ms = 100.0        # default 100
//! tracked_points_per_link = 4      # default 4, evenly spaced along each link's axis
//!
//! [robot]
//! kind = "planar"                  # planar | scara | mobile | crs_a465
//! base = [0.0, 0.0]
//! # base_disc = { radius = 0.07, color = [35, 35, 40] }   # optional static base
//! [[robot.links]]                  # planar/scara: joint, length, width, color, limits_deg
//! joint = "j1"
//! length = 0.45
//! width = 0.08
//! color = [220, 50, 50]
//! # limits_deg = [-150.0, 150.0]  # absent: the joint rotates fully
//!
//! # mobile: x_limits, y_limits, rotates, theta_limits_deg, heading_deg, length, width,
//! #         marker_length, body_color, marker_color, joint_names
//! # crs_a465: base, d1, a2, d4, d6, tool_length, keep_above_floor,
//! #         [[robot.links]] name/radius/color (4: column, upper arm, forearm, wrist),
//! #         [[robot.joints]] name/limits_deg/fixed_deg (6; fixed_deg set = not moving)
//!
//! [[cameras]]
//! projection = "orthographic"      # 2-D scenes: center, view_width_m
//! name = "top"
//! width = 100                      # default 100
//! height = 100                     # default 100
//! center = [0.0, 0.0]
//! view_width_m = 2.0
//! # projection = "perspective"    # 3-D scenes: position, look_at, up, fov_y_deg
//!
//! [background]
//! kind = "tiles"                   # tiles (default) | stripes | flat
//! seed = 1
//! tile_px = 20                     # default 20; palette_size default 5; color for flat
//!
//! [[obstacles]]                    # 2-D: disc {center, radius}, polygon {vertices}
//! kind = "disc"                    # 3-D: sphere {center, radius},
//! center = [0.55, 0.35]            #      box {center, size, yaw_deg},
//! radius = 0.12                    #      cylinder {center = [x, y], radius, z_min, z_max}
//! color = [240, 200, 20]           # every obstacle has a colour distinct from the robot's
//!
//! [motion]                         # optional: how the poses follow one another
//! kind = "video"                   # random (default) | video: see `crate::motion`
//! joint_step_deg = 4.0
//!
//! [look]                           # optional: how real cameras see the scene (absent:
//!                                  # flat colours, one per link, as above)
//! floor = "checker"                # checker | wood | plain (default plain)
//! floor_colors = [[175, 205, 235], [245, 245, 245]]
//! floor_tile_m = 0.3               # checker square / wood plank width, metres
//! floor_extent_m = 3.0             # 3-D: half side of the floor square around the base
//! wall_color = [200, 200, 195]     # 3-D: the backdrop beyond the floor
//! link_color = [150, 190, 225]     # required: every link
//! joint_cover_color = [240, 130, 30]   # required: the joint covers
//! joint_cover_scale = 1.2          # cover radius / link radius (0 = no covers)
//! specular = 0.35                  # Blinn-Phong weight (robot and obstacles)
//! shininess = 40.0
//! markers = false                  # default: no decal, no tracked points
//! height_m = 0.05                  # 2-D: height of robot and obstacles (drop shadows)
//! jpeg_quality = 85                # optional: the quality the cameras deliver JPEG at
//! [look.light]
//! direction = [0.55, -0.35, 1.0]   # towards the light, z > 0
//! intensity = 0.75
//! ambient = 0.35
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::motion::MotionSpec;

/// `(name, TOML text)` of the scenarios compiled into the crate.
const BUILTIN: &[(&str, &str)] = &[
    ("planar2", include_str!("../../../recordings/scenarios/planar2.toml")),
    ("planar3", include_str!("../../../recordings/scenarios/planar3.toml")),
    ("scara", include_str!("../../../recordings/scenarios/scara.toml")),
    ("mobile", include_str!("../../../recordings/scenarios/mobile.toml")),
    ("crs_a465", include_str!("../../../recordings/scenarios/crs_a465.toml")),
    ("elbow_3cam", include_str!("../../../recordings/scenarios/elbow_3cam.toml")),
    ("industrial_2cam", include_str!("../../../recordings/scenarios/industrial_2cam.toml")),
    ("industrial_3cam", include_str!("../../../recordings/scenarios/industrial_3cam.toml")),
];

const BUILTIN_NAMES: &[&str] =
    &["planar2", "planar3", "scara", "mobile", "crs_a465", "elbow_3cam", "industrial_2cam", "industrial_3cam"];

/// A complete simulation scenario, deserialized from TOML.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, e.g. `planar2`.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The robot.
    pub robot: RobotSpec,
    /// The cameras, in view order.
    pub cameras: Vec<CameraSpec>,
    /// The static background seen behind the robot.
    #[serde(default)]
    pub background: BackgroundSpec,
    /// Standard deviation of additive Gaussian pixel noise, in 8-bit levels (0 = off).
    #[serde(default)]
    pub noise_sigma: f64,
    /// Time between recorded frames, milliseconds.
    #[serde(default = "default_frame_interval_ms")]
    pub frame_interval_ms: f64,
    /// Number of tracked points fixed on each moving link (3 to 5 is typical).
    #[serde(default = "default_tracked_points")]
    pub tracked_points_per_link: usize,
    /// The obstacle scene of the sample obstacle recording.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// How the scene looks to a real camera (shading, shadows, textured floor, one
    /// colour for all links); absent: flat colours, one per link, as before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub look: Option<LookSpec>,
    /// How the recording's poses follow one another ([`crate::motion`]; default: each
    /// one drawn at random).
    #[serde(default, skip_serializing_if = "is_random")]
    pub motion: MotionSpec,
    /// The TOML text this scenario was read from.
    #[serde(skip)]
    source: String,
    /// Where the text came from (file path or `builtin:<name>`), for error messages.
    #[serde(skip)]
    origin: String,
}

fn is_random(motion: &MotionSpec) -> bool {
    *motion == MotionSpec::Random
}

fn default_frame_interval_ms() -> f64 {
    100.0
}
fn default_tracked_points() -> usize {
    4
}
fn default_resolution() -> u32 {
    100
}
fn default_up() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}
fn default_true() -> bool {
    true
}

/// The robot, tagged by `kind`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RobotSpec {
    /// A planar arm of N revolute links seen from above.
    Planar(ArmSpec),
    /// A SCARA arm: two revolute joints move two links in a plane, seen from above.
    Scara(ArmSpec),
    /// A rigid body translating (and optionally rotating) in a bounded plane.
    Mobile(MobileSpec),
    /// The CRS A465 six-axis arm (3-D, perspective cameras).
    CrsA465(CrsSpec),
}

/// A planar serial arm (also used for the SCARA).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmSpec {
    /// World position of the first joint, metres.
    #[serde(default)]
    pub base: [f64; 2],
    /// An optional static base disc drawn under the first link (part of the robot).
    #[serde(default)]
    pub base_disc: Option<DiscLook>,
    /// The links, from the base outwards; link `i` is rotated by joint `i`.
    pub links: Vec<ArmLinkSpec>,
}

/// A filled disc with a colour.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiscLook {
    /// Radius, metres.
    pub radius: f64,
    /// Colour.
    pub color: [u8; 3],
}

/// One link of a planar arm: a capsule from its joint, rotated relative to the previous link.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmLinkSpec {
    /// Name of the joint that rotates this link.
    pub joint: String,
    /// Joint-to-joint length, metres.
    pub length: f64,
    /// Capsule width (twice the radius), metres.
    pub width: f64,
    /// Flat colour of the link.
    pub color: [u8; 3],
    /// Joint limits `[min, max]` in degrees; absent for a fully rotating joint.
    #[serde(default)]
    pub limits_deg: Option<[f64; 2]>,
}

/// A mobile robot: a rectangle with a front marker.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MobileSpec {
    /// Range of the body centre's x, metres.
    pub x_limits: [f64; 2],
    /// Range of the body centre's y, metres.
    pub y_limits: [f64; 2],
    /// Whether the heading is a joint (`theta`).
    #[serde(default = "default_true")]
    pub rotates: bool,
    /// Heading limits in degrees; absent for full rotation. Ignored when `rotates = false`.
    #[serde(default)]
    pub theta_limits_deg: Option<[f64; 2]>,
    /// Fixed heading in degrees when `rotates = false`.
    #[serde(default)]
    pub heading_deg: f64,
    /// Body length along the heading, metres.
    pub length: f64,
    /// Body width across the heading, metres.
    pub width: f64,
    /// Length of the front marker (a band at the front of the body), metres.
    pub marker_length: f64,
    /// Body colour (link 0).
    pub body_color: [u8; 3],
    /// Front marker colour (link 1).
    pub marker_color: [u8; 3],
    /// Joint names: `[x, y]` or `[x, y, theta]`.
    #[serde(default)]
    pub joint_names: Option<Vec<String>>,
}

/// The CRS A465 arm: DH lengths, link capsules and the six joints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrsSpec {
    /// World position of the base (floor point under joint 1), metres.
    #[serde(default)]
    pub base: [f64; 3],
    /// Shoulder height above the base (DH d1), metres.
    pub d1: f64,
    /// Upper arm length (DH a2), metres.
    pub a2: f64,
    /// Forearm length, elbow to wrist centre (DH d4), metres.
    pub d4: f64,
    /// Wrist centre to tool flange (DH d6), metres.
    pub d6: f64,
    /// Gripper length beyond the flange, metres.
    #[serde(default)]
    pub tool_length: f64,
    /// Reject sampled configurations that put any link below the floor plane z = base z.
    #[serde(default = "default_true")]
    pub keep_above_floor: bool,
    /// The four link capsules: column, upper arm, forearm, wrist+gripper.
    pub links: Vec<CrsLinkSpec>,
    /// The six joints: waist, shoulder, elbow, wrist yaw, wrist pitch, wrist roll.
    pub joints: Vec<CrsJointSpec>,
    /// An asymmetric marker on one side of the upper arm. With the wrist fixed, the
    /// configurations `(waist, shoulder, elbow)` and `(waist + 180°, -shoulder, -elbow)`
    /// put the arm in the same place, so no camera tells them apart; a marker on one
    /// side of the upper arm (along the shoulder axis) shows which side faces the
    /// camera, as the paper suggests for such symmetries.
    #[serde(default)]
    pub decal: Option<CrsDecalSpec>,
}

/// The marker on the CRS A465's upper arm: a capsule beside it, parallel to it, fixed to
/// the upper arm (it moves, collides and occludes with it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrsDecalSpec {
    /// Where it starts and ends along the upper arm, as fractions of its length.
    pub along: [f64; 2],
    /// Distance of its axis from the upper arm's axis, along the shoulder axis, metres.
    pub offset: f64,
    /// Capsule radius, metres.
    pub radius: f64,
    /// Flat colour.
    pub color: [u8; 3],
}

/// One of the CRS A465's drawn links.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrsLinkSpec {
    /// Link name.
    pub name: String,
    /// Capsule radius, metres.
    pub radius: f64,
    /// Flat colour.
    pub color: [u8; 3],
}

/// One of the CRS A465's six joints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrsJointSpec {
    /// Joint name.
    pub name: String,
    /// Limits `[min, max]`, degrees.
    pub limits_deg: [f64; 2],
    /// When set, the joint does not move and stays at this angle (degrees).
    #[serde(default)]
    pub fixed_deg: Option<f64>,
}

/// A camera, tagged by `projection`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "projection", rename_all = "snake_case")]
pub enum CameraSpec {
    /// Orthographic top-down view of the plane (2-D scenes). Image columns go along +x,
    /// rows along -y. For a plane seen from straight above a pinhole camera is exactly
    /// this up to scale, so it also stands for an overhead perspective camera.
    Orthographic(OrthoSpec),
    /// Perspective pinhole camera (3-D scenes).
    Perspective(PinholeSpec),
}

/// An orthographic top-down camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrthoSpec {
    /// Camera name (topic `/<name>/image`).
    pub name: String,
    /// Image width, pixels.
    #[serde(default = "default_resolution")]
    pub width: u32,
    /// Image height, pixels.
    #[serde(default = "default_resolution")]
    pub height: u32,
    /// World point at the image centre, metres.
    #[serde(default)]
    pub center: [f64; 2],
    /// World width covered by the image width, metres (pixels are square).
    pub view_width_m: f64,
}

/// A perspective pinhole camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PinholeSpec {
    /// Camera name (topic `/<name>/image`).
    pub name: String,
    /// Image width, pixels.
    #[serde(default = "default_resolution")]
    pub width: u32,
    /// Image height, pixels.
    #[serde(default = "default_resolution")]
    pub height: u32,
    /// Optical centre in the world, metres.
    pub position: [f64; 3],
    /// World point on the optical axis.
    pub look_at: [f64; 3],
    /// World up direction (image rows go against it).
    #[serde(default = "default_up")]
    pub up: [f64; 3],
    /// Vertical field of view, degrees.
    pub fov_y_deg: f64,
}

impl CameraSpec {
    /// The camera's name.
    #[must_use]
    pub fn name(&self) -> &str {
        match self {
            Self::Orthographic(c) => &c.name,
            Self::Perspective(c) => &c.name,
        }
    }
    /// `(width, height)` in pixels.
    #[must_use]
    pub fn resolution(&self) -> (u32, u32) {
        match self {
            Self::Orthographic(c) => (c.width, c.height),
            Self::Perspective(c) => (c.width, c.height),
        }
    }
}

/// The static background behind the robot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BackgroundSpec {
    /// Texture kind.
    #[serde(default)]
    pub kind: BackgroundKind,
    /// Seed of the texture (each camera derives its own from it).
    #[serde(default)]
    pub seed: u64,
    /// Tile size, pixels (`tiles` and `stripes`).
    #[serde(default = "default_tile_px")]
    pub tile_px: u32,
    /// Number of palette colours.
    #[serde(default = "default_palette_size")]
    pub palette_size: usize,
    /// Colour of a `flat` background.
    #[serde(default = "default_flat_color")]
    pub color: [u8; 3],
}

fn default_tile_px() -> u32 {
    20
}
fn default_palette_size() -> usize {
    5
}
fn default_flat_color() -> [u8; 3] {
    [128, 128, 128]
}

impl Default for BackgroundSpec {
    fn default() -> Self {
        Self {
            kind: BackgroundKind::default(),
            seed: 0,
            tile_px: default_tile_px(),
            palette_size: default_palette_size(),
            color: default_flat_color(),
        }
    }
}

/// Background texture kinds. All are piecewise constant with long uniform runs so that
/// frames compress well as PNG.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BackgroundKind {
    /// Square tiles of muted palette colours, some split into two vertical halves.
    #[default]
    Tiles,
    /// Vertical stripes of palette colours, `tile_px` wide.
    Stripes,
    /// One flat colour (not a real background-subtraction test; for debugging).
    Flat,
}

/// The realistic look of a scenario: a directional light shading every surface
/// (Lambert diffuse plus Blinn-Phong specular), cast shadows, a textured floor under a
/// backdrop, and the robot in one colour with joint covers in another.
///
/// Colours are albedos: a surface facing the light fully shows `color × (ambient +
/// intensity)`, a shadowed one `color × ambient`, so a shadow keeps its chromaticity.
/// Under a look the floor replaces the `[background]` texture, and the robot's own link,
/// decal and base colours give way to `link_color` and `joint_cover_color`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LookSpec {
    /// The light.
    #[serde(default)]
    pub light: LightSpec,
    /// Weight of the specular highlight of robot links and obstacles (the floor is matte).
    #[serde(default = "default_specular")]
    pub specular: f64,
    /// Blinn-Phong exponent of the highlight.
    #[serde(default = "default_shininess")]
    pub shininess: f64,
    /// Floor texture, in world coordinates (3-D: the plane z = robot base height; 2-D:
    /// the plane the robot moves in).
    #[serde(default)]
    pub floor: FloorKind,
    /// The floor's two colours (`checker` alternates them, `wood` mixes them along the
    /// grain, `plain` uses the first).
    #[serde(default = "default_floor_colors")]
    pub floor_colors: [[u8; 3]; 2],
    /// Checker square side, or plank width of `wood`, metres.
    #[serde(default = "default_floor_tile_m")]
    pub floor_tile_m: f64,
    /// 3-D: half the side of the square floor around the robot base, metres; beyond it
    /// (and above the horizon) cameras see the backdrop.
    #[serde(default = "default_floor_extent_m")]
    pub floor_extent_m: f64,
    /// 3-D: colour of the backdrop (the wall behind the floor), not shaded.
    #[serde(default = "default_wall_color")]
    pub wall_color: [u8; 3],
    /// Colour of every link (the robot's own per-link colours are not used).
    pub link_color: [u8; 3],
    /// Colour of the joint covers.
    pub joint_cover_color: [u8; 3],
    /// Joint cover radius over the radius of the link it sits on (3-D: drums along the
    /// joint axes of shoulder, elbow and wrist; 2-D: discs on the joints). 0 = no covers.
    #[serde(default = "default_cover_scale")]
    pub joint_cover_scale: f64,
    /// Keep markers (decals) and tracked points; off, the views have no tracked points
    /// and the robot carries no decal.
    #[serde(default)]
    pub markers: bool,
    /// 2-D: height of the robot and obstacles above the plane, metres, which sets how far
    /// their drop shadows fall from them.
    #[serde(default = "default_height_m")]
    pub height_m: f64,
    /// JPEG quality (1–100) these cameras deliver their images at. The simulator renders
    /// the raw pixels; a recording writer is meant to encode them at this quality.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub jpeg_quality: Option<u8>,
}

impl LookSpec {
    /// The look of an industrial arm as cameras see it: light-blue links with orange joint
    /// covers on a light-blue and white checker floor, one light casting shadows, JPEG at
    /// quality 85 (the look of the `industrial_2cam` scenario, for any scenario: `vrm
    /// simulate --look realistic`).
    #[must_use]
    pub fn realistic() -> Self {
        Self {
            light: LightSpec { direction: [0.55, -0.35, 1.0], intensity: 0.65, ambient: 0.45 },
            specular: default_specular(),
            shininess: default_shininess(),
            floor: FloorKind::Checker,
            floor_colors: [[175, 205, 235], [245, 245, 245]],
            floor_tile_m: 0.30,
            floor_extent_m: 3.0,
            wall_color: [200, 200, 195],
            link_color: [150, 190, 225],
            joint_cover_color: [240, 130, 30],
            joint_cover_scale: 1.2,
            markers: false,
            height_m: default_height_m(),
            jpeg_quality: Some(85),
        }
    }
}

/// A directional light (the sun, or a far lamp).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightSpec {
    /// Direction from the scene towards the light (need not be unit length; its z must
    /// be positive: the light comes from above).
    #[serde(default = "default_light_direction")]
    pub direction: [f64; 3],
    /// Strength of the direct light.
    #[serde(default = "default_light_intensity")]
    pub intensity: f64,
    /// Strength of the ambient light (what shadows keep).
    #[serde(default = "default_ambient")]
    pub ambient: f64,
}

impl Default for LightSpec {
    fn default() -> Self {
        Self { direction: default_light_direction(), intensity: default_light_intensity(), ambient: default_ambient() }
    }
}

/// Floor textures of a look.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FloorKind {
    /// Squares of the two colours.
    Checker,
    /// Planks along x with a wavy grain between the two colours.
    Wood,
    /// One colour.
    #[default]
    Plain,
}

fn default_specular() -> f64 {
    0.35
}
fn default_shininess() -> f64 {
    40.0
}
fn default_floor_colors() -> [[u8; 3]; 2] {
    [[200, 200, 200], [150, 150, 150]]
}
fn default_floor_tile_m() -> f64 {
    0.25
}
fn default_floor_extent_m() -> f64 {
    2.5
}
fn default_wall_color() -> [u8; 3] {
    [170, 170, 165]
}
fn default_cover_scale() -> f64 {
    1.3
}
fn default_height_m() -> f64 {
    0.05
}
fn default_light_direction() -> [f64; 3] {
    [0.4, -0.3, 1.0]
}
fn default_light_intensity() -> f64 {
    0.7
}
fn default_ambient() -> f64 {
    0.35
}

/// An obstacle, tagged by `kind`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ObstacleSpec {
    /// A disc in the plane (2-D scenes).
    Disc {
        /// Centre, metres.
        center: [f64; 2],
        /// Radius, metres.
        radius: f64,
        /// Flat colour.
        color: [u8; 3],
    },
    /// A convex polygon in the plane (2-D scenes); vertices in either winding.
    Polygon {
        /// Vertices, metres.
        vertices: Vec<[f64; 2]>,
        /// Flat colour.
        color: [u8; 3],
    },
    /// A sphere (3-D scenes).
    Sphere {
        /// Centre, metres.
        center: [f64; 3],
        /// Radius, metres.
        radius: f64,
        /// Flat colour.
        color: [u8; 3],
    },
    /// A box, rotated about the vertical by `yaw_deg` (3-D scenes).
    Box {
        /// Centre, metres.
        center: [f64; 3],
        /// Edge lengths along its own x, y, z, metres.
        size: [f64; 3],
        /// Rotation about the vertical, degrees.
        #[serde(default)]
        yaw_deg: f64,
        /// Flat colour.
        color: [u8; 3],
    },
    /// A vertical cylinder (3-D scenes).
    Cylinder {
        /// Axis position `[x, y]`, metres.
        center: [f64; 2],
        /// Radius, metres.
        radius: f64,
        /// Bottom height, metres.
        z_min: f64,
        /// Top height, metres.
        z_max: f64,
        /// Flat colour.
        color: [u8; 3],
    },
}

impl ObstacleSpec {
    /// The obstacle's colour.
    #[must_use]
    pub fn color(&self) -> [u8; 3] {
        match self {
            Self::Disc { color, .. }
            | Self::Polygon { color, .. }
            | Self::Sphere { color, .. }
            | Self::Box { color, .. }
            | Self::Cylinder { color, .. } => *color,
        }
    }

    /// True for the 3-D kinds.
    #[must_use]
    pub fn is_spatial(&self) -> bool {
        matches!(self, Self::Sphere { .. } | Self::Box { .. } | Self::Cylinder { .. })
    }
}

impl RobotSpec {
    /// True for robots simulated in 3-D.
    #[must_use]
    pub fn is_spatial(&self) -> bool {
        matches!(self, Self::CrsA465(_))
    }

    /// Height of the floor and the point it is centred on: the base of a 3-D robot
    /// (the plane z = 0 around the origin for planar ones).
    #[must_use]
    pub fn floor(&self) -> (f64, crate::math::V3) {
        match self {
            Self::CrsA465(c) => (c.base[2], crate::math::V3::from_array(c.base)),
            _ => (0.0, crate::math::V3::default()),
        }
    }

    /// The colours of the moving links, in link-index order.
    #[must_use]
    pub fn link_colors(&self) -> Vec<[u8; 3]> {
        match self {
            Self::Planar(a) | Self::Scara(a) => a.links.iter().map(|l| l.color).collect(),
            Self::Mobile(m) => vec![m.body_color, m.marker_color],
            Self::CrsA465(c) => c.links.iter().map(|l| l.color).collect(),
        }
    }

    /// Every colour the robot is drawn with (links and static parts).
    #[must_use]
    pub fn all_colors(&self) -> Vec<[u8; 3]> {
        let mut colors = self.link_colors();
        if let Self::Planar(a) | Self::Scara(a) = self {
            if let Some(d) = &a.base_disc {
                colors.push(d.color);
            }
        }
        if let Self::CrsA465(c) = self {
            if let Some(d) = &c.decal {
                colors.push(d.color);
            }
        }
        colors
    }
}

impl Scenario {
    /// Colour of each moving link as drawn: the robot's own colours, or with a look its
    /// `link_color` for every link (the mobile robot's front band takes the cover colour).
    /// With a look these are albedos: shading changes the pixels around them.
    #[must_use]
    pub fn drawn_link_colors(&self) -> Vec<[u8; 3]> {
        let own = self.robot.link_colors();
        match &self.look {
            None => own,
            Some(l) => match &self.robot {
                RobotSpec::Mobile(_) => vec![l.link_color, l.joint_cover_color],
                _ => vec![l.link_color; own.len()],
            },
        }
    }

    /// Every colour the robot is drawn with (see [`RobotSpec::all_colors`]); with a look,
    /// the link and joint cover colours, and the decal's when markers are on.
    #[must_use]
    pub fn drawn_robot_colors(&self) -> Vec<[u8; 3]> {
        let Some(l) = &self.look else {
            return self.robot.all_colors();
        };
        let mut colors = vec![l.link_color, l.joint_cover_color];
        if let (RobotSpec::CrsA465(c), true) = (&self.robot, l.markers) {
            if let Some(d) = &c.decal {
                colors.push(d.color);
            }
        }
        colors
    }

    /// The JPEG quality the scenario's cameras deliver (its look's `jpeg_quality`).
    #[must_use]
    pub fn jpeg_quality(&self) -> Option<u8> {
        self.look.as_ref().and_then(|l| l.jpeg_quality)
    }

    /// The scenario compiled into the crate under `name` (see [`Scenario::builtin_names`]).
    ///
    /// # Errors
    /// [`SimError::UnknownScenario`] (listing the known names).
    pub fn builtin(name: &str) -> Result<Self, SimError> {
        let text = BUILTIN
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, t)| *t)
            .ok_or_else(|| SimError::UnknownScenario { name: name.to_owned(), known: BUILTIN_NAMES.join(", ") })?;
        Self::from_toml_str(text, &format!("builtin:{name}"))
    }

    /// Names of the builtin scenarios.
    #[must_use]
    pub fn builtin_names() -> &'static [&'static str] {
        BUILTIN_NAMES
    }

    /// Parses and validates a scenario; `origin` names the file in error messages.
    ///
    /// # Errors
    /// [`SimError::Toml`] (with line and column) or [`SimError::Invalid`].
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, SimError> {
        let mut scenario: Self = toml::from_str(text)
            .map_err(|e| SimError::Toml { origin: origin.to_owned(), message: e.to_string().trim_end().to_owned() })?;
        scenario.source = text.to_owned();
        scenario.origin = origin.to_owned();
        scenario.validate()?;
        Ok(scenario)
    }

    /// Reads, parses and validates a scenario file.
    ///
    /// # Errors
    /// [`SimError::Io`], [`SimError::Toml`] or [`SimError::Invalid`].
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| SimError::Io { path: path.display().to_string(), source })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Loads a builtin scenario by name, or a file when `name_or_path` is not a builtin
    /// name (or contains a path separator or ends in `.toml`).
    ///
    /// # Errors
    /// As [`Scenario::builtin`] or [`Scenario::load`].
    pub fn resolve(name_or_path: &str) -> Result<Self, SimError> {
        let looks_like_path = name_or_path.contains(['/', '\\']) || name_or_path.ends_with(".toml");
        if !looks_like_path && BUILTIN_NAMES.contains(&name_or_path) {
            Self::builtin(name_or_path)
        } else if looks_like_path {
            Self::load(Path::new(name_or_path))
        } else {
            Self::builtin(name_or_path)
        }
    }

    /// The TOML text the scenario was read from (for a recording's metadata). It does not
    /// reflect edits made in code (e.g. [`Scenario::set_resolution`]); use
    /// [`Scenario::to_toml`] for those.
    #[must_use]
    pub fn toml_text(&self) -> &str {
        &self.source
    }

    /// The scenario serialized back to TOML (reflects edits made in code).
    ///
    /// # Errors
    /// [`SimError::Toml`] if serialization fails.
    pub fn to_toml(&self) -> Result<String, SimError> {
        toml::to_string(self).map_err(|e| SimError::Toml { origin: self.origin.clone(), message: e.to_string() })
    }

    /// Where the scenario came from (a path or `builtin:<name>`).
    #[must_use]
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// Sets the origin used in error messages (for scenarios built or edited in code).
    pub fn set_origin(&mut self, origin: &str) {
        origin.clone_into(&mut self.origin);
    }

    /// Sets every camera's resolution (pinhole cameras keep their vertical field of view,
    /// orthographic ones their world width).
    pub fn set_resolution(&mut self, width: u32, height: u32) {
        for c in &mut self.cameras {
            match c {
                CameraSpec::Orthographic(o) => (o.width, o.height) = (width, height),
                CameraSpec::Perspective(p) => (p.width, p.height) = (width, height),
            }
        }
    }

    /// Frame interval in nanoseconds.
    #[must_use]
    pub fn frame_interval_ns(&self) -> i64 {
        (self.frame_interval_ms * 1e6).round() as i64
    }

    fn validate_look(&self, look: &LookSpec) -> Result<(), SimError> {
        let non_negative = |field: &str, v: f64| -> Result<(), SimError> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(self.invalid(format!("look.{field}"), format!("must be a number >= 0, got {v}")))
            }
        };
        let positive = |field: &str, v: f64| -> Result<(), SimError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(self.invalid(format!("look.{field}"), format!("must be positive, got {v}")))
            }
        };
        let d = look.light.direction;
        if !d.iter().all(|v| v.is_finite()) {
            return Err(self.invalid("look.light.direction", "must be finite"));
        }
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if n < 1e-9 || d[2] / n < 0.05 {
            return Err(self.invalid(
                "look.light.direction",
                "must point up towards the light (z > 0, at least 3 degrees above the horizon)",
            ));
        }
        non_negative("light.intensity", look.light.intensity)?;
        non_negative("light.ambient", look.light.ambient)?;
        non_negative("specular", look.specular)?;
        positive("shininess", look.shininess)?;
        positive("floor_tile_m", look.floor_tile_m)?;
        positive("floor_extent_m", look.floor_extent_m)?;
        non_negative("joint_cover_scale", look.joint_cover_scale)?;
        if look.joint_cover_scale > 4.0 {
            return Err(self.invalid("look.joint_cover_scale", "must be at most 4"));
        }
        non_negative("height_m", look.height_m)?;
        if let Some(q) = look.jpeg_quality {
            if !(1..=100).contains(&q) {
                return Err(self.invalid("look.jpeg_quality", format!("must be between 1 and 100, got {q}")));
            }
        }
        Ok(())
    }

    fn invalid(&self, field: impl Into<String>, message: impl Into<String>) -> SimError {
        SimError::Invalid { origin: self.origin.clone(), field: field.into(), message: message.into() }
    }

    /// Checks every value (not the camera visibility, which `Simulator::new` checks).
    ///
    /// # Errors
    /// [`SimError::Invalid`] naming the origin, the field and the problem.
    pub fn validate(&self) -> Result<(), SimError> {
        let positive = |field: String, v: f64| -> Result<(), SimError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(self.invalid(field, format!("must be a positive length, got {v}")))
            }
        };
        let limits = |field: String, l: [f64; 2]| -> Result<(), SimError> {
            if !(l[0].is_finite() && l[1].is_finite()) {
                Err(self.invalid(field, "limits must be finite"))
            } else if l[0] > l[1] {
                Err(self.invalid(field, format!("min {} is greater than max {}", l[0], l[1])))
            } else {
                Ok(())
            }
        };
        if self.name.trim().is_empty() {
            return Err(self.invalid("name", "must not be empty"));
        }
        if !(self.noise_sigma.is_finite() && self.noise_sigma >= 0.0) {
            return Err(self.invalid("noise_sigma", format!("must be >= 0, got {}", self.noise_sigma)));
        }
        if !(self.frame_interval_ms.is_finite() && self.frame_interval_ms > 0.0) {
            return Err(self.invalid("frame_interval_ms", format!("must be positive, got {}", self.frame_interval_ms)));
        }
        if let Err((field, message)) = self.motion.check() {
            return Err(self.invalid(field, message));
        }
        if self.tracked_points_per_link == 0 || self.tracked_points_per_link > 64 {
            return Err(self.invalid("tracked_points_per_link", "must be between 1 and 64"));
        }
        match &self.robot {
            RobotSpec::Planar(arm) | RobotSpec::Scara(arm) => {
                if arm.links.is_empty() {
                    return Err(self.invalid("robot.links", "the link list is empty"));
                }
                if matches!(self.robot, RobotSpec::Scara(_)) && arm.links.len() != 2 {
                    return Err(self.invalid(
                        "robot.links",
                        format!("a SCARA has exactly 2 links in the plane, got {}", arm.links.len()),
                    ));
                }
                if let Some(d) = &arm.base_disc {
                    positive("robot.base_disc.radius".into(), d.radius)?;
                }
                for (i, l) in arm.links.iter().enumerate() {
                    positive(format!("robot.links[{i}].length"), l.length)?;
                    positive(format!("robot.links[{i}].width"), l.width)?;
                    if let Some(lim) = l.limits_deg {
                        limits(format!("robot.links[{i}].limits_deg"), lim)?;
                    }
                    if l.joint.trim().is_empty() {
                        return Err(self.invalid(format!("robot.links[{i}].joint"), "empty joint name"));
                    }
                }
            }
            RobotSpec::Mobile(m) => {
                limits("robot.x_limits".into(), m.x_limits)?;
                limits("robot.y_limits".into(), m.y_limits)?;
                if let Some(l) = m.theta_limits_deg {
                    limits("robot.theta_limits_deg".into(), l)?;
                }
                positive("robot.length".into(), m.length)?;
                positive("robot.width".into(), m.width)?;
                positive("robot.marker_length".into(), m.marker_length)?;
                if m.marker_length >= m.length {
                    return Err(self.invalid("robot.marker_length", "must be shorter than the body"));
                }
                if let Some(names) = &m.joint_names {
                    let want = if m.rotates { 3 } else { 2 };
                    if names.len() != want {
                        return Err(
                            self.invalid("robot.joint_names", format!("expected {want} names, got {}", names.len()))
                        );
                    }
                }
                if m.body_color == m.marker_color {
                    return Err(self.invalid("robot.marker_color", "must differ from body_color"));
                }
            }
            RobotSpec::CrsA465(c) => {
                positive("robot.d1".into(), c.d1)?;
                positive("robot.a2".into(), c.a2)?;
                positive("robot.d4".into(), c.d4)?;
                positive("robot.d6".into(), c.d6)?;
                if !(c.tool_length.is_finite() && c.tool_length >= 0.0) {
                    return Err(self.invalid("robot.tool_length", "must be >= 0"));
                }
                if c.links.is_empty() {
                    return Err(self.invalid("robot.links", "the link list is empty"));
                }
                if c.links.len() != 4 {
                    return Err(self.invalid(
                        "robot.links",
                        format!(
                            "the CRS A465 has 4 drawn links (column, upper arm, forearm, wrist), got {}",
                            c.links.len()
                        ),
                    ));
                }
                for (i, l) in c.links.iter().enumerate() {
                    positive(format!("robot.links[{i}].radius"), l.radius)?;
                }
                if let Some(d) = &c.decal {
                    positive("robot.decal.radius".into(), d.radius)?;
                    let [a, b] = d.along;
                    if !(a.is_finite()
                        && b.is_finite()
                        && (0.0..=1.0).contains(&a)
                        && (0.0..=1.0).contains(&b)
                        && a <= b)
                    {
                        return Err(self.invalid("robot.decal.along", "must be fractions 0 <= from <= to <= 1"));
                    }
                    if !d.offset.is_finite() {
                        return Err(self.invalid("robot.decal.offset", "must be a number of metres"));
                    }
                }
                if c.joints.len() != 6 {
                    return Err(
                        self.invalid("robot.joints", format!("the CRS A465 has 6 joints, got {}", c.joints.len()))
                    );
                }
                for (i, j) in c.joints.iter().enumerate() {
                    limits(format!("robot.joints[{i}].limits_deg"), j.limits_deg)?;
                    if let Some(f) = j.fixed_deg {
                        if !(f >= j.limits_deg[0] && f <= j.limits_deg[1]) {
                            return Err(self.invalid(
                                format!("robot.joints[{i}].fixed_deg"),
                                format!("{f} is outside the limits"),
                            ));
                        }
                    }
                }
                if c.joints.iter().all(|j| j.fixed_deg.is_some()) {
                    return Err(self.invalid("robot.joints", "every joint is fixed: nothing moves"));
                }
            }
        }
        if self.cameras.is_empty() {
            return Err(self.invalid("cameras", "at least one camera is needed"));
        }
        let spatial = self.robot.is_spatial();
        for (i, cam) in self.cameras.iter().enumerate() {
            let field = |f: &str| format!("cameras[{i}] ({}).{f}", cam.name());
            if cam.name().trim().is_empty() {
                return Err(self.invalid(format!("cameras[{i}].name"), "empty camera name"));
            }
            if self.cameras[..i].iter().any(|c| c.name() == cam.name()) {
                return Err(self.invalid(field("name"), "duplicate camera name"));
            }
            let (w, h) = cam.resolution();
            if w == 0 || h == 0 || w > 8192 || h > 8192 {
                return Err(self.invalid(
                    field("width/height"),
                    format!("resolution must be between 1 and 8192 pixels, got {w}x{h}"),
                ));
            }
            match cam {
                CameraSpec::Orthographic(o) => {
                    if spatial {
                        return Err(self.invalid(field("projection"), "3-D robots need perspective cameras"));
                    }
                    positive(field("view_width_m"), o.view_width_m)?;
                }
                CameraSpec::Perspective(p) => {
                    if !spatial {
                        return Err(
                            self.invalid(field("projection"), "planar scenes use orthographic top-down cameras")
                        );
                    }
                    if !(p.fov_y_deg > 0.0 && p.fov_y_deg < 179.0) {
                        return Err(
                            self.invalid(field("fov_y_deg"), format!("must be in (0, 179), got {}", p.fov_y_deg))
                        );
                    }
                    let pos = crate::math::V3::from_array(p.position);
                    let fwd = crate::math::V3::from_array(p.look_at) - pos;
                    let up = crate::math::V3::from_array(p.up);
                    if fwd.norm() < 1e-9 {
                        return Err(self.invalid(field("look_at"), "equals the camera position"));
                    }
                    if fwd.normalized().cross(up.normalized()).norm() < 1e-6 {
                        return Err(self.invalid(field("up"), "is parallel to the viewing direction"));
                    }
                }
            }
        }
        if self.background.tile_px == 0 {
            return Err(self.invalid("background.tile_px", "must be at least 1"));
        }
        if self.background.palette_size < 2 || self.background.palette_size > 64 {
            return Err(self.invalid("background.palette_size", "must be between 2 and 64"));
        }
        if let Some(look) = &self.look {
            self.validate_look(look)?;
        }
        let robot_colors = self.drawn_robot_colors();
        for (i, o) in self.obstacles.iter().enumerate() {
            let f = |s: &str| format!("obstacles[{i}].{s}");
            if o.is_spatial() != spatial {
                return Err(self.invalid(
                    f("kind"),
                    if spatial {
                        "3-D scenes take sphere, box and cylinder obstacles"
                    } else {
                        "planar scenes take disc and polygon obstacles"
                    },
                ));
            }
            if robot_colors.contains(&o.color()) {
                return Err(self.invalid(f("color"), "must differ from every robot colour"));
            }
            match o {
                ObstacleSpec::Disc { radius, .. } | ObstacleSpec::Sphere { radius, .. } => {
                    positive(f("radius"), *radius)?;
                }
                ObstacleSpec::Polygon { vertices, .. } => {
                    if vertices.len() < 3 {
                        return Err(self.invalid(f("vertices"), "a polygon needs at least 3 vertices"));
                    }
                    if crate::obstacles::convex_ccw(vertices).is_none() {
                        return Err(self.invalid(f("vertices"), "the polygon is not convex (or is degenerate)"));
                    }
                }
                ObstacleSpec::Box { size, .. } => {
                    for (k, s) in size.iter().enumerate() {
                        positive(format!("obstacles[{i}].size[{k}]"), *s)?;
                    }
                }
                ObstacleSpec::Cylinder { radius, z_min, z_max, .. } => {
                    positive(f("radius"), *radius)?;
                    positive(f("z_max - z_min"), z_max - z_min)?;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_parses() {
        for name in Scenario::builtin_names() {
            let s = Scenario::builtin(name).unwrap();
            assert_eq!(&s.name, name);
            assert!(!s.toml_text().is_empty());
            assert_eq!(s.origin(), format!("builtin:{name}"));
        }
    }

    #[test]
    fn unknown_builtin_lists_known() {
        let err = Scenario::builtin("hexapod").unwrap_err().to_string();
        assert!(err.contains("hexapod") && err.contains("planar2") && err.contains("crs_a465"), "{err}");
    }

    #[test]
    fn invalid_toml_names_file_and_line() {
        let text = "name = \"x\"\n[robot]\nkind = \"planar\"\nlinks = [\n";
        let err = Scenario::from_toml_str(text, "bad.toml").unwrap_err().to_string();
        assert!(err.contains("bad.toml"), "{err}");
        assert!(err.contains("line"), "{err}");
        let text2 = "name = \"x\"\ncameras = []\n[robot]\nkind = \"planar\"\nlinks = 3\n";
        let err = Scenario::from_toml_str(text2, "worse.toml").unwrap_err().to_string();
        assert!(err.contains("worse.toml") && err.contains("line 3"), "{err}");
    }

    fn planar2_text() -> String {
        Scenario::builtin("planar2").unwrap().toml_text().to_owned()
    }

    #[test]
    fn bad_values_are_named() {
        let t = planar2_text().replacen("length = 0.45", "length = -0.45", 1);
        let err = Scenario::from_toml_str(&t, "p.toml").unwrap_err().to_string();
        assert!(err.contains("p.toml") && err.contains("robot.links[0].length") && err.contains("positive"), "{err}");

        let t = planar2_text().replacen("width = 100", "width = 0", 1);
        let err = Scenario::from_toml_str(&t, "p.toml").unwrap_err().to_string();
        assert!(err.contains("top") && err.contains("resolution"), "{err}");

        let mut s = Scenario::builtin("planar2").unwrap();
        if let RobotSpec::Planar(a) = &mut s.robot {
            a.links.clear();
        }
        let err = s.validate().unwrap_err().to_string();
        assert!(err.contains("robot.links") && err.contains("empty"), "{err}");

        let t = Scenario::builtin("scara").unwrap().toml_text().replacen("[-150.0, 150.0]", "[150.0, -150.0]", 1);
        let err = Scenario::from_toml_str(&t, "s.toml").unwrap_err().to_string();
        assert!(err.contains("limits_deg") && err.contains("greater than max"), "{err}");
    }

    #[test]
    fn unknown_field_is_rejected() {
        let t = planar2_text().replacen("noise_sigma", "noise_sgima", 1);
        let err = Scenario::from_toml_str(&t, "p.toml").unwrap_err().to_string();
        assert!(err.contains("noise_sgima"), "{err}");
    }

    #[test]
    fn unknown_field_in_tagged_tables_is_rejected() {
        let t = planar2_text().replacen("kind = \"planar\"", "kind = \"planar\"\nbogus = 1", 1);
        let err = Scenario::from_toml_str(&t, "p.toml").unwrap_err().to_string();
        assert!(err.contains("bogus"), "{err}");
        let t = planar2_text().replacen("projection = \"orthographic\"", "projection = \"orthographic\"\nfov = 3", 1);
        let err = Scenario::from_toml_str(&t, "p.toml").unwrap_err().to_string();
        assert!(err.contains("fov"), "{err}");
        let t = planar2_text().replacen("kind = \"planar\"", "kind = \"hexapod\"", 1);
        let err = Scenario::from_toml_str(&t, "p.toml").unwrap_err().to_string();
        assert!(err.contains("hexapod") && err.contains("line"), "{err}");
    }

    #[test]
    fn round_trips_through_toml() {
        for name in Scenario::builtin_names() {
            let s = Scenario::builtin(name).unwrap();
            let text = s.to_toml().unwrap();
            let again = Scenario::from_toml_str(&text, "again").unwrap();
            assert_eq!(again.robot, s.robot);
            assert_eq!(again.cameras, s.cameras);
            assert_eq!(again.obstacles, s.obstacles);
            assert_eq!(again.look, s.look);
        }
    }
}
