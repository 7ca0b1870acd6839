"""docs/protocol.md is enough to read a running rig with iceoryx2's own Python package: the
ctypes structure and its type name are built from the document's tables alone (offsets,
sizes, types, and the hash rule it states), then states are received from a realtime rig."""

import ctypes
import re
import subprocess
import time

import pytest

from conftest import ROOT, namespace, rig_binary

iox2 = pytest.importorskip("iceoryx2")

SCALARS = {
    "u8": ctypes.c_uint8, "u16": ctypes.c_uint16, "u32": ctypes.c_uint32,
    "u64": ctypes.c_uint64, "f64": ctypes.c_double, "f32": ctypes.c_float,
}


def fnv1a(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def table(doc: str, type_name: str):
    """The rows (offset, size, field, type) of the table under `### <type_name>`."""
    section = doc.split(f"### {type_name}\n", 1)[1].split("\n### ", 1)[0]
    rows = []
    for line in section.splitlines():
        m = re.match(r"\|\s*(\d+)\s*\|\s*(\d+)\s*\|\s*`(\w+)`\s*\|\s*`([^`]+)`\s*\|", line)
        if m:
            rows.append((int(m[1]), int(m[2]), m[3], m[4]))
    assert rows, f"no table under {type_name}"
    return rows


def ctype(spelled: str):
    m = re.fullmatch(r"\[(\w+);(\d+)\]", spelled)
    if m:
        return SCALARS[m[1]] * int(m[2])
    return SCALARS[spelled]


def structure(doc: str, name: str):
    rows = table(doc, f"hilrig::{name}")
    canon = "".join(f"{f}:{t}@{o}+{s};" for o, s, f, t in rows)
    fields = [(f, ctype(t)) for _, _, f, t in rows]
    align = max(ctypes.alignment(c) for _, c in fields)
    size = -(-(rows[-1][0] + rows[-1][1]) // align) * align
    full = f"hilrig::{name}@{fnv1a(f'{name}{{{canon}}}size={size};align={align}'.encode()):016x}"

    class Wire(ctypes.Structure):
        _fields_ = fields

        @staticmethod
        def type_name() -> str:
            return full

    for o, s, f, _ in rows:
        assert (getattr(Wire, f).offset, getattr(Wire, f).size) == (o, s), f
    assert ctypes.sizeof(Wire) == size
    return Wire, full


def test_states_of_a_running_rig_read_with_the_documented_layout(tmp_path):
    doc = (ROOT / "docs" / "protocol.md").read_text()
    State, name = structure(doc, "PlantStateV2")
    assert f"`{name}`" in doc, "the document states the name its own rule gives"
    ns = namespace("protocol")
    rig = subprocess.Popen(
        [str(rig_binary()), "run", str(ROOT / "configs" / "paper" / "pd.toml"), "--mode",
         "realtime", "--duration", "3", "--namespace", ns, "--quiet",
         "--output", str(tmp_path / "rt.mcap")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
        node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
        service_name = iox2.ServiceName.new(f"rig/{ns}/plant/state")
        # Open, never create: the plant creates the service with the rig's settings.
        deadline = time.monotonic() + 60
        while True:
            try:
                service = node.service_builder(service_name).publish_subscribe(State).open()
                break
            except Exception:
                assert time.monotonic() < deadline and rig.poll() is None, "no plant/state service"
                time.sleep(0.01)
        subscriber = service.subscriber_builder().create()
        states = []
        while rig.poll() is None or not states or not states[-1].status & 1:
            sample = subscriber.receive()
            if sample is None:
                if rig.poll() is not None:
                    break
                time.sleep(0.0005)
                continue
            s = sample.payload().contents
            states.append(State.from_buffer_copy(s))
        rig.wait(timeout=60)
    finally:
        if rig.poll() is None:
            rig.kill()
    assert rig.returncode == 0, rig.stderr.read()
    assert len(states) > 1000, len(states)
    ticks = [s.tick for s in states]
    assert ticks == sorted(ticks) and len(set(ticks)) == len(ticks)
    last = states[-1]
    assert last.tick == 3000 and last.status & 1, (last.tick, last.status)
    for s in states:
        assert 0.5 < s.q[1] < 1.5, s.q[1]  # the radial position stays near 1 m
        assert s.drive_state[0] in range(1, 8) and s.drive_state[1] in range(1, 8)
        assert s.reserved[:] == [0] * 6
    # Once enabled, the drives stay enabled (4) for the rest of this run.
    assert states[-2].drive_state[:] == [4, 4]
