"""Compiled differential evolution (DE/rand/1/bin) for the online gain refinement.

The paper (section II.B, Table 1) refines the three fuzzy PID gains at every control step with a
*modified, online* DE: the initial population is the fuzzy output plus random perturbations,
and DE stops at the first generation that holds a candidate whose IAE is below that of the fuzzy
gains; if none is found, the fuzzy gains are applied.  :func:`de_minimize` implements exactly
that rule and :func:`de_minimize_full` the classic run (to ``max_gen``, a fitness-spread
tolerance or a value to reach).  Both run inside a 1 kHz loop: they allocate nothing (the
caller passes work arrays, see :func:`de_workspace`) and can be bounded by an evaluation budget
``max_eval`` and a wall-clock budget ``max_time``.  Without ``max_time`` (0, the default)
no clock is read at all, so a run follows from its inputs and seed bit for bit; the
wall-clock budget is opt-in (a rig, where a late answer is worse than a weaker one).

Algorithm (Storn and Price, J. Glob. Optim. 11, 1997, doi:10.1023/A:1008202821328)
----------------------------------------------------------------------------------
* Generation 0 (the initial population) is member 0 = ``x_ref`` itself, with the caller's
  ``f_ref`` as its objective (not re-evaluated), and members 1..NP-1 = ``x_ref + init_spread *
  (upper - lower) * U(-1, 1)`` per coordinate, clipped to the bounds.  ``x_ref`` at the box
  centre with ``init_spread = 0.5`` gives the classic uniform initialisation.
* Generations 1, 2, ...: for each target i, mutant ``v = x_r1 + F (x_r2 - x_r3)`` with r1, r2,
  r3 distinct and != i (rejection sampling); binomial crossover with rate ``CR`` and one
  guaranteed coordinate j_rand; the trial is clipped to the bounds (clipping, not reflection:
  it lets the search land exactly on a bound, where saturated gains often are); greedy
  selection ``f(trial) <= f(target)``; immediate updating (a replaced member takes part in the
  rest of the generation, as scipy's ``updating='immediate'``; no second population needed).
* An objective value NaN counts as +inf (never selected).  ``f_ref`` NaN counts as +inf too:
  when the baseline diverged, any finite candidate improves on it.
* Stopping is checked after each complete generation (generation 0 included): online mode stops
  at the first generation whose best member is below ``f_ref``.  The budgets are checked before
  every evaluation and may cut a generation short.

Calling convention for objectives
---------------------------------
``obj(x, data) -> float`` with ``x`` a float64 1-D C-contiguous array (the candidate, do not
keep a reference to it: it is a row of the work population or the trial buffer) and ``data`` a
float64 1-D array carrying everything else (plant state, model parameters, horizon) packed by
the caller.  ``obj`` must be an ``@numba.njit`` function.  From other compiled code::

    @numba.njit(cache=True, error_model="numpy")
    def iae(x, data): ...

    @numba.njit(cache=True, error_model="numpy")
    def control_step(data, gains_fuzzy, lower, upper, rng_state, work_pop, work_fit, out_x):
        f_ref = iae(gains_fuzzy, data)
        n_gen, n_eval, improved, f_best, status = de_minimize(
            iae, data, gains_fuzzy, f_ref, lower, upper, 30, 0.1, 0.9, 20, 0.1,
            rng_state, work_pop, work_fit, out_x, 300, 0.0)
        ...

Compilation and caching (measured with numba 0.68.1)
----------------------------------------------------
Passing an ``@njit`` objective as an ordinary argument to an ``@njit(cache=True)`` function
works but defeats caching twice: the callee is never found in the cache (its signature holds
the objective's Dispatcher type, pickled with a per-process id, so each process compiles it
again and writes one more cache file), and every cached caller that passes the objective is
refused ("uses dynamic globals").  Hence:

* :func:`de_minimize` and :func:`de_minimize_full` are ``@numba.njit(inline="always")``: numba
  inlines them at IR level into the caller, the objective call resolves statically, no function
  object is passed at run time, and the caller caches normally.  The objective-free parts (trial
  generation, checks, stop tests) are separate cached functions, so the inlined loop is short:
  a new caller costs about 0.8 s of compilation (2 s for the first one, which also compiles
  the helpers), nothing once cached.  (A numba ``overload`` with
  ``inline="always"`` also works but compiles about twice as slowly; a factory closing over the
  objective lets callers cache too, but the closure itself is never cache-hit.)
* :func:`de_minimize_fp` and :func:`de_minimize_full_fp` are the Python-side twins, compiled
  once and cached with the objective typed as a first-class function
  (``numba.types.FunctionType``, called through a pointer): a new objective costs no
  compilation of the DE loop.  :func:`differential_evolution` uses them.  They cannot serve
  cached compiled callers (passing the objective would again be a dynamic global).

Same source, same random stream: the two routes give identical results (tested).  As
everywhere with numba, a cached caller in another file does not notice edits to this module or
to the objective: clear the ``__pycache__`` (or ``NUMBA_CACHE_DIR``) after such edits.

The wall-clock budget reads ``clock_gettime(CLOCK_MONOTONIC)`` through an intrinsic that
declares the libc symbol by name (a ctypes binding would bake an address into the code and
forbid caching); about 30 ns per reading, Linux and macOS only (:data:`CLOCK_AVAILABLE`).
"""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.registry import CPUDispatcher
from numba.extending import intrinsic

