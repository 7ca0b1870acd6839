#!/usr/bin/env python3
"""Independent check of hilrig recordings with the Python `mcap`, `mcap-ros1-support` and `jsonschema` packages.

Reads each recording with a reader that shares no code with the rig, validates every JSON
message against its channel's jsonschema, decodes every ros1 message (format 3's raw samples,
schema encoding ros1msg) with `mcap-ros1-support` and checks that it has every field its schema
names, with the declared lengths, and that it serializes back to the recorded bytes; optionally
checks the sample counts.

    python3 tests/validate_mcap.py [--expect N] [--same-as FORMAT2.mcap] RECORDING.mcap...

With --same-as, each format-3 RECORDING's raw messages must agree, field by field, with the JSON
records of FORMAT2.mcap, a format-2 recording of the same lockstep run: each field of the JSON
record (`t` is the raw message's log time; `drive_state` names are the schema's constants,
`applied_command` -1 is 2^64 - 1 in the raw sample; a law's fields are the diagnostics schema's
named slots, its flags bits of `flags`). Raw-only fields (the wall-clock `published_ns` etc.,
`law_values_unused`) are not compared.

Exit status 0 when every file is valid, 1 otherwise. A file the reader cannot read (cut off,
damaged, not MCAP) is reported as INVALID with the reader's reason, never with a traceback.
"""
import argparse
import io
import json
import math
import sys
from collections import Counter
from pathlib import Path

import jsonschema
from mcap.reader import make_reader

# The cyclic channels (one message per tick of their topic), from the channel table
# (`recording::channels::CHANNELS`, written to channels.json and checked by tests/tests/docs.rs).
with open(Path(__file__).with_name("channels.json"), encoding="utf-8") as table:
    CYCLIC = tuple(c["name"] for c in json.load(table)["channels"] if c["cyclic"])

U64_MAX = 2**64 - 1


def ros1_fields(definition):
    """A ros1msg definition's fields: [(name, type, length or None, {constant value: name})],
    each with the constants declared right before it (how the viewers associate them)."""
    fields, constants = [], {}
    for line in definition.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if "=" in line:
            _, assignment = line.split(None, 1)
            name, value = (x.strip() for x in assignment.split("=", 1))
            constants[int(value)] = name
            continue
        ty, name = line.split()
        length = None
        if "[" in ty:
            ty, n = ty[:-1].split("[")
            length = int(n) if n else None
        fields.append((name, ty, length, constants))
        constants = {}
    return fields


def as_list(value):
    """An array field as decoded: genpy gives uint8 arrays as bytes."""
    return list(value) if isinstance(value, (bytes, bytearray, list, tuple)) else None


def check_ros1(decoded, data, fields):
    """What is wrong with one decoded ros1 message, or None."""
    for name, ty, length, _ in fields:
        if not hasattr(decoded, name):
            return f"field {name} ({ty}) not decoded"
        if length is not None:
            value = as_list(getattr(decoded, name))
            if value is None or len(value) != length:
                return f"field {name}: {getattr(decoded, name)!r} is not {length} values"
    out = io.BytesIO()
    decoded.serialize(out)
    if out.getvalue() != data:
        return f"serialized again, the decoded message is {len(out.getvalue())} bytes, not the recorded {len(data)}"
    return None


def validate(path, expect, raw=None):
    counts = Counter()
    try:
        return check(path, expect, counts, raw)
    except ModuleNotFoundError as e:
        return [f"{path}: its ros1 channels need Python's {e.name} (pip install mcap-ros1-support)"], counts
    except Exception as e:  # the reader's errors have no common base class
        reason = f"{type(e).__name__}: {e}".strip().replace("\n", " ")
        return [f"{path}: cannot be read as a complete MCAP file: {reason}"], counts


def check(path, expect, counts, raw):
    """Checks one file; `raw`, if given, collects each ros1 channel's decoded messages:
    topic -> (fields, [(log time, message)])."""
    problems = []
    validators = {}
    decoders = {}  # schema id -> (ros1 decoder, fields)
    faults = {}  # topic -> [ros1 messages that fail, the first one's number and fault]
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
            if schema is not None and schema.encoding == "ros1msg" and channel.message_encoding == "ros1":
                d = decoders.get(schema.id)
                if d is None:
                    # imported here: format-2 files need only `mcap` and `jsonschema`
                    from mcap_ros1.decoder import DecoderFactory

                    fields = ros1_fields(schema.data.decode())
                    d = decoders[schema.id] = (DecoderFactory().decoder_for(channel.message_encoding, schema), fields)
                try:
                    decoded = d[0](message.data)
                    fault = check_ros1(decoded, message.data, d[1])
                except Exception as e:  # genpy's errors (struct.error, its DeserializationError)
                    fault = f"{type(e).__name__}: {e}"
                if fault:
                    faults.setdefault(channel.topic, [0, counts[channel.topic], fault])[0] += 1
                elif raw is not None:
                    raw.setdefault(channel.topic, (d[1], [], schema.data.decode()))[1].append((message.log_time, decoded))
                continue
            if schema is None or schema.encoding != "jsonschema" or channel.message_encoding != "json":
                problems.append(f"{path}: {channel.topic} is neither json/jsonschema nor ros1/ros1msg")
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
    for topic, (n, first, fault) in faults.items():
        problems.append(f"{path}: {topic}: {n} of {counts[topic]} ros1 messages fail, first message {first}: {fault}")
    for topic in CYCLIC:
        if expect is not None and counts[topic] != expect:
            problems.append(f"{path}: {topic} has {counts[topic]} messages, expected {expect}")
    return problems, counts


