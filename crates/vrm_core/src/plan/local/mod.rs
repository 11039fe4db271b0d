//! Motion validators (the paper's visual local planners): is the edge `(u, v)` safe?
//!
//! Each image validator builds, per view, a *swept image*: a mask that estimates
//! the image of the robot along the motion from `u` to `v`
//! ([`MotionValidator::swept`]). By the Visual Collision Theorem applied to the swept
//! volume, **an edge is unsafe only if its swept image overlaps the obstacle in every
//! view** ([`edge_is_safe`]) — the same multi-view rule as for nodes; a view whose
//! obstacle is empty makes every edge safe.
//!
//! | validator        | swept image per view                                           |
//! |------------------|----------------------------------------------------------------|
//! | [`NoneValidator`]| `u ∪ v` (but see its docs: it only checks the endpoints)       |
//! | [`Lts`]          | union of the masks of `X^(u,v) = {u, v} ∪ (N(u) ∩ N(v))`       |
//! | [`Itp`]          | `u ∪ v` plus, per link, the convex hull of its tracked points in `u` and in `v`, grown by the link's half-width |
//! | [`Jnst`]         | `u ∪ v` plus, per link, each Shi-Tomasi feature joined to the nearest one of the other node, both ways |
//! | [`VisualItp`]    | `u ∪ v` plus, per link segmented by colour, the convex hull of its pixels in `u` and in `v` (no tracked points) |
//! | [`FnValidator`]  | none: a closure answers safe / unsafe (e.g. the simulator's gold standard) |
//!
//! The same validators check the edges that attach an external start or goal image
//! ([`PoseImage`]) to roadmap nodes ([`MotionValidator::pose_edge_is_safe`]).
//!
//! ITP's hulls are grown by the robot's half-thickness in the image
//! ([`robot_half_width`]): its tracked points lie on the links' axes, and a link is a
//! body around them. JNST's features lie on the silhouette's boundary, so its joins stay
//! thin (1 px).
//!
//! # Layout
//!
//! This module holds the trait, [`SweepOptions`], the registry [`LOCAL_PLANNERS`] and
//! the swept buffers every image validator fills ([`with_swept_buffers`]: one mask per
//! view, made once per thread and reused from edge to edge); one file per validator:
//! `none.rs`, `lts.rs`, `itp.rs` (and [`robot_half_width`]), `jnst.rs`, `vitp.rs`, `closure.rs`
//! ([`FnValidator`]) and `joint_limits.rs` ([`JointLimitGuard`]). The pixel geometry
//! they draw with (segments, hulls, the distance transform) is
//! [`raster`](crate::plan::raster).
//!
//! # Adding a local planner
//!
//! 1. A file `local/<name>.rs` with a type that implements [`MotionValidator`]:
//!    - [`name`](MotionValidator::name): the short name of the plan output and of the
//!      front ends' `--local-planner` options;
//!    - [`swept`](MotionValidator::swept): fill the caller's buffers `out` in place
//!      (one per view, the views' sizes): start with `start_swept(roadmap, u, v, out)?`
//!      (it checks the nodes and the buffers and sets them to `u ∪ v`), then draw the
//!      sweep with [`raster`](crate::plan::raster) ([`draw_segment`], [`fill_hull`]).
//!      Never replace `out` and allocate nothing per edge: keep scratch per thread, as
//!      ITP's hull buffers. The default [`is_safe`](MotionValidator::is_safe) then
//!      applies the every-view rule ([`edge_is_safe`]) on this thread's buffers;
//!    - only when needed: [`is_safe`](MotionValidator::is_safe) (a validator that
//!      decides without an image returns [`PlanError::NoSweptImage`] from `swept`),
//!      [`refuses_cheaply`](MotionValidator::refuses_cheaply) (it may refuse only edges
//!      that `is_safe` refuses), and [`swept_to_pose`](MotionValidator::swept_to_pose)
//!      for the attachment edges of start and goal images (the default is
//!      `pose ∪ node`, from `start_pose_swept`).
//! 2. `mod <name>;` and `pub use <name>::<Type>;` below, and the type in the
//!    `pub use local::{..}` of [`plan`](crate::plan).
//! 3. Its entry in [`LOCAL_PLANNERS`] (name, summary, what the roadmap must hold, and its
//!    constructor; a parameter of its sweep goes in [`SweepOptions`]): every front end's
//!    help text and error, the service and the evaluation read the registry. Add the name
//!    to the list the test `the_registry_makes_each_validator_under_its_own_name` asserts.
//! 4. Its tests in `plan/tests.rs`, which has the roadmap helpers (`roadmap(masks,
//!    features, k)`, `five_line()`, `line`, `pixel`, `rect`); an image validator also
//!    goes in the validator list of `crates/vrm_core/tests/swept_allocations.rs`, which
//!    proves that validating an edge allocates nothing. A test template:
//!
//! ```ignore
//! #[test]
//! fn mine_sweeps_u_and_v_and_rejects_what_it_overlaps() {
//!     let r = five_line(); // node i's mask is column 2i of one 10x3 view
//!     let mut out = swept_buffers(&r);
//!     Mine.swept(&r, 1, 2, &mut out).unwrap();
//!     assert!(out[0].get(2, 0) && out[0].get(4, 0), "the sweep holds u ∪ v");
//!     let o = ObstacleSet::for_roadmap(&r, vec![BitMask::from_fn(10, 3, |x, _| x == 3)]).unwrap();
//!     assert_eq!(Mine.is_safe(&r, &o, 1, 2).unwrap(), !out[0].get(3, 1));
//!     assert!(Mine.swept(&r, 1, 9, &mut out).is_err(), "a node out of range is an error");
//!     assert_eq!(validator_by_name("mine", SweepOptions::default()).unwrap().name(), "mine");
//! }
//! ```

