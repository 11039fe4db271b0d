"""A ROS 2 node as rmw_zenoh puts it on the wire, written from rmw_zenoh's design and source
(ros2/rmw_zenoh: liveliness_utils.cpp, attachment_helpers.cpp) with independent tools: ROS 2's
own serializer (rclpy), the type hashes rosidl wrote beside each .msg of this environment,
eclipse-zenoh's serializer for the attachment, and the xxhash package for the GIDs.

usage:
  rmw_zenoh_node.py hashes              JSON {type name: RIHS01 hash} of the types vrm uses
  rmw_zenoh_node.py run ENDPOINT FILE   publish FILE's frames as a camera node would, send the
                                        plan requests, print what came back (JSON)

FILE: {"robot", "domain", "camera_topic", "joint_topic", "width", "height",
       "frames": [{"t_ns", "rgb_b64", "names", "positions"}], "goals": [node, ...]}
"""
import base64
import json
import os
import sys
import time

TYPES = [
    ("sensor_msgs", "Image"),
    ("sensor_msgs", "CompressedImage"),
    ("sensor_msgs", "JointState"),
    ("trajectory_msgs", "JointTrajectory"),
    ("std_msgs", "String"),
]


def type_hash(pkg: str, name: str) -> str:
    with open(os.path.join(sys.prefix, "share", pkg, "msg", name + ".json")) as f:
        return json.load(f)["type_hashes"][0]["hash_string"]


def dds(pkg: str, name: str):
    return f"{pkg}::msg::dds_::{name}_", type_hash(pkg, name)


def topic_key(domain: int, topic: str, ty) -> str:
    return f"{domain}/{topic.strip('/')}/{ty[0]}/{ty[1]}"


def mangle(s: str) -> str:
    return s.replace("/", "%")


DEFAULT_QOS = "::,:,:,:,,"


def gid(liveliness_key: str) -> bytes:
    import xxhash

    return xxhash.xxh3_128_intdigest(liveliness_key.encode()).to_bytes(16, "little")


def attachment(seq: int, stamp_ns: int, g: bytes) -> bytes:
    from zenoh.ext import Int64, z_serialize

    return z_serialize((Int64(seq), Int64(stamp_ns), g)).to_bytes()


def read_attachment(raw):
    import zenoh
    from zenoh.ext import Int64, z_deserialize

    if raw is None:
        return None
    seq, stamp, g = z_deserialize(tuple[Int64, Int64, bytes], zenoh.ZBytes(raw))
    return [int(seq), int(stamp), bytes(g).hex()]