from semiactive.base.errors import ConfigError
from semiactive.base.rng import (
    STATE_SIZE,
    rng_new,
    rng_randint,
    rng_uniform,
)

__all__ = [
    "CLOCK_AVAILABLE",
    "STOP_TARGET",
    "STOP_MAX_GEN",
    "STOP_TOL",
    "STOP_MAX_EVAL",
    "STOP_MAX_TIME",
    "STOP_MESSAGES",
    "DEResult",
    "de_minimize",
    "de_minimize_full",
    "de_minimize_fp",
    "de_minimize_full_fp",
    "de_workspace",
    "differential_evolution",
    "monotonic_time",
]

STOP_TARGET = 0
"""Status: a generation held a candidate below the target (``f_ref`` online, ``vtr`` full)."""
STOP_MAX_GEN = 1
"""Status: ``max_gen`` generations ran without reaching the target."""
STOP_TOL = 2
"""Status: the population's objective spread fell to ``tol`` or below."""
STOP_MAX_EVAL = 3
"""Status: the evaluation budget ``max_eval`` was used up."""
STOP_MAX_TIME = 4
"""Status: the wall-clock budget ``max_time`` was used up."""

STOP_MESSAGES = {
    STOP_TARGET: "target reached",
    STOP_MAX_GEN: "maximum number of generations reached",
    STOP_TOL: "population converged (objective spread <= tol)",
    STOP_MAX_EVAL: "evaluation budget exhausted",
    STOP_MAX_TIME: "wall-clock budget exhausted",
}

if sys.platform.startswith("linux"):
    _CLOCK_ID = 1  # CLOCK_MONOTONIC, <linux/time.h>
elif sys.platform == "darwin":
    _CLOCK_ID = 6  # CLOCK_MONOTONIC, <time.h> of macOS >= 10.12
else:
    _CLOCK_ID = -1
CLOCK_AVAILABLE = _CLOCK_ID >= 0
"""Whether the compiled monotonic clock, hence ``max_time``, works on this platform."""


# --------------------------------------------------------------------------- clock


@intrinsic
def _clock_monotonic(typingctx):  # pragma: no cover - compiled-code only
    sig = types.float64()

    def codegen(context, builder, signature, args):
        f64 = ir.DoubleType()
        if _CLOCK_ID < 0:
            return ir.Constant(f64, math.nan)
        i32 = ir.IntType(32)
        i64 = ir.IntType(64)
        # struct timespec {time_t tv_sec; long tv_nsec;} is two int64 on LP64 platforms.
        ts_type = ir.ArrayType(i64, 2)
        fn_type = ir.FunctionType(i32, [i32, ts_type.as_pointer()])
        fn = cgutils.get_or_insert_function(builder.module, fn_type, "clock_gettime")
        ts = cgutils.alloca_once(builder, ts_type)
        builder.call(fn, [ir.Constant(i32, _CLOCK_ID), ts])
        zero = ir.Constant(i32, 0)
        sec = builder.load(builder.gep(ts, [zero, zero]))
        nsec = builder.load(builder.gep(ts, [zero, ir.Constant(i32, 1)]))
        return builder.fadd(
            builder.sitofp(sec, f64),
            builder.fmul(builder.sitofp(nsec, f64), ir.Constant(f64, 1e-9)),
        )

    return sig, codegen


