//! A found path as ROS 2 `trajectory_msgs/msg/JointTrajectory`, CDR (XCDR1 little endian with
//! the 4-byte encapsulation header, as ROS 2 and `zenoh-bridge-ros2dds` carry it), built on
//! [`vrm_mcap::cdr::CdrWriter`].
//!
//! ```text
//! std_msgs/Header header                 # stamp 0 (= start now), frame_id ""
//! string[] joint_names
//! JointTrajectoryPoint[] points
//!   float64[] positions                  # the path node's recorded joints
//!   float64[] velocities                 # empty
//!   float64[] accelerations              # empty
//!   float64[] effort                     # empty
//!   builtin_interfaces/Duration time_from_start   # int32 sec, uint32 nanosec
//! ```
//!
//! Timing ([`TrajectoryTiming`]): the path is a sequence of recorded poses, not a timed motion;
//! each segment takes the time its largest joint change needs at `max_joint_speed` (rad/s, or
//! m/s for prismatic joints), at least `min_segment_s`; the first point is at time 0.

use vrm_mcap::cdr::{CdrError, CdrReader, CdrWriter, Header, Time};

/// ROS 2 type name of the message.
pub const JOINT_TRAJECTORY_NAME: &str = "trajectory_msgs/msg/JointTrajectory";

/// The message definition in ROS 2 `.msg` form with its dependencies (as MCAP `ros2msg`
/// schemas carry it), for readers that decode dynamically.
pub const JOINT_TRAJECTORY_DEFINITION: &str = "std_msgs/Header header
string[] joint_names
JointTrajectoryPoint[] points
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: trajectory_msgs/JointTrajectoryPoint
float64[] positions
float64[] velocities
float64[] accelerations
float64[] effort
builtin_interfaces/Duration time_from_start
================================================================================
MSG: builtin_interfaces/Duration
int32 sec
uint32 nanosec
";

/// How waypoint times are assigned (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrajectoryTiming {
    /// Largest joint speed, rad/s (m/s for prismatic joints).
    pub max_joint_speed: f64,
    /// Shortest segment, s.
    pub min_segment_s: f64,
}

impl Default for TrajectoryTiming {
    fn default() -> Self {
        Self { max_joint_speed: 0.5, min_segment_s: 0.05 }
    }
}

/// One waypoint.
#[derive(Clone, Debug, PartialEq)]
pub struct TrajectoryPoint {
    /// Joint positions, in `joint_names` order.
    pub positions: Vec<f64>,
    /// Time from the start of the trajectory, ns.
    pub time_from_start_ns: i64,
}

/// A `trajectory_msgs/msg/JointTrajectory` (velocities, accelerations, efforts empty).
#[derive(Clone, Debug, PartialEq)]
pub struct JointTrajectory {
    /// Header stamp, ns (0: start on receipt).
    pub stamp_ns: i64,
    /// Header frame id.
    pub frame_id: String,
    /// Joint names.
    pub joint_names: Vec<String>,
    /// Waypoints.
    pub points: Vec<TrajectoryPoint>,
}

/// A trajectory that cannot be encoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TrajectoryError {
    /// A time does not fit ROS 2's `int32` seconds.
    #[error("{what} of {ns} ns does not fit a ROS 2 time (int32 seconds)")]
    Time {
        /// Which time.
        what: &'static str,
        /// The value.
        ns: i64,
    },
    /// A waypoint has a different number of positions than there are joints.
    #[error("waypoint {index} has {got} positions for {joints} joints")]
    Positions {
        /// Waypoint index.
        index: usize,
        /// Positions.
        got: usize,
        /// Joint names.
        joints: usize,
    },
    /// The path has no joints (a roadmap recorded without joint states).
    #[error("path node {node} has no joint positions: the roadmap has no joints")]
    NoJoints {
        /// The node.
        node: usize,
    },
    /// A timing parameter is not positive and finite.
    #[error("trajectory timing: {0}")]
    Timing(String),
}

fn duration(ns: i64, what: &'static str) -> Result<Time, TrajectoryError> {
    Time::from_ns(ns).ok_or(TrajectoryError::Time { what, ns })
}

impl JointTrajectory {
    /// Times `waypoints` (joint positions, in path order) by `timing`.
    pub fn timed(
        joint_names: Vec<String>,
        waypoints: Vec<Vec<f64>>,
        timing: TrajectoryTiming,
    ) -> Result<Self, TrajectoryError> {
        if !(timing.max_joint_speed.is_finite() && timing.max_joint_speed > 0.0) {
            return Err(TrajectoryError::Timing(format!(
                "max_joint_speed {} must be positive",
                timing.max_joint_speed
            )));
        }
        if !(timing.min_segment_s.is_finite() && timing.min_segment_s >= 0.0) {
            return Err(TrajectoryError::Timing(format!("min_segment_s {} must be ≥ 0", timing.min_segment_s)));
        }
        let mut points = Vec::with_capacity(waypoints.len());
        let mut t = 0.0f64;
        let mut prev: Option<&Vec<f64>> = None;
        for (index, p) in waypoints.iter().enumerate() {
            if p.len() != joint_names.len() {
                return Err(TrajectoryError::Positions { index, got: p.len(), joints: joint_names.len() });
            }
            if let Some(q) = prev {
                let largest = p.iter().zip(q).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                t += (largest / timing.max_joint_speed).max(timing.min_segment_s);
            }
            prev = Some(p);
            points.push(TrajectoryPoint { positions: p.clone(), time_from_start_ns: (t * 1e9).round() as i64 });
        }
        Ok(Self { stamp_ns: 0, frame_id: String::new(), joint_names, points })
    }

