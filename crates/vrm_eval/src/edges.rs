//! The paper's edge experiment (its §VI): a roadmap of simulated images, the scenario's
//! obstacles applied (colliding nodes pruned by mask overlap), then every edge between
//! free nodes judged by each local planner and by the gold standard (joint-space
//! interpolation at 1° on the true geometry). Shared by [`table3`](crate::table3) and
//! [`density`](crate::density).

use std::collections::BTreeMap;
use std::time::Instant;

use rayon::prelude::*;
use vrm_core::features::Metric;
use vrm_core::plan::{
    validator_by_name, Jnst, JointLimitGuard, MotionValidator, SweepOptions, ViewVeto, VisualItp, VALIDATOR_NAMES,
};
use vrm_core::roadmap::BuildOptions;
use vrm_pipeline::{elapsed_ms, PlanState, ServiceOptions, SweepSettings};
use vrm_sim::Simulator;

use crate::gold::{fraction, limited_joints, node_joints, Gold, GOLD_STEP};
use crate::{source, EvalError, Progress};

/// The local planners the edge experiment knows beyond the registry's
/// ([`LOCAL_PLANNERS`](vrm_core::plan::LOCAL_PLANNERS)), with what each checks: visual ITP
/// with its other vetoes across views ([`ViewVeto`]), to measure the veto, and the gold
/// standard.
pub const VARIANTS: [(&str, &str); 3] = [
    (
        "vitp-each-view",
        "visual ITP without the veto across views: a link one view cannot bound makes only that view's sweep \
         the whole image",
    ),
    (
        "vitp-veto-all",
        "visual ITP vetoing for any reason: any link any view cannot bound makes every view's sweep the whole image",
    ),
    (crate::gold::GOLD, crate::gold::GOLD_SUMMARY),
];

/// Every local planner the edge experiment knows: the registry's, then [`VARIANTS`].
pub fn planner_names() -> Vec<&'static str> {
    VALIDATOR_NAMES.iter().copied().chain(VARIANTS.iter().map(|(name, _)| *name)).collect()
}

/// Checks local planner names.
pub fn check_planners(names: &[String]) -> Result<(), EvalError> {
    crate::error::ensure(!names.is_empty(), "local_planners", "no local planner given")?;
    let known = planner_names();
    for name in names {
        if !known.contains(&name.as_str()) {
            return Err(EvalError::UnknownPlanner { name: name.clone(), known: known.join(", ") });
        }
    }
    Ok(())
}

/// What one local planner left of the edges between free nodes.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PlannerTally {
    /// The local planner.
    pub local_planner: String,
    /// Edges between free nodes it passed (the edges that remain after pruning).
    pub passed: usize,
    /// Of those, the ones the gold standard finds unsafe: bad edges left.
    pub unsafe_passed: usize,
    /// Edges the gold standard finds safe that it rejected.
    pub safe_rejected: usize,
    /// `unsafe_passed / passed` (0 when nothing passed): the paper's Table III cell.
    pub unsafe_fraction: f64,
    /// `unsafe_passed / candidate_edges` (0 without candidates).
    pub unsafe_of_candidates: f64,
    /// Time to judge every candidate edge, milliseconds.
    pub judge_ms: f64,
}

/// One roadmap (one metric, one sample count, one seed) and what each planner left.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct GraphTally {
    /// The metric.
    pub metric: String,
    /// Roadmap nodes.
    pub nodes: usize,
    /// Seed of the roadmap's frames.
    pub seed: u64,
    /// Undirected graph edges.
    pub edges: usize,
    /// Nodes whose images overlap the obstacles in every view (pruned).
    pub colliding_nodes: usize,
    /// Nodes called free by the images that collide in truth (the Visual Collision
    /// Theorem says 0).
    pub missed_collisions: usize,
    /// Edges whose two endpoints are free: what the local planners judge.
    pub candidate_edges: usize,
    /// Of those, the ones the gold standard finds unsafe.
    pub unsafe_candidates: usize,
    /// Per local planner.
    pub planners: Vec<PlannerTally>,
    /// Time per stage, milliseconds.
    pub timings_ms: BTreeMap<String, f64>,
}

impl GraphTally {
    /// The tally of `planner`, if it was run.
    pub fn planner(&self, name: &str) -> Option<&PlannerTally> {
        self.planners.iter().find(|p| p.local_planner == name)
    }
}

