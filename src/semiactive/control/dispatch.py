"""Dispatch from a controller kind to its compiled step function.

The closed-loop kernel calls :func:`controller_step` once per control step.  Each built-in
controller lives in its own module with an ``@njit`` step function, listed with its integer
id in the kinds table :class:`semiactive.control.kinds.Kind`; the simulation core is never
touched when a controller is added.

Calling convention of every step function::

    step(fp, ip, state, meas, log) -> voltage

``fp`` float64 and ``ip`` int64 parameter vectors, ``state`` float64 controller state
(mutable), ``meas`` the measurement vector (:mod:`semiactive.control.measurements`),
``log`` float64 per-step diagnostics written by the controller (its columns are named by
the controller object).  The kernel saturates the returned voltage to [0, v_max].

Compile only what a run uses
----------------------------
``controller_step`` asks numba for the *literal* value of ``kind``
(:func:`numba.literally`).  numba then types every caller that passes ``kind`` through from
its own arguments (the closed loop, the batch kernel) once per kind value, and the
dispatcher links in the step function of that one kind only.  A passive run therefore never
compiles the Fuzzy-DE-PID code (which, with the online DE inlined, takes most of a cold
start), and each per-kind specialisation is cached on disk like any other signature
(measured with numba 0.68).  Callers must pass a plain ``int`` (``int(Kind.PID)``), not an
enum member.  An id missing from the table compiles to a kernel that raises
:class:`~semiactive.errors.ConfigError` when it runs.  (numba can pass functions as
arguments, but every such call site recompiles per function and defeats the on-disk cache.)
"""

from __future__ import annotations

import numba
from numba import literally, types
from numba.extending import overload

from semiactive.control.kinds import Kind, step_function, valid_kinds
from semiactive.errors import ConfigError

_VALID = valid_kinds()


def _dispatch(kind, fp, ip, state, meas, log):  # pragma: no cover - compiled-code only
    raise NotImplementedError("compiled-code only: call controller_step")


@overload(_dispatch, prefer_literal=True)
def _dispatch_overload(kind, fp, ip, state, meas, log):
    if not isinstance(kind, types.IntegerLiteral):
        # Ask the caller for the literal value of kind (propagates up through callers
        # that take kind as an argument).
        return lambda kind, fp, ip, state, meas, log: literally(kind)
    k = kind.literal_value
    if k not in {int(m) for m in Kind}:

        def unknown(kind, fp, ip, state, meas, log):
            raise ConfigError("controller.kind", kind, _VALID)

        return unknown
    fn = step_function(k)
    return lambda kind, fp, ip, state, meas, log: fn(fp, ip, state, meas, log)


@numba.njit(cache=True)
def controller_step(kind, fp, ip, state, meas, log):
    """Run one step of the controller ``kind``; returns the commanded voltage [V].

    Parameters
    ----------
    kind : int
        Controller kind (:class:`semiactive.control.kinds.Kind`), a plain int.
    fp, ip, state : ndarray
        Packed float parameters, int parameters and state of the controller.
    meas : ndarray
        Measurement vector (:mod:`semiactive.control.measurements`).
    log : ndarray
        Per-step diagnostics, written by the controller.

    Raises
    ------
    ConfigError
        ``kind`` is not in the kinds table.
    """
    return _dispatch(kind, fp, ip, state, meas, log)
