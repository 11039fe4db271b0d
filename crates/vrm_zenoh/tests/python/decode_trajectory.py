"""Decodes a trajectory_msgs/msg/JointTrajectory CDR message (with its 4-byte encapsulation
header) with mcap-ros2-support's dynamic CDR reader, from the standard ROS 2 message definition
written out below (not vrm's copy), and prints it as JSON.

usage: decode_trajectory.py MESSAGE.cdr
"""
import json
import sys

from mcap_ros2._dynamic import generate_dynamic

# trajectory_msgs/msg/JointTrajectory as ROS 2 (Humble .. Rolling) defines it, comments dropped,
# with its dependencies in the concatenated form MCAP ros2msg schemas use.
DEFINITION = """std_msgs/Header header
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
"""


def trajectory_json(msg) -> dict:
    """A decoded JointTrajectory as JSON, whichever decoder made it (mcap_ros2's or rclpy's)."""
    return {
        "stamp": [msg.header.stamp.sec, msg.header.stamp.nanosec],
        "frame_id": msg.header.frame_id,
        "joint_names": list(msg.joint_names),
        "points": [
            {
                "positions": list(p.positions),
                "velocities": list(p.velocities),
                "accelerations": list(p.accelerations),
                "effort": list(p.effort),
                "time_from_start": [p.time_from_start.sec, p.time_from_start.nanosec],
            }
            for p in msg.points
        ],
    }


def main() -> None:
    data = open(sys.argv[1], "rb").read()
    decoders = generate_dynamic("trajectory_msgs/msg/JointTrajectory", DEFINITION)
    json.dump(trajectory_json(decoders["trajectory_msgs/msg/JointTrajectory"](data)), sys.stdout)


if __name__ == "__main__":
    main()
