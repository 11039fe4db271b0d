"""The ROS 2 end of scripts/ros2-e2e.sh: real rclpy nodes on DDS (ROS 2 Kilted's wheels,
rmw_fastrtps_cpp), with `vrm serve` reached through zenoh-plugin-ros2dds.

- node `vrm_e2e_camera` publishes every sensor_msgs Image / CompressedImage / JointState
  message of an MCAP recording on its topic, in the recording's order, as the bytes the
  recording holds (rclpy publishes serialized messages as they are);
- node `vrm_e2e_listener` subscribes to the path's trajectory_msgs/msg/JointTrajectory topic
  and, once the service has learned every frame set (its status, read with eclipse-zenoh),
  asks for a plan between two nodes on the std_msgs/msg/String topic pair
  `/vrm/<robot>/plan_request` / `plan_response`.

It checks what came back against the recording itself: the trajectory ROS 2 received
(deserialized by rclpy) has the recording's joint names, one point per node of the path, and
each point is the joint state recorded with that node's frame set (node i is the i-th frame
set learned), from the start's to the goal's. Prints one JSON object; exits 1 when
a check fails.

usage: ros2_e2e.py RECORDING.mcap ZENOH_ENDPOINT ROBOT FRAME_SETS
"""
import json
import queue
import sys
import time

import rclpy
import zenoh
from mcap.reader import make_reader
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import CompressedImage, Image, JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

TYPES = {
    "sensor_msgs/msg/Image": Image,
    "sensor_msgs/msg/CompressedImage": CompressedImage,
    "sensor_msgs/msg/JointState": JointState,
}
TIMEOUT_S = 120.0
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200, reliability=ReliabilityPolicy.RELIABLE)


def log(*args) -> None:
    print("ros2_e2e:", *args, file=sys.stderr, flush=True)


def read_recording(path: str):
    """[(topic, type, cdr bytes)] in log-time order, and the joint states in order."""
    messages, joints = [], []
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            if schema is None or schema.name not in TYPES:
                continue
            data = bytes(message.data)
            messages.append((channel.topic, schema.name, data))
            if schema.name == "sensor_msgs/msg/JointState":
                joints.append(deserialize_message(data, JointState))
    return messages, joints


def wait_for(what: str, ready, node_list) -> None:
    start = time.monotonic()
    while not ready():
        if time.monotonic() - start > TIMEOUT_S:
            raise SystemExit(f"ros2_e2e: timed out waiting for {what}")
        for n in node_list:
            rclpy.spin_once(n, timeout_sec=0.05)


def status(session, robot: str) -> dict:
    for reply in session.get(f"vrm/{robot}/status", timeout=5.0):
        if reply.ok is not None:
            return json.loads(reply.ok.payload.to_bytes())
    return {}


