//! The plan service: a loaded roadmap, its preprocessor, the current obstacles and
//! validity checker, answering plan and IK requests from several threads at once.
//!
//! Every request is answered against one consistent state (a read lock held for the
//! whole request); obstacle updates and insertions compute their new state beside the
//! current one and swap it in under a short write lock, so plans keep being answered
//! while obstacles change. Each answer says which obstacle state answered it
//! ([`PlanResponse::obstacles_version`]).
//!
//! Planning follows OMPL's split: the metric (the roadmap's), the validity checker
//! ([`ValidityChecker`]: a node collides only if it overlaps the obstacle in every view),
//! the motion validator (a local planner by name, guarded by the declared joint limits)
//! and the planner (lazy or eager [`Planner`], with a deadline).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock, PoisonError, RwLock, RwLockReadGuard};
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use vrm_core::features::circular_distance;
use vrm_core::plan::{
    robot_half_width, safest_validator, safest_validator_name, EdgeCache, Endpoint, JointLimitGuard, JointSegment,
    MotionValidator, ObstacleSet, Plan, PlanError, Planner, PoseImage, Query, SweepOptions, Terminal, Validation,
    ValidityChecker, AUTO_VALIDATOR, LOCAL_PLANNERS,
};
use vrm_core::preprocess::{Preprocessor, ProcessedFrameSet};
use vrm_core::roadmap::Roadmap;
use vrm_core::search::{Landmarks, DEFAULT_LANDMARKS};
use vrm_core::{BitMask, FrameSet};

use crate::error::PipelineError;
use crate::observer::{FrameSetsInserted, Observer, Observers, ObstaclesApplied, PlanAnswered, PoseLocated};
use crate::wire::{IkResult, Joints, Neighbor, PathNode, PlanQuery, PlanRequest, PlanResponse, Pose};

/// How obstacles are grown and edges swept.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SweepSettings {
    /// Grow the obstacle masks by this many pixels, so that contact finer than the
    /// pixel grid still shows as overlap (default 1).
    pub margin_px: u32,
    /// ITP: half-thickness of the link bodies around their tracked points, pixels;
    /// default the robot's half-thickness in the roadmap's images.
    pub radius_px: Option<f32>,
    /// ITP: the largest turn of a link in the image, degrees, that its straight-line
    /// sweep is trusted for (default 30).
    pub max_turn_deg: f64,
    /// jseg: the neighbourhood radius as a multiple of the roadmap's joint spacing
    /// (default 1).
    pub jseg_radius: f64,
    /// jseg: near an end whose image is known, the neighbourhood as a multiple of the
    /// distance to that end (default 1.5; 0: the full radius everywhere).
    pub jseg_end_factor: f64,
}

impl Default for SweepSettings {
    fn default() -> Self {
        Self {
            margin_px: 1,
            radius_px: None,
            max_turn_deg: 30.0,
            jseg_radius: JointSegment::RADIUS_FACTOR,
            jseg_end_factor: JointSegment::END_FACTOR,
        }
    }
}

impl SweepSettings {
    /// The local planners' sweep options on `roadmap`.
    pub fn options(&self, roadmap: &Roadmap) -> Result<SweepOptions, PipelineError> {
        if let Some(r) = self.radius_px {
            if !(r.is_finite() && r >= 0.0) {
                return Err(PipelineError::Invalid("the sweep radius must be a non-negative number of pixels".into()));
            }
        }
        if !(self.max_turn_deg.is_finite() && self.max_turn_deg >= 0.0) {
            return Err(PipelineError::Invalid("the largest turn must be a non-negative number of degrees".into()));
        }
        if !(self.jseg_radius.is_finite() && self.jseg_radius > 0.0) {
            return Err(PipelineError::Invalid(
                "the jseg radius must be a positive multiple of the joint spacing".into(),
            ));
        }
        if !(self.jseg_end_factor.is_finite() && self.jseg_end_factor >= 0.0) {
            return Err(PipelineError::Invalid(
                "the jseg end factor must be a non-negative multiple of the distance to an end".into(),
            ));
        }
        Ok(SweepOptions {
            radius: self.radius_px.unwrap_or_else(|| robot_half_width(roadmap, 200)),
            max_turn: (self.max_turn_deg as f32).to_radians(),
            jseg_radius: self.jseg_radius,
            jseg_end_factor: self.jseg_end_factor,
            ..SweepOptions::default()
        })
    }
}

/// How the service plans.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ServiceOptions {
    /// The local planner of requests that name none (`none`, `lts`, `itp`, `jnst`,
    /// `vitp`), or `auto` (the default): the safest the roadmap supports
    /// ([`safest_validator_name`]), resolved when the roadmap is loaded.
    pub local_planner: String,
    /// Obstacle margin and sweep parameters.
    pub sweep: SweepSettings,
    /// Joints with limits (the roadmap's names): an edge along which such a joint would
    /// turn more than half a turn is refused (the robot goes the long way round).
    pub limited_joints: Vec<String>,
    /// Roadmap nodes a start or goal image is attached to.
    pub k: usize,
    /// Lazy (default) or eager edge validation.
    pub validation: Validation,
}

