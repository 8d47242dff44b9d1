"""Controllers: the controller contract, built-in compiled controllers, the registry.

Adding a compiled controller takes three steps, none of them in the simulation core:

1. its own module, say ``control/mylaw.py``: an ``@numba.njit(cache=True, error_model="numpy")`` step function
   ``mylaw_step(fp, ip, state, meas, log) -> voltage`` reading its packed vectors through
   named layouts (``MyFp = layout("MyFp", gain=1, ...)``, :mod:`semiactive.base.layout`), and
   a :class:`CompiledController` subclass whose ``pack(ctx)`` returns ``pack(MyFp, ...)``,
   the int vector and the initial state, with ``kind = Kind.MYLAW``;
2. one line in the kinds table :class:`semiactive.control.kinds.Kind`:
   ``MYLAW = 8, "semiactive.control.mylaw:mylaw_step"``;
3. one registry entry in :data:`semiactive.control.registry.CONTROLLERS` (its name and
   options for ``--controller``).

The dispatcher (:mod:`semiactive.control.dispatch`) finds the step function through the
kinds table, and a run compiles only the controller it uses.  The contract tests
(``tests/control/test_contract.py``, ``tests/control/test_kinds.py``) then cover the new
controller.  See ``docs/guide/controllers-extending.md`` for a worked example.
"""

from semiactive.control.base import (
    CompiledController,
    ControlContext,
    Controller,
    PythonController,
)
from semiactive.control.classical import Constant, Passive
from semiactive.control.measurements import MEAS_NAMES, Measurement
from semiactive.control.registry import CONTROLLERS, parse_controller

__all__ = [
    "CONTROLLERS",
    "MEAS_NAMES",
    "CompiledController",
    "Constant",
    "ControlContext",
    "Controller",
    "Measurement",
    "Passive",
    "PythonController",
    "parse_controller",
]
