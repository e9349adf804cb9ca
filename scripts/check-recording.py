#!/usr/bin/env python3
"""An independent check of a vservo recording, with the MCAP project's own
Python reader and Foxglove's published protobuf schemas (PyPI:
mcap, foxglove-schemas-protobuf): every message of every channel decodes;
every foxglove.* protobuf message parses with Foxglove's published message
class and re-encodes to the same bytes (no field outside the schema); the
JSON RawImage has the fields of foxglove.RawImage with a consistent size;
every JSON message validates against the JSON Schema its channel embeds
(the `jsonschema` package, draft 2020-12; `schema_violations` counts the
failures); every JSON array is as long as its channel's schema says; the overlay's
circles sit on the features of the same step, one per point; the camera
frame of /tf is the forward kinematics of the recorded q (a serial arm's:
every link frame present, the camera where the plant's ground truth puts
it); exactly every Nth image; in lockstep the log time spans the
simulated duration.

Usage: check-recording.py FILE.mcap --every N --scale S [--lockstep] [--serial]
Prints one JSON line with the counts; exits 1 naming the first failure."""

import argparse
import base64
import json
import math
import sys

from mcap.reader import make_reader
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from jsonschema import Draft202012Validator
from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

PROTO = {
    "foxglove.ImageAnnotations": ImageAnnotations,
    "foxglove.FrameTransforms": FrameTransforms,
    "foxglove.SceneUpdate": SceneUpdate,
    "foxglove.CameraCalibration": CameraCalibration,
}