@numba.njit(cache=True, error_model="numpy")
def monotonic_time() -> float:
    """Read the monotonic clock from compiled code (same clock as :func:`time.monotonic`).

    Returns
    -------
    float
        Seconds since an arbitrary fixed origin [s]; NaN where :data:`CLOCK_AVAILABLE` is False.
    """
    return _clock_monotonic()


# --------------------------------------------------------------------------- checks


@numba.njit(cache=True, error_model="numpy")
def _check_args(
    x_ref, lower, upper, pop_size, F, CR, max_gen, init_spread, rng_state, work_pop, work_fit,
    out_x, max_eval, max_time,
):  # fmt: skip
    dim = x_ref.shape[0]
    if dim < 1:
        raise ConfigError("de.x_ref.size", dim, ">= 1")
    if pop_size < 4:
        raise ConfigError("de.pop_size", pop_size, ">= 4 (r1, r2, r3 distinct and != i)")
    if not (F > 0.0 and F <= 2.0):
        raise ConfigError("de.F", F, "0 < F <= 2")
    if not (CR >= 0.0 and CR <= 1.0):
        raise ConfigError("de.CR", CR, "0 <= CR <= 1")
    if max_gen < 0:
        raise ConfigError("de.max_gen", max_gen, ">= 0")
    if not (init_spread >= 0.0 and init_spread < np.inf):
        raise ConfigError("de.init_spread", init_spread, "finite, >= 0 [fraction of upper - lower]")
    if max_eval < 0:
        raise ConfigError("de.max_eval", max_eval, ">= 0 (0: no budget)")
    if not (max_time >= 0.0):
        raise ConfigError("de.max_time", max_time, ">= 0 [s] (0: no budget)")
    if max_time > 0.0 and not CLOCK_AVAILABLE:
        raise ConfigError("de.max_time", max_time, "0 (no monotonic clock on this platform)")
    if lower.shape[0] != dim:
        raise ConfigError("de.lower.size", lower.shape[0], "x_ref.size")
    if upper.shape[0] != dim:
        raise ConfigError("de.upper.size", upper.shape[0], "x_ref.size")
    if out_x.shape[0] != dim:
        raise ConfigError("de.out_x.size", out_x.shape[0], "x_ref.size")
    if work_pop.shape[0] < pop_size:
        raise ConfigError("de.work_pop.shape[0]", work_pop.shape[0], ">= pop_size")
    if work_pop.shape[1] != dim:
        raise ConfigError("de.work_pop.shape[1]", work_pop.shape[1], "x_ref.size")
    if work_fit.shape[0] < pop_size:
        raise ConfigError("de.work_fit.size", work_fit.shape[0], ">= pop_size")
    if rng_state.shape[0] != STATE_SIZE:
        raise ConfigError("de.rng_state.size", rng_state.shape[0], "4")
    for j in range(dim):
        if not np.isfinite(lower[j]):
            raise ConfigError("de.lower", lower[j], "finite")
        if not (np.isfinite(upper[j]) and upper[j] >= lower[j]):
            raise ConfigError("de.upper", upper[j], "finite, >= lower (each coordinate)")


# --------------------------------------------------------------------------- compiled core


# The DE step is split into objective-free helpers, compiled once and cached, and a short loop
# that calls the objective and is inlined into every caller: this keeps the per-caller compile
# time of the inlined part small.


@numba.njit(cache=True, error_model="numpy")
def _stop_budget(n_eval, max_eval, t_start, max_time):
    if max_eval > 0 and n_eval >= max_eval:
        return STOP_MAX_EVAL
    if max_time > 0.0 and _clock_monotonic() - t_start >= max_time:
        return STOP_MAX_TIME
    return -1


