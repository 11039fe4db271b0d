#!/usr/bin/env python3
"""Independent reader for vrm recordings: reads an MCAP file with the official Python `mcap`
package and its decoders (mcap-ros2-support for CDR, mcap-protobuf-support + protobuf for the
foxglove schemas) and prints what it found as one JSON object on stdout.

Usage: read_check.py FILE.mcap [MAX_PER_TOPIC]

Output keys: header, channels (topic, schema, encodings, message count), metadata, images
(per topic: stamp, frame_id, width, height, flat RGB pixel list), joint_states,
tracked_points, proto_fields (field name -> number of each decoded protobuf type, and
whether they equal foxglove_schemas_protobuf's official descriptors).
"""
import io
import json
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory
from PIL import Image


def official_fields(name):
    if name == "foxglove.RawImage":
        from foxglove_schemas_protobuf.RawImage_pb2 import RawImage as M
    elif name == "foxglove.CompressedImage":
        from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage as M
    else:
        return None
    return {f.name: [f.number, f.type] for f in M.DESCRIPTOR.fields}


def stamp_ns_ros(h):
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


def rgb_of_raw(width, height, encoding, step, data):
    data = bytes(data)
    assert encoding == "rgb8", encoding
    rows = [data[y * step : y * step + width * 3] for y in range(height)]
    return list(b"".join(rows))


def main():
    path = sys.argv[1]
    max_per_topic = int(sys.argv[2]) if len(sys.argv) > 2 else 2
    out = {"images": {}, "joint_states": [], "tracked_points": {}, "proto_fields": {}}
    with open(path, "rb") as f:
        reader = make_reader(
            f, decoder_factories=[Ros2DecoderFactory(), ProtobufDecoderFactory()]
        )
        header = reader.get_header()
        out["header"] = {"library": header.library, "profile": header.profile}
        summary = reader.get_summary()
        stats_counts = summary.statistics.channel_message_counts
        # Counted by the reader's own iteration over every message, not taken from the
        # statistics record our writer stored.
        counts = {}
        for _schema, channel, _message in reader.iter_messages():
            counts[channel.id] = counts.get(channel.id, 0) + 1
        chans = []
        for cid, ch in sorted(summary.channels.items()):
            sc = summary.schemas.get(ch.schema_id)
            chans.append(
                {
                    "topic": ch.topic,
                    "schema_name": sc.name if sc else "",
                    "schema_encoding": sc.encoding if sc else "",
                    "message_encoding": ch.message_encoding,
                    "count": counts.get(cid, 0),
                    "stats_count": stats_counts.get(cid, 0),
                }
            )
        out["channels"] = chans
        out["metadata"] = [
            {"name": m.name, "metadata": dict(m.metadata)} for m in reader.iter_metadata()
        ]
        json_topics = [c["topic"] for c in chans if c["message_encoding"] == "json"]
        other_topics = [c["topic"] for c in chans if c["message_encoding"] != "json"]
        seen = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages(
            topics=other_topics, log_time_order=True
        ):
            n = seen.get(channel.topic, 0)
            if n >= max_per_topic:
                continue
            seen[channel.topic] = n + 1
            if schema.name == "sensor_msgs/msg/JointState":
                out["joint_states"].append(
                    {
                        "log_time": message.log_time,
                        "stamp_ns": stamp_ns_ros(decoded.header),
                        "name": list(decoded.name),
                        "position": list(decoded.position),
                        "velocity": list(decoded.velocity),
                        "effort": list(decoded.effort),
                    }
                )
                continue
            if schema.name == "sensor_msgs/msg/Image":
                img = {
                    "stamp_ns": stamp_ns_ros(decoded.header),
                    "frame_id": decoded.header.frame_id,
                    "width": decoded.width,
                    "height": decoded.height,
                    "encoding": decoded.encoding,
                    "pixels": rgb_of_raw(
                        decoded.width, decoded.height, decoded.encoding, decoded.step, decoded.data
                    ),
                }
            elif schema.name in ("foxglove.RawImage", "foxglove.CompressedImage"):
                fields = {f.name: [f.number, f.type] for f in decoded.DESCRIPTOR.fields}
                out["proto_fields"][schema.name] = {
                    "full_name": decoded.DESCRIPTOR.full_name,
                    "fields": fields,
                    "matches_official": fields == official_fields(schema.name),
                }
                ts = decoded.timestamp.seconds * 1_000_000_000 + decoded.timestamp.nanos
                if schema.name == "foxglove.RawImage":
                    img = {
                        "stamp_ns": ts,
                        "frame_id": decoded.frame_id,
                        "width": decoded.width,
                        "height": decoded.height,
                        "encoding": decoded.encoding,
                        "pixels": rgb_of_raw(
                            decoded.width, decoded.height, decoded.encoding, decoded.step, decoded.data
                        ),
                    }
                else:
                    pil = Image.open(io.BytesIO(decoded.data))
                    fmt = pil.format
                    pil = pil.convert("RGB")
                    img = {
                        "stamp_ns": ts,
                        "frame_id": decoded.frame_id,
                        "width": pil.width,
                        "height": pil.height,
                        "encoding": decoded.format,
                        "pil_format": fmt,
                        "pixels": list(pil.tobytes()),
                    }
            else:
                continue
            img["log_time"] = message.log_time
            img["publish_time"] = message.publish_time
            out["images"].setdefault(channel.topic, []).append(img)
        seen = {}
        for schema, channel, message in reader.iter_messages(topics=json_topics, log_time_order=True):
            n = seen.get(channel.topic, 0)
            if n >= max_per_topic:
                continue
            seen[channel.topic] = n + 1
            entry = {
                "schema_name": schema.name,
                "schema": json.loads(schema.data),
                "message": json.loads(message.data),
                "log_time": message.log_time,
            }
            out["tracked_points"].setdefault(channel.topic, []).append(entry)
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