mod closure;
mod itp;
mod jnst;
mod joint_limits;
mod jseg;
mod lts;
mod none;
mod vitp;

pub use closure::FnValidator;
pub use itp::{robot_half_width, Itp};
pub use jnst::Jnst;
pub use joint_limits::JointLimitGuard;
pub use jseg::JointSegment;
pub use lts::Lts;
pub use none::NoneValidator;
pub use vitp::{ViewVeto, VisualItp, VETO_MIN_PIXELS};

pub use super::link_shape::{link_shapes, LinkShape, LINK_MIN_PIXELS};
pub use super::raster::{draw_segment, fill_hull};

use super::pose::PoseImage;
use super::validity::{check_view_masks, masks_collide, ObstacleSet};
use super::PlanError;
use crate::roadmap::Roadmap;
use crate::BitMask;

/// A local planner: decides whether the edge `(u, v)` of a roadmap is safe.
pub trait MotionValidator: Sync {
    /// Short name (`none`, `lts`, `itp`, `jnst`, ...), as in the plan output.
    fn name(&self) -> &str;

    /// Fills `out` (one mask per view, the views' sizes; see [`swept_buffers`]) with the
    /// swept image of the edge `(u, v)`. Validators that decide without an image return
    /// [`PlanError::NoSweptImage`].
    fn swept(&self, roadmap: &Roadmap, u: usize, v: usize, out: &mut [BitMask]) -> Result<(), PlanError>;

    /// True when the edge `(u, v)` is safe against `obstacles`. The default builds the
    /// swept image and applies [`edge_is_safe`].
    fn is_safe(&self, roadmap: &Roadmap, obstacles: &ObstacleSet, u: usize, v: usize) -> Result<bool, PlanError> {
        with_swept_buffers(roadmap, |out| {
            self.swept(roadmap, u, v, out)?;
            Ok(edge_is_safe(out, obstacles))
        })
    }

    /// True when the edge `(u, v)` is certainly unsafe against `obstacles` by a test that
    /// draws nothing: the lazy search asks it of every edge it relaxes (so it must cost far
    /// less than [`is_safe`](Self::is_safe)) and never relaxes an edge it refuses, so it may
    /// refuse only edges that `is_safe` refuses. False when unsure, and for nodes out of
    /// range (`is_safe` reports those). The default knows nothing.
    fn refuses_cheaply(&self, roadmap: &Roadmap, obstacles: &ObstacleSet, u: usize, v: usize) -> bool {
        let _ = (roadmap, obstacles, u, v);
        false
    }

    /// Fills `out` with the swept image of the attachment edge from the external `pose`
    /// to roadmap node `node`. The default is the superimposition `pose ∪ node`.
    fn swept_to_pose(
        &self,
        roadmap: &Roadmap,
        pose: &PoseImage,
        node: usize,
        out: &mut [BitMask],
    ) -> Result<(), PlanError> {
        start_pose_swept(roadmap, pose, node, out)
    }

