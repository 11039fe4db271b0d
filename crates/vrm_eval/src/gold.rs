//! The simulator's ground truth as the evaluation uses it: the gold standard as a local
//! planner, free poses for queries, and the joints behind every roadmap node.

use vrm_core::plan::local::with_swept_buffers;
use vrm_core::plan::{check_node, edge_is_safe, MotionValidator, ObstacleSet, PlanError, PoseImage};
use vrm_core::roadmap::Roadmap;
use vrm_core::BitMask;
use vrm_sim::{JointKind, Simulator};

use crate::EvalError;

/// The gold standard's name as a local planner.
pub const GOLD: &str = "gold";

/// What the gold standard checks, for help texts.
pub const GOLD_SUMMARY: &str =
    "the gold standard on the nodes' recorded joints: joint-space interpolation at 1° on the true geometry";

/// The gold-standard step, radians (the paper's 1°).
pub const GOLD_STEP: f64 = 0.017_453_292_519_943_295;

/// The simulator's gold standard as a local planner: an edge is safe when every pose
/// interpolated in joint space at 1° between the two nodes' recorded joints is free
/// (attachment edges: from the pose's recorded joints).
pub struct Gold<'a> {
    /// The simulator whose true geometry judges.
    pub sim: &'a Simulator,
}

impl MotionValidator for Gold<'_> {
    fn name(&self) -> &str {
        GOLD
    }

    fn swept(&self, _roadmap: &Roadmap, _u: usize, _v: usize, _out: &mut [BitMask]) -> Result<(), PlanError> {
        Err(PlanError::NoSweptImage { validator: GOLD.into() })
    }

    fn is_safe(&self, roadmap: &Roadmap, _obstacles: &ObstacleSet, u: usize, v: usize) -> Result<bool, PlanError> {
        check_node(roadmap, u)?;
        check_node(roadmap, v)?;
        let missing = PlanError::Missing { validator: GOLD, what: "joint states" };
        match (&roadmap.nodes()[u].joints, &roadmap.nodes()[v].joints) {
            (Some(a), Some(b)) => Ok(self.sim.edge_is_safe(a, b, GOLD_STEP)),
            _ => Err(missing),
        }
    }

    fn pose_edge_is_safe(
        &self,
        roadmap: &Roadmap,
        obstacles: &ObstacleSet,
        pose: &PoseImage,
        node: usize,
    ) -> Result<bool, PlanError> {
        check_node(roadmap, node)?;
        match (&pose.joints, &roadmap.nodes()[node].joints) {
            (Some(a), Some(b)) => Ok(self.sim.edge_is_safe(a, b, GOLD_STEP)),
            // Without joints, the superimposition of the two images, in this thread's
            // buffers (as the trait's default does).
            _ => with_swept_buffers(roadmap, |out| {
                self.swept_to_pose(roadmap, pose, node, out)?;
                Ok(edge_is_safe(out, obstacles))
            }),
        }
    }
}

/// `count` configurations that are free in truth and above the floor, from a sample
/// stream derived from `seed` (so the pairs differ from the roadmap's frames).
pub fn free_poses(sim: &Simulator, count: usize, seed: u64) -> Result<Vec<Vec<f64>>, EvalError> {
    let draw = count.saturating_mul(200).max(1000);
    let poses: Vec<Vec<f64>> = sim
        .sample_configurations(draw, seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0x000e_7a19_a125)
        .into_iter()
        .filter(|q| !sim.collides(q) && sim.robot().above_floor(q))
        .take(count)
        .collect();
    if poses.len() != count {
        return Err(EvalError::FreePoses {
            scenario: sim.scenario().name.clone(),
            found: poses.len(),
            wanted: count,
            drawn: draw,
        });
    }
    Ok(poses)
}

/// The roadmap's nodes' joints, for experiments that need them all.
pub fn node_joints(roadmap: &Roadmap) -> Result<Vec<&[f64]>, EvalError> {
    roadmap
        .nodes()
        .iter()
        .enumerate()
        .map(|(node, n)| n.joints.as_deref().ok_or(EvalError::MissingJoints { node }))
        .collect()
}

/// The joints of `sim` that have limits (every joint but the continuous ones), by name:
/// what a URDF's limit tags would tell the image local planners.
pub fn limited_joints(sim: &Simulator) -> Vec<String> {
    sim.joints().iter().filter(|j| !matches!(j.kind, JointKind::Continuous)).map(|j| j.name.clone()).collect()
}

/// The joint-space length of the step `a` → `b` as the robot moves it (shortest way
/// round for fully rotating joints, straight for limited ones): the L2 norm of the
/// joints' travels.
pub fn joint_step(sim: &Simulator, a: &[f64], b: &[f64]) -> f64 {
    sim.joints().iter().zip(a.iter().zip(b)).map(|(j, (x, y))| j.kind.travel(*x, *y).powi(2)).sum::<f64>().sqrt()
}

/// `part / whole`, 0 when `whole` is 0.
pub(crate) fn fraction(part: usize, whole: usize) -> f64 {
    if whole == 0 {
        0.0
    } else {
        part as f64 / whole as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vrm_sim::Scenario;

    #[test]
    fn a_joint_step_goes_the_short_way_round_a_continuous_joint() {
        // planar2's joints rotate fully: from 170° to -170° is 20°, not 340°.
        let sim = Simulator::new(Scenario::builtin("planar2").unwrap()).unwrap();
        let (a, b) = (170f64.to_radians(), -170f64.to_radians());
        let step = joint_step(&sim, &[a, 0.0], &[b, 0.0]);
        assert!((step - 20f64.to_radians()).abs() < 1e-9, "{step}");
        // Two joints: the L2 norm of the travels, a 3-4-5 triangle.
        let step = joint_step(&sim, &[0.0, 0.0], &[0.3, 0.4]);
        assert!((step - 0.5).abs() < 1e-12, "{step}");
        assert!(limited_joints(&sim).is_empty());
    }

    #[test]
    fn free_poses_are_free_in_truth_and_deterministic() {
        let sim = Simulator::new(Scenario::builtin("planar3").unwrap()).unwrap();
        let poses = free_poses(&sim, 20, 7).unwrap();
        assert_eq!(poses.len(), 20);
        assert!(poses.iter().all(|q| !sim.collides(q)));
        assert_eq!(poses, free_poses(&sim, 20, 7).unwrap());
        assert_ne!(poses, free_poses(&sim, 20, 8).unwrap());
    }
}