def main() -> int:
    recording, endpoint, robot, expected = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
    messages, joints = read_recording(recording)
    if len(joints) != expected:
        raise SystemExit(f"ros2_e2e: {recording} has {len(joints)} joint states, expected {expected}")
    rclpy.init()
    camera = Node("vrm_e2e_camera")
    listener = Node("vrm_e2e_listener")
    publishers = {}
    for topic, ty, _ in messages:
        if topic not in publishers:
            publishers[topic] = camera.create_publisher(TYPES[ty], topic, QOS)
    trajectories: "queue.Queue[JointTrajectory]" = queue.Queue()
    trajectory_topic = f"/vrm/{robot}/path/joint_trajectory"
    sub = listener.create_subscription(JointTrajectory, trajectory_topic, trajectories.put, 10)
    answers: "queue.Queue[String]" = queue.Queue()
    plan_request = listener.create_publisher(String, f"/vrm/{robot}/plan_request", 10)
    plan_response = listener.create_subscription(String, f"/vrm/{robot}/plan_response", answers.put, 10)
    conf = zenoh.Config.from_json5(
        json.dumps(
            {
                "mode": "client",
                "connect": {"endpoints": [endpoint]},
                "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
            }
        )
    )
    started = time.monotonic()
    with zenoh.open(conf) as session:
        # The bridge routes a topic once it has seen both ends: wait until each of our
        # publishers has its DDS reader (vrm serve subscribed through the bridge), and the
        # trajectory subscription its writer.
        wait_for("the bridge to subscribe to every topic",
                 lambda: all(p.get_subscription_count() > 0 for p in publishers.values()), [camera, listener])
        wait_for(f"the bridge to publish {trajectory_topic} and the plan responses",
                 lambda: sub.get_publisher_count() > 0 and plan_response.get_publisher_count() > 0
                 and plan_request.get_subscription_count() > 0, [camera, listener])
        matched_s = time.monotonic() - started
        log(f"routes matched after {matched_s:.1f} s; publishing {len(messages)} messages")
        published = time.monotonic()
        for i, (topic, _, data) in enumerate(messages):
            publishers[topic].publish(data)
            if i % 16 == 15:
                rclpy.spin_once(camera, timeout_sec=0.0)
                time.sleep(0.02)
        publish_s = time.monotonic() - published
        # Every frame set learned and the roadmap built. The sync decides a frame set when the
        # next one arrives, so the last one may still wait for its successor.
        deadline = time.monotonic() + TIMEOUT_S
        st = {}
        while time.monotonic() < deadline:
            st = status(session, robot)
            if st.get("nodes", 0) >= expected - 1:
                break
            time.sleep(0.5)
        learned_s = time.monotonic() - published
        nodes = st.get("nodes", 0)
        if nodes < expected - 1:
            raise SystemExit(f"ros2_e2e: the service has {nodes} of {expected} nodes: {json.dumps(st)}")
        # From the first frame set's node to the one whose recorded pose is farthest from it.
        def far(j):
            return max(abs(a - b) for a, b in zip(joints[j].position, joints[0].position))
        start_node, goal_node = 0, max(range(1, nodes), key=far)
        request = {"start": {"kind": "node", "node": start_node}, "goal": {"kind": "node", "node": goal_node}, "id": "e2e"}
        # The plan asked by a ROS 2 node: the request's JSON as a std_msgs/msg/String on the
        # request topic, the answer on the response topic (both through the bridge).
        answer = None
        message = String()
        message.data = json.dumps(request)
        deadline = time.monotonic() + 60.0
        while answer is None and time.monotonic() < deadline:
            plan_request.publish(message)
            until = time.monotonic() + 2.0
            while answer is None and time.monotonic() < until:
                rclpy.spin_once(listener, timeout_sec=0.1)
                try:
                    answer = json.loads(answers.get_nowait().data)
                except queue.Empty:
                    pass
        if answer is None or answer.get("status") != "found":
            raise SystemExit(f"ros2_e2e: plan {start_node} -> {goal_node} on {plan_request.topic_name}: {answer}")
        replies = [answer]
        trajectory = None
        deadline = time.monotonic() + 30.0
        while trajectory is None and time.monotonic() < deadline:
            rclpy.spin_once(listener, timeout_sec=0.1)
            try:
                trajectory = trajectories.get_nowait()
            except queue.Empty:
                pass
    if trajectory is None:
        raise SystemExit(f"ros2_e2e: no JointTrajectory on {trajectory_topic}")
    first, last = list(trajectory.points[0].positions), list(trajectory.points[-1].positions)
    want_first, want_last = list(joints[start_node].position), list(joints[goal_node].position)
    checks = {
        "joint_names": list(trajectory.joint_names) == list(joints[0].name),
        "starts_at_the_start_frame_set": max(abs(a - b) for a, b in zip(first, want_first)) < 1e-9,
        "ends_at_the_goal_frame_set": max(abs(a - b) for a, b in zip(last, want_last)) < 1e-9,
        "points_as_the_path": len(trajectory.points) == len(replies[0]["path"]),
        "every_point_at_its_frame_sets_pose": all(
            max(abs(a - b) for a, b in zip(pt.positions, joints[node["node"]].position)) < 1e-9
            for pt, node in zip(trajectory.points, replies[0]["path"])
        ),
    }
    out = {
        "messages_published": len(messages),
        "frame_sets": expected,
        "nodes": st.get("nodes"),
        "frame_sets_inserted": st.get("counts", {}).get("frame_sets_inserted"),
        "routes_matched_s": round(matched_s, 2),
        "publish_s": round(publish_s, 2),
        "publish_to_learned_s": round(learned_s, 2),
        "plan": {"start": start_node, "goal": goal_node, "path_nodes": [p.get("node") for p in replies[0]["path"]],
                 "local_planner": replies[0].get("local_planner")},
        "trajectory_points": len(trajectory.points),
        "joint_names": list(trajectory.joint_names),
        "checks": checks,
    }
    print(json.dumps(out))
    camera.destroy_node()
    listener.destroy_node()
    rclpy.shutdown()
    return 0 if all(checks.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