/// Builds the roadmap of `samples` frames of `sim` (stream `seed`) under `metric`,
/// applies the scenario's obstacles, and judges every edge between free nodes with each
/// of `planners` and the gold standard.
#[allow(clippy::too_many_arguments)]
pub fn tally(
    progress: &dyn Progress,
    sim: &Simulator,
    samples: usize,
    seed: u64,
    metric: Metric,
    k: usize,
    planners: &[String],
    sweep: SweepSettings,
) -> Result<GraphTally, EvalError> {
    let mut timings = BTreeMap::new();
    let started = Instant::now();
    let options = BuildOptions { metric, k, ..BuildOptions::default() };
    let roadmap = source::roadmap(progress, sim, samples, seed, options)?;
    timings.insert("roadmap".to_owned(), elapsed_ms(started));

    let started = Instant::now();
    let limited_joints = limited_joints(sim);
    let service_options =
        ServiceOptions { sweep, limited_joints: limited_joints.clone(), k, ..ServiceOptions::default() };
    let mut state = PlanState::new(roadmap, service_options)?;
    let masks = state.obstacle_masks(&source::obstacle_scene(sim), "the scenario's obstacle images")?;
    state.set_obstacle_masks(masks)?;
    timings.insert("obstacles".to_owned(), elapsed_ms(started));
    let roadmap = state.roadmap();
    let checker = state.checker();
    let joints = node_joints(roadmap)?;

    let truth: Vec<bool> = joints.par_iter().map(|q| sim.collides(q)).collect();
    let missed = (0..roadmap.len()).filter(|&i| checker.is_free(i) && truth[i]).count();
    let candidates: Vec<(usize, usize)> = roadmap
        .graph()
        .edges()
        .map(|(u, v, _)| (u as usize, v as usize))
        .filter(|&(u, v)| checker.is_free(u) && checker.is_free(v))
        .collect();

    let started = Instant::now();
    let gold: Vec<bool> =
        candidates.par_iter().map(|&(u, v)| sim.edge_is_safe(joints[u], joints[v], GOLD_STEP)).collect();
    timings.insert("gold_standard".to_owned(), elapsed_ms(started));
    let unsafe_candidates = gold.iter().filter(|&&safe| !safe).count();

    let limited: Vec<bool> = roadmap.joint_names().iter().map(|n| limited_joints.contains(n)).collect();
    let mut tallies = Vec::with_capacity(planners.len());
    for name in planners {
        let started = Instant::now();
        let passed = judge(&state, sim, name, &limited, &candidates)?;
        let judge_ms = elapsed_ms(started);
        let passed_count = passed.iter().filter(|&&p| p).count();
        let unsafe_passed = passed.iter().zip(&gold).filter(|&(&p, &safe)| p && !safe).count();
        let safe_rejected = passed.iter().zip(&gold).filter(|&(&p, &safe)| !p && safe).count();
        tallies.push(PlannerTally {
            local_planner: name.clone(),
            passed: passed_count,
            unsafe_passed,
            safe_rejected,
            unsafe_fraction: fraction(unsafe_passed, passed_count),
            unsafe_of_candidates: fraction(unsafe_passed, candidates.len()),
            judge_ms,
        });
    }
    Ok(GraphTally {
        metric: metric.to_string(),
        nodes: roadmap.len(),
        seed,
        edges: roadmap.graph().edge_count(),
        colliding_nodes: roadmap.len() - checker.free_count(),
        missed_collisions: missed,
        candidate_edges: candidates.len(),
        unsafe_candidates,
        planners: tallies,
        timings_ms: timings,
    })
}

/// Which of `edges` the local planner `name` passes, judged in parallel.
fn judge(
    state: &PlanState,
    sim: &Simulator,
    name: &str,
    limited: &[bool],
    edges: &[(usize, usize)],
) -> Result<Vec<bool>, EvalError> {
    let roadmap = state.roadmap();
    let sweep: SweepOptions = state.sweep();
    let image: Box<dyn MotionValidator + '_> =
        match name {
            crate::gold::GOLD => Box::new(Gold { sim }),
            // JNST's features once per node, not once per edge end.
            "jnst" => Box::new(Jnst::precompute(roadmap, sweep.jnst_radius).map_err(|source| EvalError::Planner {
                planner: name.into(),
                edge: None,
                source: Box::new(source),
            })?),
            // Visual ITP's link shapes likewise (and its veto across views, by name).
            "vitp" | "vitp-each-view" | "vitp-veto-all" => {
                let veto = match name {
                    "vitp-each-view" => ViewVeto::Off,
                    "vitp-veto-all" => ViewVeto::Unbounded,
                    _ => ViewVeto::default(),
                };
                Box::new(VisualItp::for_sweep(&sweep).with_veto(veto).precompute(roadmap).map_err(|source| {
                    EvalError::Planner { planner: name.into(), edge: None, source: Box::new(source) }
                })?)
            }
            other => validator_by_name(other, sweep)
                .ok_or_else(|| EvalError::UnknownPlanner { name: other.into(), known: planner_names().join(", ") })?,
        };
    let guarded;
    let validator: &dyn MotionValidator = if name != crate::gold::GOLD && limited.iter().any(|&l| l) {
        guarded = JointLimitGuard::new(image.as_ref(), limited.to_vec());
        &guarded
    } else {
        image.as_ref()
    };
    let obstacles = state.checker().obstacles();
    edges
        .par_iter()
        .map(|&(u, v)| {
            validator.is_safe(roadmap, obstacles, u, v).map_err(|source| EvalError::Planner {
                planner: name.into(),
                edge: Some((u, v)),
                source: Box::new(source),
            })
        })
        .collect()
}
