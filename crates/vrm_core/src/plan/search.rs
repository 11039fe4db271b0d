//! The planner: shortest paths on the free roadmap between an attached start and goal,
//! with edges validated lazily (LazyPRM, the default) or eagerly.
//!
//! - **Lazy**: Dijkstra over free nodes, skipping edges known to be invalid; the edges
//!   of the candidate path not yet known are validated (in parallel), each result is
//!   cached, and the search is repeated until a path whose every edge is valid
//!   is found, or none remains. The result is a shortest path among valid edges, the
//!   same cost as the eager search. The repeated searches are incremental
//!   ([`IncrementalSearch`]: only the part of the shortest-path tree below the refused
//!   edges is searched again), with the answers of a from-scratch Dijkstra per round.
//! - **Eager**: every edge between free nodes is validated first (in parallel), then one
//!   Dijkstra; for evaluating local planners.
//!
//! Start and goal are either roadmap nodes or external poses attached to given
//! `(roadmap node, edge weight)` lists (the caller finds the k nearest nodes); the
//! attachment edges are checked by the caller's closure `attach_ok(endpoint, node)` (its
//! local planner for query images). Attachments to colliding nodes are skipped.

use std::collections::HashMap;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::local::MotionValidator;
use super::pose::PoseImage;
use super::validity::{masks_collide, NodeStatus, ObstacleSet};
use super::PlanError;
use crate::roadmap::Roadmap;
use crate::search::{shortest_to_goal, IncrementalSearch, Landmarks};
use crate::BitMask;

/// Which end of a query.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Endpoint {
    /// The start.
    Start,
    /// The goal.
    Goal,
}

/// One end of a query.
#[derive(Clone, Debug, PartialEq)]
pub enum Terminal {
    /// A roadmap node.
    Node(usize),
    /// An external pose attached to roadmap nodes.
    Attached {
        /// `(roadmap node, edge weight)` pairs, typically its k nearest nodes.
        attach: Vec<(usize, f32)>,
        /// Its masks, one per view, checked against the obstacles (multi-view rule);
        /// `None` when the caller has checked it is free.
        masks: Option<Vec<BitMask>>,
    },
}

impl Terminal {
    /// An external pose attached to `attach`, already known to be free.
    #[must_use]
    pub fn attached(attach: Vec<(usize, f32)>) -> Self {
        Self::Attached { attach, masks: None }
    }
}

/// A planning query.
#[derive(Clone, Debug, PartialEq)]
pub struct Query {
    /// Where the path starts.
    pub start: Terminal,
    /// Where it ends.
    pub goal: Terminal,
}

/// How edges are validated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Validation {
    /// Only the edges of candidate shortest paths (LazyPRM).
    #[default]
    Lazy,
    /// Every edge between free nodes, before searching.
    Eager,
}

/// The outcome of a query; not finding a path is a status, not an error. Serialised as
/// [`as_str`](Self::as_str) (`"found"`, `"no_path"`, ...).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    /// A path was found.
    Found,
    /// Start and goal are attached but no path of safe edges joins them.
    NoPath,
    /// The start pose collides.
    StartInCollision,
    /// The goal pose collides.
    GoalInCollision,
    /// No attachment edge of the start is usable (all to colliding nodes or rejected).
    StartNotAttached,
    /// No attachment edge of the goal is usable.
    GoalNotAttached,
    /// The deadline passed before the search ended (OMPL's termination condition):
    /// not an error, and no path.
    Timeout,
}

/// Ordered by name (as the JSON shows them), not by declaration.
impl PartialOrd for PlanStatus {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for PlanStatus {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.as_str().cmp(other.as_str())
    }
}

impl PlanStatus {
    /// The snake-case name of the plan output (`found`, `no_path`, ...).
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Found => "found",
            Self::NoPath => "no_path",
            Self::StartInCollision => "start_in_collision",
            Self::GoalInCollision => "goal_in_collision",
            Self::StartNotAttached => "start_not_attached",
            Self::GoalNotAttached => "goal_not_attached",
            Self::Timeout => "timeout",
        }
    }
}