impl Default for ServiceOptions {
    fn default() -> Self {
        Self {
            local_planner: AUTO_VALIDATOR.into(),
            sweep: SweepSettings::default(),
            limited_joints: Vec::new(),
            k: 10,
            validation: Validation::Lazy,
        }
    }
}

/// What an obstacle update did.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObstacleUpdate {
    /// The new obstacle state's version.
    pub version: u64,
    /// Nodes rechecked (only those whose mask box touches the changed region).
    pub rechecked: usize,
    /// Nodes whose status changed.
    pub changed: usize,
    /// Free nodes now.
    pub free_nodes: usize,
    /// Colliding nodes now.
    pub colliding_nodes: usize,
    /// Time to make the masks, milliseconds.
    pub masks_ms: f64,
    /// Time to check the nodes, milliseconds.
    pub check_ms: f64,
}

/// What an insertion did.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct InsertReport {
    /// The first new node.
    pub first_node: usize,
    /// New nodes.
    pub count: usize,
    /// Nodes now.
    pub nodes: usize,
    /// Time to preprocess the frame sets and compute the graph's growth beside the
    /// roadmap (plans go on meanwhile), milliseconds.
    #[serde(default)]
    pub prepare_ms: f64,
    /// Time the roadmap was held for writing (plans wait), milliseconds.
    #[serde(default)]
    pub apply_ms: f64,
}

/// The service's counters.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ServiceStatus {
    /// Roadmap nodes.
    pub nodes: usize,
    /// Roadmap edges.
    pub edges: usize,
    /// Nodes free of the current obstacles.
    pub free_nodes: usize,
    /// The obstacle state's version.
    pub obstacles_version: u64,
    /// Plan requests answered (errors included).
    pub plans_answered: u64,
    /// Plan requests that failed with an error.
    pub plan_errors: u64,
    /// Queries located.
    pub poses_located: u64,
    /// Frame sets inserted.
    pub frame_sets_inserted: u64,
    /// The local planner plans use.
    #[serde(default)]
    pub local_planner: String,
    /// Why it is that one (what of the roadmap decided `auto`, or that it was named).
    #[serde(default)]
    pub local_planner_reason: String,
}

/// One consistent state: the roadmap, its preprocessor and the obstacles' validity
/// checker. Read it through [`PlanService::with_state`], or own one directly for
/// single-threaded use (evaluation, benchmarks).
#[derive(Debug, Clone)]
pub struct PlanState {
    roadmap: Roadmap,
    pre: Preprocessor,
    checker: ValidityChecker,
    sweep: SweepOptions,
    limited: Vec<bool>,
    options: ServiceOptions,
    /// Why [`ServiceOptions::local_planner`] is the one it is.
    planner_reason: &'static str,
    version: u64,
    validators: Validators,
    /// The search's landmark distances ([`warm_search`](Self::warm_search)); dropped when
    /// the roadmap grows.
    landmarks: OnceLock<Arc<Landmarks>>,
}

/// The local planners of one roadmap, each made on its first query and kept for the next:
/// a validator may index the roadmap on first use (jseg's joint grid, a pass over every
/// node), which a warm query must not pay again. Valid for one roadmap and sweep: a
/// clone starts with none made, and an insertion keeps those that take in the new nodes
/// ([`MotionValidator::roadmap_grew`]).
#[derive(Default)]
struct Validators {
    made: [OnceLock<Box<dyn MotionValidator + Send>>; LOCAL_PLANNERS.len()],
}

impl Validators {
    /// The validator named `name` (one of [`LOCAL_PLANNERS`]), made with `sweep` on first use.
    fn get(&self, name: &str, sweep: SweepOptions) -> Option<&dyn MotionValidator> {
        let i = LOCAL_PLANNERS.iter().position(|p| p.name == name)?;
        let made = self.made.get(i)?;
        Some(made.get_or_init(|| LOCAL_PLANNERS[i].validator(&sweep)).as_ref())
    }

    /// After nodes were appended to `roadmap`: each validator made takes them in, or is
    /// dropped (made anew on its next use).
    fn roadmap_grew(&mut self, roadmap: &Roadmap) {
        for made in &mut self.made {
            if made.get_mut().is_some_and(|v| !v.roadmap_grew(roadmap)) {
                *made = OnceLock::new();
            }
        }
    }
}

impl Clone for Validators {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl std::fmt::Debug for Validators {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let made: Vec<&str> =
            self.made.iter().zip(&LOCAL_PLANNERS).filter(|(m, _)| m.get().is_some()).map(|(_, p)| p.name).collect();
        f.debug_struct("Validators").field("made", &made).finish()
    }
}

/// A start or goal resolved against the roadmap.
enum Resolved {
    Image(PoseImage),
    Node(usize),
}

