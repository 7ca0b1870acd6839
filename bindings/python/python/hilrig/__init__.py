"""Your own controller on the hilrig rig, in Python.

Start the plant and the recorder with ``rig run --controller external``; it prints the
``--config`` and ``--namespace`` to attach with. Then either iterate::

    with hilrig.Controller(config, namespace=ns) as rig:
        for state in rig:
            rig.send((f1, f2))

or hand a function to :func:`run`::

    hilrig.run(lambda state: (f1, f2), config=config, namespace=ns)

The library does what the built-in ``rig-controller`` does besides the law: the start
handshake and scenario agreement, heartbeats, liveness, the CiA 402 enable sequence and stop.
Each state carries the scenario's reference (``q_nominal``, ``qdd_desired``, ...) and its
rough ``model``, so a law reproduces a built-in one bit for bit.
"""

from ._hilrig import (
    ConfigError,
    Controller,
    HilrigError,
    LostPeerError,
    Model,
    State,
    run,
)

__all__ = [
    "ConfigError",
    "Controller",
    "HilrigError",
    "LostPeerError",
    "Model",
    "State",
    "run",
]