    /// True when the attachment edge `pose`–`node` is safe against `obstacles`. The
    /// default builds [`swept_to_pose`](Self::swept_to_pose) and applies [`edge_is_safe`].
    fn pose_edge_is_safe(
        &self,
        roadmap: &Roadmap,
        obstacles: &ObstacleSet,
        pose: &PoseImage,
        node: usize,
    ) -> Result<bool, PlanError> {
        with_swept_buffers(roadmap, |out| {
            self.swept_to_pose(roadmap, pose, node, out)?;
            Ok(edge_is_safe(out, obstacles))
        })
    }

    /// Takes in the nodes appended to `roadmap` since the validator last saw it (the live
    /// service's insertions), so that it judges the grown roadmap without being made anew;
    /// false when it cannot, and a new one must be made. The default cannot.
    fn roadmap_grew(&mut self, roadmap: &Roadmap) -> bool {
        let _ = roadmap;
        false
    }

    /// Builds now what the validator would index on its first use of `roadmap` (jseg's
    /// joint grid), so that a service's first query does not pay it. The default has
    /// nothing to build.
    fn warm(&self, roadmap: &Roadmap) {
        let _ = roadmap;
    }
}

/// How the image validators draw their sweeps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepOptions {
    /// ITP: half-thickness of the link bodies around their tracked points, pixels
    /// (typically [`robot_half_width`]: tracked points lie on the links' axes).
    pub radius: f32,
    /// JNST: half-thickness of the joins, pixels (default 1: Shi-Tomasi features are
    /// corners on the silhouette's boundary, so a thicker stroke would spill outside
    /// the body).
    pub jnst_radius: f32,
    /// ITP: the largest turn of a link in the image, radians, that its straight-line
    /// sweep is trusted for (see [`Itp`]).
    pub max_turn: f32,
    /// jseg: the neighbourhood radius as a multiple of the roadmap's joint spacing (see
    /// [`JointSegment`]).
    pub jseg_radius: f64,
    /// jseg: near an end whose image is known, the neighbourhood as a multiple of the
    /// distance to that end (see [`JointSegment::end_factor`]; 0: the full radius).
    pub jseg_end_factor: f64,
}

impl Default for SweepOptions {
    fn default() -> Self {
        Self {
            radius: 1.0,
            jnst_radius: 1.0,
            max_turn: Itp::new(1.0).max_turn,
            jseg_radius: JointSegment::RADIUS_FACTOR,
            jseg_end_factor: JointSegment::END_FACTOR,
        }
    }
}

/// One local planner of the registry ([`LOCAL_PLANNERS`]): its name, what it sweeps, what
/// the roadmap must hold, and how it is made from the sweep's options.
#[derive(Clone, Copy)]
pub struct LocalPlannerEntry {
    /// The name front ends and the plan output use (`lts`).
    pub name: &'static str,
    /// What it checks, in a phrase for help texts.
    pub summary: &'static str,
    /// What the roadmap must hold for it (`None`: any roadmap).
    pub needs: Option<&'static str>,
    make: fn(&SweepOptions) -> Box<dyn MotionValidator + Send>,
}

impl LocalPlannerEntry {
    /// The validator, with the parameters of `sweep` it reads.
    #[must_use]
    pub fn validator(&self, sweep: &SweepOptions) -> Box<dyn MotionValidator + Send> {
        (self.make)(sweep)
    }
}

impl std::fmt::Debug for LocalPlannerEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LocalPlannerEntry")
            .field("name", &self.name)
            .field("needs", &self.needs)
            .finish_non_exhaustive()
    }
}