impl PlanState {
    /// The state of `roadmap` without obstacles.
    pub fn new(roadmap: Roadmap, options: ServiceOptions) -> Result<Self, PipelineError> {
        if roadmap.backgrounds().is_empty() {
            return Err(PipelineError::NoBackgrounds { roadmap: roadmap.params().source.clone() });
        }
        if options.k == 0 {
            return Err(PipelineError::Invalid("k (nodes a start or goal is attached to) must be at least 1".into()));
        }
        let mut options = options;
        let mut planner_reason = "named in the options";
        if options.local_planner == AUTO_VALIDATOR {
            let choice = safest_validator(&roadmap);
            options.local_planner = choice.name.to_string();
            planner_reason = choice.reason;
        }
        if !LOCAL_PLANNERS.iter().any(|p| p.name == options.local_planner) {
            return Err(PipelineError::UnknownPlanner { name: options.local_planner.clone() });
        }
        if let Some(unknown) = options.limited_joints.iter().find(|n| !roadmap.joint_names().contains(n)) {
            return Err(PipelineError::UnknownJoint { joint: unknown.clone(), have: roadmap.joint_names().to_vec() });
        }
        let limited = roadmap.joint_names().iter().map(|n| options.limited_joints.contains(n)).collect();
        let sweep = options.sweep.options(&roadmap)?;
        let pre = roadmap.preprocessor().map_err(PipelineError::preprocess(format!(
            "{}: the roadmap's background models",
            roadmap.params().source
        )))?;
        let checker = ValidityChecker::new(&roadmap, ObstacleSet::empty(&roadmap))
            .map_err(PipelineError::plan("checking the roadmap's nodes"))?;
        Ok(Self {
            roadmap,
            pre,
            checker,
            sweep,
            limited,
            options,
            planner_reason,
            version: 0,
            validators: Validators::default(),
            landmarks: OnceLock::new(),
        })
    }

    /// Makes the default planner now and builds what it indexes on first use (jseg's joint
    /// grid), and computes the search's landmark distances ([`warm_search`](Self::warm_search)),
    /// so that the first query does not pay it: for a service about to answer queries
    /// (one-shot commands leave it to the query, or to no query at all).
    pub fn warm_default_planner(&self) {
        self.warm_search();
        self.warm_planner(&self.options.local_planner);
    }

    /// Computes the search's landmark distances now ([`Landmarks`], once per roadmap until
    /// it grows), so that plans search as A* towards their goal: on a large roadmap they
    /// settle a small part of the nodes a plain search would. Plans made before (or after
    /// an insertion, until the next call) search without them, for the same cost.
    pub fn warm_search(&self) -> &Landmarks {
        self.landmarks.get_or_init(|| Arc::new(Landmarks::compute(self.roadmap.graph(), DEFAULT_LANDMARKS, 0)))
    }

    /// The search's landmark distances, when [`warm_search`](Self::warm_search) computed
    /// them for the roadmap as it is.
    #[must_use]
    pub fn landmarks(&self) -> Option<&Landmarks> {
        self.landmarks.get().map(AsRef::as_ref).filter(|l| l.fits(self.roadmap.graph()))
    }

    /// Makes the local planner `name` now and builds what it indexes on first use (jseg's
    /// joint grid, ITP's bounded views per edge); false when no local planner is called so.
    pub fn warm_planner(&self, name: &str) -> bool {
        let Some(v) = self.validators.get(name, self.sweep) else {
            return false;
        };
        v.warm(&self.roadmap);
        true
    }

    /// The roadmap.
    #[must_use]
    pub fn roadmap(&self) -> &Roadmap {
        &self.roadmap
    }

    /// The preprocessor its queries go through (the roadmap's own backgrounds).
    #[must_use]
    pub fn preprocessor(&self) -> &Preprocessor {
        &self.pre
    }

    /// The validity checker of the current obstacles.
    #[must_use]
    pub fn checker(&self) -> &ValidityChecker {
        &self.checker
    }

    /// The local planners' sweep options.
    #[must_use]
    pub fn sweep(&self) -> SweepOptions {
        self.sweep
    }

    /// The options.
    #[must_use]
    pub fn options(&self) -> &ServiceOptions {
        &self.options
    }

