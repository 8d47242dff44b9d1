"""The one table of compiled controller kinds.

Each line is ``NAME = id, "module:step_function"``: the integer id that the closed-loop
kernel dispatches on and the ``@numba.njit`` step function that runs for it (see
:mod:`semiactive.control.dispatch` for the calling convention).  Every
:class:`~semiactive.control.base.CompiledController` class sets ``kind = Kind.NAME``; a
test checks each class against this table.

numba types a :class:`Kind` member as the *literal* integer it stands for (registered
below), so a kernel that receives ``kind`` as a member is compiled, and cached, once per
kind, and the dispatcher links in that kind's step function only: a run compiles the
controller it uses.  A plain ``int`` compiles the generic dispatcher over every kind
instead (same results, longer cold start).  Pass the member through unchanged, not
``int(kind)``.

This module imports nothing of the package, so any module may import it.
"""

from __future__ import annotations

import functools
import importlib
from enum import IntEnum
from typing import Any

from numba import types
from numba.extending import typeof_impl


class Kind(IntEnum):
    """Compiled controller kinds: id and the dotted path of the step function."""

    step_path: str

    def __new__(cls, value: int, step_path: str) -> Kind:
        obj = int.__new__(cls, value)
        obj._value_ = value
        obj.step_path = step_path
        return obj

    PASSIVE = 0, "semiactive.control.classical:passive_step"
    CONSTANT = 1, "semiactive.control.classical:constant_step"
    HYBRID = 2, "semiactive.control.laws:hybrid_step"
    PID = 5, "semiactive.control.pid:pid_step"
    FUZZY_PID = 6, "semiactive.control.fuzzy_pid:fuzzy_pid_step"
    FUZZY_DE_PID = 7, "semiactive.control.fuzzy_de_pid:fuzzy_de_pid_step"
    # The same controller with a spencer-vh internal damper (FuzzyDEPID.setup chooses it):
    # its vh code is compiled only for runs that use it (semiactive.models.kernels).
    FUZZY_DE_PID_VH = 8, "semiactive.control.fuzzy_de_pid:fuzzy_de_pid_vh_step"
    ADD = 9, "semiactive.control.add:add_step"
    SH_ADD = 10, "semiactive.control.sh_add:sh_add_step"
    # Continuous skyhook/groundhook/hybrid through the inverse model (mode=continuous).
    HYBRID_FT = 11, "semiactive.control.force_tracking:tracking_hybrid_step"
    CLIPPED_LQ = 15, "semiactive.control.clipped_lq:clipped_lq_step"
    MPC = 16, "semiactive.control.mpc:mpc_step"
    REPLAY = 20, "semiactive.control.replay:replay_step"
    POLICY = 21, "semiactive.control.policy:policy_step"


@typeof_impl.register(Kind)
def _typeof_kind(val: Kind, c: Any) -> types.IntegerLiteral:
    # A member is a compile-time constant: kernels specialise per kind (module docstring).
    # Numba types are immutable: one per member (constructing one took 6 us of each call).
    return _literal(int(val))


@functools.cache
def _literal(value: int) -> types.IntegerLiteral:
    return types.IntegerLiteral(value)


def step_function(kind: int) -> Any:
    """The compiled step function of ``kind`` (imports its module on first use).

    Raises
    ------
    ValueError
        ``kind`` is not in :class:`Kind`.
    """
    module, name = Kind(int(kind)).step_path.split(":")
    return getattr(importlib.import_module(module), name)


def valid_kinds() -> str:
    """Human-readable list of the valid kinds, for error messages."""
    return ", ".join(f"{int(k)} ({k.name.lower()})" for k in Kind)