/// Time spent, microseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlanTimings {
    /// Checking start and goal and their attachment edges.
    pub attach_us: f64,
    /// Dijkstra searches.
    pub search_us: f64,
    /// Validating roadmap edges.
    pub validate_us: f64,
}

/// The result of a query.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// What happened.
    pub status: PlanStatus,
    /// Roadmap nodes from the start's neighbour (or the start node) to the goal's;
    /// empty unless [`PlanStatus::Found`].
    pub path: Vec<usize>,
    /// Sum of the edge weights along the path, attachment edges included (0 unless found).
    pub cost: f64,
    /// Roadmap edges the validator was asked about (cache hits not counted).
    pub edges_validated: usize,
    /// Of those, the ones found unsafe.
    pub edges_rejected: usize,
    /// Edges the lazy search refused without asking the validator to validate them: its
    /// cheap test ([`MotionValidator::refuses_cheaply`]) proved them unsafe when they were
    /// first relaxed (each direction counts).
    pub edges_screened: usize,
    /// Attachment edges checked by `attach_ok`.
    pub attachments_checked: usize,
    /// Of those, the ones rejected.
    pub attachments_rejected: usize,
    /// Dijkstra searches run.
    pub searches: usize,
    /// Nodes the lazy searches settled (a node settled again after a repair counts
    /// again); 0 for eager validation.
    #[serde(default)]
    pub nodes_settled: usize,
    /// Whether the lazy search ran as A* on landmark bounds ([`Planner::landmarks`]).
    #[serde(default)]
    pub guided: bool,
    /// Time spent.
    pub timings: PlanTimings,
}

impl Plan {
    fn status(status: PlanStatus) -> Self {
        Self {
            status,
            path: Vec::new(),
            cost: 0.0,
            edges_validated: 0,
            edges_rejected: 0,
            edges_screened: 0,
            attachments_checked: 0,
            attachments_rejected: 0,
            searches: 0,
            nodes_settled: 0,
            guided: false,
            timings: PlanTimings::default(),
        }
    }
}

/// Validity of roadmap edges already validated, keyed by `(min, max)` node; valid only
/// for one obstacle set and validator (clear it when either changes).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct EdgeCache {
    known: HashMap<(u32, u32), bool>,
}

impl EdgeCache {
    /// An empty cache.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// The cached validity of the edge `(u, v)`.
    #[must_use]
    pub fn get(&self, u: usize, v: usize) -> Option<bool> {
        self.known.get(&key(u, v)).copied()
    }

    /// Records the validity of the edge `(u, v)`.
    pub fn insert(&mut self, u: usize, v: usize, safe: bool) {
        self.known.insert(key(u, v), safe);
    }

    /// Edges cached.
    #[must_use]
    pub fn len(&self) -> usize {
        self.known.len()
    }

    /// True when nothing is cached.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.known.is_empty()
    }

    /// Forgets everything (after the obstacles or the validator changed).
    pub fn clear(&mut self) {
        self.known.clear();
    }
}

fn key(u: usize, v: usize) -> (u32, u32) {
    let (a, b) = if u < v { (u, v) } else { (v, u) };
    (a as u32, b as u32)
}

/// A planner over one roadmap, its node statuses (from the validity checker), the
/// obstacles and a motion validator.
#[derive(Clone, Copy)]
pub struct Planner<'a> {
    /// The roadmap.
    pub roadmap: &'a Roadmap,
    /// Every node's status against `obstacles`.
    pub statuses: &'a [NodeStatus],
    /// The obstacles.
    pub obstacles: &'a ObstacleSet,
    /// The local planner for roadmap edges.
    pub validator: &'a dyn MotionValidator,
    /// Lazy (default) or eager edge validation.
    pub mode: Validation,
    /// Landmark distances on the roadmap's graph ([`Landmarks::compute`]): the lazy search
    /// runs as A* towards the goal, which settles far fewer nodes on a large roadmap and
    /// finds a path of the same cost. Ignored when they do not fit the graph.
    pub landmarks: Option<&'a Landmarks>,
}

impl std::fmt::Debug for Planner<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Planner")
            .field("validator", &self.validator.name())
            .field("mode", &self.mode)
            .finish_non_exhaustive()
    }
}