    /// Why the options' local planner is the one plans use: what of the roadmap decided
    /// it when `auto` was asked for ([`safest_validator`]), else that it was named.
    #[must_use]
    pub fn local_planner_reason(&self) -> &'static str {
        self.planner_reason
    }

    /// The obstacle state's version.
    #[must_use]
    pub fn obstacles_version(&self) -> u64 {
        self.version
    }

    /// The obstacle masks of `scene` (images of the obstacles without the robot), one
    /// per roadmap view in camera order, grown by the margin. A camera without an image,
    /// or an image that cannot be made a mask, is an error naming `what` and the camera.
    pub fn obstacle_masks(&self, scene: &FrameSet, what: &str) -> Result<Vec<BitMask>, PipelineError> {
        let have: Vec<String> = scene.cameras().map(str::to_owned).collect();
        self.roadmap
            .params()
            .cameras
            .iter()
            .map(|c| {
                let view = scene.view(&c.name).ok_or_else(|| PipelineError::MissingCamera {
                    what: what.to_owned(),
                    camera: c.name.clone(),
                    have: have.clone(),
                })?;
                let mask = self
                    .pre
                    .obstacle_mask(&c.name, &view.image)
                    .map_err(PipelineError::preprocess(format!("{what}: camera {}", c.name)))?;
                Ok(mask.dilated(self.options.sweep.margin_px))
            })
            .collect()
    }

    /// Replaces the obstacles by `masks` (one per view), rechecking only the nodes
    /// whose box touches the changed region; returns what the update rechecked.
    pub fn set_obstacle_masks(&mut self, masks: Vec<BitMask>) -> Result<vrm_core::plan::UpdateReport, PipelineError> {
        let obstacles = ObstacleSet::for_roadmap(&self.roadmap, masks)
            .map_err(PipelineError::plan("the obstacle masks do not fit the roadmap"))?;
        let report =
            self.checker.update(&self.roadmap, obstacles).map_err(PipelineError::plan("updating the obstacles"))?;
        self.version += 1;
        Ok(report)
    }

    /// Preprocesses query frame sets (`what[i]` names each in errors), in parallel.
    pub fn preprocess(&self, frames: &[FrameSet], what: &[String]) -> Result<Vec<ProcessedFrameSet>, PipelineError> {
        frames
            .par_iter()
            .enumerate()
            .map(|(i, fs)| {
                let name = what.get(i).map_or_else(|| format!("query {i}"), Clone::clone);
                self.pre
                    .process(fs)
                    .map_err(PipelineError::preprocess(format!("{name}: frame set at {} ns", fs.time_ns)))
            })
            .collect()
    }

    /// Start or goal images as poses attached to their `k` nearest free nodes: each is
    /// checked against the roadmap's cameras first (the error names `what[i]`), then all
    /// are featured together and located ([`Roadmap::nearest_all`]).
    pub fn pose_images(
        &self,
        processed: &[ProcessedFrameSet],
        what: &[String],
        k: usize,
    ) -> Result<Vec<PoseImage>, PipelineError> {
        let name = |i: usize| what.get(i).map_or_else(|| format!("query {i}"), Clone::clone);
        let poses = processed
            .iter()
            .enumerate()
            .map(|(i, p)| {
                PoseImage::new(&self.roadmap, p)
                    .map_err(PipelineError::plan(format!("{}: the image does not fit the roadmap", name(i))))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let features = self.roadmap.query_features_all(processed).map_err(|source| PipelineError::Query {
            what: format!("{}: featuring the images", (0..processed.len()).map(name).collect::<Vec<_>>().join(" and ")),
            source,
        })?;
        let free = |i: usize| self.checker.is_free(i);
        let near = self.roadmap.nearest_all(&features, k, free);
        Ok(poses
            .into_iter()
            .zip(near)
            .zip(&features)
            .map(|((pose, n), f)| {
                let mut attach: Vec<(usize, f32)> = n.iter().map(|x| (x.id as usize, x.dist)).collect();
                // A pose with recorded joints is also offered the nodes nearest in joint
                // space: where the robot is, which an image metric may place among poses
                // that look alike but lie elsewhere (a mirror pose, a link hidden in a view).
                if let Some(q) = &pose.joints {
                    for i in self.roadmap.nearest_by_joints(q, k, free) {
                        if !attach.iter().any(|&(j, _)| j == i) {
                            attach.push((i, self.roadmap.query_distance(f, i)));
                        }
                    }
                }
                attach.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
                pose.attach_to(attach)
            })
            .collect())
    }

    /// The planner of `validator` over this state.
    #[must_use]
    pub fn planner<'a>(&'a self, validator: &'a dyn MotionValidator, mode: Validation) -> Planner<'a> {
        Planner {
            roadmap: &self.roadmap,
            statuses: self.checker.statuses(),
            obstacles: self.checker.obstacles(),
            validator,
            mode,
            landmarks: self.landmarks(),
        }
    }

    /// The local planner a request naming `name` gets: the service's default for `None`,
    /// the safest the roadmap supports for `auto`
    /// ([`safest_validator_name`]).
    #[must_use]
    pub fn local_planner_name<'a>(&'a self, name: Option<&'a str>) -> &'a str {
        match name {
            None => &self.options.local_planner,
            Some(AUTO_VALIDATOR) => safest_validator_name(&self.roadmap),
            Some(name) => name,
        }
    }

    /// The motion validator named `name` (the service's default for `None`), guarded by
    /// the declared joint limits; `f` runs with it.
    pub fn with_validator<R>(
        &self,
        name: Option<&str>,
        f: impl FnOnce(&dyn MotionValidator) -> R,
    ) -> Result<R, PipelineError> {
        let name = self.local_planner_name(name);
        let image =
            self.validators.get(name, self.sweep).ok_or_else(|| PipelineError::UnknownPlanner { name: name.into() })?;
        if self.options.limited_joints.is_empty() {
            return Ok(f(image));
        }
        let guarded = JointLimitGuard::new(image, self.limited.clone());
        Ok(f(&guarded))
    }

    fn nearest_joint_node(&self, q: &[f64], what: &str) -> Result<usize, PipelineError> {
        if self.roadmap.joint_names().len() != q.len() {
            return Err(PipelineError::Invalid(format!(
                "{what}: {} joint positions, the roadmap has {} joints ({})",
                q.len(),
                self.roadmap.joint_names().len(),
                self.roadmap.joint_names().join(", ")
            )));
        }
        let mut best: Option<(f64, usize)> = None;
        for (i, node) in self.roadmap.nodes().iter().enumerate() {
            let Some(joints) = &node.joints else { continue };
            let d: f64 = joints.iter().zip(q).map(|(a, b)| circular_distance(*a, *b).powi(2)).sum();
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, i));
            }
        }
        best.map(|(_, i)| i)
            .ok_or_else(|| PipelineError::Invalid(format!("{what}: the roadmap's nodes have no joints")))
    }

    /// Answers `query` (see the [module docs](self)).
    pub fn plan(&self, query: &PlanQuery) -> Result<PlanResponse, PipelineError> {
        let started = Instant::now();
        let mut resolved = Vec::with_capacity(2);
        let mut images = Vec::new();
        let mut image_names = Vec::new();
        for (pose, what) in [(&query.start, "start"), (&query.goal, "goal")] {
            match pose {
                Pose::Node(i) => {
                    if *i >= self.roadmap.len() {
                        return Err(PipelineError::plan(what)(PlanError::NodeOutOfRange {
                            node: *i,
                            len: self.roadmap.len(),
                        }));
                    }
                    resolved.push(Some(*i));
                }
                Pose::Joints(q) => resolved.push(Some(self.nearest_joint_node(q, what)?)),
                Pose::Images(fs) => {
                    resolved.push(None);
                    images.push(fs.clone());
                    image_names.push(what.to_string());
                }
            }
        }
        let processed = self.preprocess(&images, &image_names)?;
        let mut poses = self.pose_images(&processed, &image_names, self.options.k)?.into_iter();
        let ends: Vec<Resolved> = resolved
            .into_iter()
            .map(|r| match r {
                Some(i) => Ok(Resolved::Node(i)),
                None => poses.next().map(Resolved::Image).ok_or_else(|| PipelineError::Invalid("pose images".into())),
            })
            .collect::<Result<_, _>>()?;
        let featurise_ms = started.elapsed().as_secs_f64() * 1e3;
        let [start, goal] = <[Resolved; 2]>::try_from(ends).map_err(|_| PipelineError::Invalid("two poses".into()))?;
        let name = self.local_planner_name(query.local_planner.as_deref()).to_owned();
        let plan = self.with_validator(Some(&name), |validator| {
            plan_between(&self.planner(validator, self.options.validation), validator, &start, &goal, query.deadline)
        })??;
        let mut timings = BTreeMap::from([
            ("featurise".to_string(), featurise_ms),
            ("attach".to_string(), plan.timings.attach_us / 1e3),
            ("search".to_string(), plan.timings.search_us / 1e3),
            ("validate".to_string(), plan.timings.validate_us / 1e3),
        ]);
        timings.insert("total".into(), started.elapsed().as_secs_f64() * 1e3);
        Ok(self.response(&plan, name, timings, query.id.clone()))
    }

    /// The wire answer of `plan`.
    #[must_use]
    pub fn response(
        &self,
        plan: &Plan,
        local_planner: String,
        timings_ms: BTreeMap<String, f64>,
        id: Option<String>,
    ) -> PlanResponse {
        PlanResponse {
            status: plan.status,
            local_planner,
            sweep_radius_px: self.sweep.radius,
            cost: plan.cost,
            path: plan.path.iter().filter_map(|&node| self.path_node(node)).collect(),
            colliding_nodes: self.roadmap.len() - self.checker.free_count(),
            edges_validated: plan.edges_validated,
            edges_rejected: plan.edges_rejected,
            timings_ms,
            id,
            obstacles_version: self.version,
            nodes: self.roadmap.len(),
            nodes_settled: plan.nodes_settled,
            search_guided: plan.guided,
        }
    }

    fn path_node(&self, node: usize) -> Option<PathNode> {
        let n = self.roadmap.nodes().get(node)?;
        Some(PathNode {
            node,
            time_ns: n.time_ns,
            joints: n.joints.clone().map(|positions| Joints { names: self.roadmap.joint_names().to_vec(), positions }),
        })
    }

    /// Locates query frame sets on the roadmap (visual IK, [`vrm_core::ik::locate`]: the
    /// `k` nearest nodes reported, the joints on the local chart); `what` names the
    /// queries in errors.
    pub fn locate(
        &self,
        frames: &[FrameSet],
        k: usize,
        what: &str,
    ) -> Result<Vec<(ProcessedFrameSet, IkResult)>, PipelineError> {
        if k == 0 {
            return Err(PipelineError::Invalid("k (nodes of the local chart) must be at least 1".into()));
        }
        let processed = self
            .pre
            .process_all(frames)
            .map_err(PipelineError::preprocess(format!("{what}: preprocessing the queries")))?;
        let features = self.roadmap.query_features_all(&processed).map_err(|source| PipelineError::Query {
            what: format!("{what}: the queries do not fit the roadmap"),
            source,
        })?;
        Ok(frames
            .iter()
            .zip(processed)
            .zip(&features)
            .enumerate()
            .map(|(index, ((fs, p), features))| {
                let foregrounds: Vec<vrm_core::image::RgbImage> =
                    p.views.iter().map(|v| v.foreground.clone()).collect();
                let options = vrm_core::ik::LocateOptions { k, ..Default::default() };
                let estimate = vrm_core::ik::locate(&self.roadmap, features, Some(&foregrounds), &options);
                let truth = fs.joints.as_ref().filter(|j| j.names == self.roadmap.joint_names());
                let max_error_deg = estimate.joints.as_ref().zip(truth).map(|(est, t)| {
                    est.iter()
                        .zip(&t.positions)
                        .map(|(a, b)| circular_distance(*a, *b).to_degrees())
                        .fold(0.0, f64::max)
                });
                let result = IkResult {
                    query: index,
                    time_ns: fs.time_ns,
                    neighbors: estimate.neighbors.iter().map(|w| Neighbor { node: w.node, weight: w.weight }).collect(),
                    joints: estimate
                        .joints
                        .map(|positions| Joints { names: self.roadmap.joint_names().to_vec(), positions }),
                    max_error_deg,
                    joints_from: estimate.joints_from,
                };
                (p, result)
            })
            .collect())
    }
}