    /// Encodes to CDR.
    pub fn encode(&self) -> Result<Vec<u8>, TrajectoryError> {
        let n = self.joint_names.len();
        let mut w = CdrWriter::with_capacity(64 + 16 * n + self.points.len() * (24 + 8 * n));
        let stamp = duration(self.stamp_ns, "header stamp")?;
        w.header(&Header { stamp, frame_id: &self.frame_id });
        w.len(n);
        for name in &self.joint_names {
            w.string(name);
        }
        w.len(self.points.len());
        for (index, p) in self.points.iter().enumerate() {
            if p.positions.len() != n {
                return Err(TrajectoryError::Positions { index, got: p.positions.len(), joints: n });
            }
            w.len(p.positions.len());
            for &x in &p.positions {
                w.f64(x);
            }
            for _ in 0..3 {
                w.len(0); // velocities, accelerations, effort
            }
            let d = duration(p.time_from_start_ns, "time_from_start")?;
            w.i32(d.sec);
            w.u32(d.nanosec);
        }
        Ok(w.finish())
    }

    /// Decodes from CDR (velocities, accelerations and efforts are read and dropped).
    pub fn decode(data: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(data)?;
        let header = r.header()?;
        let joint_names = r.string_seq("joint_names")?.into_iter().map(str::to_owned).collect();
        let count = r.len("points", 20)?;
        let mut points = Vec::with_capacity(count);
        for _ in 0..count {
            let positions = r.f64_seq("points.positions")?;
            r.f64_seq("points.velocities")?;
            r.f64_seq("points.accelerations")?;
            r.f64_seq("points.effort")?;
            let sec = r.i32("points.time_from_start.sec")?;
            let nanosec = r.u32("points.time_from_start.nanosec")?;
            points.push(TrajectoryPoint { positions, time_from_start_ns: Time { sec, nanosec }.to_ns() });
        }
        Ok(Self { stamp_ns: header.stamp.to_ns(), frame_id: header.frame_id.to_owned(), joint_names, points })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timing_by_largest_joint_change() {
        let timing = TrajectoryTiming { max_joint_speed: 0.5, min_segment_s: 0.1 };
        let t = JointTrajectory::timed(
            vec!["j1".into(), "j2".into()],
            vec![vec![0.0, 0.0], vec![0.5, -0.25], vec![0.5, -0.24]],
            timing,
        )
        .unwrap();
        let times: Vec<i64> = t.points.iter().map(|p| p.time_from_start_ns).collect();
        // 0.5 rad at 0.5 rad/s = 1 s; then 0.01 rad = 0.02 s, raised to the 0.1 s minimum.
        assert_eq!(times, [0, 1_000_000_000, 1_100_000_000]);
        assert!(JointTrajectory::timed(vec!["j".into()], vec![vec![1.0, 2.0]], timing).is_err());
    }

    #[test]
    fn layout_by_hand_and_round_trip() {
        let t = JointTrajectory {
            stamp_ns: 0,
            frame_id: String::new(),
            joint_names: vec!["j1".into()],
            points: vec![TrajectoryPoint { positions: vec![0.25], time_from_start_ns: 1_500_000_000 }],
        };
        let b = t.encode().unwrap();
        let mut want = vec![0u8, 1, 0, 0];
        want.extend_from_slice(&0i32.to_le_bytes()); // stamp.sec            @0
        want.extend_from_slice(&0u32.to_le_bytes()); // stamp.nanosec        @4
        want.extend_from_slice(&1u32.to_le_bytes()); // frame_id length (NUL) @8
        want.extend_from_slice(&[0, 0, 0, 0]); // "\0" + 3 pad               @12
        want.extend_from_slice(&1u32.to_le_bytes()); // joint_names count    @16
        want.extend_from_slice(&3u32.to_le_bytes()); // "j1\0"               @20
        want.extend_from_slice(b"j1\0\0"); // + 1 pad                        @24
        want.extend_from_slice(&1u32.to_le_bytes()); // points count         @28
        want.extend_from_slice(&1u32.to_le_bytes()); // positions count      @32
        want.extend_from_slice(&0.25f64.to_le_bytes()); // @40, after the padding below
        want.extend_from_slice(&0u32.to_le_bytes()); // velocities
        want.extend_from_slice(&0u32.to_le_bytes()); // accelerations
        want.extend_from_slice(&0u32.to_le_bytes()); // effort
        want.extend_from_slice(&1i32.to_le_bytes()); // time_from_start.sec
        want.extend_from_slice(&500_000_000u32.to_le_bytes());
        // positions count ends at relative offset 36, which is not 8-aligned: 4 bytes of padding.
        want.splice(4 + 36..4 + 36, [0u8; 4]);
        assert_eq!(b, want);
        assert_eq!(JointTrajectory::decode(&b).unwrap(), t);
        for n in 0..b.len() {
            assert!(JointTrajectory::decode(&b[..n]).is_err(), "prefix {n}");
        }
    }
}