impl<'a> Planner<'a> {
    /// A lazy planner without landmarks (set the fields for others).
    #[must_use]
    pub fn lazy(
        roadmap: &'a Roadmap,
        statuses: &'a [NodeStatus],
        obstacles: &'a ObstacleSet,
        validator: &'a dyn MotionValidator,
    ) -> Self {
        Self { roadmap, statuses, obstacles, validator, mode: Validation::Lazy, landmarks: None }
    }

    /// Answers `query` with a fresh [`EdgeCache`].
    pub fn plan(&self, query: &Query, attach_ok: &dyn Fn(Endpoint, usize) -> bool) -> Result<Plan, PlanError> {
        self.plan_cached(query, attach_ok, &mut EdgeCache::new())
    }

    /// Answers `query`, reusing and extending `cache` (valid for this planner's
    /// obstacles and validator).
    pub fn plan_cached(
        &self,
        query: &Query,
        attach_ok: &dyn Fn(Endpoint, usize) -> bool,
        cache: &mut EdgeCache,
    ) -> Result<Plan, PlanError> {
        self.plan_until(query, attach_ok, cache, None)
    }

    /// Answers `query` as [`plan_cached`](Self::plan_cached) does, giving up with
    /// [`PlanStatus::Timeout`] once `deadline` has passed (checked between attachment
    /// checks, searches and validation rounds).
    pub fn plan_until(
        &self,
        query: &Query,
        attach_ok: &dyn Fn(Endpoint, usize) -> bool,
        cache: &mut EdgeCache,
        deadline: Option<Instant>,
    ) -> Result<Plan, PlanError> {
        let expired = || deadline.is_some_and(|d| Instant::now() >= d);
        let timed_out = |mut plan: Plan| {
            plan.status = PlanStatus::Timeout;
            plan.path.clear();
            plan.cost = 0.0;
            Ok(plan)
        };
        let roadmap = self.roadmap;
        let n = roadmap.len();
        if self.statuses.len() != n || roadmap.graph().len() != n {
            return Err(PlanError::Length { what: "node statuses", expected: n, actual: self.statuses.len() });
        }
        super::validity::check_masks(roadmap, self.obstacles.masks())?;
        let t0 = Instant::now();
        let mut plan = Plan::status(PlanStatus::Found);
        let start = self.terminal(&query.start, Endpoint::Start, attach_ok, &mut plan)?;
        let goal = match start {
            Ok(_) => self.terminal(&query.goal, Endpoint::Goal, attach_ok, &mut plan)?,
            Err(_) => Ok(Vec::new()),
        };
        plan.timings.attach_us = t0.elapsed().as_secs_f64() * 1e6;
        if expired() {
            return timed_out(plan);
        }
        let (start, goal) = match (start, goal) {
            (Ok(s), Ok(g)) => (s, g),
            (Err(status), _) | (_, Err(status)) => {
                plan.status = status;
                return Ok(plan);
            }
        };
        let mut goal_cost = vec![f64::INFINITY; n];
        for &(g, w) in &goal {
            goal_cost[g] = goal_cost[g].min(w);
        }

        let eager_ok = if self.mode == Validation::Eager {
            let t = Instant::now();
            let graph = roadmap.graph();
            let edges: Vec<(usize, usize)> = (0..n)
                .flat_map(|u| graph.neighbors(u).iter().map(move |&v| (u, v as usize)))
                .filter(|&(u, v)| u < v && self.statuses[u].is_free() && self.statuses[v].is_free())
                .collect();
            let results: Vec<Result<bool, PlanError>> =
                edges.par_iter().map(|&(u, v)| self.validator.is_safe(roadmap, self.obstacles, u, v)).collect();
            for (&(u, v), r) in edges.iter().zip(results) {
                let safe = r?;
                plan.edges_validated += 1;
                plan.edges_rejected += usize::from(!safe);
                cache.insert(u, v, safe);
            }
            // Mirror into both directions' slots.
            let mut ok = vec![false; graph.slot_arrays().0.len()];
            for u in 0..n {
                let first = graph.edge_slots(u).start;
                for (idx, &v) in graph.neighbors(u).iter().enumerate() {
                    ok[first + idx] = cache.get(u, v as usize) == Some(true);
                }
            }
            plan.timings.validate_us += t.elapsed().as_secs_f64() * 1e6;
            Some(ok)
        } else {
            None
        };

        // Lazy rounds keep their search (see `crate::search::incremental`): after a
        // refusal only the part of the shortest-path tree below the refused edges is
        // searched again; the answers are those of a from-scratch Dijkstra per round.
        let mut search = match &eager_ok {
            Some(_) => None,
            None => {
                let graph = roadmap.graph();
                let mut s = match self.landmarks.filter(|l| l.fits(graph)) {
                    Some(table) => {
                        plan.guided = true;
                        IncrementalSearch::with_bound(graph, &start, goal_cost.clone(), table.towards(&goal))
                    }
                    None => IncrementalSearch::new(graph, &start, goal_cost.clone()),
                };
                for (&(a, b), &safe) in &cache.known {
                    if !safe {
                        s.refuse(roadmap.graph(), a as usize, b as usize);
                    }
                }
                Some(s)
            }
        };
        let free = |v: usize| self.statuses[v].is_free();
        loop {
            if expired() {
                return timed_out(plan);
            }
            let t = Instant::now();
            let found = match (&eager_ok, &mut search) {
                (Some(ok), _) => shortest_to_goal(roadmap.graph(), &start, &goal_cost, free, |_, slot, _| ok[slot]),
                (None, Some(s)) => {
                    let screen = |u: usize, v: usize| self.validator.refuses_cheaply(roadmap, self.obstacles, u, v);
                    let found = s.search_screened(roadmap.graph(), free, screen);
                    plan.edges_screened = s.stats().screened;
                    plan.nodes_settled = s.stats().settled;
                    found
                }
                (None, None) => None,
            };
            plan.searches += 1;
            plan.timings.search_us += t.elapsed().as_secs_f64() * 1e6;
            let Some((path, cost)) = found else {
                plan.status = PlanStatus::NoPath;
                return Ok(plan);
            };
            if eager_ok.is_some() {
                return Ok(found_plan(plan, path, cost));
            }
            // Every edge of the candidate path not yet known is validated (in parallel):
            // one search then learns all of the path's invalid edges, not just the first.
            let t = Instant::now();
            let unknown: Vec<(usize, usize)> =
                path.windows(2).map(|e| (e[0], e[1])).filter(|&(u, v)| cache.get(u, v).is_none()).collect();
            let results: Vec<Result<bool, PlanError>> =
                unknown.par_iter().map(|&(u, v)| self.validator.is_safe(roadmap, self.obstacles, u, v)).collect();
            for (&(u, v), safe) in unknown.iter().zip(results) {
                let safe = safe?;
                plan.edges_validated += 1;
                plan.edges_rejected += usize::from(!safe);
                cache.insert(u, v, safe);
                if !safe {
                    if let Some(s) = &mut search {
                        s.refuse(roadmap.graph(), u, v);
                    }
                }
            }
            let all_ok = path.windows(2).all(|e| cache.get(e[0], e[1]) == Some(true));
            plan.timings.validate_us += t.elapsed().as_secs_f64() * 1e6;
            if all_ok {
                return Ok(found_plan(plan, path, cost));
            }
        }
    }