@numba.njit(cache=True, error_model="numpy")
def _stop_generation(f_best, vtr, tol, work_fit, pop_size):
    if f_best < vtr:
        return STOP_TARGET
    if tol >= 0.0:
        lo = work_fit[0]
        hi = work_fit[0]
        for i in range(1, pop_size):
            lo = min(lo, work_fit[i])
            hi = max(hi, work_fit[i])
        if hi - lo <= tol:
            return STOP_TOL
    return -1


@numba.njit(cache=True, error_model="numpy")
def _init_member(i, x_ref, lower, upper, init_spread, rng_state, work_pop):
    for j in range(x_ref.shape[0]):
        u = 2.0 * rng_uniform(rng_state) - 1.0
        v = x_ref[j] + init_spread * (upper[j] - lower[j]) * u
        if v < lower[j]:
            v = lower[j]
        elif v > upper[j]:
            v = upper[j]
        work_pop[i, j] = v


@numba.njit(cache=True, error_model="numpy")
def _make_trial(i, pop_size, F, CR, lower, upper, rng_state, work_pop, out_x):
    r1 = rng_randint(rng_state, pop_size)
    while r1 == i:
        r1 = rng_randint(rng_state, pop_size)
    r2 = rng_randint(rng_state, pop_size)
    while r2 == i or r2 == r1:
        r2 = rng_randint(rng_state, pop_size)
    r3 = rng_randint(rng_state, pop_size)
    while r3 == i or r3 == r1 or r3 == r2:
        r3 = rng_randint(rng_state, pop_size)
    dim = out_x.shape[0]
    j_rand = rng_randint(rng_state, dim)
    for j in range(dim):
        if rng_uniform(rng_state) < CR or j == j_rand:
            v = work_pop[r1, j] + F * (work_pop[r2, j] - work_pop[r3, j])
        else:
            v = work_pop[i, j]
        if v < lower[j]:
            v = lower[j]
        elif v > upper[j]:
            v = upper[j]
        out_x[j] = v


@numba.njit(cache=True, error_model="numpy")
def _copy_row(src, dst):
    for j in range(dst.shape[0]):
        dst[j] = src[j]


def _de_core(
    obj, data, x_ref, f_ref, lower, upper, pop_size, F, CR, max_gen, init_spread, rng_state,
    work_pop, work_fit, out_x, tol, vtr, max_eval, max_time,
):  # fmt: skip
    # Shared body of both modes; leaves the best member in out_x.  tol < 0 disables the
    # spread test; returns (n_gen, n_eval, f_best, status) with f_best NaN-mapped to inf.
    _check_args(
        x_ref, lower, upper, pop_size, F, CR, max_gen, init_spread, rng_state, work_pop,
        work_fit, out_x, max_eval, max_time,
    )  # fmt: skip
    fr = f_ref if f_ref == f_ref else np.inf
    t_start = _clock_monotonic() if max_time > 0.0 else 0.0
    _copy_row(x_ref, work_pop[0])
    work_fit[0] = fr
    best = 0
    f_best = fr
    n_eval = 0
    status = -1
    for i in range(1, pop_size):
        status = _stop_budget(n_eval, max_eval, t_start, max_time)
        if status >= 0:
            break
        _init_member(i, x_ref, lower, upper, init_spread, rng_state, work_pop)
        f = obj(work_pop[i], data)
        n_eval += 1
        if f != f:
            f = np.inf
        work_fit[i] = f
        if f < f_best:
            f_best = f
            best = i

    n_gen = 0
    if status < 0:
        status = _stop_generation(f_best, vtr, tol, work_fit, pop_size)
    while status < 0 and n_gen < max_gen:
        n_gen += 1
        for i in range(pop_size):
            status = _stop_budget(n_eval, max_eval, t_start, max_time)
            if status >= 0:
                break
            _make_trial(i, pop_size, F, CR, lower, upper, rng_state, work_pop, out_x)
            f = obj(out_x, data)
            n_eval += 1
            if f != f:
                f = np.inf
            if f <= work_fit[i]:  # greedy selection
                _copy_row(out_x, work_pop[i])
                work_fit[i] = f
                if f < f_best:
                    f_best = f
                    best = i
        if status >= 0:
            break
        status = _stop_generation(f_best, vtr, tol, work_fit, pop_size)

    if status < 0:
        status = STOP_MAX_GEN
    _copy_row(work_pop[best], out_x)
    return n_gen, n_eval, f_best, status


