"""Type stubs of the hilrig package (the extension module hilrig._hilrig)."""

from os import PathLike
from types import TracebackType
from typing import Callable, Iterator, Optional, Sequence, Tuple, Type, Union

Pair = Tuple[float, float]

class HilrigError(Exception):
    """A run of the rig failed; the message says why."""

class LostPeerError(HilrigError):
    """A peer of the controller (the plant, or a recorder holding the run back) was lost."""

class ConfigError(HilrigError):
    """The scenario, the namespace, a timeout or the diagnostic names cannot be used."""

class Model:
    """The scenario's rough model of the plant."""

    def inverse_dynamics(self, q: Pair, qd: Pair, qdd: Pair) -> Pair:
        """``H^(q) qdd + C^(q, qd) qd + g^(q)``, as the built-in laws compute it."""

class State:
    """The plant's state at a tick (fields as the wire type ``hilrig::PlantStateV2``), with the
    scenario's reference for it and its rough model."""

    @property
    def tick(self) -> int: ...
    @property
    def q(self) -> Pair:
        """Wheel angle [rad], radial position [m] (true)."""
    @property
    def qd(self) -> Pair: ...
    @property
    def qdd(self) -> Pair: ...
    @property
    def force(self) -> Pair:
        """Force applied over the previous interval [N m, N]."""
    @property
    def disturbance(self) -> Pair: ...
    @property
    def q_measured(self) -> Pair:
        """What the drive reports; the built-in laws use the measured values."""
    @property
    def qd_measured(self) -> Pair: ...
    @property
    def qdd_measured(self) -> Pair: ...
    @property
    def applied_command(self) -> int: ...
    @property
    def missed_commands(self) -> int: ...
    @property
    def late_commands(self) -> int: ...
    @property
    def published_ns(self) -> int: ...
    @property
    def scheduled_ns(self) -> int: ...
    @property
    def status(self) -> int:
        """Status bits (FINAL 1, STOPPED 2, HELD 4, FAULT 8, SATURATED 16, NO_ACCELERATION 32, ABORTED 64)."""
    @property
    def watchdog(self) -> int: ...
    @property
    def statusword(self) -> Tuple[int, int]:
        """CiA 402 statusword per axis."""
    @property
    def error_code(self) -> Tuple[int, int]:
        """CiA 402 error code per axis (0x8130: watchdog)."""
    @property
    def drive_state(self) -> Tuple[int, int]:
        """CiA 402 drive state per axis (4: operation enabled, 7: fault)."""
    @property
    def enabled(self) -> bool:
        """Both drives are operation-enabled: the force sent is applied (else sent as 0)."""
    @property
    def is_final(self) -> bool: ...
    @property
    def q_nominal(self) -> Pair:
        """The nominal trajectory at this tick."""
    @property
    def qd_nominal(self) -> Pair: ...
    @property
    def qdd_nominal(self) -> Pair: ...
    @property
    def error(self) -> Pair:
        """``q_measured - q_nominal``."""
    @property
    def error_rate(self) -> Pair:
        """``qd_measured - qd_nominal``."""
    @property
    def qdd_desired(self) -> Pair:
        """``qdd_nominal - 2 lam error_rate - lam**2 error`` (the PD-type prescription)."""
    @property
    def lam(self) -> float:
        """The scenario's lambda [1/s]."""
    @property
    def model(self) -> Model: ...

class Controller(Iterator[State]):
    """A controller on a running rig: an iterator of the plant's states; answer each with
    :meth:`send` before taking the next. The GIL is released while waiting; Ctrl-C ends the
    run cleanly, then raises ``KeyboardInterrupt``."""

    def __init__(
        self,
        config: Union[str, PathLike],
        namespace: str = "default",
        diagnostics: Sequence[str] = (),
        start_timeout: Optional[float] = None,
        peer_timeout: Optional[float] = None,
    ) -> None: ...
    def __iter__(self) -> "Controller": ...
    def __next__(self) -> State: ...
    def send(self, force: Pair, diagnostics: Optional[Sequence[float]] = None) -> None:
        """Answers the state taken last (force sent as 0 until both drives are enabled)."""
    @property
    def model(self) -> Model: ...
    def stop(self) -> None:
        """Asks the run to stop, as Ctrl-C does."""
    def close(self) -> None:
        """Leaves the rig; with a state unanswered, as a controller that crashed."""
    def __enter__(self) -> "Controller": ...
    def __exit__(
        self,
        exc_type: Optional[Type[BaseException]],
        exc: Optional[BaseException],
        tb: Optional[TracebackType],
    ) -> bool: ...

def run(
    step: Callable[[State], object],
    config: Union[str, PathLike],
    namespace: str = "default",
    diagnostics: Sequence[str] = (),
    start_timeout: Optional[float] = None,
    peer_timeout: Optional[float] = None,
) -> int:
    """Calls ``step(state) -> (f1, f2)`` (``((f1, f2), values)`` with diagnostics) on every
    state and returns the number answered. An exception or a wrong shape (``TypeError``)
    leaves the state unanswered: the plant's watchdog faults the drives."""