/// Plans between two resolved ends with `validator` (attachment edges of images
/// checked by it; errors it raises while attaching are returned, not swallowed).
fn plan_between(
    planner: &Planner<'_>,
    validator: &dyn MotionValidator,
    start: &Resolved,
    goal: &Resolved,
    deadline: Option<Instant>,
) -> Result<Plan, PipelineError> {
    let terminal = |r: &Resolved| match r {
        Resolved::Image(p) => p.terminal(),
        Resolved::Node(i) => Terminal::Node(*i),
    };
    let failure: Mutex<Option<PlanError>> = Mutex::new(None);
    let attach_ok = |end: Endpoint, node: usize| {
        let pose = match (end, start, goal) {
            (Endpoint::Start, Resolved::Image(p), _) | (Endpoint::Goal, _, Resolved::Image(p)) => p,
            _ => return true,
        };
        match validator.pose_edge_is_safe(planner.roadmap, planner.obstacles, pose, node) {
            Ok(safe) => safe,
            Err(e) => {
                failure.lock().unwrap_or_else(PoisonError::into_inner).get_or_insert(e);
                false
            }
        }
    };
    let query = Query { start: terminal(start), goal: terminal(goal) };
    let plan = planner
        .plan_until(&query, &attach_ok, &mut EdgeCache::new(), deadline)
        .map_err(PipelineError::plan("planning"))?;
    match failure.into_inner().unwrap_or_else(PoisonError::into_inner) {
        Some(e) => Err(PipelineError::plan("checking an attachment edge")(e)),
        None => Ok(plan),
    }
}