_de_core_inline = numba.njit(inline="always")(_de_core)


@numba.njit(inline="always")
def de_minimize(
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
    tol: float = -1.0,
) -> tuple[int, int, bool, float, int]:
    """Online DE step (paper, section II.B): stop at the first generation that improves.

    Entry point for compiled code: inlined into the ``@njit`` caller, which stays cacheable
    (module docstring).  Also callable from Python, but then compiled for each objective in
    each process; Python callers should use :func:`de_minimize_fp`.  Allocates nothing.

    Parameters
    ----------
    obj : numba.njit function
        Objective ``obj(x, data) -> float`` to minimise (e.g. the IAE of the body displacement
        over a prediction horizon [m s]).
    data : numpy.ndarray of float64, shape (m,)
        Everything else ``obj`` needs, packed by the caller.
    x_ref : numpy.ndarray of float64, shape (d,)
        Reference point (the fuzzy gains); member 0 of the initial population.  Should lie in
        the bounds (it is used as given).
    f_ref : float
        ``obj(x_ref, data)``, computed by the caller (not re-evaluated).  NaN counts as +inf.
    lower, upper : numpy.ndarray of float64, shape (d,)
        Box bounds, ``lower <= upper``; every generated candidate is clipped into them.
    pop_size : int
        Population size NP >= 4 (paper: 30).
    F : float
        Scale factor, 0 < F <= 2 (paper: 0.1, a local-refinement setting).
    CR : float
        Crossover rate in [0, 1] (paper: 0.9).
    max_gen : int
        Cap on the generations after generation 0, >= 0.
    init_spread : float
        Half-width of the initial perturbations as a fraction of ``upper - lower``, >= 0.
    rng_state : numpy.ndarray of uint64, shape (4,)
        Generator state (:func:`semiactive.base.rng.rng_new`), advanced in place.
    work_pop : numpy.ndarray of float64, shape (>= pop_size, d), C-contiguous
        Work population, overwritten.
    work_fit : numpy.ndarray of float64, shape (>= pop_size,)
        Work objective values, overwritten.
    out_x : numpy.ndarray of float64, shape (d,)
        Result: the best candidate of the stopping generation if ``improved``, else ``x_ref``.
        Also used as the trial buffer during the run.
    max_eval : int
        Evaluation budget (``f_ref`` not counted); 0 for none.
    max_time : float
        Wall-clock budget [s]; 0 for none.
    tol : float
        Stop (and fall back) once the population's objective spread is <= ``tol``, e.g. 0 to
        give up at once on a locally flat objective; negative (default) disables the test.

    Returns
    -------
    n_gen : int
        Generation at which DE stopped (0: the initial population; ``max_gen`` if the cap
        was reached).
    n_eval : int
        Objective evaluations made (at most ``(max_gen + 1) * pop_size - 1``).
    improved : bool
        Whether a candidate with objective < ``f_ref`` was found.
    f_best : float
        Objective at ``out_x`` (``f_ref`` on fallback).
    status : int
        One of the ``STOP_*`` constants.

    Raises
    ------
    ConfigError
        On an invalid option or inconsistent array sizes (field names ``de.*``).

    Notes
    -----
    When a budget stops the run mid-generation, the best candidate so far is returned if it
    improves on ``f_ref``, else ``x_ref``.
    """
    fr = f_ref if f_ref == f_ref else np.inf
    n_gen, n_eval, f_best, status = _de_core_inline(
        obj, data, x_ref, f_ref, lower, upper, pop_size, F, CR, max_gen, init_spread,
        rng_state, work_pop, work_fit, out_x, tol, fr, max_eval, max_time,
    )  # fmt: skip
    improved = f_best < fr
    if not improved:
        # Fallback to the reference point exactly, even if an equal-valued member drifted in.
        _copy_row(x_ref, out_x)
        f_best = f_ref
    return n_gen, n_eval, improved, f_best, status


