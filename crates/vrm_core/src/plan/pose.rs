//! External poses: a start or goal *image* (not a roadmap node) and the edges that attach
//! it to its nearest roadmap nodes.
//!
//! A [`PoseImage`] is a preprocessed query frame set reordered to the roadmap's views:
//! its masks (for its own collision status and for swept images), its tracked points
//! when the source had them (ITP), its Shi-Tomasi features (JNST), and the roadmap nodes
//! it is attached to. Every [`MotionValidator`](super::MotionValidator) checks an
//! attachment edge pose → node with
//! [`pose_edge_is_safe`](super::MotionValidator::pose_edge_is_safe), by the same rule as
//! a roadmap edge; [`Planner::plan_poses`](super::Planner::plan_poses) plans between two.

use super::link_shape::{link_shapes, LinkShape};
use super::validity::{camera_name, masks_collide, ObstacleSet};
use super::PlanError;
use crate::features::{st_features, StFeatures};
use crate::preprocess::ProcessedFrameSet;
use crate::roadmap::Roadmap;
use crate::{BitMask, RgbImage, TrackedPoint};

/// A start or goal image prepared for planning on one roadmap.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseImage {
    /// Foreground masks, one per roadmap view (the roadmap's camera order).
    pub masks: Vec<BitMask>,
    /// Foreground RGB per view (for Shi-Tomasi features).
    pub foregrounds: Vec<RgbImage>,
    /// Tracked points per view at the working resolution, when every view had them.
    pub tracked: Option<Vec<Vec<TrackedPoint>>>,
    /// Shi-Tomasi features, extracted as the roadmap's nodes' (per link when link
    /// colours are known, else the whole foreground as one set).
    pub st: StFeatures,
    /// Per view, what [`VisualItp`](crate::plan::VisualItp) reads of each link (pixels,
    /// hull, centroid, junctions), when the views have link masks (the preprocessing
    /// knows at least two link colours).
    pub link_shapes: Option<Vec<Vec<LinkShape>>>,
    /// `(roadmap node, edge weight)`: the nodes it is attached to, nearest first (empty
    /// until [`attach_to`](Self::attach_to)).
    pub near: Vec<(usize, f32)>,
    /// The joint positions recorded with the image, in the roadmap's joint order (`None`
    /// when the image has none or they do not name the roadmap's joints): where the robot
    /// is, for the validators that read joints and for attaching the pose to the nodes
    /// nearest in joint space.
    pub joints: Option<Vec<f64>>,
}

impl PoseImage {
    /// Prepares a preprocessed frame set for `roadmap`: its views are matched to the
    /// roadmap's cameras by name and must have their sizes. The error names the camera.
    pub fn new(roadmap: &Roadmap, query: &ProcessedFrameSet) -> Result<Self, PlanError> {
        let mut masks = Vec::with_capacity(roadmap.views().len());
        let mut foregrounds = Vec::with_capacity(roadmap.views().len());
        let mut tracked = Vec::with_capacity(roadmap.views().len());
        let mut links = Vec::with_capacity(roadmap.views().len());
        for (vi, store) in roadmap.views().iter().enumerate() {
            let camera = camera_name(roadmap, vi);
            let view = query
                .view(&camera)
                .ok_or_else(|| PlanError::MissingView { camera: camera.clone(), time_ns: query.time_ns })?;
            let expected = (store.width(), store.height());
            let actual = (view.mask.width(), view.mask.height());
            if actual != expected {
                return Err(PlanError::MaskSize { camera, expected, actual });
            }
            masks.push(view.mask.clone());
            foregrounds.push(view.foreground.clone());
            tracked.push(view.tracked_points.clone());
            links.push(view.links.clone());
        }
        let tracked: Option<Vec<Vec<TrackedPoint>>> = tracked.into_iter().collect();
        // As the nodes' features (the roadmap's `st`, or JNST's own): per link when the
        // views have link masks, i.e. the preprocessing knows link colours.
        let per_link = links.iter().all(|l| !l.is_empty());
        let links = if per_link { links } else { Vec::new() };
        let st = st_features(&foregrounds, &links, &roadmap.params().shi_tomasi).map_err(PlanError::Features)?;
        let link_shapes =
            (per_link && links.iter().all(|l| l.len() >= 2)).then(|| links.iter().map(|l| link_shapes(l)).collect());
        Ok(Self {
            masks,
            foregrounds,
            tracked,
            st,
            link_shapes,
            near: Vec::new(),
            joints: query.joints.as_ref().and_then(|j| in_roadmap_order(roadmap.joint_names(), j)),
        })
    }

    /// Sets the nodes the pose is attached to: `(roadmap node, edge weight)`.
    #[must_use]
    pub fn attach_to(mut self, near: Vec<(usize, f32)>) -> Self {
        self.near = near;
        self
    }

    /// True when the pose itself collides (overlaps the obstacle in every view).
    #[must_use]
    pub fn collides(&self, obstacles: &ObstacleSet) -> bool {
        masks_collide(&self.masks, obstacles)
    }
}

/// The positions of `state` in the order of `names`; `None` unless `state` names each of
/// them once, with a position for every name.
fn in_roadmap_order(names: &[String], state: &crate::JointState) -> Option<Vec<f64>> {
    if names.is_empty() || state.names.len() != state.positions.len() || state.names.len() != names.len() {
        return None;
    }
    names.iter().map(|n| state.names.iter().position(|m| m == n).map(|i| state.positions[i])).collect()
}
