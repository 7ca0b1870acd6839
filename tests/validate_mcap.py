#!/usr/bin/env python3
"""Independent check of hilrig recordings with the Python `mcap` and `jsonschema` packages.

Reads each recording with a reader that shares no code with the rig, validates every JSON
message against its channel's jsonschema, and optionally checks the sample counts.

    python3 tests/validate_mcap.py [--expect N] RECORDING.mcap...

Exit status 0 when every file is valid, 1 otherwise. A file the reader cannot read (cut off,
damaged, not MCAP) is reported as INVALID with the reader's reason, never with a traceback.
"""
import argparse
import json
import sys
from collections import Counter
from pathlib import Path

import jsonschema
from mcap.reader import make_reader

# The cyclic channels (one message per tick of their topic), from the channel table
# (`recording::channels::CHANNELS`, written to channels.json and checked by tests/tests/docs.rs).
with open(Path(__file__).with_name("channels.json"), encoding="utf-8") as table:
    CYCLIC = tuple(c["name"] for c in json.load(table)["channels"] if c["cyclic"])


def validate(path, expect):
    counts = Counter()
    try:
        return check(path, expect, counts)
    except Exception as e:  # the reader's errors have no common base class
        reason = f"{type(e).__name__}: {e}".strip().replace("\n", " ")
        return [f"{path}: cannot be read as a complete MCAP file: {reason}"], counts


def check(path, expect, counts):
    problems = []
    validators = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None:
            return [f"{path}: no summary section (unfinished file?)"], counts
        attachments = [a.name for a in reader.iter_attachments()]
        if "config.toml" not in attachments:
            problems.append(f"{path}: no config.toml attachment (found {attachments})")
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        if "rig" not in metadata:
            problems.append(f"{path}: no `rig` metadata record")
        for schema, channel, message in reader.iter_messages():
            counts[channel.topic] += 1
            if schema is None or schema.encoding != "jsonschema" or channel.message_encoding != "json":
                problems.append(f"{path}: {channel.topic} is not json/jsonschema")
                continue
            v = validators.get(schema.id)
            if v is None:
                s = json.loads(schema.data)
                cls = jsonschema.validators.validator_for(s)
                cls.check_schema(s)
                v = validators[schema.id] = cls(s)
            try:
                v.validate(json.loads(message.data))
            except jsonschema.ValidationError as e:
                if len(problems) < 20:
                    problems.append(f"{path}: {channel.topic} message {counts[channel.topic]}: {e.message}")
    for topic in CYCLIC:
        if expect is not None and counts[topic] != expect:
            problems.append(f"{path}: {topic} has {counts[topic]} messages, expected {expect}")
    return problems, counts


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recordings", nargs="+")
    parser.add_argument("--expect", type=int, help="messages expected on each cyclic channel")
    args = parser.parse_args()
    failed = False
    for path in args.recordings:
        problems, counts = validate(path, args.expect)
        listing = ", ".join(f"{t} {n}" for t, n in sorted(counts.items()))
        if problems:
            failed = True
            print(f"INVALID {path}: {listing}")
            for p in problems:
                print(f"  {p}")
        else:
            print(f"valid {path}: {listing}; every message matches its schema")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
