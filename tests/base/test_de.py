"""Tests of the compiled differential evolution (semiactive.base.de).

Global-search tests use F = 0.5-0.8 (F = 0.7 for Rosenbrock: with F = 0.5, CR = 0.9 and 30
members, DE/rand/1/bin stagnates on a fair share of seeds, as scipy's rand1bin does too).  The
paper's F = 0.1 is a local-refinement setting, tested in the online mode.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np
import pytest
from de_twin import de_minimize_full_reference, de_minimize_reference

from semiactive.base.de import (
    STOP_MAX_EVAL,
    STOP_MAX_GEN,
    STOP_MAX_TIME,
    STOP_TARGET,
    STOP_TOL,
    de_minimize,
    de_minimize_fp,
    de_minimize_full,
    de_minimize_full_fp,
    de_workspace,
    differential_evolution,
    monotonic_time,
)
from semiactive.base.errors import ConfigError
from semiactive.base.rng import rng_new

POP = 30
GAINS_OPT = np.array([1.2, 0.4, 0.05])  # optimum of the gain-like test objective
GAINS_LO = np.array([0.0, 0.0, 0.0])
GAINS_HI = np.array([5.0, 2.0, 0.5])


# --------------------------------------------------------------------------- objectives


@numba.njit(cache=True)
def sphere(x, data):
    s = 0.0
    for v in x:
        s += v * v
    return s


@numba.njit(cache=True)
def rosenbrock(x, data):
    s = 0.0
    for i in range(x.size - 1):
        s += 100.0 * (x[i + 1] - x[i] ** 2) ** 2 + (1.0 - x[i]) ** 2
    return s


@numba.njit(cache=True)
def rastrigin(x, data):
    s = 10.0 * x.size
    for v in x:
        s += v * v - 10.0 * math.cos(2.0 * math.pi * v)
    return s


@numba.njit(cache=True)
def shifted_sphere(x, data):
    # optimum at data[0:3]; data[3] counts the calls; data[4:7] / data[7:10] record the
    # smallest / largest coordinates seen
    data[3] += 1.0
    s = 0.0
    for j in range(3):
        data[4 + j] = min(data[4 + j], x[j])
        data[7 + j] = max(data[7 + j], x[j])
        s += (x[j] - data[j]) ** 2
    return s


@numba.njit(cache=True)
def step_objective(x, data):
    # 1 for the first data[1] calls, 0.5 afterwards; data[0] counts the calls
    data[0] += 1.0
    return 1.0 if data[0] <= data[1] else 0.5


@numba.njit(cache=True)
def constant(x, data):
    return 1.0


@numba.njit(cache=True)
def nan_right_half(x, data):
    if x[0] > 0.0:
        return np.nan
    return sphere(x, data)


@numba.njit(cache=True)
def slow_sphere(x, data):
    s = 0.0
    for k in range(int(data[0])):  # busy work, about 1 ns per iteration
        s += math.sin(k * 1e-9)
    return sphere(x, data) + 0.0 * s


def gains_data(opt: np.ndarray = GAINS_OPT) -> np.ndarray:
    return np.concatenate([opt, [0.0], np.full(3, np.inf), np.full(3, -np.inf)])


# --------------------------------------------------------------------------- compiled callers


@numba.njit(cache=True)
def online_gains_jit(data, x_ref, f_ref, lower, upper, pop, F, CR, max_gen, spread, state,
                     work_pop, work_fit, out_x, max_eval):  # fmt: skip
    return de_minimize(shifted_sphere, data, x_ref, f_ref, lower, upper, pop, F, CR, max_gen,
                       spread, state, work_pop, work_fit, out_x, max_eval, 0.0)  # fmt: skip


@numba.njit(cache=True)
def online_gains_jit_defaults(data, x_ref, f_ref, lower, upper, state, work_pop, work_fit, out_x):
    return de_minimize(shifted_sphere, data, x_ref, f_ref, lower, upper, 30, 0.1, 0.9, 20, 0.1,
                       state, work_pop, work_fit, out_x)  # fmt: skip


@numba.njit(cache=True)
def full_rosenbrock_jit(data, x_ref, f_ref, lower, upper, pop, F, CR, max_gen, spread, state,
                        work_pop, work_fit, out_x, tol):  # fmt: skip
    return de_minimize_full(rosenbrock, data, x_ref, f_ref, lower, upper, pop, F, CR, max_gen,
                            spread, state, work_pop, work_fit, out_x, tol, -np.inf, 0, 0.0)  # fmt: skip


# --------------------------------------------------------------------------- helpers


def run(kernel, obj, x_ref, lower, upper, *, data=None, f_ref=None, pop=POP, F=0.1, CR=0.9,
        max_gen=20, spread=0.1, seed=0, extra=()):  # fmt: skip
    """Run one kernel on fresh work arrays; returns (result tuple, out_x, work_pop, work_fit,
    rng_state, data)."""
    data = np.zeros(0) if data is None else data.copy()
    x_ref = np.asarray(x_ref, dtype=np.float64)
    if f_ref is None:
        f_ref = obj(x_ref, data.copy())
    state = rng_new(seed)
    work_pop, work_fit, out_x = de_workspace(pop, x_ref.size)
    res = kernel(obj, data, x_ref, f_ref, lower, upper, pop, F, CR, max_gen, spread, state,
                 work_pop, work_fit, out_x, *extra)  # fmt: skip
    return res, out_x, work_pop, work_fit, state, data


# --------------------------------------------------------------------------- known optima


@pytest.mark.parametrize("seed", range(4))
def test_sphere_reaches_optimum(seed: int) -> None:
    # asymmetric box: the default start (its centre) is not the optimum
    r = differential_evolution(sphere, [(-3.0, 5.0)] * 3, F=0.5, CR=0.9, seed=seed)
    assert r.fun < 1e-10
    np.testing.assert_allclose(r.x, 0.0, atol=1e-5)
    assert r.status == STOP_TOL and r.improved


@pytest.mark.parametrize("seed", range(4))
def test_rosenbrock_reaches_optimum(seed: int) -> None:
    r = differential_evolution(
        rosenbrock, [(-2.048, 2.048)] * 3, F=0.7, CR=0.9, max_gen=3000, seed=seed
    )
    assert r.fun < 1e-10
    np.testing.assert_allclose(r.x, 1.0, atol=1e-4)


@pytest.mark.parametrize("seed", range(4))
def test_rastrigin_reaches_optimum(seed: int) -> None:
    # Rastrigin is separable: a low crossover rate suits it.
    r = differential_evolution(rastrigin, [(-4.0, 5.12)] * 3, F=0.5, CR=0.2, seed=seed)
    assert r.fun < 1e-10
    np.testing.assert_allclose(r.x, 0.0, atol=1e-5)


def test_result_consistent_with_objective() -> None:
    r = differential_evolution(rosenbrock, [(-2.048, 2.048)] * 3, F=0.7, max_gen=50, seed=3)
    assert r.fun == rosenbrock(r.x, np.zeros(0))
    assert r.f_ref == rosenbrock(np.zeros(3), np.zeros(0))  # default x0: box centre
    assert r.nit == 50 and r.status == STOP_MAX_GEN
    assert r.nfev == 1 + (POP - 1) + 50 * POP


# --------------------------------------------------------------------------- online rule


def test_paper_setting_improves_perturbed_start() -> None:
    # F = 0.1, CR = 0.9, NP = 30 (paper Table 1): local refinement around perturbed gains.
    x_ref = np.array([2.0, 0.8, 0.2])
    for seed in range(20):
        res, out_x, *_, data = run(
            de_minimize_fp, shifted_sphere, x_ref, GAINS_LO, GAINS_HI, data=gains_data(),
            seed=seed,
        )  # fmt: skip
        n_gen, n_eval, improved, f_best, status = res
        f_ref = shifted_sphere(x_ref, gains_data())
        assert improved and status == STOP_TARGET
        assert f_best < f_ref
        assert f_best == shifted_sphere(out_x, gains_data())
        assert n_eval == data[3]


def test_repeated_online_steps_converge() -> None:
    # As in the controller: each step starts from the last applied gains.
    data = gains_data()
    state = rng_new(9)
    work_pop, work_fit, out_x = de_workspace(POP, 3)
    x = np.array([4.0, 1.8, 0.45])
    f0 = shifted_sphere(x, data)
    f_prev = f0
    for _ in range(200):
        f_ref = shifted_sphere(x, data)
        _, _, improved, f_best, _ = de_minimize_fp(
            shifted_sphere, data, x, f_ref, GAINS_LO, GAINS_HI, POP, 0.1, 0.9, 20, 0.1, state,
            work_pop, work_fit, out_x,
        )  # fmt: skip
        assert f_best <= f_prev
        f_prev = f_best
        x = out_x.copy()
    assert f_prev < 1e-6 * f0


def test_optimal_reference_falls_back_after_max_gen() -> None:
    max_gen = 5
    res, out_x, work_pop, _, _, data = run(
        de_minimize_fp, shifted_sphere, GAINS_OPT, GAINS_LO, GAINS_HI, data=gains_data(),
        max_gen=max_gen,
    )  # fmt: skip
    assert res == (max_gen, (max_gen + 1) * POP - 1, False, 0.0, STOP_MAX_GEN)
    assert data[3] == (max_gen + 1) * POP - 1  # counted by the objective itself
    np.testing.assert_array_equal(out_x, GAINS_OPT)


def test_poor_reference_stops_at_generation_zero() -> None:
    res, out_x, work_pop, work_fit, _, data = run(
        de_minimize_fp, shifted_sphere, GAINS_HI, GAINS_LO, GAINS_HI, data=gains_data()
    )
    n_gen, n_eval, improved, f_best, status = res
    assert (n_gen, n_eval, improved, status) == (0, POP - 1, True, STOP_TARGET)
    # best candidate of the stopping generation
    k = int(np.argmin(work_fit[:POP]))
    assert f_best == work_fit[k] == shifted_sphere(out_x, gains_data())
    np.testing.assert_array_equal(out_x, work_pop[k])


@pytest.mark.parametrize("stop_gen", [1, 2, 3])
def test_stops_after_first_generation_with_improvement(stop_gen: int) -> None:
    # The objective only improves once the initial population and stop_gen - 1 generations
    # have been evaluated; the stopping generation is completed, then DE returns.
    k = (POP - 1) + (stop_gen - 1) * POP
    res, out_x, *_, data = run(
        de_minimize_fp, step_objective, np.full(3, 0.5), np.zeros(3), np.ones(3),
        data=np.array([0.0, k]), f_ref=1.0, max_gen=10,
    )  # fmt: skip
    assert res == (stop_gen, k + POP, True, 0.5, STOP_TARGET)
    assert data[0] == k + POP


def test_fallback_is_exactly_the_reference() -> None:
    # Equal-valued trials drift into the population (selection is <=), yet the fallback
    # returns x_ref itself.
    x_ref = np.array([0.3, 0.6, 0.9])
    res, out_x, work_pop, *_ = run(
        de_minimize_fp, constant, x_ref, np.zeros(3), np.ones(3), max_gen=3
    )
    assert res == (3, 4 * POP - 1, False, 1.0, STOP_MAX_GEN)
    np.testing.assert_array_equal(out_x, x_ref)
    assert np.any(work_pop[:POP] != x_ref)


def test_nan_objective_never_selected_and_nan_reference() -> None:
    lo, hi = np.full(3, -1.0), np.full(3, 1.0)
    res, out_x, *_ = run(
        de_minimize_full_fp, nan_right_half, np.full(3, -0.5), lo, hi, F=0.5, max_gen=60,
        spread=0.5,
    )  # fmt: skip
    assert np.isfinite(res[3]) and out_x[0] <= 0.0
    # a diverged baseline (NaN) counts as +inf: any finite candidate improves on it
    res, out_x, *_ = run(de_minimize_fp, sphere, np.full(3, 0.5), lo, hi, f_ref=np.nan)
    assert res[0] == 0 and res[2] and np.isfinite(res[3])


# --------------------------------------------------------------------------- budgets


def test_max_eval_budget_fallback() -> None:
    res, out_x, *_, data = run(
        de_minimize_fp, shifted_sphere, GAINS_OPT, GAINS_LO, GAINS_HI, data=gains_data(),
        max_gen=100, extra=(50,),
    )  # fmt: skip
    assert res == (1, 50, False, 0.0, STOP_MAX_EVAL)
    assert data[3] == 50
    np.testing.assert_array_equal(out_x, GAINS_OPT)


def test_max_eval_budget_inside_initial_population() -> None:
    res, *_ = run(
        de_minimize_fp, shifted_sphere, GAINS_OPT, GAINS_LO, GAINS_HI, data=gains_data(),
        extra=(10,),
    )  # fmt: skip
    assert res[:3] == (0, 10, False) and res[4] == STOP_MAX_EVAL


def test_max_eval_budget_returns_improvement_found_so_far() -> None:
    res, *_ = run(
        de_minimize_fp, step_objective, np.full(3, 0.5), np.zeros(3), np.ones(3),
        data=np.array([0.0, 40.0]), f_ref=1.0, max_gen=10, extra=(45,),
    )  # fmt: skip
    assert res == (1, 45, True, 0.5, STOP_MAX_EVAL)


def test_max_time_budget() -> None:
    assert abs(monotonic_time() - time.monotonic()) < 0.05
    data = np.array([20_000.0])  # roughly 20 us per evaluation
    t0 = time.monotonic()
    res, out_x, *_ = run(
        de_minimize_fp, slow_sphere, np.zeros(3), np.full(3, -1.0), np.ones(3), data=data,
        f_ref=0.0, max_gen=10**9, extra=(0, 0.02),
    )  # fmt: skip
    elapsed = time.monotonic() - t0
    assert res[4] == STOP_MAX_TIME and not res[2] and res[1] >= 1
    assert elapsed < 2.0  # generous: the point is that the run stops at all
    np.testing.assert_array_equal(out_x, np.zeros(3))


# --------------------------------------------------------------------------- twins


CASES = {
    "online-poor": (de_minimize_fp, de_minimize_reference, shifted_sphere, GAINS_HI, {}),
    "online-optimal": (
        de_minimize_fp, de_minimize_reference, shifted_sphere, GAINS_OPT, {"max_gen": 4}
    ),
    "online-budget": (
        de_minimize_fp, de_minimize_reference, shifted_sphere, GAINS_OPT,
        {"max_gen": 4, "extra": (70,)},
    ),
    "full-tol": (
        de_minimize_full_fp, de_minimize_full_reference, shifted_sphere, GAINS_HI,
        {"F": 0.7, "max_gen": 40, "spread": 0.5, "extra": (1e-6,)},
    ),
    "full-vtr-budget": (
        de_minimize_full_fp, de_minimize_full_reference, shifted_sphere, GAINS_HI,
        {"F": 0.5, "CR": 0.3, "max_gen": 40, "extra": (-1.0, 1e-3, 500)},
    ),
    "full-clipping": (
        de_minimize_full_fp, de_minimize_full_reference, shifted_sphere, GAINS_LO,
        {"F": 2.0, "CR": 1.0, "max_gen": 10, "spread": 1.0},
    ),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("seed", [0, 17])
def test_compiled_matches_reference_bitwise(case: str, seed: int) -> None:
    kernel, reference, obj, x_ref, kw = CASES[case]
    a = run(kernel, obj, x_ref, GAINS_LO, GAINS_HI, data=gains_data(), seed=seed, **kw)
    b = run(reference, obj, x_ref, GAINS_LO, GAINS_HI, data=gains_data(), seed=seed, **kw)
    assert a[0] == b[0]
    for u, v in zip(a[1:], b[1:], strict=True):
        np.testing.assert_array_equal(u, v)


def test_nan_objective_matches_reference() -> None:
    lo, hi = np.full(3, -1.0), np.full(3, 1.0)
    kw = {"F": 0.5, "max_gen": 20, "spread": 0.5}
    a = run(de_minimize_full_fp, nan_right_half, np.full(3, -0.5), lo, hi, **kw)
    b = run(de_minimize_full_reference, nan_right_half, np.full(3, -0.5), lo, hi, **kw)
    assert a[0] == b[0]
    for u, v in zip(a[1:], b[1:], strict=True):
        np.testing.assert_array_equal(u, v)


def test_inlined_route_matches_python_route() -> None:
    x_ref = np.array([2.0, 0.8, 0.2])
    for seed in range(3):
        for max_eval in (0, 40):
            data = gains_data()
            f_ref = shifted_sphere(x_ref, data.copy())
            state = rng_new(seed)
            work_pop, work_fit, out_x = de_workspace(POP, 3)
            got = online_gains_jit(data, x_ref, f_ref, GAINS_LO, GAINS_HI, POP, 0.1, 0.9, 20,
                                   0.1, state, work_pop, work_fit, out_x, max_eval)  # fmt: skip
            ref = run(de_minimize_fp, shifted_sphere, x_ref, GAINS_LO, GAINS_HI,
                      data=gains_data(), f_ref=f_ref, seed=seed, extra=(max_eval, 0.0))  # fmt: skip
            assert got == ref[0]
            for u, v in zip((out_x, work_pop, work_fit, state, data), ref[1:], strict=True):
                np.testing.assert_array_equal(u, v)
    # defaults (max_eval, max_time omitted) work inside compiled code
    state = rng_new(1)
    work_pop, work_fit, out_x = de_workspace(POP, 3)
    got = online_gains_jit_defaults(gains_data(), x_ref, f_ref, GAINS_LO, GAINS_HI, state,
                                    work_pop, work_fit, out_x)  # fmt: skip
    assert got == run(de_minimize_fp, shifted_sphere, x_ref, GAINS_LO, GAINS_HI,
                      data=gains_data(), f_ref=f_ref, seed=1)[0]  # fmt: skip
    # full mode
    x0 = np.zeros(3)
    state = rng_new(4)
    work_pop, work_fit, out_x = de_workspace(POP, 3)
    lo, hi = np.full(3, -2.0), np.full(3, 2.0)
    got = full_rosenbrock_jit(np.zeros(0), x0, 2.0, lo, hi, POP, 0.7, 0.9, 30, 0.5, state,
                              work_pop, work_fit, out_x, 1e-12)  # fmt: skip
    ref = run(de_minimize_full_fp, rosenbrock, x0, lo, hi, f_ref=2.0, F=0.7, max_gen=30,
              spread=0.5, seed=4, extra=(1e-12,))  # fmt: skip
    assert got == ref[0]
    np.testing.assert_array_equal(out_x, ref[1])


def test_inlined_caller_is_cached_across_processes() -> None:
    # Compile (or load) here, then a fresh interpreter must load the caller from the cache.
    online_gains_jit_defaults(gains_data(), GAINS_HI.copy(), 1.0, GAINS_LO, GAINS_HI,
                              rng_new(0), *de_workspace(POP, 3))  # fmt: skip
    here = str(Path(__file__).parent)
    code = (
        f"import sys, warnings; sys.path.insert(0, {here!r}); warnings.simplefilter('error');"
        "import numpy as np, test_de as t;"
        "from semiactive.base.rng import rng_new;"
        "from semiactive.base.de import de_workspace;"
        "t.online_gains_jit_defaults(t.gains_data(), t.GAINS_HI.copy(), 1.0, t.GAINS_LO,"
        " t.GAINS_HI, rng_new(0), *de_workspace(30, 3));"
        "print(sum(t.online_gains_jit_defaults.stats.cache_hits.values()))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ, "NUMBA_DEBUG_CACHE": "1"},
        check=True,
    )  # fmt: skip
    assert out.stdout.strip().splitlines()[-1] == "1", out.stdout[-3000:]


# --------------------------------------------------------------------------- properties


def test_same_seed_same_result_different_seed_differs() -> None:
    kw = {"data": gains_data(), "max_gen": 3}
    a = run(de_minimize_fp, shifted_sphere, GAINS_OPT, GAINS_LO, GAINS_HI, seed=5, **kw)
    b = run(de_minimize_fp, shifted_sphere, GAINS_OPT, GAINS_LO, GAINS_HI, seed=5, **kw)
    c = run(de_minimize_fp, shifted_sphere, GAINS_OPT, GAINS_LO, GAINS_HI, seed=6, **kw)
    assert a[0] == b[0]
    np.testing.assert_array_equal(a[2], b[2])
    assert not np.array_equal(a[2], c[2])
    r1 = differential_evolution(rosenbrock, [(-2.0, 2.0)] * 3, F=0.7, max_gen=40, seed=8)
    r2 = differential_evolution(rosenbrock, [(-2.0, 2.0)] * 3, F=0.7, max_gen=40, seed=8)
    r3 = differential_evolution(rosenbrock, [(-2.0, 2.0)] * 3, F=0.7, max_gen=40, seed=9)
    assert (r1.fun, r1.nit, r1.nfev) == (r2.fun, r2.nit, r2.nfev)
    np.testing.assert_array_equal(r1.x, r2.x)
    assert r1.fun != r3.fun


@pytest.mark.parametrize("x_ref", [GAINS_LO, GAINS_HI, np.array([0.0, 2.0, 0.25])])
def test_bounds_respected(x_ref: np.ndarray) -> None:
    # Large F and spread push most mutants outside the box; clipping puts them on the bound.
    _, out_x, work_pop, *_, data = run(
        de_minimize_full_fp, shifted_sphere, x_ref, GAINS_LO, GAINS_HI,
        data=gains_data(np.array([-1.0, 3.0, 0.25])), F=2.0, CR=1.0, max_gen=30, spread=1.0,
    )  # fmt: skip
    seen_lo, seen_hi = data[4:7], data[7:10]
    assert np.all(seen_lo >= GAINS_LO) and np.all(seen_hi <= GAINS_HI)
    np.testing.assert_array_equal(seen_lo, GAINS_LO)  # clipped exactly onto the bounds
    np.testing.assert_array_equal(seen_hi, GAINS_HI)
    assert np.all((work_pop[:POP] >= GAINS_LO) & (work_pop[:POP] <= GAINS_HI))
    assert np.all((out_x >= GAINS_LO) & (out_x <= GAINS_HI))


# --------------------------------------------------------------------------- validation


def _plain(x, data):
    return 0.0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"pop_size": 3}, "pop_size"),
        ({"pop_size": 10.0}, "pop_size"),
        ({"F": 0.0}, "F"),
        ({"F": 2.5}, "F"),
        ({"CR": -0.1}, "CR"),
        ({"CR": 1.5}, "CR"),
        ({"max_gen": 0}, "max_gen"),
        ({"seed": -1}, "seed"),
        ({"init_spread": 0.0}, "init_spread"),
        ({"max_eval": 0}, "max_eval"),
        ({"max_time": 0.0}, "max_time"),
        ({"tol": -1.0}, "tol"),
        ({"early_stop_below": math.nan}, "early_stop_below"),
        ({"x0": [9.0, 0.0, 0.0]}, "x0"),
        ({"x0": [0.0, 0.0]}, "x0"),
        ({"data": np.zeros((2, 2))}, "data"),
        ({"bounds": [(1.0, 1.0)] * 3}, "bounds"),
        ({"bounds": [(2.0, 1.0)] * 3}, "bounds"),
        ({"bounds": [(0.0, math.inf)] * 3}, "bounds"),
        ({"bounds": [1.0, 2.0, 3.0]}, "bounds"),
        ({"func": _plain}, "func"),
    ],
)
def test_wrapper_option_validation(kwargs: dict, field: str) -> None:
    args = {"func": sphere, "bounds": [(-1.0, 1.0)] * 3, **kwargs}
    with pytest.raises(ConfigError) as err:
        differential_evolution(args.pop("func"), args.pop("bounds"), **args)
    assert err.value.field == field


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"pop": 3}, "de.pop_size"),
        ({"F": 0.0}, "de.F"),
        ({"CR": 1.1}, "de.CR"),
        ({"max_gen": -1}, "de.max_gen"),
        ({"spread": -0.1}, "de.init_spread"),
        ({"lower": np.array([0.0, 3.0, 0.0])}, "de.upper"),
        ({"lower": np.array([0.0, -np.inf, 0.0])}, "de.lower"),
        ({"work_rows": 10}, "de.work_pop.shape[0]"),
        ({"state_size": 3}, "de.rng_state.size"),
        ({"extra": (-1, 0.0)}, "de.max_eval"),
    ],
)
def test_kernel_validation(change: dict, field: str) -> None:
    pop = change.get("pop", POP)
    work_pop, work_fit, out_x = de_workspace(max(pop, change.get("work_rows", pop)), 3)
    if "work_rows" in change:
        work_pop = np.ascontiguousarray(work_pop[: change["work_rows"]])
    state = np.zeros(change.get("state_size", 4), dtype=np.uint64)
    with pytest.raises(ConfigError) as err:
        de_minimize_fp(
            sphere, np.zeros(0), np.full(3, 0.5), 0.75, change.get("lower", GAINS_LO),
            GAINS_HI, pop, change.get("F", 0.1), change.get("CR", 0.9),
            change.get("max_gen", 5), change.get("spread", 0.1), state, work_pop, work_fit,
            out_x, *change.get("extra", ()),
        )  # fmt: skip
    assert err.value.field == field
    with pytest.raises(ConfigError):
        de_minimize_fp(_plain, np.zeros(0), np.full(3, 0.5), 0.0, GAINS_LO, GAINS_HI, POP, 0.1,
                       0.9, 5, 0.1, rng_new(0), *de_workspace(POP, 3))  # fmt: skip
