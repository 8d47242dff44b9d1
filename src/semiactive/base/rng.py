"""Explicit-state pseudo-random numbers usable inside numba-compiled code.

The generator is xoshiro256** 1.0 (Blackman and Vigna, "Scrambled linear pseudorandom number
generators", ACM Trans. Math. Softw. 47(4), 2021, doi:10.1145/3460772), period 2**256 - 1, with
its four 64-bit state words seeded by splitmix64 from one integer, as its authors recommend.

The state is a plain ``numpy.uint64`` array of length 4 owned by the caller, not numba's global
``np.random`` stream: several controllers in one process draw from independent streams, and a
run is reproducible from its seed whatever else the process does.  Every function below is
``@numba.njit(cache=True, error_model="numpy")``: it can be called from Python and from other compiled code, and it
allocates nothing except :func:`rng_new`.

Plain-Python twins (``*_reference``) implement the same generator with Python integers on the
same state array; the tests check them against the compiled functions bit for bit.

Examples
--------
>>> state = rng_new(42)
>>> u = rng_uniform(state)      # float in [0, 1)
>>> k = rng_randint(state, 30)  # int in [0, 30)
"""

from __future__ import annotations

import math

import numba
import numpy as np

from semiactive.base.errors import ConfigError

__all__ = [
    "STATE_SIZE",
    "rng_new",
    "rng_seed",
    "rng_next",
    "rng_uniform",
    "rng_normal",
    "rng_randint",
    "rng_new_reference",
    "rng_next_reference",
    "rng_uniform_reference",
    "rng_normal_reference",
    "rng_randint_reference",
]

STATE_SIZE = 4
"""Number of ``uint64`` words in a generator state."""

_MASK = (1 << 64) - 1
_SEED_VALID = "an integer in [0, 2**64)"

# numba types uint64 <op> int64 as float64, so every constant is a np.uint64.
_U7 = np.uint64(7)
_U11 = np.uint64(11)
_U17 = np.uint64(17)
_U27 = np.uint64(27)
_U30 = np.uint64(30)
_U31 = np.uint64(31)
_U45 = np.uint64(45)
_U5 = np.uint64(5)
_U9 = np.uint64(9)
_U0 = np.uint64(0)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_TWO_M53 = 2.0**-53
_TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------- compiled


@numba.njit(cache=True, error_model="numpy")
def rng_seed(state: np.ndarray, seed: int) -> None:
    """Seed ``state`` in place from an integer via splitmix64.

    Parameters
    ----------
    state : numpy.ndarray of uint64, shape (4,)
        Generator state, overwritten.
    seed : int
        Seed; a negative int64 is taken modulo 2**64 (two's complement) inside compiled code.
    """
    if state.shape[0] != STATE_SIZE:
        raise ConfigError("rng.state.shape[0]", state.shape[0], "4")
    x = np.uint64(seed)
    for k in range(STATE_SIZE):
        x = x + _GOLDEN
        z = x
        z = (z ^ (z >> _U30)) * _MIX1
        z = (z ^ (z >> _U27)) * _MIX2
        state[k] = z ^ (z >> _U31)


@numba.njit(cache=True, error_model="numpy")
def _rng_new_jit(seed: int) -> np.ndarray:
    state = np.empty(STATE_SIZE, dtype=np.uint64)
    rng_seed(state, seed)
    return state


def rng_new(seed: int) -> np.ndarray:
    """Create a generator state seeded from an integer.

    Callable from Python (validates ``seed``) and from compiled code (where ``seed`` is an
    int64 and a negative value is taken modulo 2**64).

    Parameters
    ----------
    seed : int
        Seed in [0, 2**64).

    Returns
    -------
    numpy.ndarray of uint64, shape (4,)
        New generator state.

    Raises
    ------
    ConfigError
        If ``seed`` is not an integer in [0, 2**64).
    """
    return rng_new_reference(seed)


@numba.extending.overload(rng_new, jit_options={"cache": True})
def _rng_new_overload(seed):  # pragma: no cover - compiled-code entry point
    def impl(seed):
        return _rng_new_jit(seed)

    return impl


@numba.njit(cache=True, error_model="numpy", inline="always")
def _rotl(x: np.uint64, k: np.uint64) -> np.uint64:
    return (x << k) | (x >> (np.uint64(64) - k))


@numba.njit(cache=True, error_model="numpy")
def rng_next(state: np.ndarray) -> np.uint64:
    """Advance the generator and return the next raw 64-bit output (xoshiro256**).

    Parameters
    ----------
    state : numpy.ndarray of uint64, shape (4,)
        Generator state, advanced in place.

    Returns
    -------
    numpy.uint64
        Next output, uniform on [0, 2**64).
    """
    s0 = state[0]
    s1 = state[1]
    s2 = state[2]
    s3 = state[3]
    result = _rotl(s1 * _U5, _U7) * _U9
    t = s1 << _U17
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, _U45)
    state[0] = s0
    state[1] = s1
    state[2] = s2
    state[3] = s3
    return result


