#!/usr/bin/env python3
"""Writes the small MCAP fixtures of vrm_mcap's tests with the official Python writers
(independent of our Rust writer), and `expected.json` with the RGB pixels every image must
decode to.

Usage: make_fixtures.py OUT_DIR   (the committed copies live in crates/vrm_mcap/tests/fixtures)

- ros2.mcap (mcap-ros2-support): sensor_msgs/msg/Image on /rgb8/image (row padding: step =
  width*3 + 2), /bgr8/image, /mono8/image, /mono16/image (big-endian), /rgba8/image,
  /bgra8/image; sensor_msgs/msg/CompressedImage (png) on /png/image/compressed;
  sensor_msgs/msg/JointState on /joint_states.
- foxglove.mcap (mcap-protobuf-support + foxglove-schemas-protobuf): foxglove.RawImage
  (rgb8 and bgra8) on /raw/image and /bgra/image, foxglove.CompressedImage (png) on
  /compressed/image.

Three frames, 0.1 s apart, 5x4 pixels; frame k pixel (x, y) = (x*40 + k, y*60, 200 - 10*k).
"""
import io
import json
import os
import struct
import sys

from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from google.protobuf.timestamp_pb2 import Timestamp
from mcap_protobuf.writer import Writer as ProtobufWriter
from mcap_ros2.writer import Writer as Ros2Writer
from PIL import Image

W, H, FRAMES = 5, 4, 3
T0 = 1_700_000_000_000_000_000
DT = 100_000_000

SEP = "=" * 80
HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
TIME = "int32 sec\nuint32 nanosec\n"


def with_deps(top):
    return f"{top}\n{SEP}\nMSG: std_msgs/Header\n{HEADER}\n{SEP}\nMSG: builtin_interfaces/Time\n{TIME}"


IMAGE_DEF = with_deps(
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n"
)
COMPRESSED_DEF = with_deps("std_msgs/Header header\nstring format\nuint8[] data\n")
JOINT_DEF = with_deps(
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n"
)


def rgb(k):
    return [(x * 40 + k, y * 60, 200 - 10 * k) for y in range(H) for x in range(W)]


def gray8(k):
    return [((x * 40 + y * 60 + k) % 256) for y in range(H) for x in range(W)]


def gray16(k):
    return [((x * 40 + y * 60 + k) % 256) * 256 + 17 for y in range(H) for x in range(W)]


def flat(px):
    return [c for p in px for c in p]


def png_bytes(k):
    img = Image.new("RGB", (W, H))
    img.putdata(rgb(k))
    b = io.BytesIO()
    img.save(b, format="PNG")
    return b.getvalue()


def ros_header(t, frame):
    return {"stamp": {"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000}, "frame_id": frame}


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    expected = {"width": W, "height": H, "frames": FRAMES, "t0": T0, "dt": DT, "topics": {}, "joints": []}

    def expect(topic, k, pixels):
        expected["topics"].setdefault(topic, []).append(pixels)

    with open(os.path.join(out, "ros2.mcap"), "wb") as f:
        w = Ros2Writer(f)
        img_schema = w.register_msgdef("sensor_msgs/msg/Image", IMAGE_DEF)
        comp_schema = w.register_msgdef("sensor_msgs/msg/CompressedImage", COMPRESSED_DEF)
        joint_schema = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_DEF)
        for k in range(FRAMES):
            t = T0 + k * DT
            px = rgb(k)
            variants = {
                "/rgb8/image": ("rgb8", 3, 0, lambda p: bytes(p), W * 3 + 2),
                "/bgr8/image": ("bgr8", 3, 0, lambda p: bytes([p[2], p[1], p[0]]), W * 3),
                "/rgba8/image": ("rgba8", 4, 0, lambda p: bytes([p[0], p[1], p[2], 255]), W * 4),
                "/bgra8/image": ("bgra8", 4, 0, lambda p: bytes([p[2], p[1], p[0], 128]), W * 4),
            }
            for topic, (enc, bpp, be, conv, step) in variants.items():
                rows = []
                for y in range(H):
                    row = b"".join(conv(px[y * W + x]) for x in range(W))
                    rows.append(row + b"\xee" * (step - W * bpp))
                msg = {"header": ros_header(t, topic.split("/")[1]), "height": H, "width": W,
                       "encoding": enc, "is_bigendian": be, "step": step, "data": b"".join(rows)}
                w.write_message(topic, img_schema, msg, log_time=t, publish_time=t, sequence=k)
                expect(topic, k, flat(px))
            g = gray8(k)
            w.write_message("/mono8/image", img_schema,
                            {"header": ros_header(t, "mono8"), "height": H, "width": W, "encoding": "mono8",
                             "is_bigendian": 0, "step": W, "data": bytes(g)}, log_time=t, publish_time=t)
            expect("/mono8/image", k, flat([(v, v, v) for v in g]))
            g16 = gray16(k)
            w.write_message("/mono16/image", img_schema,
                            {"header": ros_header(t, "mono16"), "height": H, "width": W, "encoding": "mono16",
                             "is_bigendian": 1, "step": W * 2, "data": b"".join(struct.pack(">H", v) for v in g16)},
                            log_time=t, publish_time=t)
            expect("/mono16/image", k, flat([(v >> 8, v >> 8, v >> 8) for v in g16]))
            w.write_message("/png/image/compressed", comp_schema,
                            {"header": ros_header(t, "png"), "format": "png", "data": png_bytes(k)},
                            log_time=t, publish_time=t)
            expect("/png/image/compressed", k, flat(px))
            pos = [0.1 * k, -0.5 + k, 2.0]
            w.write_message("/joint_states", joint_schema,
                            {"header": ros_header(t, ""), "name": ["j1", "j2", "j3"], "position": pos,
                             "velocity": [], "effort": []}, log_time=t, publish_time=t)
            expected["joints"].append({"names": ["j1", "j2", "j3"], "positions": pos})
        w.finish()

    with open(os.path.join(out, "foxglove.mcap"), "wb") as f:
        w = ProtobufWriter(f)
        for k in range(FRAMES):
            t = T0 + k * DT
            ts = Timestamp(seconds=t // 1_000_000_000, nanos=t % 1_000_000_000)
            px = rgb(k)
            w.write_message("/raw/image", RawImage(timestamp=ts, frame_id="raw", width=W, height=H,
                                                   encoding="rgb8", step=W * 3, data=bytes(flat(px))),
                            log_time=t, publish_time=t)
            expect("/raw/image", k, flat(px))
            bgra = b"".join(bytes([p[2], p[1], p[0], 255]) for p in px)
            w.write_message("/bgra/image", RawImage(timestamp=ts, frame_id="bgra", width=W, height=H,
                                                    encoding="bgra8", step=W * 4, data=bgra),
                            log_time=t, publish_time=t)
            expect("/bgra/image", k, flat(px))
            w.write_message("/compressed/image", CompressedImage(timestamp=ts, frame_id="compressed",
                                                                 format="png", data=png_bytes(k)),
                            log_time=t, publish_time=t)
            expect("/compressed/image", k, flat(px))
        w.finish()

    with open(os.path.join(out, "expected.json"), "w") as f:
        json.dump(expected, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
