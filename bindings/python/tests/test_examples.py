"""The Python examples against a real rig, as a user runs them."""

import json

from conftest import ROOT, ExternalRig, builtin_lockstep, example, rig

PD = ROOT / "configs" / "paper" / "pd.toml"
RFPT = ROOT / "configs" / "paper" / "rfpt-disturbed.toml"


def test_pd_py_in_lockstep_is_bit_identical_to_the_built_in_pd(tmp_path):
    builtin = tmp_path / "builtin.mcap"
    builtin_lockstep(PD, builtin, "1")
    external = tmp_path / "external.mcap"
    r = ExternalRig(PD, external, "pd", "--mode", "lockstep", "--duration", "1")
    controller = r.attach(*example("pd.py"))
    code, out, err = r.wait()
    assert controller.returncode == 0, controller.stderr
    assert "answered 1001 states" in controller.stdout
    assert code == 0, err
    compared = rig("compare", str(builtin), str(external),
                   "--channels", "/plant/state,/controller/command")
    assert compared.returncode == 0, compared.stdout + compared.stderr


def test_rfpt_py_tracks_the_disturbed_trajectory(tmp_path):
    out_file = tmp_path / "rfpt.mcap"
    r = ExternalRig(RFPT, out_file, "rfpt", "--mode", "lockstep", "--duration", "2")
    controller = r.attach(*example("rfpt.py"))
    code, out, err = r.wait()
    assert controller.returncode == 0, controller.stderr
    assert "answered 2001 states" in controller.stdout
    assert code == 0, err
    # `rig: RMS tracking error: q1 1.234e-4 rad, q2 5.678e-5 m`
    line = next(l for l in out.splitlines() if "RMS tracking error" in l)
    q1 = float(line.split("q1 ")[1].split(" ")[0])
    q2 = float(line.split("q2 ")[1].split(" ")[0])
    # The built-in rfpt on this scenario stays well below 1e-2 on both axes; a law that
    # left its basin, or never ran (drives not enabled), is far above.
    assert q1 < 1e-2 and q2 < 1e-2, line


def events(recording):
    from mcap.reader import make_reader

    with open(recording, "rb") as f:
        reader = make_reader(f)
        return [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/rig/events"])]


def controller_fails(tmp_path, body: str, expected: str):
    """A step that fails at tick 300 in realtime: traceback, exit 1, the plant's watchdog
    faults both drives, and the recording is finished with the fault."""
    script = tmp_path / "bad.py"
    script.write_text(
        "import argparse, hilrig\n"
        "p = argparse.ArgumentParser()\n"
        "p.add_argument('--config'); p.add_argument('--namespace')\n"
        "a = p.parse_args()\n"
        "def step(s):\n"
        "    if s.tick == 300:\n"
        f"        {body}\n"
        "    return s.model.inverse_dynamics(s.q_measured, s.qd_measured, s.qdd_desired)\n"
        "hilrig.run(step, config=a.config, namespace=a.namespace)\n"
    )
    recording = tmp_path / "bad.mcap"
    r = ExternalRig(PD, recording, "bad", "--mode", "realtime", "--duration", "10",
                    "--peer-timeout", "1")
    import sys

    controller = r.attach(sys.executable, str(script))
    code, out, err = r.wait()
    assert controller.returncode == 1, controller.stderr
    assert "Traceback" in controller.stderr, controller.stderr
    assert expected in controller.stderr, controller.stderr
    assert recording.exists(), err
    found = events(recording)
    faults = [e for e in found if e.get("kind") == "drive-fault"]
    assert len(faults) >= 2, found
    assert all("0x8130" in e["detail"] for e in faults), faults
    axes = {e["detail"].split(":")[0] for e in faults}
    assert axes == {"axis 1", "axis 2"}, faults
    return found


def test_an_exception_in_step_leaves_the_drives_to_their_watchdog(tmp_path):
    controller_fails(tmp_path, "raise RuntimeError('the law broke')", "RuntimeError: the law broke")


def test_a_wrong_return_shape_is_a_type_error_naming_what_was_expected(tmp_path):
    controller_fails(tmp_path, "return 1.0", "TypeError: step's return value must be the force per axis, a pair of floats (f1, f2); got float 1.0")