/// The plan service (see the [module docs](self)). `Send + Sync`: share it in an `Arc`.
#[derive(Debug)]
pub struct PlanService {
    state: RwLock<PlanState>,
    /// Serialises the writers (obstacle updates, insertions) so that each computes its
    /// new state from the latest one.
    writer: Mutex<()>,
    observers: Observers,
    plans: AtomicU64,
    plan_errors: AtomicU64,
    located: AtomicU64,
    inserted: AtomicU64,
}

impl PlanService {
    /// A service over `roadmap`, without obstacles.
    pub fn new(roadmap: Roadmap, options: ServiceOptions) -> Result<Self, PipelineError> {
        Ok(Self::from_state(PlanState::new(roadmap, options)?))
    }

    /// A service over a roadmap file, read by [`Roadmap::open`]: the file is mapped and
    /// checked, but the views' colours (which only JNST, insertion of image metrics and
    /// picture output read) are checked on first use, where damage is the error naming
    /// the file and section.
    pub fn open(path: &Path, options: ServiceOptions) -> Result<Self, PipelineError> {
        let roadmap = Roadmap::open(path)?;
        if roadmap.backgrounds().is_empty() {
            return Err(PipelineError::NoBackgrounds { roadmap: path.display().to_string() });
        }
        Self::new(roadmap, options)
    }

    /// A service over `state`.
    #[must_use]
    pub fn from_state(state: PlanState) -> Self {
        Self {
            state: RwLock::new(state),
            writer: Mutex::new(()),
            observers: Observers::new(),
            plans: AtomicU64::new(0),
            plan_errors: AtomicU64::new(0),
            located: AtomicU64::new(0),
            inserted: AtomicU64::new(0),
        }
    }

    /// The same service, reporting to `observers`.
    #[must_use]
    pub fn with_observers(mut self, observers: Observers) -> Self {
        self.observers = observers;
        self
    }

