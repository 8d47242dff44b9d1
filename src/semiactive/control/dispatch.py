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
A :class:`~semiactive.control.kinds.Kind` member is typed by numba as the literal integer
it stands for, so a kernel that receives ``kind`` as a member (the closed loop, the batch
kernel, given ``CompiledController.kind``) is compiled once per kind, and for a literal
kind the dispatcher links in that kind's step function only.  A passive run therefore
never compiles the Fuzzy-DE-PID code (which, with the online DE inlined, took most of a
23 s cold start), and each per-kind specialisation is cached on disk like any other
signature (measured with numba 0.68).  A plain ``int`` kind selects the generic dispatcher,
one branch per kind of the table, compiled once for all kinds.  In both forms a kind
missing from the table raises :class:`~semiactive.base.errors.ConfigError` when the kernel
runs, never returns a silent 0 V.  (numba can pass functions as arguments, but every such
call site recompiles per function and defeats the on-disk cache.)
"""

from __future__ import annotations

import numba
from numba import types
from numba.extending import overload

from semiactive.base.errors import ConfigError
from semiactive.control.kinds import Kind, step_function, valid_kinds

_VALID = valid_kinds()


def _dispatch(kind, fp, ip, state, meas, log):  # pragma: no cover - compiled-code only
    raise NotImplementedError("compiled-code only: call controller_step")


def _generic_impl():
    # One branch per kind of the table and a raise at the end.  The source is generated
    # from the table so that adding a kind never touches this file.
    env: dict = {"ConfigError": ConfigError, "_VALID": _VALID}
    lines = ["def impl(kind, fp, ip, state, meas, log):"]
    for k in Kind:
        env[f"_step_{int(k)}"] = step_function(k)
        lines += [f"    if kind == {int(k)}:",
                  f"        return _step_{int(k)}(fp, ip, state, meas, log)"]  # fmt: skip
    # Constant arguments only: numba 0.68 cannot rebuild runtime exception arguments of a
    # function loaded from the disk cache (it raises a RuntimeError instead).
    lines.append("    raise ConfigError('controller.kind', 'not in the kinds table', _VALID)")
    exec("\n".join(lines), env)  # noqa: S102 - source built from the kinds table only
    return env["impl"]


@overload(_dispatch, prefer_literal=True)
def _dispatch_overload(kind, fp, ip, state, meas, log):
    if not isinstance(kind, types.IntegerLiteral):
        return _generic_impl()
    k = kind.literal_value
    if k not in {int(m) for m in Kind}:

        def unknown(kind, fp, ip, state, meas, log):
            raise ConfigError("controller.kind", k, _VALID)

        return unknown
    fn = step_function(k)
    return lambda kind, fp, ip, state, meas, log: fn(fp, ip, state, meas, log)


@numba.njit(cache=True, error_model="numpy")
def controller_step(kind, fp, ip, state, meas, log):
    """Run one step of the controller ``kind``; returns the commanded voltage [V].

    Parameters
    ----------
    kind : Kind or int
        Controller kind (:class:`semiactive.control.kinds.Kind`): a member compiles for
        that kind only, a plain int compiles the generic dispatcher.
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