    /// The usable `(node, weight)` attachments of a terminal, or the failure status.
    fn terminal(
        &self,
        t: &Terminal,
        end: Endpoint,
        attach_ok: &dyn Fn(Endpoint, usize) -> bool,
        plan: &mut Plan,
    ) -> Result<Result<Vec<(usize, f64)>, PlanStatus>, PlanError> {
        let n = self.roadmap.len();
        let (in_collision, not_attached) = match end {
            Endpoint::Start => (PlanStatus::StartInCollision, PlanStatus::StartNotAttached),
            Endpoint::Goal => (PlanStatus::GoalInCollision, PlanStatus::GoalNotAttached),
        };
        match t {
            Terminal::Node(i) => {
                if *i >= n {
                    return Err(PlanError::NodeOutOfRange { node: *i, len: n });
                }
                if self.statuses[*i].is_free() {
                    Ok(Ok(vec![(*i, 0.0)]))
                } else {
                    Ok(Err(in_collision))
                }
            }
            Terminal::Attached { attach, masks } => {
                if let Some(m) = masks {
                    super::validity::check_masks(self.roadmap, m)?;
                    if masks_collide(m, self.obstacles) {
                        return Ok(Err(in_collision));
                    }
                }
                let mut out = Vec::with_capacity(attach.len());
                for &(node, w) in attach {
                    if node >= n {
                        return Err(PlanError::NodeOutOfRange { node, len: n });
                    }
                    if !(w.is_finite() && w >= 0.0) {
                        return Err(PlanError::Weight { node, weight: w });
                    }
                    if !self.statuses[node].is_free() {
                        continue;
                    }
                    plan.attachments_checked += 1;
                    if attach_ok(end, node) {
                        out.push((node, f64::from(w)));
                    } else {
                        plan.attachments_rejected += 1;
                    }
                }
                if out.is_empty() {
                    Ok(Err(not_attached))
                } else {
                    Ok(Ok(out))
                }
            }
        }
    }
}