    fn read(&self) -> RwLockReadGuard<'_, PlanState> {
        self.state.read().unwrap_or_else(PoisonError::into_inner)
    }

    /// [`PlanState::warm_default_planner`] on the current state, its landmark distances
    /// computed outside the lock ([`warm_search`](Self::warm_search)), so that an insertion
    /// meanwhile does not wait for them.
    pub fn warm_default_planner(&self) {
        self.warm_search();
        let state = self.read();
        state.warm_planner(&state.options.local_planner);
    }

    /// [`PlanState::warm_search`] for the current state, computed on a copy of its graph
    /// outside the lock (nothing when its landmark distances are there): a learning
    /// service calls it when no frame sets are waiting, after an insertion dropped them.
    /// Plans and insertions go on meanwhile; a table an insertion made stale on the way is
    /// not kept.
    pub fn warm_search(&self) {
        let graph = {
            let state = self.read();
            if state.landmarks().is_some() {
                return;
            }
            state.roadmap.graph().clone()
        };
        let table = Landmarks::compute(&graph, DEFAULT_LANDMARKS, 0);
        let state = self.read();
        // An insertion adds nodes: a table of the graph as it was does not fit the new one.
        if table.fits(state.roadmap.graph()) {
            // Set once: a concurrent warm may have set the same table first.
            let _ = state.landmarks.set(Arc::new(table));
        }
    }

    /// Runs `f` on the current state (a read lock is held meanwhile).
    pub fn with_state<R>(&self, f: impl FnOnce(&PlanState) -> R) -> R {
        f(&self.read())
    }

    /// Applies obstacle images (`what` names them in errors): masks by background
    /// subtraction, grown by the margin, and an incremental validity update.
    pub fn set_obstacles(&self, scene: &FrameSet, what: &str) -> Result<ObstacleUpdate, PipelineError> {
        let started = Instant::now();
        let masks = self.read().obstacle_masks(scene, what)?;
        let masks_ms = started.elapsed().as_secs_f64() * 1e3;
        let mut update = self.apply_masks(masks, Some(scene))?;
        update.masks_ms = masks_ms;
        Ok(update)
    }

    /// Applies obstacle masks (one per roadmap view, already grown).
    pub fn set_obstacle_masks(&self, masks: Vec<BitMask>) -> Result<ObstacleUpdate, PipelineError> {
        self.apply_masks(masks, None)
    }

    fn apply_masks(&self, masks: Vec<BitMask>, images: Option<&FrameSet>) -> Result<ObstacleUpdate, PipelineError> {
        let _writer = self.writer.lock().unwrap_or_else(PoisonError::into_inner);
        let started = Instant::now();
        // The new checker is made beside the current one: plans go on meanwhile.
        let (checker, report) = {
            let state = self.read();
            let obstacles = ObstacleSet::for_roadmap(&state.roadmap, masks)
                .map_err(PipelineError::plan("the obstacle masks do not fit the roadmap"))?;
            let mut checker = state.checker.clone();
            let report =
                checker.update(&state.roadmap, obstacles).map_err(PipelineError::plan("updating the obstacles"))?;
            (checker, report)
        };
        {
            let mut state = self.state.write().unwrap_or_else(PoisonError::into_inner);
            state.checker = checker;
            state.version += 1;
        }
        let check_ms = started.elapsed().as_secs_f64() * 1e3;
        let state = self.read();
        self.observers.obstacles_applied(&ObstaclesApplied {
            roadmap: &state.roadmap,
            images,
            masks: state.checker.obstacles().masks(),
            statuses: state.checker.statuses(),
            update: Some(report),
            version: state.version,
        });
        let free = state.checker.free_count();
        Ok(ObstacleUpdate {
            version: state.version,
            rechecked: report.rechecked,
            changed: report.changed,
            free_nodes: free,
            colliding_nodes: state.roadmap.len() - free,
            masks_ms: 0.0,
            check_ms,
        })
    }

    /// Answers `query` against the current state.
    pub fn plan(&self, query: &PlanQuery) -> Result<PlanResponse, PipelineError> {
        let state = self.read();
        let answer = state.plan(query);
        self.plans.fetch_add(1, Ordering::Relaxed);
        match &answer {
            Ok(response) => self.observers.plan_answered(&PlanAnswered {
                roadmap: &state.roadmap,
                statuses: state.checker.statuses(),
                query,
                response,
            }),
            Err(_) => {
                self.plan_errors.fetch_add(1, Ordering::Relaxed);
            }
        }
        answer
    }

    /// Answers a wire request (its deadline counts from now).
    pub fn plan_request(&self, request: PlanRequest) -> Result<PlanResponse, PipelineError> {
        let query = request.into_query(Instant::now());
        match query {
            Ok(q) => self.plan(&q),
            Err(e) => {
                self.plans.fetch_add(1, Ordering::Relaxed);
                self.plan_errors.fetch_add(1, Ordering::Relaxed);
                Err(e)
            }
        }
    }

    /// Locates query frame sets (visual IK: see [`PlanState::locate`]).
    pub fn locate(&self, frames: &[FrameSet], k: usize, what: &str) -> Result<Vec<IkResult>, PipelineError> {
        let state = self.read();
        let located = state.locate(frames, k, what)?;
        self.located.fetch_add(located.len() as u64, Ordering::Relaxed);
        Ok(located
            .into_iter()
            .map(|(query, result)| {
                self.observers.pose_located(&PoseLocated { roadmap: &state.roadmap, query: &query, result: &result });
                result
            })
            .collect())
    }

    /// Inserts frame sets into the roadmap (its k-NN graph updated as a rebuild would
    /// make it) and checks the new nodes against the current obstacles: the same as
    /// [`prepare_insert`](Self::prepare_insert) then [`PendingInsertion::commit`].
    pub fn insert(&self, frames: &[FrameSet], what: &str) -> Result<InsertReport, PipelineError> {
        self.prepare_insert(frames, what)?.commit()
    }

    /// The first half of an insertion: the frame sets preprocessed and the graph's growth
    /// computed under the read lock, beside the current state
    /// ([`Roadmap::prepare_insert`]), so plans go on meanwhile and after it until
    /// [`PendingInsertion::commit`]. Other writers (obstacle updates, insertions) wait
    /// for the commit or the drop of the pending insertion.
    pub fn prepare_insert<'a>(
        &'a self,
        frames: &'a [FrameSet],
        what: &str,
    ) -> Result<PendingInsertion<'a>, PipelineError> {
        let started = Instant::now();
        let writer = self.writer.lock().unwrap_or_else(PoisonError::into_inner);
        let prepared = if frames.is_empty() {
            None
        } else {
            let state = self.read();
            let names: Vec<String> = (0..frames.len()).map(|i| format!("{what}: frame set {i}")).collect();
            let processed = state.preprocess(frames, &names)?;
            Some(
                state
                    .roadmap
                    .prepare_insert(&processed)
                    .map_err(|source| PipelineError::Build { source_name: what.to_owned(), source })?,
            )
        };
        Ok(PendingInsertion {
            service: self,
            _writer: writer,
            frames,
            what: what.to_owned(),
            prepared,
            prepare_ms: started.elapsed().as_secs_f64() * 1e3,
        })
    }
    /// Saves the roadmap (atomically: temp file and rename).
    pub fn save(&self, path: &Path) -> Result<(), PipelineError> {
        Ok(self.read().roadmap.save(path)?)
    }

    /// The counters.
    #[must_use]
    pub fn status(&self) -> ServiceStatus {
        let state = self.read();
        ServiceStatus {
            nodes: state.roadmap.len(),
            edges: state.roadmap.graph().edge_count(),
            free_nodes: state.checker.free_count(),
            obstacles_version: state.version,
            plans_answered: self.plans.load(Ordering::Relaxed),
            plan_errors: self.plan_errors.load(Ordering::Relaxed),
            poses_located: self.located.load(Ordering::Relaxed),
            frame_sets_inserted: self.inserted.load(Ordering::Relaxed),
            local_planner: state.options.local_planner.clone(),
            local_planner_reason: state.planner_reason.to_string(),
        }
    }
}

