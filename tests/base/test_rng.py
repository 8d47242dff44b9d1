"""Tests of the explicit-state xoshiro256** generator (semiactive.base.rng)."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from scipy import stats

from semiactive.base.errors import ConfigError
from semiactive.base.rng import (
    rng_new,
    rng_new_reference,
    rng_next,
    rng_next_reference,
    rng_normal,
    rng_normal_reference,
    rng_randint,
    rng_randint_reference,
    rng_seed,
    rng_uniform,
    rng_uniform_reference,
)

# Published outputs of xoshiro256** from the state {1, 2, 3, 4} (reference C code by Blackman
# and Vigna, as quoted by the rand_xoshiro test suite).
XOSHIRO_1234 = [
    11520,
    0,
    1509978240,
    1215971899390074240,
    1216172134540287360,
    607988272756665600,
    16172922978634559625,
    8476171486693032832,
    10595114339597558777,
    2904607092377533576,
]
# splitmix64 outputs for seed 1234567 (Rosetta Code "Pseudo-random numbers/Splitmix64") and
# seed 0 (Vigna's splitmix64.c).
SPLITMIX_1234567 = [
    6457827717110365317,
    3203168211198807973,
    9817491932198370423,
    4593380528125082431,
]
SPLITMIX_0 = [0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4, 0x06C45D188009454F]


@numba.njit(cache=True)
def _fill_uniform(state, out):
    for k in range(out.size):
        out[k] = rng_uniform(state)


@numba.njit(cache=True)
def _fill_normal(state, out):
    for k in range(out.size):
        out[k] = rng_normal(state)


@numba.njit(cache=True)
def _fill_randint(state, n, out):
    for k in range(out.size):
        out[k] = rng_randint(state, n)


@numba.njit(cache=True)
def _new_in_jit(seed):
    return rng_new(seed)


def test_published_xoshiro_vector() -> None:
    for step in (rng_next, rng_next_reference):
        state = np.array([1, 2, 3, 4], dtype=np.uint64)
        assert [int(step(state)) for _ in XOSHIRO_1234] == XOSHIRO_1234


def test_splitmix_seeding_matches_published_values() -> None:
    assert [int(v) for v in rng_new(1234567)] == SPLITMIX_1234567
    assert [int(v) for v in rng_new(0)[:3]] == SPLITMIX_0
    state = np.zeros(4, dtype=np.uint64)
    rng_seed(state, 1234567)
    assert [int(v) for v in state] == SPLITMIX_1234567


@pytest.mark.parametrize("seed", [0, 1, 42, 2**63 - 1])
def test_rng_new_same_in_python_and_compiled_code(seed: int) -> None:
    np.testing.assert_array_equal(_new_in_jit(seed), rng_new_reference(seed))
    np.testing.assert_array_equal(rng_new(seed), rng_new_reference(seed))


def test_compiled_matches_reference_bitwise() -> None:
    a = rng_new(2024)
    b = rng_new_reference(2024)
    for k in range(600):
        kind = k % 4
        if kind == 0:
            assert int(rng_next(a)) == rng_next_reference(b)
        elif kind == 1:
            assert rng_uniform(a) == rng_uniform_reference(b)
        elif kind == 2:
            assert rng_normal(a) == rng_normal_reference(b)
        else:
            n = 1 + (k * 7919) % 1000
            assert rng_randint(a, n) == rng_randint_reference(b, n)
        np.testing.assert_array_equal(a, b)
    # large bounds, where about a quarter of the raw outputs is rejected
    for n in (2**62 + 1, 3 * 2**61, 2**63 - 1):
        for _ in range(50):
            r = rng_randint(a, n)
            assert r == rng_randint_reference(b, n)
            assert 0 <= r < n
    np.testing.assert_array_equal(a, b)


def test_uniform_distribution() -> None:
    n = 200_000
    u = np.empty(n)
    _fill_uniform(rng_new(7), u)
    assert u.min() >= 0.0 and u.max() < 1.0
    # 6-sigma bands of the sample mean and variance of U(0, 1)
    assert abs(u.mean() - 0.5) < 6.0 * math.sqrt(1.0 / 12.0 / n)
    assert abs(u.var() - 1.0 / 12.0) < 6.0 * math.sqrt(1.0 / 180.0 / n)
    counts = np.histogram(u, bins=50, range=(0.0, 1.0))[0]
    assert stats.chisquare(counts).pvalue > 1e-4
    assert stats.kstest(u, "uniform").pvalue > 1e-4


@pytest.mark.parametrize("n", [1, 3, 7, 30])
def test_randint_distribution(n: int) -> None:
    size = 60_000
    k = np.empty(size, dtype=np.int64)
    _fill_randint(rng_new(11), n, k)
    assert k.min() >= 0 and k.max() < n
    if n > 1:
        counts = np.bincount(k, minlength=n)
        assert counts.size == n
        assert stats.chisquare(counts).pvalue > 1e-4


def test_normal_moments() -> None:
    n = 200_000
    z = np.empty(n)
    _fill_normal(rng_new(3), z)
    assert abs(z.mean()) < 6.0 / math.sqrt(n)
    assert abs(z.var() - 1.0) < 6.0 * math.sqrt(2.0 / n)
    assert abs(stats.skew(z)) < 6.0 * math.sqrt(6.0 / n)
    assert abs(stats.kurtosis(z)) < 6.0 * math.sqrt(24.0 / n)
    assert stats.kstest(z, "norm").pvalue > 1e-4


def test_streams_reproducible_and_independent() -> None:
    a, b, c = rng_new(5), rng_new(5), rng_new(6)
    xa, xb, xc = np.empty(100), np.empty(100), np.empty(100)
    _fill_uniform(a, xa)
    _fill_uniform(c, xc)  # advancing another stream must not disturb b
    _fill_uniform(b, xb)
    np.testing.assert_array_equal(xa, xb)
    assert not np.any(xa == xc)


@pytest.mark.parametrize("seed", [-1, 2**64, 1.5, True, "1", None])
def test_bad_seed(seed: object) -> None:
    with pytest.raises(ConfigError) as err:
        rng_new(seed)  # type: ignore[arg-type]
    assert err.value.field == "seed"


def test_bad_randint_bound_and_state() -> None:
    with pytest.raises(ConfigError) as err:
        rng_randint(rng_new(1), 0)
    assert err.value.field == "rng_randint.n"
    with pytest.raises(ConfigError):
        rng_randint_reference(rng_new(1), 0)
    with pytest.raises(ConfigError):
        rng_seed(np.zeros(3, dtype=np.uint64), 1)
