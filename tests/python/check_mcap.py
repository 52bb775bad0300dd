#!/usr/bin/env python3
"""Reads a pipetrack MCAP recording with the `mcap` Python library and checks it.

Usage: check_mcap.py FILE.mcap --frames N [--json]

Checks, each reported by name:
- every expected channel is present, with its schema (name, `jsonschema`
  encoding, valid JSON) and `json` message encoding;
- message counts: detections, track states, commands, truth = N (the run's
  frame count); images = N minus the drops the recorder reported in its
  `pipetrack.recorder` metadata record; annotations = detections;
- log times strictly increasing per frame channel, non-decreasing on the others;
- every message decodes as JSON, every image is a JPEG.
Prints one JSON object with the counts; exit status 1 on any failure.
"""
import argparse
import base64
import json
import sys

from mcap.reader import make_reader

FRAME_CHANNELS = [
    "/camera/image",
    "/camera/annotations",
    "/pipetrack/detection",
    "/pipetrack/track",
    "/pipetrack/command",
    "/pipetrack/truth",
]
OTHER_CHANNELS = ["/pipetrack/legs"] + [f"/pipetrack/heartbeat/{s}" for s in ("capture", "vision", "tracker", "motion")]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("file")
    ap.add_argument("--frames", type=int, required=True)
    args = ap.parse_args()
    failures = []

    with open(args.file, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        schemas = summary.schemas
        for topic in FRAME_CHANNELS + OTHER_CHANNELS:
            c = channels.get(topic)
            if c is None:
                failures.append(f"channel {topic} missing")
                continue
            s = schemas.get(c.schema_id)
            if s is None or s.encoding != "jsonschema" or c.message_encoding != "json":
                failures.append(f"channel {topic}: schema/encoding {s and s.encoding}/{c.message_encoding}")
                continue
            try:
                json.loads(s.data)
            except ValueError as e:
                failures.append(f"schema {s.name}: {e}")
        meta = {}
        for m in reader.iter_metadata():
            if m.name == "pipetrack.recorder":
                meta = dict(m.metadata)
        if not meta:
            failures.append("no pipetrack.recorder metadata")
        counts, last = {}, {}
        for schema, channel, message in reader.iter_messages():
            t = channel.topic
            counts[t] = counts.get(t, 0) + 1
            prev = last.get(t)
            strict = t in FRAME_CHANNELS
            if prev is not None and (message.log_time <= prev if strict else message.log_time < prev):
                failures.append(f"{t}: log time {message.log_time} after {prev}")
            last[t] = message.log_time
            body = json.loads(message.data)
            if t == "/camera/image":
                jpeg = base64.b64decode(body["data"])
                if not (jpeg[:2] == b"\xff\xd8" and body["format"] == "jpeg"):
                    failures.append("an image is not a JPEG")

    n = args.frames
    dropped = int(meta.get("frames_dropped", -1))
    expect = {
        "/pipetrack/detection": n,
        "/pipetrack/track": n,
        "/pipetrack/command": n,
        "/pipetrack/truth": n,
        "/camera/annotations": n,
        "/camera/image": n - dropped,
    }
    for t, e in expect.items():
        if counts.get(t, 0) != e:
            failures.append(f"{t}: {counts.get(t, 0)} messages, expected {e}")
    for t in OTHER_CHANNELS:
        if counts.get(t, 0) == 0:
            failures.append(f"{t}: no messages")
    print(json.dumps({"counts": counts, "recorder": meta, "failures": failures}))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
