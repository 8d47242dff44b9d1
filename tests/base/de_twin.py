"""Plain-Python twins of the compiled DE kernels of :mod:`semiactive.base.de` (test-only).

Same arguments and the same random stream (the ``*_reference`` generator functions of
:mod:`semiactive.base.rng`): with the same seed they return the same results and leave
``rng_state`` and ``out_x`` identical to the compiled :func:`~semiactive.base.de.de_minimize`
and :func:`~semiactive.base.de.de_minimize_full`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from semiactive.base.de import (
    STOP_MAX_EVAL,
    STOP_MAX_GEN,
    STOP_MAX_TIME,
    STOP_TARGET,
    STOP_TOL,
    _check_args,
)
from semiactive.base.rng import rng_randint_reference, rng_uniform_reference


def _reference_core(
    obj, data, x_ref, f_ref, lower, upper, pop_size, F, CR, max_gen, init_spread, rng_state,
    work_pop, work_fit, out_x, tol, vtr, max_eval, max_time,
):  # fmt: skip
    _check_args(
        x_ref, lower, upper, pop_size, F, CR, max_gen, init_spread, rng_state, work_pop,
        work_fit, out_x, max_eval, max_time,
    )  # fmt: skip
    dim = len(x_ref)
    lo = [float(v) for v in lower]
    hi = [float(v) for v in upper]
    xr = [float(v) for v in x_ref]
    fr = math.inf if math.isnan(f_ref) else float(f_ref)
    t_start = time.monotonic() if max_time > 0.0 else 0.0  # no budget: no clock read

    def out_of_budget(n_eval: int) -> int:
        if max_eval > 0 and n_eval >= max_eval:
            return STOP_MAX_EVAL
        if max_time > 0.0 and time.monotonic() - t_start >= max_time:
            return STOP_MAX_TIME
        return -1

    def clip(v: float, j: int) -> float:
        return lo[j] if v < lo[j] else (hi[j] if v > hi[j] else v)

    def evaluate(x: np.ndarray) -> float:
        f = float(obj(x, data))
        return math.inf if math.isnan(f) else f

    pop = [list(xr)]
    fit = [fr]
    best = 0  # member that first reached the current minimum, as in the compiled kernel
    n_eval = 0
    status = -1
    for _ in range(1, pop_size):
        status = out_of_budget(n_eval)
        if status >= 0:
            break
        member = [
            clip(xr[j] + init_spread * (hi[j] - lo[j]) * (2.0 * rng_uniform_reference(rng_state) - 1.0), j)
            for j in range(dim)
        ]  # fmt: skip
        pop.append(member)
        fit.append(evaluate(np.array(member)))
        n_eval += 1
        if fit[-1] < fit[best]:
            best = len(fit) - 1

    def target_or_tol() -> int:
        if fit[best] < vtr:
            return STOP_TARGET
        if tol >= 0.0 and max(fit) - min(fit) <= tol:
            return STOP_TOL
        return -1

    n_gen = 0
    if status < 0:
        status = target_or_tol()
    while status < 0 and n_gen < max_gen:
        n_gen += 1
        for i in range(pop_size):
            status = out_of_budget(n_eval)
            if status >= 0:
                break
            r = []
            while len(r) < 3:
                k = rng_randint_reference(rng_state, pop_size)
                if k != i and k not in r:
                    r.append(k)
            j_rand = rng_randint_reference(rng_state, dim)
            trial = []
            for j in range(dim):
                if rng_uniform_reference(rng_state) < CR or j == j_rand:
                    v = pop[r[0]][j] + F * (pop[r[1]][j] - pop[r[2]][j])
                else:
                    v = pop[i][j]
                trial.append(clip(v, j))
            f = evaluate(np.array(trial))
            n_eval += 1
            if f <= fit[i]:
                pop[i] = trial
                fit[i] = f
                if f < fit[best]:
                    best = i
        if status >= 0:
            break
        status = target_or_tol()
    if status < 0:
        status = STOP_MAX_GEN

    work_pop[: len(pop)] = np.array(pop)
    work_fit[: len(fit)] = fit
    out_x[:] = pop[best]
    return n_gen, n_eval, fit[best], status


def de_minimize_reference(
    obj: Callable[[np.ndarray, np.ndarray], float],
    data: np.ndarray,
    x_ref: np.ndarray,
    f_ref: float,
    lower: np.ndarray,
    upper: np.ndarray,
    pop_size: int,
    F: float,
    CR: float,
    max_gen: int,
    init_spread: float,
    rng_state: np.ndarray,
    work_pop: np.ndarray,
    work_fit: np.ndarray,
    out_x: np.ndarray,
    max_eval: int = 0,
    max_time: float = 0.0,
) -> tuple[int, int, bool, float, int]:
    """Plain-Python twin of :func:`~semiactive.base.de.de_minimize` (same arguments, same random stream).

    Uses the ``*_reference`` generator functions of :mod:`semiactive.base.rng`; with the
    same seed it returns the same results and leaves ``rng_state`` and ``out_x`` identical.
    ``obj`` may be any Python callable.

    Parameters
    ----------
    obj, data, x_ref, f_ref, lower, upper, pop_size, F, CR, max_gen, init_spread, rng_state, \
work_pop, work_fit, out_x, max_eval, max_time
        As in :func:`~semiactive.base.de.de_minimize`.
    """
    fr = math.inf if math.isnan(f_ref) else float(f_ref)
    n_gen, n_eval, f_best, status = _reference_core(
        obj, data, x_ref, f_ref, lower, upper, pop_size, F, CR, max_gen, init_spread,
        rng_state, work_pop, work_fit, out_x, -1.0, fr, max_eval, max_time,
    )  # fmt: skip
    improved = f_best < fr
    if not improved:
        out_x[:] = x_ref
        f_best = f_ref
    return n_gen, n_eval, improved, f_best, status


def de_minimize_full_reference(
    obj: Callable[[np.ndarray, np.ndarray], float],
    data: np.ndarray,
    x_ref: np.ndarray,
    f_ref: float,
    lower: np.ndarray,
    upper: np.ndarray,
    pop_size: int,
    F: float,
    CR: float,
    max_gen: int,
    init_spread: float,
    rng_state: np.ndarray,
    work_pop: np.ndarray,
    work_fit: np.ndarray,
    out_x: np.ndarray,
    tol: float = 0.0,
    vtr: float = -np.inf,
    max_eval: int = 0,
    max_time: float = 0.0,
) -> tuple[int, int, bool, float, int]:
    """Plain-Python twin of :func:`~semiactive.base.de.de_minimize_full` (same arguments, same random stream).

    Parameters
    ----------
    obj, data, x_ref, f_ref, lower, upper, pop_size, F, CR, max_gen, init_spread, rng_state, \
work_pop, work_fit, out_x, tol, vtr, max_eval, max_time
        As in :func:`~semiactive.base.de.de_minimize_full`.
    """
    fr = math.inf if math.isnan(f_ref) else float(f_ref)
    n_gen, n_eval, f_best, status = _reference_core(
        obj, data, x_ref, f_ref, lower, upper, pop_size, F, CR, max_gen, init_spread,
        rng_state, work_pop, work_fit, out_x, tol, vtr, max_eval, max_time,
    )  # fmt: skip
    return n_gen, n_eval, f_best < fr, f_best, status
