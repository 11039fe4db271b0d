//! Video motion: frames along a continuous joint-space motion, checked against the
//! joint steps, limits and floor rule the scenario states, and against the random stream.
#![allow(clippy::unwrap_used)]

use std::f64::consts::PI;

use vrm_sim::{JointKind, MotionSpec, Scenario, SimError, Simulator};

fn with_motion(name: &str, motion: MotionSpec) -> Simulator {
    let mut scenario = Scenario::resolve(name).unwrap();
    scenario.motion = motion;
    Simulator::new(scenario).unwrap()
}

/// The joint-space change from `a` to `b`, fully rotating joints the short way round.
fn change(kind: &JointKind, a: f64, b: f64) -> f64 {
    match kind {
        JointKind::Continuous => (b - a + PI).rem_euclid(2.0 * PI) - PI,
        _ => b - a,
    }
}

fn poses(sim: &Simulator, n: usize, seed: u64) -> Vec<Vec<f64>> {
    sim.frames(n, seed).map(|f| f.joints).collect()
}

#[test]
fn a_video_moves_no_joint_more_than_its_step_and_stays_in_its_limits() {
    for (name, step) in [("planar2", 4.0), ("crs_a465", 2.5), ("mobile", 4.0), ("scara", 1.0)] {
        let sim = with_motion(name, MotionSpec::video(step));
        let qs = poses(&sim, 600, 3);
        let mut largest = 0.0f64;
        for w in qs.windows(2) {
            for (j, joint) in sim.joints().iter().enumerate() {
                let d = change(&joint.kind, w[0][j], w[1][j]).abs();
                let limit = match joint.kind {
                    JointKind::Prismatic { .. } => 0.02,
                    _ => step.to_radians(),
                };
                assert!(d <= limit + 1e-9, "{name}: joint {} moved {d} > {limit}", joint.name);
                if !matches!(joint.kind, JointKind::Prismatic { .. }) {
                    largest = largest.max(d / limit);
                }
            }
        }
        // It moves, at full speed on some joint between most frames.
        assert!(largest > 0.99, "{name}: the largest step is {largest} of the limit");
        for q in &qs {
            for (v, joint) in q.iter().zip(sim.joints()) {
                let (lo, hi) = joint.kind.range();
                assert!((lo - 1e-9..=hi + 1e-9).contains(v), "{name}: {} = {v} outside [{lo}, {hi}]", joint.name);
            }
        }
        if name == "crs_a465" {
            assert!(qs.iter().all(|q| sim.robot().above_floor(q)), "crs_a465: a video frame below the floor");
        }
    }
}

#[test]
fn a_program_is_run_again_and_again_with_its_pauses() {
    let motion = MotionSpec::Video { joint_step_deg: 5.0, linear_step_m: 0.02, pause_frames: 3, program_poses: 3 };
    let sim = with_motion("planar2", motion);
    let qs = poses(&sim, 1500, 9);
    // The poses held (the same for 4 frames running: the arrival and 3 pauses).
    let mut held: Vec<(usize, Vec<f64>)> = Vec::new();
    let mut i = 0;
    while i + 3 < qs.len() {
        if qs[i..i + 4].iter().all(|q| q == &qs[i]) {
            held.push((i, qs[i].clone()));
            i += 4;
        } else {
            i += 1;
        }
    }
    let mut distinct: Vec<Vec<f64>> = Vec::new();
    for (_, q) in &held {
        if !distinct.contains(q) {
            distinct.push(q.clone());
        }
    }
    assert_eq!(distinct.len(), 3, "held poses {distinct:?}");
    assert!(held.len() >= 9, "{} poses reached in 1500 frames", held.len());
    // In the program's order, cycle after cycle.
    for w in held.windows(4) {
        assert_eq!(w[0].1, w[3].1, "frames {} and {}", w[0].0, w[3].0);
        assert_ne!(w[0].1, w[1].1);
    }
}

#[test]
fn videos_are_deterministic_and_random_motion_is_the_random_stream() {
    let sim = with_motion("crs_a465", MotionSpec::video(3.0));
    assert_eq!(poses(&sim, 200, 5), poses(&sim, 200, 5));
    assert_ne!(poses(&sim, 200, 5), poses(&sim, 200, 6));
    let random = Simulator::builtin("crs_a465").unwrap();
    assert_eq!(random.scenario().motion, MotionSpec::Random);
    assert_eq!(poses(&random, 50, 5), random.sample_configurations(50, 5));
    // Stamps at the scenario's frame interval, whatever the motion.
    let interval = (sim.scenario().frame_interval_ms * 1e6).round() as i64;
    assert_eq!(sim.frame_time_ns(1_000, 7) - sim.frame_time_ns(1_000, 6), interval);
}

#[test]
fn the_motion_reads_from_toml_and_bad_steps_are_named() {
    let base = Scenario::resolve("planar2").unwrap().to_toml().unwrap();
    let text = format!("{base}\n[motion]\nkind = \"video\"\njoint_step_deg = 2.0\npause_frames = 4\n");
    let scenario = Scenario::from_toml_str(&text, "video.toml").unwrap();
    assert_eq!(
        scenario.motion,
        MotionSpec::Video { joint_step_deg: 2.0, linear_step_m: 0.02, pause_frames: 4, program_poses: 0 }
    );
    // Written back and read again: the same motion.
    let again = Scenario::from_toml_str(&scenario.to_toml().unwrap(), "again.toml").unwrap();
    assert_eq!(again.motion, scenario.motion);
    let bad = format!("{base}\n[motion]\nkind = \"video\"\njoint_step_deg = 0.0\n");
    let err = Scenario::from_toml_str(&bad, "bad.toml").unwrap_err();
    assert!(
        matches!(&err, SimError::Invalid { origin, field, .. } if origin == "bad.toml" && field == "motion.joint_step_deg"),
        "{err}"
    );
    let unknown = format!("{base}\n[motion]\nkind = \"video\"\nspeed = 2.0\n");
    let err = Scenario::from_toml_str(&unknown, "unknown.toml").unwrap_err().to_string();
    assert!(err.contains("speed"), "{err}");
}
