#!/usr/bin/env python3
"""Checks of tests/net/two-hosts.sh on the recordings of its runs (read with the `mcap` package).

    check.py realtime LOCAL.mcap ACROSS.mcap   prints misses and state-to-command figures of both
                                                (both recordings finished; figures not asserted)
    check.py slow FILE.mcap                     misses, late commands and the watchdog fault counted
    check.py cut FILE.mcap [PERIOD_MS]          the drives fault at zero torque within the watchdog
    check.py back FILE.mcap                     after the fault, commands are applied again to the end
    check.py shm A.txt B.txt                    the node names of each host's iceoryx2 (find output)

Exit 1 with one line naming what failed.
"""

import json
import sys

from mcap.reader import make_reader

WATCHDOG = 0x8130
ENABLED = "operation-enabled"
ABORTED = 1 << 6  # bus::wire::status::ABORTED


def fail(what):
    print(f"check.py: FAILED: {what}", file=sys.stderr)
    sys.exit(1)


def channel(path, topic):
    """The JSON messages of one channel; the file must be a finished recording (summary, footer)."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        if reader.get_summary() is None:
            fail(f"{path}: no summary: the recording was not finished")
        return [json.loads(m.data) for _, _, m in reader.iter_messages(topics=[topic])]


def percentile(values, q):
    v = sorted(values)
    return v[round((len(v) - 1) * q)] if v else 0


def realtime(local, across):
    rows = []
    for name, path in (("local", local), ("across", across)):
        states = channel(path, "/plant/state")
        timing = channel(path, "/rig/timing")
        lat = [t["state_to_command_ns"] for t in timing]
        last = states[-1]
        rows.append((name, len(states), last["missed_commands"], last["late_commands"],
                     percentile(lat, 0.5) / 1e3, percentile(lat, 0.99) / 1e3))
        print(f"check.py: realtime {name}: {len(states)} states, {last['missed_commands']} missed, "
              f"{last['late_commands']} late; command published after its state p50 "
              f"{rows[-1][4]:.0f} µs, p99 {rows[-1][5]:.0f} µs")


def faults(states):
    return [s for s in states if WATCHDOG in s["error_code"]]


def slow(path):
    states = channel(path, "/plant/state")
    last = states[-1]
    if last["missed_commands"] == 0 or last["late_commands"] == 0:
        fail(f"slow link: {last['missed_commands']} missed, {last['late_commands']} late: both must be counted")
    if not faults(states):
        fail("slow link: the watchdog never faulted")
    events = channel(path, "/rig/events")
    kinds = {e.get("kind") for e in events}
    print(f"check.py: slow link: {len(states)} states, {last['missed_commands']} missed, "
          f"{last['late_commands']} late, watchdog fault at tick {faults(states)[0]['tick']}, "
          f"events {sorted(k for k in kinds if k)}; the recording is finished")


def cut_fault(path):
    """The tick of the watchdog fault, the last tick that applied a fresh command before it."""
    states = channel(path, "/plant/state")
    fault = faults(states)
    if not fault:
        fail(f"{path}: no watchdog fault")
    first = fault[0]["tick"]
    fresh = [s["tick"] for s in states if s["tick"] < first and s["applied_command"] == s["tick"] - 1]
    if not fresh:
        fail(f"{path}: no command applied before the fault")
    return states, first, fresh[-1]


def cut(path, period_ms="1"):
    states, first, fresh = cut_fault(path)
    cycles = first - fresh
    period = float(period_ms)
    if (cycles - 1) * period > 10:
        fail(f"link cut: the drives faulted {cycles} cycles of {period:g} ms after the last command, later than the 10 ms watchdog")
    after = [s for s in states if s["tick"] > first]
    torque = [s for s in after if any(f != 0.0 for f in s["force"])]
    if torque:
        fail(f"link cut: torque {torque[0]['force']} at tick {torque[0]['tick']} after the fault")
    print(f"check.py: link cut: last command applied at tick {fresh}, watchdog fault at tick {first} "
          f"({cycles} cycles, {cycles * period:g} ms), zero torque for the {len(after)} states after it; "
          f"the last state {(states[-1]['tick'] - fresh) * period:g} ms after the last command")


def back(path):
    states, first, _ = cut_fault(path)
    later = [s for s in states if s["tick"] > first]
    enabled = [s for s in later if s["applied_command"] == s["tick"] - 1
               and all(d == ENABLED for d in s["drive_state"])]
    if not enabled:
        fail("controller back: no command applied with the drives enabled after the fault")
    if states[-1]["status"] & ABORTED:
        fail("controller back: the run was aborted")
    print(f"check.py: controller back: watchdog fault at tick {first}, commands applied with the drives "
          f"enabled again from tick {enabled[0]['tick']}, run completed at tick {states[-1]['tick']}")


def shm(a, b):
    names = {}
    for host, path in (("A", a), ("B", b)):
        text = open(path).read()
        names[host] = {n for n in ("rig-plant", "rig-recorder", "rig-controller") if n in text}
    if "rig-controller" in names["A"] or names["B"] & {"rig-plant", "rig-recorder"}:
        fail(f"iceoryx2 nodes: A has {sorted(names['A'])}, B has {sorted(names['B'])}")
    print(f"check.py: iceoryx2 nodes: A {sorted(names['A'])}, B {sorted(names['B'])}: none on the other host")


def main():
    if len(sys.argv) < 3:
        fail(__doc__)
    what, args = sys.argv[1], sys.argv[2:]
    {"realtime": realtime, "slow": slow, "cut": cut, "back": back, "shm": shm}[what](*args)


if __name__ == "__main__":
    main()
