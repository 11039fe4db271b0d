//! ROS 2's own serializer as the judge: `sensor_msgs/msg/Image` (rgb8, bgr8, rgba8, bgra8,
//! mono8, mono16 in both byte orders, with and without row padding), `CompressedImage` (PNG,
//! JPEG), `JointState` and `std_msgs/msg/String` (the plan topics over rmw_zenoh), serialized
//! by rclpy (`python/ros2_check.py`, ROS 2 Kilted's wheels pinned in
//! `python/requirements.txt`), decoded by vrm's decoders; the pixels are compared with the RGB
//! the script computes on its own (Pillow for PNG and JPEG), and vrm's String encoding is
//! rclpy's byte for byte.
//!
//! The interpreter is `$VRM_PYTHON`, else `<repo>/.venv/bin/python`; without it the test
//! fails and says how to create the venv.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

use serde_json::Value;
use vrm_mcap::decode::{decode_joint_state, parse_image};
use vrm_mcap::json::base64_decode;
use vrm_mcap::MessageKind;

use crate::python_reader::{python, repo};

fn rclpy_messages() -> Vec<Value> {
    let out = Command::new(python())
        .arg(repo().join("python/ros2_check.py"))
        .arg("messages")
        .output()
        .expect("running python/ros2_check.py");
    assert!(out.status.success(), "ros2_check.py messages failed:\n{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice::<Value>(&out.stdout).expect("ros2_check.py prints JSON").as_array().unwrap().clone()
}

fn bytes(v: &Value) -> Vec<u8> {
    base64_decode(v.as_str().unwrap()).unwrap()
}

#[test]
fn messages_serialized_by_rclpy_decode_to_the_pixels_and_joints_they_hold() {
    let cases = rclpy_messages();
    assert_eq!(cases.len(), 13, "every case of ros2_check.py");
    for case in &cases {
        let name = case["name"].as_str().unwrap();
        let cdr = bytes(&case["cdr"]);
        let stamp_ns = case["stamp_ns"].as_i64().unwrap();
        match case["kind"].as_str().unwrap() {
            kind @ ("image" | "compressed") => {
                let message_kind =
                    if kind == "image" { MessageKind::Ros2Image } else { MessageKind::Ros2CompressedImage };
                let msg = parse_image(message_kind, &cdr).unwrap_or_else(|e| panic!("{name}: {e}"));
                assert_eq!(msg.stamp_ns, stamp_ns, "{name}");
                assert_eq!(msg.frame_id, case["frame_id"].as_str().unwrap(), "{name}");
                let image = msg.payload.to_rgb().unwrap_or_else(|e| panic!("{name}: {e}"));
                let (w, h) = (case["width"].as_u64().unwrap() as u32, case["height"].as_u64().unwrap() as u32);
                assert_eq!((image.width(), image.height()), (w, h), "{name}");
                let want = bytes(&case["rgb"]);
                let tolerance = case["tolerance"].as_u64().unwrap() as u8;
                let worst = image.as_raw().iter().zip(&want).map(|(a, b)| a.abs_diff(*b)).max().unwrap();
                assert_eq!(image.as_raw().len(), want.len(), "{name}");
                assert!(worst <= tolerance, "{name}: a channel differs by {worst} (allowed {tolerance})");
            }
            "joint_state" => {
                let (stamp, joints) =
                    decode_joint_state(MessageKind::Ros2JointState, &cdr).unwrap_or_else(|e| panic!("{name}: {e}"));
                assert_eq!(stamp, stamp_ns, "{name}");
                let names: Vec<&str> = case["names"].as_array().unwrap().iter().map(|n| n.as_str().unwrap()).collect();
                assert_eq!(joints.names, names, "{name}");
                let positions: Vec<f64> =
                    case["positions"].as_array().unwrap().iter().map(|p| p.as_f64().unwrap()).collect();
                assert_eq!(joints.positions, positions, "{name}: bit for bit");
            }
            "string" => {
                let text = case["data"].as_str().unwrap();
                let msg = vrm_mcap::cdr::StringMsg::decode(&cdr).unwrap_or_else(|e| panic!("{name}: {e}"));
                assert_eq!(msg.data, text, "{name}");
                assert_eq!(vrm_mcap::cdr::StringMsg { data: text }.encode(), cdr, "{name}: vrm's encoding is rclpy's");
            }
            other => panic!("{name}: unknown kind {other}"),
        }
    }
}