/// An insertion prepared by [`PlanService::prepare_insert`], not yet visible to plans.
#[derive(Debug)]
pub struct PendingInsertion<'a> {
    service: &'a PlanService,
    /// Held until the commit: writers compute from the latest state.
    _writer: std::sync::MutexGuard<'a, ()>,
    frames: &'a [FrameSet],
    what: String,
    prepared: Option<vrm_core::roadmap::PreparedInsertion>,
    prepare_ms: f64,
}

impl PendingInsertion<'_> {
    /// New nodes it adds.
    #[must_use]
    pub fn len(&self) -> usize {
        self.prepared.as_ref().map_or(0, vrm_core::roadmap::PreparedInsertion::len)
    }

    /// True when it adds nothing.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Makes the insertion visible: under the write lock, the new nodes appended and the
    /// graph's growth written in ([`Roadmap::apply_insert`]: `O(batch)` plus the k-NN
    /// lists that change), and the new nodes checked against the current obstacles
    /// ([`ValidityChecker::extend`], `O(batch)`).
    pub fn commit(self) -> Result<InsertReport, PipelineError> {
        let Self { service, _writer, frames, what, prepared, prepare_ms } = self;
        let Some(prepared) = prepared else {
            let nodes = service.read().roadmap.len();
            return Ok(InsertReport { first_node: nodes, count: 0, nodes, prepare_ms, apply_ms: 0.0 });
        };
        let applying = Instant::now();
        let (first_node, nodes) = {
            let mut state = service.state.write().unwrap_or_else(PoisonError::into_inner);
            let first_node = state.roadmap.len();
            state
                .roadmap
                .apply_insert(prepared)
                .map_err(|source| PipelineError::Build { source_name: what.clone(), source })?;
            let PlanState { roadmap, checker, validators, landmarks, .. } = &mut *state;
            // The validators index the roadmap as it was (jseg's joint grid), the landmark
            // distances its graph.
            validators.roadmap_grew(roadmap);
            *landmarks = OnceLock::new();
            if let Err(e) = checker.extend(roadmap) {
                // Cannot happen (the insertion keeps the views); should it, the checker
                // is made anew so that it always covers every node.
                tracing::warn!("extending the validity checker: {e}; checking every node");
                *checker = ValidityChecker::new(roadmap, checker.obstacles().clone())
                    .map_err(PipelineError::plan("checking the new nodes"))?;
            }
            (first_node, state.roadmap.len())
        };
        let apply_ms = applying.elapsed().as_secs_f64() * 1e3;
        service.inserted.fetch_add(frames.len() as u64, Ordering::Relaxed);
        let state = service.read();
        service.observers.frame_sets_inserted(&FrameSetsInserted {
            roadmap: &state.roadmap,
            first_node,
            count: nodes - first_node,
            frames,
        });
        Ok(InsertReport { first_node, count: nodes - first_node, nodes, prepare_ms, apply_ms })
    }
}
