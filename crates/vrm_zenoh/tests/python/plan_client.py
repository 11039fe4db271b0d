"""A controller written with eclipse-zenoh (Python): asks `vrm serve` for a plan and takes the
path it publishes, both as DESIGN.md JSON and as a ROS 2 JointTrajectory (decoded with
mcap-ros2-support, see decode_trajectory.py, and with rclpy's deserialize_message). Prints one
JSON object.

usage: plan_client.py ENDPOINT ROBOT REQUEST.json
"""
import json
import queue
import sys

import zenoh

from decode_trajectory import DEFINITION, trajectory_json
from mcap_ros2._dynamic import generate_dynamic
from rclpy.serialization import deserialize_message
from trajectory_msgs.msg import JointTrajectory

TIMEOUT_S = 60.0


def main() -> None:
    endpoint, robot, request_path = sys.argv[1], sys.argv[2], sys.argv[3]
    request = open(request_path, "rb").read()
    conf = zenoh.Config.from_json5(
        json.dumps(
            {
                "mode": "client",
                "connect": {"endpoints": [endpoint]},
                "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
            }
        )
    )
    paths: "queue.Queue[bytes]" = queue.Queue()
    trajectories: "queue.Queue[bytes]" = queue.Queue()
    with zenoh.open(conf) as session:
        session.declare_subscriber(f"vrm/{robot}/path", lambda s: paths.put(s.payload.to_bytes()))
        session.declare_subscriber(
            f"vrm/{robot}/path/joint_trajectory", lambda s: trajectories.put(s.payload.to_bytes())
        )
        querier = session.declare_querier(f"vrm/{robot}/plan", timeout=TIMEOUT_S)
        # Wait until the plan queryable is known instead of sleeping.
        matched: "queue.Queue[bool]" = queue.Queue()
        listener = querier.declare_matching_listener(lambda st: matched.put(st.matching))
        if not querier.matching_status:
            while not matched.get(timeout=TIMEOUT_S):
                pass
        replies = []
        for reply in querier.get(payload=request):
            if reply.ok is not None:
                replies.append({"ok": json.loads(reply.ok.payload.to_bytes())})
            else:
                replies.append({"err": reply.err.payload.to_string()})
        out = {"replies": replies}
        if replies and "ok" in replies[0] and replies[0]["ok"].get("status") == "found":
            out["path"] = json.loads(paths.get(timeout=TIMEOUT_S))
            decode = generate_dynamic("trajectory_msgs/msg/JointTrajectory", DEFINITION)
            cdr = trajectories.get(timeout=TIMEOUT_S)
            out["trajectory"] = trajectory_json(decode["trajectory_msgs/msg/JointTrajectory"](cdr))
            # ROS 2's own deserializer on the same bytes.
            out["trajectory_rclpy"] = trajectory_json(deserialize_message(cdr, JointTrajectory))
        listener.undeclare()
        json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
