//! The full chain with real ROS 2 nodes on DDS (`scripts/ros2-e2e.sh`): an rclpy node
//! publishes a recording through zenoh-plugin-ros2dds to `vrm serve`, and an rclpy
//! subscriber receives the planned JointTrajectory, checked against the recorded joint
//! states by the script's own Python (ROS 2's deserializer). Runs when the bridge has been
//! built (`bash scripts/ros2-e2e.sh` once, which installs cmake and builds it); otherwise
//! it prints that it was skipped and why.

use std::process::Command;

use crate::common::repo;

#[test]
fn rclpy_images_reach_vrm_serve_through_the_ros2dds_bridge_and_the_trajectory_reaches_rclpy() {
    let out = Command::new("bash")
        .arg(repo().join("scripts/ros2-e2e.sh"))
        .arg("--check")
        .env("VRM_BIN", env!("CARGO_BIN_EXE_vrm"))
        .env("VRM_E2E_FRAMES", "120")
        .current_dir(repo())
        .output()
        .expect("running scripts/ros2-e2e.sh");
    let stderr = String::from_utf8_lossy(&out.stderr);
    if out.status.code() == Some(77) {
        // Written to the stderr handle itself, which the test harness does not capture, so
        // that a passing run's log says the chain was skipped and why.
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), "{}", stderr.trim());
        return;
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "scripts/ros2-e2e.sh failed ({}):\n{stdout}\n{stderr}", out.status);
    let result: serde_json::Value = serde_json::from_str(stdout.trim()).expect("the script's JSON result");
    let checks = result["checks"].as_object().expect("checks");
    assert_eq!(checks.len(), 5, "{result}");
    assert!(checks.values().all(|v| v == true), "{result}");
    assert!(result["nodes"].as_u64().is_some_and(|n| n >= 119), "{result}");
    assert!(result["trajectory_points"].as_u64().is_some_and(|n| n >= 2), "{result}");
    eprintln!("{stderr}");
}
