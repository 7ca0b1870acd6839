"""Helpers for the package's tests: they run the rig's real binaries (``target/release`` by
default, ``HILRIG_BIN=DIR`` for another folder) and the examples as a user would."""

import itertools
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
BIN = Path(os.environ.get("HILRIG_BIN", ROOT / "target" / "release"))
EXAMPLES = ROOT / "examples" / "python"
_next = itertools.count()


def rig_binary() -> Path:
    rig = BIN / "rig"
    if not rig.exists():
        pytest.fail(f"{rig} is missing: run `cargo build --release` first (or set HILRIG_BIN)")
    return rig


def namespace(tag: str) -> str:
    """A namespace no other test (or test process) uses."""
    return f"py-{tag}-{os.getpid()}-{next(_next)}"


class ExternalRig:
    """``rig run --controller external``: the plant and the recorder, waiting for a controller."""

    def __init__(self, scenario: Path, output: Path, tag: str, *extra: str):
        self.namespace = namespace(tag)
        self.output = output
        self.process = subprocess.Popen(
            [str(rig_binary()), "run", str(scenario), "--controller", "external",
             "--namespace", self.namespace, "--output", str(output), *extra],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.said = []
        for line in self.process.stdout:
            self.said.append(line)
            if "waiting for an outside controller" in line:
                self.config = line.split("--config ")[1].split(" ")[0]
                assert f"--namespace {self.namespace}" in line, line
                break
        else:
            raise AssertionError("rig ended before saying how to attach:\n" + "".join(self.said)
                                 + self.process.stderr.read())

    def attach(self, *command: str, **kwargs) -> subprocess.CompletedProcess:
        """Runs a controller (e.g. an example) with this rig's --config and --namespace."""
        return subprocess.run(
            [*command, "--config", self.config, "--namespace", self.namespace],
            capture_output=True,
            text=True,
            **kwargs,
        )

    def wait(self):
        out, err = self.process.communicate(timeout=120)
        self.said.append(out)
        return self.process.returncode, "".join(self.said), err


def example(name: str):
    return [sys.executable, str(EXAMPLES / name)]


def rig(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(rig_binary()), *args], capture_output=True, text=True)


def builtin_lockstep(scenario: Path, output: Path, duration: str) -> None:
    run = rig("run", str(scenario), "--mode", "lockstep", "--duration", duration,
              "--namespace", namespace("builtin"), "--quiet", "--output", str(output))
    assert run.returncode == 0, run.stderr