def fail(msg):
    print(f"check-recording: {msg}", file=sys.stderr)
    sys.exit(1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("file")
    ap.add_argument("--every", type=int, default=20)
    ap.add_argument("--scale", type=int, default=2)
    ap.add_argument("--lockstep", action="store_true")
    # A serial arm's recording: features are pixels (u, v), and the camera
    # frame is checked against the plant's own camera position.
    ap.add_argument("--serial", action="store_true")
    # Only the decoding and the JSON Schema checks: for recordings whose
    # samples hold injected NaNs, or a realtime run's.
    ap.add_argument("--schema-only", action="store_true")
    a = ap.parse_args()
    counts, times = {}, []
    # Every JSON message against the JSON Schema its channel embeds.
    validators, violations, validated = {}, {}, 0
    features, states, truths, images, annotations, transforms = {}, {}, {}, {}, [], []
    arrays_checked = 0
    with open(a.file, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        meta = {}
        for m in reader.iter_metadata():
            if m.name == "vservo.run":
                meta = dict(m.metadata)
        for schema, channel, msg in reader.iter_messages():
            t = channel.topic
            counts[t] = counts.get(t, 0) + 1
            times.append(msg.log_time)
            if channel.message_encoding == "json":
                try:
                    v = json.loads(msg.data)
                except ValueError as e:
                    fail(f"{t}: not JSON ({e})")
                if schema.id not in validators:
                    js = json.loads(schema.data)
                    Draft202012Validator.check_schema(js)
                    validators[schema.id] = Draft202012Validator(js)
                validated += 1
                for e in validators[schema.id].iter_errors(v):
                    key = f"{t}: {'/'.join(map(str, e.absolute_path))}: {e.message[:80]}"
                    violations[key] = violations.get(key, 0) + 1
                # Every array as long as its JSON schema says.
                props = json.loads(schema.data).get("properties", {})
                for k, p in props.items():
                    if p.get("type") == "array" and "maxItems" in p:
                        if not p["minItems"] <= len(v[k]) <= p["maxItems"]:
                            fail(f"{t}: {k} has {len(v[k])} entries, its schema {p['minItems']}..{p['maxItems']}")
                        arrays_checked += 1
                if t == "/vservo/plant/truth":
                    truths.setdefault(v["step"], v)
                if t == "/vservo/vision/features":
                    features[v["step"]] = v
                elif t == "/vservo/plant/state":
                    states.setdefault(v["step"], v)
                elif t == "/vservo/camera/image":
                    for k in ("timestamp", "frame_id", "width", "height", "encoding", "step", "data"):
                        if k not in v:
                            fail(f"{t}: no {k}")
                    if v["encoding"] != "mono8" or v["step"] != v["width"]:
                        fail(f"{t}: mono8 rows of width bytes expected, got {v['encoding']} step {v['step']}")
                    if len(base64.b64decode(v["data"])) != v["width"] * v["height"]:
                        fail(f"{t}: data is not width × height bytes")
                    ts = v["timestamp"]
                    images[(ts["sec"], ts["nsec"])] = msg.log_time
            elif channel.message_encoding == "protobuf":
                cls = PROTO.get(schema.name)
                if cls is None:
                    fail(f"{t}: unexpected schema {schema.name}")
                m = cls.FromString(msg.data)
                if m.SerializeToString() != bytes(msg.data):
                    fail(f"{t}: fields outside Foxglove's published {schema.name}")
                if schema.name == "foxglove.ImageAnnotations":
                    annotations.append((msg.log_time, m))
                elif schema.name == "foxglove.FrameTransforms":
                    transforms.append((msg.log_time, m))
            else:
                fail(f"{t}: unknown encoding {channel.message_encoding}")
    if a.schema_only:
        print(json.dumps({
            "messages": sum(counts.values()), "channels": len(counts),
            "json_messages_validated": validated,
            "schema_violations": sum(violations.values()),
            "schema_violations_by_field": dict(sorted(violations.items())[:20]),
        }))
        return
    t0 = min(times)
    steps = max(states)
    dt_ns = 1_000_000
    n_img = counts.get("/vservo/camera/image", 0)
    if a.every > 0 and n_img != steps // a.every + 1:
        fail(f"{n_img} images for {steps} steps, every {a.every}")
    if a.lockstep and max(times) - t0 != steps * dt_ns:
        fail(f"log time spans {(max(times) - t0) / 1e9} s, the run {steps * dt_ns / 1e9} s")
    sc = json.loads(json.dumps(meta))
    circles = 0
    for log_time, m in annotations:
        key = (m.timestamp.seconds, m.timestamp.nanos)
        if key not in images:
            fail(f"annotation at {key} has no image with that stamp")
        step = (log_time - t0) // dt_ns
        f = features[step]
        if f["valid"] != 1:
            continue
        if len(m.circles) != len(f["points"]) // 2:
            fail(f"step {step}: {len(m.circles)} circles for {len(f['points']) // 2} points")
        for i, c in enumerate(m.circles):
            x, y = f["points"][2 * i], f["points"][2 * i + 1]
            # Features are pixels from the principal point on every arm.
            ex, ey = (319.5 + x + 0.5) / a.scale, (239.5 + y + 0.5) / a.scale
            if abs(c.position.x - ex) > 1e-9 or abs(c.position.y - ey) > 1e-9:
                fail(f"step {step}: circle {i} at ({c.position.x}, {c.position.y}), feature at ({ex}, {ey})")
            circles += 1
    for log_time, m in transforms:
        step = (log_time - t0) // dt_ns
        by = {tf.child_frame_id: tf for tf in m.transforms}
        if a.serial:
            # Each frame in the world; the camera where the plant says it is.
            n = len(states[step]["q"])
            for child in ["slave_base"] + [f"slave_link{i}" for i in range(1, n + 1)] + ["slave_camera", "target"]:
                if child not in by or by[child].parent_frame_id != "world":
                    fail(f"step {step}: no frame {child} in the world")
            tr = by["slave_camera"].translation
            cam = truths[step]["slave_tip"]
            if max(abs(tr.x - cam[0]), abs(tr.y - cam[1]), abs(tr.z - cam[2])) > 1e-12:
                fail(f"step {step}: camera frame at ({tr.x}, {tr.y}, {tr.z}), the plant's camera at {cam}")
            continue
        q1, q2 = states[step]["q"]
        x = y = th = 0.0
        for child in ("slave_link1", "slave_link2", "slave_camera"):
            tf = by[child]
            tr, r = tf.translation, tf.rotation
            x, y = x + math.cos(th) * tr.x - math.sin(th) * tr.y, y + math.sin(th) * tr.x + math.cos(th) * tr.y
            th += 2 * math.atan2(r.z, r.w)
        tip = (0.4 * math.cos(q1) + 0.4 * math.cos(q1 + q2), 0.4 * math.sin(q1) + 0.4 * math.sin(q1 + q2))
        if abs(x - tip[0]) > 1e-12 or abs(y - tip[1]) > 1e-12:
            fail(f"step {step}: camera at ({x}, {y}), forward kinematics ({tip[0]}, {tip[1]})")
        if by["slave_link1"].parent_frame_id != "world" or not by["slave_camera"].child_frame_id.endswith("camera"):
            fail("frame tree: world → … → …camera expected")
    print(json.dumps({
        "messages": sum(counts.values()), "channels": len(counts), "images": n_img,
        "annotations": len(annotations), "circles_checked": circles, "transforms": len(transforms),
        "arrays_checked": arrays_checked,
        "json_messages_validated": validated,
        "schema_violations": sum(violations.values()),
        "schema_violations_by_field": dict(sorted(violations.items())[:20]),
        "steps": steps, "span_s": (max(times) - t0) / 1e9, "scenario": sc.get("scenario"),
        "chunks": len(summary.chunk_indexes) if summary else None,
        "compression": sorted({c.compression for c in summary.chunk_indexes}) if summary else None,
    }))


if __name__ == "__main__":
    main()
