"""The controller contract.

A controller sees the measurements of one control step and returns a damper voltage [V];
it may keep state.  Two kinds exist:

* :class:`CompiledController` -- built-in controllers whose step runs inside the compiled
  closed loop (see :mod:`semiactive.control.dispatch`).  They also run through the Python
  path, so every front end (simulation, a rig runtime) can drive them step by step.
* :class:`PythonController` -- any object with ``reset(seed)`` and ``step(measurement)``;
  runs through the slower Python path of :func:`semiactive.simulation.simulate`
  (a few microseconds of interpreter overhead per control step).

Example of a user controller (Python path)::

    from semiactive import simulate
    from semiactive.control import PythonController

    class BangBangSkyhook(PythonController):
        name = "my-skyhook"

        def step(self, m):
            return 2.25 if m.body_vel * m.susp_vel > 0 else 0.0

    result = simulate(controller=BangBangSkyhook(), road="sine:amplitude=0.04,frequency=2")

Every controller's output is saturated to [0, v_max] by the loop; a non-finite output is
replaced by 0 V (the safe, least-damping state).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from semiactive.control.measurements import Measurement
from semiactive.models.damper import SpencerDamper
from semiactive.models.vehicle import QuarterCar


@dataclass(frozen=True)
class ControlContext:
    """What a controller may know about the system it controls when it is set up.

    Attributes
    ----------
    vehicle : QuarterCar
        Vehicle parameters (a model-based controller may use them or its own).
    damper : SpencerDamper or None
        MR damper parameters (None for the passive car).
    period : float
        Control period [s].
    v_max : float
        Highest admissible voltage [V].
    seed : int
        Seed for any randomness of the controller.
    road_preview : ndarray or None
        The road on the integration grid [m] (simulation only; None on a rig).
    road_dt : float
        Grid step of ``road_preview`` [s].
    """

    vehicle: QuarterCar
    damper: SpencerDamper | None
    period: float
    v_max: float
    seed: int = 0
    road_preview: np.ndarray | None = None
    road_dt: float = 0.0


class Controller(ABC):
    """Base class of all controllers."""

    #: Short name used in tables and result metadata.
    name: str = "controller"
    #: Names of per-step diagnostic columns the controller writes (e.g. gains).
    log_names: tuple[str, ...] = ()
    #: Units of the diagnostic columns.
    log_units: dict[str, str] = {}
    #: True when the controller needs the MR damper (False only for the passive car).
    uses_mr_damper: bool = True
    #: Sensor channels it cannot work without (names of semiactive.sensing.CHANNELS).
    requires: tuple[str, ...] = ()

    def setup(self, ctx: ControlContext) -> None:  # noqa: B027 - optional hook
        """Called once before a run with the system description."""

    def reset(self, seed: int | None = None) -> None:  # noqa: B027 - optional hook
        """Reset internal state (called at the start of every run)."""

    @abstractmethod
    def step(self, m: Measurement) -> float:
        """Return the commanded voltage [V] for the measurements ``m``."""

    def config(self) -> dict[str, Any]:
        """JSON-serialisable description (stored in result files)."""
        return {"type": self.name}

    def log(self) -> tuple[float, ...]:
        """Diagnostics of the last step (same order as :attr:`log_names`)."""
        return ()


class PythonController(Controller):
    """Convenience base for user controllers written in Python (see module docstring)."""

    name = "python"

    def step(self, m: Measurement) -> float:  # pragma: no cover - abstract in spirit
        raise NotImplementedError


class CompiledController(Controller):
    """A controller with a compiled step function (kind id in the dispatcher).

    Subclasses implement :meth:`pack`, returning the float parameters, int parameters and
    initial state arrays that their ``@njit`` step function receives.  :meth:`step` runs
    the same compiled function from Python, so both paths give identical voltages.
    """

    kind: int = -1

    def __init__(self) -> None:
        self._packed: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._ctx: ControlContext | None = None
        self._log = np.zeros(max(len(self.log_names), 1))

    @abstractmethod
    def pack(self, ctx: ControlContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (fp float64, ip int64, state float64) for the compiled step."""

    def setup(self, ctx: ControlContext) -> None:
        self._ctx = ctx
        self._packed = None

    def reset(self, seed: int | None = None) -> None:
        if self._ctx is None:
            raise RuntimeError(f"controller {self.name!r}: setup() must be called before reset()")
        ctx = (
            self._ctx
            if seed is None
            else ControlContext(**{**self._ctx.__dict__, "seed": int(seed)})
        )
        fp, ip, st = self.pack(ctx)
        self._packed = (
            np.ascontiguousarray(fp, dtype=np.float64),
            np.ascontiguousarray(ip, dtype=np.int64),
            np.ascontiguousarray(st, dtype=np.float64),
        )

    def packed_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fresh copies of the packed arrays for one run."""
        if self._packed is None:
            self.reset()
        assert self._packed is not None
        return tuple(a.copy() for a in self._packed)  # type: ignore[return-value]

    def step(self, m: Measurement) -> float:
        from semiactive.control.dispatch import controller_step

        if self._packed is None:
            self.reset()
        assert self._packed is not None
        fp, ip, st = self._packed
        return float(controller_step(self.kind, fp, ip, st, m.to_array(), self._log))

    def log(self) -> tuple[float, ...]:
        return tuple(float(v) for v in self._log[: len(self.log_names)])
