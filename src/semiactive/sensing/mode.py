"""Whether a run measures through sensors and the estimator, as a compile-time constant.

numba types a :class:`SensingMode` member as the *literal* integer it stands for (as the
controller kinds, :mod:`semiactive.control.kinds`), so the simulation loop compiled for an
``IDEAL`` run leaves out the sensor model and the Kalman estimator (a few seconds of a cold
start), and one compiled for ``MEASURED`` leaves out the full-state copy.  A plain ``int``
(the batch path, where runs of one group may differ) compiles both, with the same results.

This module imports nothing of the package.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Any

from numba import types
from numba.extending import typeof_impl


class SensingMode(IntEnum):
    """``IDEAL`` (1): the controller reads the true state; ``MEASURED`` (0): sensors and
    estimator."""

    MEASURED = 0
    IDEAL = 1


@typeof_impl.register(SensingMode)
def _typeof_mode(val: SensingMode, c: Any) -> types.IntegerLiteral:
    return _MODE_TYPES[val]  # one immutable numba type per member, built once


_MODE_TYPES = {m: types.IntegerLiteral(int(m)) for m in SensingMode}