@numba.njit(cache=True, error_model="numpy")
def rng_uniform(state: np.ndarray) -> float:
    """Draw a float uniform on [0, 1) with 53 random bits.

    Parameters
    ----------
    state : numpy.ndarray of uint64, shape (4,)
        Generator state, advanced by one step.

    Returns
    -------
    float
        Sample in [0, 1), a multiple of 2**-53.
    """
    return np.float64(rng_next(state) >> _U11) * _TWO_M53


@numba.njit(cache=True, error_model="numpy")
def rng_normal(state: np.ndarray) -> float:
    """Draw a standard normal sample (Box-Muller, cosine branch; the sine branch is dropped).

    Parameters
    ----------
    state : numpy.ndarray of uint64, shape (4,)
        Generator state, advanced by two steps.

    Returns
    -------
    float
        Sample of N(0, 1).
    """
    u1 = rng_uniform(state)
    u2 = rng_uniform(state)
    # 1 - u1 lies in (0, 1], so the logarithm is finite.
    return math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(_TWO_PI * u2)


@numba.njit(cache=True, error_model="numpy")
def rng_randint(state: np.ndarray, n: int) -> int:
    """Draw an integer uniform on [0, n) without modulo bias.

    Raw outputs below ``2**64 mod n`` are rejected (O'Neill's bounded-rand method), so every
    value has exactly the same probability; the expected number of steps is below 2.

    Parameters
    ----------
    state : numpy.ndarray of uint64, shape (4,)
        Generator state, advanced by one step or more.
    n : int
        Number of values, >= 1.

    Returns
    -------
    int
        Sample in [0, n).
    """
    if n < 1:
        raise ConfigError("rng_randint.n", n, ">= 1")
    un = np.uint64(n)
    threshold = (_U0 - un) % un
    while True:
        r = rng_next(state)
        if r >= threshold:
            return np.int64(r % un)


# --------------------------------------------------------------------------- reference


def _check_seed(seed: int) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ConfigError("seed", seed, _SEED_VALID)
    seed = int(seed)
    if not 0 <= seed <= _MASK:
        raise ConfigError("seed", seed, _SEED_VALID)
    return seed


def rng_new_reference(seed: int) -> np.ndarray:
    """Plain-Python twin of :func:`rng_new` (splitmix64 seeding).

    Parameters
    ----------
    seed : int
        Seed in [0, 2**64).

    Returns
    -------
    numpy.ndarray of uint64, shape (4,)
        New generator state.
    """
    x = _check_seed(seed)
    words = []
    for _ in range(STATE_SIZE):
        x = (x + 0x9E3779B97F4A7C15) & _MASK
        z = x
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
        words.append(z ^ (z >> 31))
    return np.array(words, dtype=np.uint64)


def _rotl_py(x: int, k: int) -> int:
    return ((x << k) | (x >> (64 - k))) & _MASK


def rng_next_reference(state: np.ndarray) -> int:
    """Plain-Python twin of :func:`rng_next`; advances ``state`` identically.

    Parameters
    ----------
    state : numpy.ndarray of uint64, shape (4,)
        Generator state, advanced in place.

    Returns
    -------
    int
        Next output in [0, 2**64).
    """
    s0, s1, s2, s3 = (int(v) for v in state)
    result = (_rotl_py((s1 * 5) & _MASK, 7) * 9) & _MASK
    t = (s1 << 17) & _MASK
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl_py(s3, 45)
    state[:] = np.array([s0, s1, s2, s3], dtype=np.uint64)
    return result


def rng_uniform_reference(state: np.ndarray) -> float:
    """Plain-Python twin of :func:`rng_uniform`.

    Parameters
    ----------
    state : numpy.ndarray of uint64, shape (4,)
        Generator state, advanced in place.
    """
    return float(rng_next_reference(state) >> 11) * _TWO_M53


def rng_normal_reference(state: np.ndarray) -> float:
    """Plain-Python twin of :func:`rng_normal`.

    Parameters
    ----------
    state : numpy.ndarray of uint64, shape (4,)
        Generator state, advanced in place.
    """
    u1 = rng_uniform_reference(state)
    u2 = rng_uniform_reference(state)
    return math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(_TWO_PI * u2)


def rng_randint_reference(state: np.ndarray, n: int) -> int:
    """Plain-Python twin of :func:`rng_randint`.

    Parameters
    ----------
    state : numpy.ndarray of uint64, shape (4,)
        Generator state, advanced in place.
    n : int
        Number of values, >= 1.
    """
    if n < 1:
        raise ConfigError("rng_randint.n", n, ">= 1")
    threshold = ((1 << 64) - n) % n
    while True:
        r = rng_next_reference(state)
        if r >= threshold:
            return r % n