def json_records(path):
    """The cyclic channels' JSON records of a format-2 recording: topic -> [(log time, record)]."""
    records = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(topics=list(CYCLIC)):
            if channel.message_encoding != "json":
                raise ValueError(f"{path}: {channel.topic} is {channel.message_encoding}, not json (not format 2)")
            records.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))
    return records


def same_value(record_value, raw_value):
    if isinstance(record_value, float) or isinstance(raw_value, float):
        return float(record_value) == float(raw_value) or (math.isnan(record_value) and math.isnan(raw_value))
    return record_value == raw_value


def differences(topic, record, log_time, decoded, fields, definition):
    """The fields of a JSON record that the decoded raw message does not agree with."""
    by_name = {f[0]: f for f in fields}
    flags = by_name.get("flags")
    out = []
    for name, want in record.items():
        if name == "t":
            # logical time: the raw message's log time, k x period
            got = log_time / 1e9
            if abs(got - want) > 1e-9 * max(1.0, abs(want)):
                out.append(f"t {want} but log time {log_time} ns")
            continue
        if name == "law" and topic == "/controller/diagnostics":
            # the law's name is in the schema's title (`... of law `rfpt`: ...`), its id in `law`
            if f"of law `{want}`" not in definition.split("\n", 1)[0]:
                out.append(f"law {want} but the schema's title is {definition.splitlines()[0]!r}")
            continue
        # an array of the record may be one scalar field per element in the schema (`name_1`, ...)
        split = [by_name.get(f"{name}_{i + 1}") for i in range(len(want))] if isinstance(want, list) else []
        if name not in by_name and split and all(split):
            by_name[name] = (name, split[0][1], len(split), split[0][3])
            elements = [getattr(decoded, f[0]) for f in split]
        else:
            elements = None
        if name in by_name:
            got = getattr(decoded, name) if elements is None else elements
            _, ty, length, constants = by_name[name]
            if name == "drive_state":
                got = [constants.get(v, "UNKNOWN").lower().replace("_", "-") for v in as_list(got)]
            elif name == "applied_command" and want == -1:
                want = U64_MAX
            elif length is not None:
                got = as_list(got)
            if length is not None:
                if not isinstance(want, list) or len(want) != len(got) or not all(map(same_value, want, got)):
                    out.append(f"{name} {want} but raw {got}")
            elif not same_value(want, got):
                out.append(f"{name} {want} but raw {got}")
        elif isinstance(want, bool) and flags is not None:
            bit = {v: k for k, v in flags[3].items()}.get(f"FLAG_{name.upper()}")
            if bit is None:
                out.append(f"{name}: no constant FLAG_{name.upper()} among flags' constants")
            elif bool(decoded.flags & bit) != want:
                out.append(f"{name} {want} but flags {decoded.flags} (bit {bit})")
        else:
            out.append(f"{name}: no such field in the raw message's schema")
    return out


def compare(path, raw, same_as, records):
    """Format-3 `raw` messages of `path` against the JSON records of format-2 `same_as`."""
    problems = []
    for topic in CYCLIC:
        if topic not in raw:
            problems.append(f"{path}: {topic} has no decoded ros1 messages to compare with {same_as}")
            continue
        fields, msgs, definition = raw[topic]
        want = records.get(topic, [])
        if len(want) != len(msgs):
            problems.append(f"{path}: {topic} has {len(msgs)} messages, {same_as} {len(want)}")
        bad = 0
        for i, ((t3, decoded), (t2, record)) in enumerate(zip(msgs, want)):
            diff = differences(topic, record, t3, decoded, fields, definition)
            if t3 != t2:
                diff.insert(0, f"log time {t3}, in {same_as} {t2}")
            if diff:
                bad += 1
                if bad <= 5:
                    problems.append(f"{path}: {topic} message {i + 1}: {'; '.join(diff[:4])}")
        if bad > 5:
            problems.append(f"{path}: {topic}: {bad} messages differ in all")
    return problems


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recordings", nargs="+")
    parser.add_argument("--expect", type=int, help="messages expected on each cyclic channel")
    parser.add_argument(
        "--same-as",
        metavar="FORMAT2.mcap",
        help="a format-2 recording of the same lockstep run whose JSON records each format-3 recording's raw messages must agree with",
    )
    args = parser.parse_args()
    records = None
    if args.same_as:
        try:
            records = json_records(args.same_as)
        except Exception as e:
            print(f"INVALID {args.same_as}: cannot be read as a format-2 recording: {type(e).__name__}: {e}")
            sys.exit(1)
    failed = False
    for path in args.recordings:
        raw = {} if records is not None else None
        problems, counts = validate(path, args.expect, raw)
        compared = ""
        if records is not None and not problems:
            problems = compare(path, raw, args.same_as, records)
            compared = f"; its raw messages agree with the JSON records of {args.same_as}"
        listing = ", ".join(f"{t} {n}" for t, n in sorted(counts.items()))
        if problems:
            failed = True
            print(f"INVALID {path}: {listing}")
            for p in problems:
                print(f"  {p}")
        else:
            print(f"valid {path}: {listing}; every message matches its schema{compared}")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
