"""ROS 2's own serializer as the judge of vrm's CDR (rclpy.serialization, ROS 2 Kilted's wheels).

usage:
  ros2_check.py messages          JSON list of messages serialized by rclpy, each with what it
                                  holds computed here (the RGB pixels vrm must decode to)
  ros2_check.py trajectory FILE   JSON of the trajectory_msgs/msg/JointTrajectory in FILE (CDR),
                                  deserialized by rclpy

The pixels are computed independently of vrm: rgb8 as is, bgr8 and bgra8 swapped, mono8
repeated, mono16 by its top byte (in the message's byte order); PNG and JPEG as Pillow decodes
them (a JPEG decoder may differ from another by a few levels: the case says how many).
"""
import base64
import io
import json
import sys

import numpy as np
from PIL import Image as PILImage
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import CompressedImage, Image, JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

STAMP = (1_700_000_123, 456_789_012)


def b64(data: bytes) -> str:
    return base64.b64encode(bytes(data)).decode("ascii")


def set_header(msg, frame_id: str) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = STAMP
    msg.header.frame_id = frame_id


def pattern(w: int, h: int, c: int, seed: int) -> np.ndarray:
    """A deterministic pattern of every level, `h × w × c` bytes."""
    k = np.arange(w * h * c, dtype=np.uint64)
    return ((k * 37 + seed * 11) % 251).astype(np.uint8).reshape(h, w, c)


def image_case(encoding: str, w: int, h: int, pad: int, big_endian: int = 0) -> dict:
    """A sensor_msgs/msg/Image with `pad` bytes after each row, and its RGB."""
    if encoding == "mono16":
        values = ((np.arange(w * h, dtype=np.uint64) * 2731 + 17) % 65536).astype(np.uint16).reshape(h, w)
        stored = values.astype(">u2" if big_endian else "<u2")
        rows = [stored[y].tobytes() for y in range(h)]
        rgb = np.repeat((values >> 8).astype(np.uint8)[..., None], 3, axis=2)
    else:
        channels = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1}[encoding]
        px = pattern(w, h, channels, len(encoding))
        rows = [px[y].tobytes() for y in range(h)]
        rgb = {
            "rgb8": lambda: px,
            "bgr8": lambda: px[..., ::-1],
            "rgba8": lambda: px[..., :3],
            "bgra8": lambda: px[..., 2::-1],
            "mono8": lambda: np.repeat(px, 3, axis=2),
        }[encoding]()
    row_bytes = len(rows[0])
    msg = Image()
    set_header(msg, f"cam_{encoding}")
    msg.height, msg.width, msg.encoding = h, w, encoding
    msg.is_bigendian = big_endian
    msg.step = row_bytes + pad
    msg.data = b"".join(r + bytes([0xEE]) * pad for r in rows)
    return {
        "name": f"Image {encoding} {w}x{h} step {msg.step}" + (" big-endian" if big_endian else ""),
        "kind": "image",
        "cdr": b64(serialize_message(msg)),
        "frame_id": msg.header.frame_id,
        "width": w,
        "height": h,
        "rgb": b64(np.ascontiguousarray(rgb).tobytes()),
        "tolerance": 0,
    }


def compressed_case(fmt: str, w: int, h: int) -> dict:
    """A sensor_msgs/msg/CompressedImage of a pattern, and the RGB Pillow decodes it to."""
    px = pattern(w, h, 3, 5)
    # Smooth content so that JPEG keeps it close: a ramp plus the pattern's low bits.
    ramp = (np.add.outer(np.arange(h) * 3, np.arange(w) * 2) % 200).astype(np.uint8)
    img = np.stack([ramp, ramp // 2 + (px[..., 1] & 7), 255 - ramp], axis=2).astype(np.uint8)
    buf = io.BytesIO()
    if fmt == "png":
        PILImage.fromarray(img, "RGB").save(buf, format="PNG")
    else:
        PILImage.fromarray(img, "RGB").save(buf, format="JPEG", quality=90)
    data = buf.getvalue()
    decoded = np.asarray(PILImage.open(io.BytesIO(data)).convert("RGB"))
    msg = CompressedImage()
    set_header(msg, f"cam_{fmt}")
    msg.format = fmt
    msg.data = data
    return {
        "name": f"CompressedImage {fmt} {w}x{h}",
        "kind": "compressed",
        "cdr": b64(serialize_message(msg)),
        "frame_id": msg.header.frame_id,
        "width": w,
        "height": h,
        "rgb": b64(decoded.tobytes()),
        # Two JPEG decoders (Pillow's libjpeg, vrm's) agree to a few levels, not exactly.
        "tolerance": 0 if fmt == "png" else 6,
    }


def joint_state_case() -> dict:
    msg = JointState()
    set_header(msg, "base_link")
    msg.name = ["joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6", "joint_7"]
    msg.position = [0.0, -1.5707963267948966, 3.141592653589793, 1e-12, -0.25, 2.5, -3.0]
    msg.velocity = [0.1] * 7
    msg.effort = []
    return {
        "name": "JointState 7 joints",
        "kind": "joint_state",
        "cdr": b64(serialize_message(msg)),
        "names": list(msg.name),
        "positions": list(msg.position),
    }


def string_case(text: str) -> dict:
    msg = String()
    msg.data = text
    return {"name": f"String of {len(text.encode())} bytes", "kind": "string", "cdr": b64(serialize_message(msg)), "data": text}


def messages() -> list:
    cases = [
        image_case("rgb8", 5, 3, 0),
        image_case("rgb8", 5, 3, 1),
        image_case("bgr8", 7, 4, 3),
        image_case("rgba8", 3, 2, 0),
        image_case("bgra8", 3, 2, 4),
        image_case("mono8", 9, 5, 7),
        image_case("mono16", 6, 4, 2),
        image_case("mono16", 6, 4, 0, big_endian=1),
        compressed_case("png", 32, 24),
        compressed_case("jpeg", 64, 48),
        joint_state_case(),
        string_case('{"start": {"kind": "node", "node": 0}, "id": "é✓"}'),
        string_case(""),
    ]
    for c in cases:
        c["stamp_ns"] = STAMP[0] * 1_000_000_000 + STAMP[1]
    return cases


def trajectory(path: str) -> dict:
    msg = deserialize_message(open(path, "rb").read(), JointTrajectory)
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
    if len(sys.argv) == 2 and sys.argv[1] == "messages":
        json.dump(messages(), sys.stdout)
    elif len(sys.argv) == 3 and sys.argv[1] == "trajectory":
        json.dump(trajectory(sys.argv[2]), sys.stdout)
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main()