/// Every local planner a front end can name, in the order help texts list them: the one
/// registry that [`validator_by_name`], [`VALIDATOR_NAMES`], the CLI's help texts and
/// errors, the service's errors and the evaluation's lists read.
pub const LOCAL_PLANNERS: [LocalPlannerEntry; 6] = [
    LocalPlannerEntry {
        name: "none",
        summary: "the endpoints only (no check along the edge)",
        needs: None,
        make: |_| Box::new(NoneValidator),
    },
    LocalPlannerEntry {
        name: "lts",
        summary: "the images of the nodes both ends share as neighbours (the paper's LTS)",
        needs: None,
        make: |_| Box::new(Lts),
    },
    LocalPlannerEntry {
        name: "itp",
        summary: "each link's tracked points swept between the ends (the paper's ITP)",
        needs: Some("tracked points in every view"),
        make: |sweep| Box::new(Itp { max_turn: sweep.max_turn, ..Itp::new(sweep.radius) }.remembering()),
    },
    LocalPlannerEntry {
        name: "jnst",
        summary: "each Shi-Tomasi feature joined to its nearest at the other end (the paper's JNST)",
        needs: None,
        make: |sweep| Box::new(Jnst::new(sweep.jnst_radius)),
    },
    LocalPlannerEntry {
        name: "vitp",
        summary: "each link segmented by colour swept between the ends (visual ITP)",
        needs: Some("two or more link colours"),
        make: |sweep| Box::new(VisualItp::for_sweep(sweep)),
    },
    LocalPlannerEntry {
        name: "jseg",
        summary: "the recorded images along the edge's segment in joint space",
        needs: Some("joint states on every node"),
        make: |sweep| {
            Box::new(JointSegment::new(sweep.jseg_radius, JointSegment::STEP).with_end_factor(sweep.jseg_end_factor))
        },
    },
];

/// The names of [`LOCAL_PLANNERS`], in order.
pub const VALIDATOR_NAMES: [&str; LOCAL_PLANNERS.len()] = {
    let mut names = [""; LOCAL_PLANNERS.len()];
    let mut i = 0;
    while i < names.len() {
        names[i] = LOCAL_PLANNERS[i].name;
        i += 1;
    }
    names
};

/// The validators by name ([`LOCAL_PLANNERS`]); `None` for another name.
#[must_use]
pub fn validator_by_name(name: &str, sweep: SweepOptions) -> Option<Box<dyn MotionValidator + Send>> {
    LOCAL_PLANNERS.iter().find(|p| p.name == name).map(|p| p.validator(&sweep))
}

/// The registry's names joined for a help text or an error: `none, lts, itp, jnst, vitp, jseg`.
#[must_use]
pub fn validator_names() -> String {
    VALIDATOR_NAMES.join(", ")
}

/// The name that asks for the safest local planner a roadmap supports
/// ([`safest_validator_name`]).
pub const AUTO_VALIDATOR: &str = "auto";

/// The safest local planner `roadmap` supports, by the gold standard (docs/results.md):
/// `jseg` when every node has joint states (the recording's own images along the motion
/// in joint space), else `itp` when every view has tracked points (ideal
/// correspondences), else `vitp` when the preprocessing knows at least two link colours
/// (correspondences read from the segmented links), else `lts` (its superimposition
/// passes fewer unsafe edges than JNST's joins and than `none`).
#[must_use]
pub fn safest_validator_name(roadmap: &Roadmap) -> &'static str {
    safest_validator(roadmap).name
}

/// The local planner [`AUTO_VALIDATOR`] resolves to on a roadmap, and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ValidatorChoice {
    /// The validator's name ([`validator_by_name`]).
    pub name: &'static str,
    /// What of the roadmap decided it, in a phrase a user reads ("every node has joint
    /// states").
    pub reason: &'static str,
}

/// [`safest_validator_name`] with the reason for the choice.
#[must_use]
pub fn safest_validator(roadmap: &Roadmap) -> ValidatorChoice {
    let (name, reason) = if roadmap_supports(roadmap, "jseg") {
        ("jseg", "every node has joint states: the recorded images along each motion in joint space")
    } else if roadmap_supports(roadmap, "itp") {
        ("itp", "no joint states on every node; every view has tracked points")
    } else if roadmap_supports(roadmap, "vitp") {
        ("vitp", "no joint states on every node, no tracked points; the preprocessing knows link colours")
    } else {
        (
            "lts",
            "no joint states on every node, no tracked points, no link colours: the image-only planner \
             (not 99 % collision-free on every eval row: docs/results.md)",
        )
    };
    ValidatorChoice { name, reason }
}

