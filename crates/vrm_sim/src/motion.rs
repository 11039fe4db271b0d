//! How a recording's poses follow one another: independent random poses, or the frames of
//! a continuous motion, as a video of the robot moving is (the paper builds its real
//! robots' roadmaps from such videos).
//!
//! A video ([`MotionSpec::Video`]) moves in straight joint-space segments between poses
//! drawn as [`crate::Simulator::sample_configuration`] draws them, every joint arriving at
//! once (a joint-interpolated move): the segment takes as many frames as its largest joint
//! change needs at `joint_step_deg` per frame (`linear_step_m` for prismatic joints), so no
//! joint moves more than that between two frames, and fully rotating joints go the short
//! way round. The robot may hold each pose it reaches for `pause_frames` frames, and with
//! `program_poses = N` it cycles through N poses again and again, as a robot running a
//! program does. For a CRS A465 kept above its floor, a segment that would take a link
//! below the floor is not taken (another pose is drawn; a program's closing segment, back to
//! its first pose, is not checked). The stamps are the scenario's
//! `frame_interval_ms` apart ([`crate::Simulator::frame_time_ns`]).
//!
//! ```toml
//! [motion]
//! kind = "video"           # random (default) | video
//! joint_step_deg = 4.0     # largest revolute joint change between frames (default 4)
//! linear_step_m = 0.02     # the same for prismatic joints (default 0.02)
//! pause_frames = 0         # frames held at each pose reached (default 0)
//! program_poses = 0        # 0: a new random pose each time; N: cycle through N poses
//! ```

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::math::wrap_angle;
use crate::robot::JointKind;
use crate::sim::Simulator;

/// How the recording's poses follow one another (see the [module docs](self)).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MotionSpec {
    /// Independent poses, each drawn uniformly within the joint limits.
    #[default]
    Random,
    /// Frames along a continuous motion between random poses.
    Video {
        /// Largest change of a revolute joint between two frames, degrees.
        #[serde(default = "default_joint_step_deg")]
        joint_step_deg: f64,
        /// Largest change of a prismatic joint between two frames, metres.
        #[serde(default = "default_linear_step_m")]
        linear_step_m: f64,
        /// Frames the robot holds each pose it reaches.
        #[serde(default)]
        pause_frames: usize,
        /// 0: each pose is a new random one; N: the motion cycles through N poses.
        #[serde(default)]
        program_poses: usize,
    },
}

/// The default largest joint change between video frames, degrees.
pub const DEFAULT_JOINT_STEP_DEG: f64 = 4.0;

fn default_joint_step_deg() -> f64 {
    DEFAULT_JOINT_STEP_DEG
}
fn default_linear_step_m() -> f64 {
    0.02
}

impl MotionSpec {
    /// A video at `joint_step_deg` per frame, the other fields at their defaults.
    #[must_use]
    pub fn video(joint_step_deg: f64) -> Self {
        Self::Video { joint_step_deg, linear_step_m: default_linear_step_m(), pause_frames: 0, program_poses: 0 }
    }

    /// True for [`MotionSpec::Video`].
    #[must_use]
    pub fn is_video(&self) -> bool {
        matches!(self, Self::Video { .. })
    }

    /// The field that is out of range and why, if one is.
    pub(crate) fn check(&self) -> Result<(), (&'static str, String)> {
        if let Self::Video { joint_step_deg, linear_step_m, .. } = *self {
            if !(joint_step_deg.is_finite() && joint_step_deg > 0.0) {
                return Err(("motion.joint_step_deg", format!("must be positive, got {joint_step_deg}")));
            }
            if !(linear_step_m.is_finite() && linear_step_m > 0.0) {
                return Err(("motion.linear_step_m", format!("must be positive, got {linear_step_m}")));
            }
        }
        Ok(())
    }
}

/// Draws at most this many poses for a segment the floor rule refuses before taking the
/// last one anyway (a robot kept above its floor always has some pose it can reach).
const SEGMENT_ATTEMPTS: usize = 1000;

/// The pose of each frame in turn, for [`MotionSpec`] (the state of a video between frames).
#[derive(Clone, Debug)]
pub(crate) struct Trajectory {
    spec: MotionSpec,
    /// The last pose returned.
    current: Option<Vec<f64>>,
    /// The segment being travelled: its start, its end, frames done and frames in all.
    segment: Option<(Vec<f64>, Vec<f64>, usize, usize)>,
    /// Frames still to hold the current pose.
    hold: usize,
    /// A program's poses and the next one to go to.
    program: Vec<Vec<f64>>,
    next_pose: usize,
}