@numba.njit(inline="always")
def de_minimize_full(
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
    """Classic DE/rand/1/bin run returning the best point found.

    Same arguments and returns as :func:`de_minimize`, except that the run continues until
    ``max_gen``, a budget, the spread test or the value to reach, and ``out_x`` is always the
    best member (``x_ref`` at worst, since it is member 0).

    Parameters
    ----------
    obj, data, x_ref, f_ref, lower, upper, pop_size, F, CR, max_gen, init_spread, rng_state, \
work_pop, work_fit, out_x, max_eval, max_time
        As in :func:`de_minimize`.
    tol : float
        Stop when ``max(fit) - min(fit) <= tol`` over the population after a generation
        [objective units]; negative disables.
    vtr : float
        Value to reach: stop after the first generation whose best is below it; ``-inf``
        disables.

    Returns
    -------
    n_gen, n_eval, improved, f_best, status
        As in :func:`de_minimize`; ``improved`` is ``f_best < f_ref``.
    """
    fr = f_ref if f_ref == f_ref else np.inf
    n_gen, n_eval, f_best, status = _de_core_inline(
        obj, data, x_ref, f_ref, lower, upper, pop_size, F, CR, max_gen, init_spread,
        rng_state, work_pop, work_fit, out_x, tol, vtr, max_eval, max_time,
    )  # fmt: skip
    return n_gen, n_eval, f_best < fr, f_best, status


# Objective type of the Python-side kernels: one compiled DE loop for every objective.
_OBJ_TYPE = types.FunctionType(types.float64(types.float64[::1], types.float64[::1]))
_VEC = types.float64[::1]
_RET = types.Tuple((types.int64, types.int64, types.boolean, types.float64, types.int64))
_HEAD = (_OBJ_TYPE, _VEC, _VEC, types.float64, _VEC, _VEC, types.int64, types.float64)
_MID = (types.float64, types.int64, types.float64, types.uint64[::1], types.float64[:, ::1])
_ONLINE_SIG = _RET(*_HEAD, *_MID, _VEC, _VEC, types.int64, types.float64, types.float64)
_FULL_SIG = _RET(
    *_HEAD, *_MID, _VEC, _VEC, types.float64, types.float64, types.int64, types.float64
)


@functools.cache
def _online_kernel() -> Any:
    return numba.njit(_ONLINE_SIG, cache=True)(de_minimize.py_func)


@functools.cache
def _full_kernel() -> Any:
    return numba.njit(_FULL_SIG, cache=True)(de_minimize_full.py_func)


def _require_jitted(obj: Any) -> None:
    if not isinstance(obj, CPUDispatcher):
        raise ConfigError("de.obj", obj, "an @numba.njit function obj(x, data) -> float")


def de_minimize_fp(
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
    """Python-side :func:`de_minimize`, compiled and cached once for every objective.

    Same arguments, results and random stream as :func:`de_minimize`; the objective is typed
    as a first-class function and called through a pointer, so a new objective costs no
    compilation of the DE loop.  Arrays must be float64 (``rng_state`` uint64), 1-D
    C-contiguous (``work_pop`` 2-D C-contiguous).  Not for use inside compiled code (a caller
    passing the objective could not be cached).

    Parameters
    ----------
    obj, data, x_ref, f_ref, lower, upper, pop_size, F, CR, max_gen, init_spread, rng_state, \
work_pop, work_fit, out_x, max_eval, max_time
        As in :func:`de_minimize`.
    """
    _require_jitted(obj)
    return _online_kernel()(
        obj, data, x_ref, f_ref, lower, upper, pop_size, F, CR, max_gen, init_spread,
        rng_state, work_pop, work_fit, out_x, max_eval, max_time, -1.0,
    )  # fmt: skip


def de_minimize_full_fp(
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
    """Python-side :func:`de_minimize_full`, compiled and cached once for every objective.

    See :func:`de_minimize_fp` for the array requirements.

    Parameters
    ----------
    obj, data, x_ref, f_ref, lower, upper, pop_size, F, CR, max_gen, init_spread, rng_state, \
work_pop, work_fit, out_x, tol, vtr, max_eval, max_time
        As in :func:`de_minimize_full`.
    """
    _require_jitted(obj)
    return _full_kernel()(
        obj, data, x_ref, f_ref, lower, upper, pop_size, F, CR, max_gen, init_spread,
        rng_state, work_pop, work_fit, out_x, tol, vtr, max_eval, max_time,
    )  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def de_workspace(pop_size: int, dim: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Allocate the work arrays of :func:`de_minimize` once, outside the control loop.

    Parameters
    ----------
    pop_size : int
        Population size NP.
    dim : int
        Dimension d (3 for Kp, Ki, Kd).

    Returns
    -------
    work_pop : numpy.ndarray of float64, shape (pop_size, dim)
    work_fit : numpy.ndarray of float64, shape (pop_size,)
    out_x : numpy.ndarray of float64, shape (dim,)
    """
    return np.empty((pop_size, dim)), np.empty(pop_size), np.empty(dim)


# --------------------------------------------------------------------------- Python API


@dataclass(frozen=True)
class DEResult:
    """Outcome of :func:`differential_evolution`.

    Attributes
    ----------
    x : numpy.ndarray
        Best point found (the starting point, member 0, takes part).
    fun : float
        Objective at ``x``.
    nit : int
        Generations run after the initial population.
    nfev : int
        Objective evaluations, the one at the starting point included.
    improved : bool
        ``fun`` is below the reference: ``early_stop_below`` if given, else the objective at
        the starting point.
    f_ref : float
        Objective at the starting point.
    status : int
        One of the ``STOP_*`` constants.
    message : str
        Why the run stopped.
    """

    x: np.ndarray
    fun: float
    nit: int
    nfev: int
    improved: bool
    f_ref: float
    status: int
    message: str


def _check_int(field: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ConfigError(field, value, f"an integer >= {minimum}")
    return int(value)


def _check_float(field: str, value: Any, valid: str, ok: Callable[[float], bool]) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(field, value, valid) from None
    if isinstance(value, bool) or math.isnan(v) or not ok(v):
        raise ConfigError(field, value, valid)
    return v


def _check_bounds(bounds: Any) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds (contiguous float64) of :func:`differential_evolution`.

    Raises
    ------
    ConfigError
        Not a sequence of finite (low, high) pairs with low < high.
    """
    try:
        b = np.array(bounds, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError("bounds", bounds, "a sequence of (low, high) pairs") from None
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
        raise ConfigError("bounds", bounds, "a sequence of (low, high) pairs, length >= 1")
    lower = np.ascontiguousarray(b[:, 0])
    upper = np.ascontiguousarray(b[:, 1])
    if not (np.all(np.isfinite(b)) and np.all(lower < upper)):
        raise ConfigError("bounds", bounds, "finite (low, high) pairs with low < high")
    return lower, upper


def _check_x0(x0: Any, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The starting point (member 0): ``x0``, or the box centre without it.

    Raises
    ------
    ConfigError
        ``x0`` is not ``lower.size`` numbers inside the bounds.
    """
    dim = lower.size
    if x0 is None:
        return 0.5 * (lower + upper)
    try:
        x_ref = np.array(x0, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError("x0", x0, f"{dim} numbers inside the bounds") from None
    if x_ref.size != dim or not np.all((x_ref >= lower) & (x_ref <= upper)):
        raise ConfigError("x0", x0, f"{dim} numbers inside the bounds")
    return x_ref


def _check_data(data: Any) -> np.ndarray:
    """The objective's data array (an empty one without ``data``).

    Raises
    ------
    ConfigError
        ``data`` is not 1-D.
    """
    if data is None:
        return np.zeros(0)
    data_arr = np.ascontiguousarray(data, dtype=np.float64)
    if data_arr.ndim != 1:
        raise ConfigError("data", data, "a 1-D array of floats")
    return data_arr


def differential_evolution(
    func: Callable[[np.ndarray, np.ndarray], float],
    bounds: Sequence[tuple[float, float]] | np.ndarray,
    *,
    x0: Sequence[float] | np.ndarray | None = None,
    data: np.ndarray | None = None,
    pop_size: int = 30,
    F: float = 0.5,
    CR: float = 0.9,
    max_gen: int = 1000,
    tol: float = 1e-12,
    init_spread: float | None = None,
    seed: int = 0,
    early_stop_below: float | None = None,
    max_eval: int | None = None,
    max_time: float | None = None,
) -> DEResult:
    """Minimise an ``@njit`` objective with compiled DE/rand/1/bin.

    Parameters
    ----------
    func : numba.njit function
        Objective ``func(x, data) -> float``.
    bounds : sequence of (low, high) pairs, length d
        Finite box bounds with low < high.
    x0 : array_like, shape (d,), optional
        Starting point inside the bounds (member 0).  Default: the box centre.
    data : array_like of float, shape (m,), optional
        Passed to ``func`` unchanged.  Default: an empty array.
    pop_size : int
        Population size, >= 4.
    F : float
        Scale factor, 0 < F <= 2.  0.5-0.8 for global search; the paper's 0.1 refines locally.
    CR : float
        Crossover rate, 0 <= CR <= 1.
    max_gen : int
        Maximum number of generations, >= 1.
    tol : float
        Stop when the population's objective spread max - min is <= tol, >= 0 [objective units].
    init_spread : float, optional
        Half-width of the initial perturbations as a fraction of ``high - low``, in (0, 1].
        Default 0.5 without ``x0`` (uniform over the box), 0.1 with it.
    seed : int
        Seed of the xoshiro256** stream, in [0, 2**64).
    early_stop_below : float, optional
        Online rule: stop after the first generation (the initial one included) that holds a
        candidate with objective below this value.  Pass ``func(x0, data)`` for the paper's
        rule.  Default: classic run.
    max_eval : int, optional
        Evaluation budget (the one at the starting point not counted), >= 1.
    max_time : float, optional
        Wall-clock budget [s], > 0.

    Returns
    -------
    DEResult
        Best point and run statistics.

    Raises
    ------
    ConfigError
        On an invalid option.
    """
    if not isinstance(func, CPUDispatcher):
        raise ConfigError("func", func, "an @numba.njit function func(x, data) -> float")
    lower, upper = _check_bounds(bounds)
    x_ref = _check_x0(x0, lower, upper)
    data_arr = _check_data(data)
    pop_size = _check_int("pop_size", pop_size, 4)
    max_gen = _check_int("max_gen", max_gen, 1)
    F = _check_float("F", F, "0 < F <= 2", lambda v: 0.0 < v <= 2.0)
    CR = _check_float("CR", CR, "0 <= CR <= 1", lambda v: 0.0 <= v <= 1.0)
    tol = _check_float("tol", tol, "a finite number >= 0", lambda v: 0.0 <= v < math.inf)
    if init_spread is None:
        init_spread = 0.5 if x0 is None else 0.1
    spread = _check_float(
        "init_spread", init_spread, "0 < init_spread <= 1 [fraction of high - low]",
        lambda v: 0.0 < v <= 1.0,
    )  # fmt: skip
    vtr = -math.inf
    if early_stop_below is not None:
        vtr = _check_float("early_stop_below", early_stop_below, "a number", lambda v: True)
    n_max_eval = 0 if max_eval is None else _check_int("max_eval", max_eval, 1)
    t_max = 0.0
    if max_time is not None:
        t_max = _check_float(
            "max_time", max_time, "a finite number > 0 [s]", lambda v: 0.0 < v < math.inf
        )
        if not CLOCK_AVAILABLE:
            raise ConfigError("max_time", max_time, "None (no monotonic clock on this platform)")
    state = rng_new(seed)

    f_ref = float(func(x_ref, data_arr))
    work_pop, work_fit, out_x = de_workspace(pop_size, lower.size)
    n_gen, n_eval, improved, f_best, status = _full_kernel()(
        func, data_arr, x_ref, f_ref, lower, upper, pop_size, F, CR, max_gen, spread, state,
        work_pop, work_fit, out_x, tol, vtr, n_max_eval, t_max,
    )  # fmt: skip
    if early_stop_below is not None:
        improved = f_best < vtr
    return DEResult(
        x=out_x.copy(),
        fun=float(f_best),
        nit=int(n_gen),
        nfev=int(n_eval) + 1,
        improved=bool(improved),
        f_ref=f_ref,
        status=int(status),
        message=STOP_MESSAGES[int(status)],
    )