fn found_plan(mut plan: Plan, path: Vec<usize>, cost: f64) -> Plan {
    plan.status = PlanStatus::Found;
    plan.path = path;
    plan.cost = cost;
    plan
}

impl PoseImage {
    /// The pose as a query end: attached to [`near`](Self::near), its masks checked
    /// against the obstacles by the planner.
    #[must_use]
    pub fn terminal(&self) -> Terminal {
        Terminal::Attached { attach: self.near.clone(), masks: Some(self.masks.clone()) }
    }
}

impl Planner<'_> {
    /// Plans from the image `start` to the image `goal`: both checked against the
    /// obstacles, their attachment edges checked by the planner's validator
    /// ([`MotionValidator::pose_edge_is_safe`](super::MotionValidator::pose_edge_is_safe)), then the search of
    /// [`plan_cached`](Self::plan_cached). An attachment edge the validator cannot check
    /// (e.g. the pose does not fit the roadmap) is an error, not a rejected edge.
    pub fn plan_poses(&self, start: &PoseImage, goal: &PoseImage, cache: &mut EdgeCache) -> Result<Plan, PlanError> {
        self.plan_poses_until(start, goal, cache, None)
    }

    /// [`plan_poses`](Self::plan_poses) with a deadline: past it, the plan's status is
    /// [`PlanStatus::Timeout`](super::PlanStatus::Timeout).
    pub fn plan_poses_until(
        &self,
        start: &PoseImage,
        goal: &PoseImage,
        cache: &mut EdgeCache,
        deadline: Option<std::time::Instant>,
    ) -> Result<Plan, PlanError> {
        let failure: std::sync::Mutex<Option<PlanError>> = std::sync::Mutex::new(None);
        let attach_ok = |end: Endpoint, node: usize| {
            let pose = match end {
                Endpoint::Start => start,
                Endpoint::Goal => goal,
            };
            match self.validator.pose_edge_is_safe(self.roadmap, self.obstacles, pose, node) {
                Ok(safe) => safe,
                Err(e) => {
                    if let Ok(mut slot) = failure.lock() {
                        slot.get_or_insert(e);
                    }
                    false
                }
            }
        };
        let query = Query { start: start.terminal(), goal: goal.terminal() };
        let plan = self.plan_until(&query, &attach_ok, cache, deadline)?;
        match failure.into_inner().ok().flatten() {
            Some(e) => Err(e),
            None => Ok(plan),
        }
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BinaryHeap;

    use super::*;
    use crate::features::{FeatureMatrix, Metric};
    use crate::knn::{exact_l2, ExactOptions};
    use crate::plan::{check_nodes, FnValidator};
    use crate::preprocess::{PreprocessConfig, ProcessedFrameSet, ProcessedView};
    use crate::roadmap::{BuildOptions, Node, RoadmapBuilder, ViewStore};
    use crate::search::incremental::tests::Rng;
    use crate::search::HeapEntry as Entry;
    use crate::{JointState, RgbImage};

    /// A roadmap of one 8×8 view whose node `i` is the single pixel `i mod 64`, with the
    /// exact k-NN graph of `x`.
    fn roadmap(x: FeatureMatrix, k: usize) -> Roadmap {
        let frame = |t: i64, px: u32| {
            let mask = BitMask::from_fn(8, 8, |x, y| y * 8 + x == px);
            ProcessedFrameSet {
                time_ns: t,
                views: vec![ProcessedView {
                    camera: "cam".into(),
                    stamp_ns: t,
                    foreground: RgbImage::new(8, 8),
                    mask,
                    links: Vec::new(),
                    tracked_points: None,
                }],
                joints: Some(JointState { names: vec!["j".into()], positions: vec![t as f64] }),
            }
        };
        let n = x.n;
        let options = BuildOptions { metric: Metric::Joint, k: 1, ..BuildOptions::default() };
        let mut b = RoadmapBuilder::new(options, PreprocessConfig::default()).unwrap();
        b.push(&[frame(0, 0), frame(1, 1)]).unwrap();
        let r = b.finish("test", "test", Default::default()).unwrap().0;
        let mut store = ViewStore::new(8, 8);
        for i in 0..n {
            let f = frame(i as i64, (i % 64) as u32);
            store.push(&f.views[0].foreground, &f.views[0].mask).unwrap();
        }
        let mut r = r.into_parts();
        r.graph = exact_l2(&x, k, &ExactOptions::default()).unwrap();
        r.nodes = (0..n as i64).map(|t| Node { time_ns: t, joints: None }).collect();
        r.joint_names = Vec::new();
        r.views = vec![store];
        r.tracked = None;
        r.features = x;
        r.params.k = k;
        Roadmap::from_parts(r).unwrap()
    }

    /// The lazy planner without the incremental search: Dijkstra from scratch every
    /// round (edge costs floored as every search floors them). Returns `(status, path, cost, validated,
    /// rejected, searches)`.
    fn reference(
        p: &Planner<'_>,
        start: &[(usize, f64)],
        goal_cost: &[f64],
        cache: &mut EdgeCache,
    ) -> (PlanStatus, Vec<usize>, f64, usize, usize, usize) {
        let graph = p.roadmap.graph();
        let n = graph.len();
        let dijkstra = |cache: &EdgeCache| -> Option<(Vec<usize>, f64)> {
            let mut dist = vec![f64::INFINITY; n];
            let mut prev = vec![u32::MAX; n];
            let mut heap = BinaryHeap::new();
            for &(s, w) in start {
                if w < dist[s] {
                    dist[s] = w;
                    heap.push(Entry { dist: w, node: s as u32 });
                }
            }
            let mut best = (f64::INFINITY, usize::MAX);
            while let Some(Entry { dist: d, node }) = heap.pop() {
                if d >= best.0 {
                    break;
                }
                let u = node as usize;
                if d > dist[u] {
                    continue;
                }
                let total = d + goal_cost[u];
                if total < best.0 {
                    best = (total, u);
                }
                for (v, w) in graph.edges_of(u) {
                    let vu = v as usize;
                    if !p.statuses[vu].is_free() || cache.get(u, vu) == Some(false) {
                        continue;
                    }
                    // The searches' cost of an edge: its weight, at least the floor.
                    let nd = d + crate::search::edge_cost(w);
                    if nd < dist[vu] {
                        dist[vu] = nd;
                        prev[vu] = node;
                        heap.push(Entry { dist: nd, node: v });
                    }
                }
            }
            if best.1 == usize::MAX {
                return None;
            }
            let mut path = vec![best.1];
            let mut at = best.1;
            while prev[at] != u32::MAX {
                at = prev[at] as usize;
                path.push(at);
            }
            path.reverse();
            Some((path, best.0))
        };
        let (mut validated, mut rejected, mut searches) = (0, 0, 0);
        loop {
            searches += 1;
            let Some((path, cost)) = dijkstra(cache) else {
                return (PlanStatus::NoPath, Vec::new(), 0.0, validated, rejected, searches);
            };
            for e in path.windows(2) {
                if cache.get(e[0], e[1]).is_none() {
                    let safe = p.validator.is_safe(p.roadmap, p.obstacles, e[0], e[1]).unwrap();
                    validated += 1;
                    rejected += usize::from(!safe);
                    cache.insert(e[0], e[1], safe);
                }
            }
            if path.windows(2).all(|e| cache.get(e[0], e[1]) == Some(true)) {
                return (PlanStatus::Found, path, cost, validated, rejected, searches);
            }
        }
    }

    fn yes(_: Endpoint, _: usize) -> bool {
        true
    }

    /// The lazy planner against the old from-scratch planner on random roadmaps
    /// (points anywhere, on a grid with equal costs, and with duplicates), random
    /// colliding nodes, a validator refusing about a third of the edges, and a cache
    /// shared by consecutive queries: the same status, path, cost and counts.
    #[test]
    fn lazy_plans_equal_the_from_scratch_planner() {
        let mut rng = Rng(0x0bad_cafe);
        let (mut found, mut detours) = (0, 0);
        for trial in 0..60 {
            let n = 150 + rng.below(250);
            let pts: Vec<f32> = match trial % 3 {
                0 => (0..2 * n).map(|_| rng.below(1 << 20) as f32 / 4096.0).collect(),
                1 => (0..n).flat_map(|i| [(i % 20) as f32, (i / 20) as f32]).collect(),
                _ => (0..2 * n).map(|i| ((i / 2 % (n / 2)) * 7 % 101 + i % 2 * 13) as f32).collect(),
            };
            let r = roadmap(FeatureMatrix::new(n, 2, pts).unwrap(), 3 + rng.below(5));
            let o = ObstacleSet::for_roadmap(&r, vec![BitMask::from_fn(8, 8, |x, y| (x + 3 * y) % 9 == 0)]).unwrap();
            let statuses = check_nodes(&r, &o).unwrap();
            let seed = rng.next();
            let v = FnValidator::new("hash", move |a, b| {
                let (a, b) = (a.min(b) as u64, a.max(b) as u64);
                !(a.wrapping_mul(0x9e37_79b9).wrapping_add(b.wrapping_mul(0x85eb_ca6b)) ^ seed).is_multiple_of(3)
            });
            let planner = Planner::lazy(&r, &statuses, &o, &v);
            let (mut cache, mut old_cache) = (EdgeCache::new(), EdgeCache::new());
            for query in 0..6 {
                let attach = |rng: &mut Rng| -> Vec<(usize, f32)> {
                    (0..1 + rng.below(4)).map(|_| (rng.below(n), rng.below(4) as f32 * 0.5)).collect()
                };
                let q = if query % 3 == 0 {
                    Query { start: Terminal::Node(rng.below(n)), goal: Terminal::Node(rng.below(n)) }
                } else {
                    Query { start: Terminal::attached(attach(&mut rng)), goal: Terminal::attached(attach(&mut rng)) }
                };
                let got = planner.plan_cached(&q, &yes, &mut cache).unwrap();
                // The reference gets the same usable attachments.
                let mut scratch = Plan::status(PlanStatus::Found);
                let start = planner.terminal(&q.start, Endpoint::Start, &yes, &mut scratch).unwrap();
                let goal = planner.terminal(&q.goal, Endpoint::Goal, &yes, &mut scratch).unwrap();
                let (Ok(start), Ok(goal)) = (start, goal) else {
                    assert_ne!(got.status, PlanStatus::Found, "trial {trial} query {query}");
                    continue;
                };
                let mut goal_cost = vec![f64::INFINITY; n];
                for &(g, w) in &goal {
                    goal_cost[g] = goal_cost[g].min(w);
                }
                let want = reference(&planner, &start, &goal_cost, &mut old_cache);
                let have =
                    (got.status, got.path.clone(), got.cost, got.edges_validated, got.edges_rejected, got.searches);
                assert_eq!(have, want, "trial {trial} query {query}");
                found += usize::from(got.status == PlanStatus::Found);
                detours += usize::from(got.edges_rejected > 0);
            }
            assert_eq!(cache, old_cache, "trial {trial}");
        }
        assert!(found > 150 && detours > 100, "{found} found, {detours} with refused edges");
    }
}