impl Trajectory {
    pub(crate) fn new(spec: MotionSpec) -> Self {
        Self { spec, current: None, segment: None, hold: 0, program: Vec::new(), next_pose: 0 }
    }

    /// The next frame's pose.
    pub(crate) fn next_pose(&mut self, sim: &Simulator, rng: &mut impl Rng) -> Vec<f64> {
        let MotionSpec::Video { pause_frames, program_poses, .. } = self.spec else {
            return sim.sample_configuration(rng);
        };
        let Some(current) = self.current.clone() else {
            let first =
                if program_poses > 0 { self.program_pose(sim, rng, None) } else { sim.sample_configuration(rng) };
            self.current = Some(first.clone());
            return first;
        };
        if self.hold > 0 {
            self.hold -= 1;
            return current;
        }
        if self.segment.is_none() {
            let end = if program_poses > 0 {
                self.program_pose(sim, rng, Some(&current))
            } else {
                self.reachable_pose(sim, rng, &current)
            };
            let frames = self.frames_between(sim, &current, &end);
            self.segment = Some((current.clone(), end, 0, frames));
        }
        let (pose, arrived) = match &mut self.segment {
            Some((start, end, done, frames)) => {
                *done += 1;
                let arrived = *done >= *frames;
                (if arrived { end.clone() } else { between(sim, start, end, *done, *frames) }, arrived)
            }
            None => return current,
        };
        if arrived {
            self.segment = None;
            self.hold = pause_frames;
        }
        self.current = Some(pose.clone());
        pose
    }

    /// The next pose of the program (drawn the first time round, reachable from the one
    /// before it), then the program again.
    fn program_pose(&mut self, sim: &Simulator, rng: &mut impl Rng, from: Option<&[f64]>) -> Vec<f64> {
        let MotionSpec::Video { program_poses, .. } = self.spec else {
            return sim.sample_configuration(rng);
        };
        if self.program.len() < program_poses {
            let pose = match from {
                Some(from) => self.reachable_pose(sim, rng, from),
                None => sim.sample_configuration(rng),
            };
            self.program.push(pose);
        }
        let pose = self.program[self.next_pose % self.program.len()].clone();
        self.next_pose = (self.next_pose + 1) % program_poses.max(1);
        pose
    }

    /// A random pose whose segment from `from` keeps the robot above its floor.
    fn reachable_pose(&self, sim: &Simulator, rng: &mut impl Rng, from: &[f64]) -> Vec<f64> {
        let mut pose = sim.sample_configuration(rng);
        for _ in 1..SEGMENT_ATTEMPTS {
            let frames = self.frames_between(sim, from, &pose);
            if (1..frames).all(|k| sim.robot().above_floor(&between(sim, from, &pose, k, frames))) {
                break;
            }
            pose = sim.sample_configuration(rng);
        }
        pose
    }

    /// Frames a segment from `a` to `b` takes: the largest joint change over its step,
    /// rounded up (at least 1).
    fn frames_between(&self, sim: &Simulator, a: &[f64], b: &[f64]) -> usize {
        let MotionSpec::Video { joint_step_deg, linear_step_m, .. } = self.spec else {
            return 1;
        };
        let steps = sim
            .joints()
            .iter()
            .zip(a.iter().zip(b))
            .map(|(j, (&x, &y))| {
                let (change, step) = match j.kind {
                    JointKind::Continuous => (wrap_angle(y - x).abs(), joint_step_deg.to_radians()),
                    JointKind::Revolute { .. } => ((y - x).abs(), joint_step_deg.to_radians()),
                    JointKind::Prismatic { .. } => ((y - x).abs(), linear_step_m),
                };
                (change / step).ceil()
            })
            .fold(1.0f64, f64::max);
        steps as usize
    }
}

/// The pose `k / frames` of the way from `a` to `b`, fully rotating joints in `[-π, π)`.
fn between(sim: &Simulator, a: &[f64], b: &[f64], k: usize, frames: usize) -> Vec<f64> {
    let t = k as f64 / frames.max(1) as f64;
    sim.joints()
        .iter()
        .zip(a.iter().zip(b))
        .map(|(j, (&x, &y))| match j.kind {
            JointKind::Continuous => wrap_angle(j.kind.interpolate(x, y, t)),
            _ => j.kind.interpolate(x, y, t),
        })
        .collect()
}