def run(endpoint: str, path: str) -> dict:
    import zenoh
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Image, JointState
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory

    with open(path) as f:
        spec = json.load(f)
    domain, robot = spec["domain"], spec["robot"]
    image_t, joints_t = dds("sensor_msgs", "Image"), dds("sensor_msgs", "JointState")
    traj_t, string_t = dds("trajectory_msgs", "JointTrajectory"), dds("std_msgs", "String")

    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    zid = str(session.info.zid())

    trajectories, responses = [], []
    session.declare_subscriber(
        topic_key(domain, f"/vrm/{robot}/joint_trajectory", traj_t),
        lambda s: trajectories.append((s.payload.to_bytes(), s.attachment and s.attachment.to_bytes())),
    )
    session.declare_subscriber(
        topic_key(domain, f"/vrm/{robot}/plan_response", string_t),
        lambda s: responses.append((s.payload.to_bytes(), s.attachment and s.attachment.to_bytes())),
    )

    # This node's own entities, announced as rmw_zenoh does.
    node = "camera_node"
    tokens_held = [session.liveliness().declare_token(f"@ros2_lv/{domain}/{zid}/0/0/NN/%/%/{node}")]
    publishers = {}
    for i, (topic, ty) in enumerate(
        [(spec["camera_topic"], image_t), (spec["joint_topic"], joints_t), (f"/vrm/{robot}/plan_request", string_t)]
    ):
        lv = f"@ros2_lv/{domain}/{zid}/0/{i + 1}/MP/%/%/{node}/{mangle(topic)}/{ty[0]}/{ty[1]}/{DEFAULT_QOS}"
        tokens_held.append(session.liveliness().declare_token(lv))
        pub = session.declare_publisher(topic_key(domain, topic, ty), congestion_control=zenoh.CongestionControl.BLOCK)
        publishers[topic] = [pub, gid(lv), 0]

    def put(topic: str, payload: bytes, skip: int = 0) -> None:
        p = publishers[topic]
        p[2] += 1 + skip
        p[0].put(payload, attachment=attachment(p[2], time.time_ns(), p[1]))

    # The service's node, as a ROS 2 tool discovers it.
    deadline = time.time() + 60
    theirs = []
    while time.time() < deadline:
        theirs = [str(r.ok.key_expr) for r in session.liveliness().get(f"@ros2_lv/{domain}/**", timeout=5) if r.ok]
        theirs = [t for t in theirs if f"/vrm_{robot}" in t]
        if len(theirs) >= 6:
            break
        time.sleep(0.2)
    time.sleep(0.5)

    for k, fr in enumerate(spec["frames"]):
        sec, nsec = divmod(fr["t_ns"], 1_000_000_000)
        js = JointState()
        js.header.stamp.sec, js.header.stamp.nanosec = sec, nsec
        js.name = fr["names"]
        js.position = fr["positions"]
        put(spec["joint_topic"], serialize_message(js))
        img = Image()
        img.header.stamp.sec, img.header.stamp.nanosec = sec, nsec
        img.header.frame_id = "top"
        img.height, img.width, img.encoding, img.step = spec["height"], spec["width"], "rgb8", spec["width"] * 3
        img.data = base64.b64decode(fr["rgb_b64"])
        # As if the link had lost three images before the 11th: its sequence number says so.
        put(spec["camera_topic"], serialize_message(img), skip=3 if k == 10 else 0)

    # Until the service has learned every frame (its own status key).
    status = {}
    while time.time() < deadline + 60:
        replies = [r.ok for r in session.get(f"vrm/{robot}/status", timeout=5) if r.ok]
        if replies:
            status = json.loads(replies[0].payload.to_bytes())
            if status.get("nodes", 0) >= len(spec["frames"]):
                break
        time.sleep(0.2)

    requests = [
        json.dumps({"start": {"kind": "node", "node": 0}, "goal": {"kind": "node", "node": g}, "id": f"ros-{g}"})
        for g in spec["goals"]
    ]
    requests.append(json.dumps({"start": {"kind": "node", "node": 0}, "goal": {"kind": "node", "node": 999999}, "id": "ros-bad"}))
    requests.append("not json")
    for text in requests:
        msg = String()
        msg.data = text
        put(f"/vrm/{robot}/plan_request", serialize_message(msg))
    end = time.time() + 60
    while len(responses) < len(requests) and time.time() < end:
        time.sleep(0.05)
    answers = [json.loads(deserialize_message(p, String).data) for p, _ in responses]
    found = sum(1 for a in answers if a.get("status") == "found")
    while len(trajectories) < found and time.time() < end:
        time.sleep(0.05)

    out_traj = []
    for p, a in trajectories:
        t = deserialize_message(p, JointTrajectory)
        out_traj.append(
            {
                "joint_names": list(t.joint_names),
                "points": [list(pt.positions) for pt in t.points],
                "attachment": read_attachment(a),
            }
        )
    traj_token = next((t for t in theirs if "/MP/" in t and mangle(f"/vrm/{robot}/joint_trajectory") in t), "")
    result = {
        "tokens": theirs,
        "status": status,
        "responses": answers,
        "response_attachments": [read_attachment(a) for _, a in responses],
        "trajectories": out_traj,
        "trajectory_gid": gid(traj_token).hex() if traj_token else None,
    }
    for t in tokens_held:
        t.undeclare()
    session.close()
    return result


def main() -> None:
    if sys.argv[1:2] == ["hashes"]:
        print(json.dumps({f"{pkg}/msg/{name}": type_hash(pkg, name) for pkg, name in TYPES}))
    elif sys.argv[1:2] == ["run"] and len(sys.argv) == 4:
        print(json.dumps(run(sys.argv[2], sys.argv[3])))
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main()
