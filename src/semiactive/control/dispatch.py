"""Dispatch from a controller kind to its compiled step function.

The closed-loop kernel calls :func:`controller_step` once per control step; each built-in
controller lives in its own module with an ``@njit`` step function and a unique kind id
registered here.  Adding a controller touches this file and the registry in
:mod:`semiactive.control.registry`, never the simulation core.  (numba can pass functions
as arguments, but every such call site recompiles per function and defeats the on-disk
cache; an integer dispatch keeps cold starts short.)

Calling convention of every step function::

    step(fp, ip, state, meas, log) -> voltage

``fp`` float64 and ``ip`` int64 parameter vectors, ``state`` float64 controller state
(mutable), ``meas`` the measurement vector (:mod:`semiactive.control.measurements`),
``log`` float64 per-step diagnostics written by the controller (its columns are named by
the controller object).  The kernel saturates the returned voltage to [0, v_max].
"""

from __future__ import annotations

import numba

from semiactive.control.fuzzy_de_pid import fuzzy_de_pid_step
from semiactive.control.fuzzy_pid import fuzzy_pid_step
from semiactive.control.laws import hybrid_step
from semiactive.control.pid import pid_step

KIND_PASSIVE = 0
KIND_CONSTANT = 1
KIND_HYBRID = 2
KIND_PID = 5
KIND_FUZZY_PID = 6
KIND_FUZZY_DE_PID = 7


@numba.njit(cache=True)
def controller_step(kind, fp, ip, state, meas, log):
    """Run one step of the controller ``kind``; returns the commanded voltage [V]."""
    if kind == KIND_CONSTANT:
        return fp[0]
    if kind == KIND_HYBRID:
        return hybrid_step(fp, ip, state, meas, log)
    if kind == KIND_PID:
        return pid_step(fp, ip, state, meas, log)
    if kind == KIND_FUZZY_PID:
        return fuzzy_pid_step(fp, ip, state, meas, log)
    if kind == KIND_FUZZY_DE_PID:
        return fuzzy_de_pid_step(fp, ip, state, meas, log)
    return 0.0