/// True when `roadmap` holds what the local planner `name` needs (its
/// [`LocalPlannerEntry::needs`]): joint states on every node for `jseg`, tracked points in
/// every view for `itp`, two or more link colours for `vitp`; the others need nothing.
/// False for a name not in [`LOCAL_PLANNERS`].
#[must_use]
pub fn roadmap_supports(roadmap: &Roadmap, name: &str) -> bool {
    let views = roadmap.views().len();
    let joints = roadmap.joint_names().len();
    match name {
        "jseg" => {
            joints > 0
                && !roadmap.is_empty()
                && roadmap.nodes().iter().all(|n| n.joints.as_ref().is_some_and(|q| q.len() == joints))
        }
        "itp" => roadmap.tracked().is_some_and(|t| views > 0 && t.len() == views),
        "vitp" => roadmap.params().preprocess.links.len() >= 2,
        other => LOCAL_PLANNERS.iter().any(|p| p.name == other),
    }
}

/// One empty mask per view of `roadmap`, the buffers [`MotionValidator::swept`] fills.
#[must_use]
pub fn swept_buffers(roadmap: &Roadmap) -> Vec<BitMask> {
    roadmap.views().iter().map(|v| BitMask::new(v.width(), v.height())).collect()
}

thread_local! {
    /// Each thread's swept buffers, reused from edge to edge (the validators fill them
    /// whole: `u ∪ v` first, then their sweep).
    static SWEPT: std::cell::RefCell<Vec<BitMask>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Runs `f` with this thread's swept buffers for `roadmap` (one mask per view, the
/// views' sizes), made once per thread and view sizes instead of once per edge; a
/// nested call (a validator that validates inside its sweep) gets fresh buffers.
pub fn with_swept_buffers<R>(roadmap: &Roadmap, f: impl FnOnce(&mut [BitMask]) -> R) -> R {
    SWEPT.with(|cell| match cell.try_borrow_mut() {
        Ok(mut bufs) => {
            let fits = bufs.len() == roadmap.views().len()
                && bufs.iter().zip(roadmap.views()).all(|(m, v)| (m.width(), m.height()) == (v.width(), v.height()));
            if !fits {
                *bufs = swept_buffers(roadmap);
            }
            f(&mut bufs)
        }
        Err(_) => f(&mut swept_buffers(roadmap)),
    })
}

/// True unless the swept image overlaps the obstacle in every view (see the
/// [module docs](self)). A swept image that does not fit the obstacles (view count or
/// sizes) is unsafe.
#[must_use]
pub fn edge_is_safe(swept: &[BitMask], obstacles: &ObstacleSet) -> bool {
    !masks_collide(swept, obstacles)
}

/// Checks `u`, `v` and the buffers, and sets the buffers to `u ∪ v`.
fn start_swept(roadmap: &Roadmap, u: usize, v: usize, out: &mut [BitMask]) -> Result<(), PlanError> {
    check_node(roadmap, u)?;
    check_node(roadmap, v)?;
    check_view_masks(roadmap, "swept buffers", out)?;
    for (v_index, (m, view)) in out.iter_mut().zip(roadmap.views()).enumerate() {
        m.set_union_of_words(view.mask_words(u), view.mask_words(v)).map_err(|e| mask_error(roadmap, v_index, e))?;
    }
    Ok(())
}

/// Checks `node`, the pose and the buffers; sets the buffers to `pose ∪ node`.
fn start_pose_swept(roadmap: &Roadmap, pose: &PoseImage, node: usize, out: &mut [BitMask]) -> Result<(), PlanError> {
    check_node(roadmap, node)?;
    check_view_masks(roadmap, "swept buffers", out)?;
    check_view_masks(roadmap, "pose masks", &pose.masks)?;
    for (v_index, ((m, view), p)) in out.iter_mut().zip(roadmap.views()).zip(&pose.masks).enumerate() {
        m.set_union_of_words(p.words(), view.mask_words(node)).map_err(|e| mask_error(roadmap, v_index, e))?;
    }
    Ok(())
}

/// A swept buffer that cannot be combined with a node's mask: an error, never a
/// silently empty (collision-free) sweep.
fn mask_error(roadmap: &Roadmap, view: usize, e: crate::mask::MaskWordsError) -> PlanError {
    PlanError::MaskWords { camera: super::validity::camera_name(roadmap, view), expected: e.expected, actual: e.actual }
}

/// An error unless `i` is a node of the roadmap, its graph and every view.
pub fn check_node(roadmap: &Roadmap, i: usize) -> Result<(), PlanError> {
    if i >= roadmap.len() || i >= roadmap.graph().len() || roadmap.views().iter().any(|v| i >= v.len()) {
        return Err(PlanError::NodeOutOfRange { node: i, len: roadmap.len() });
    }
    Ok(())
}
