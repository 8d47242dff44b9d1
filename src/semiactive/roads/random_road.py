"""The paper's "random" road: a band-limited random multisine with a stated amplitude.

The paper excites its quarter car with a "random disturbance of 9 cm amplitude" and never
defines it.  This module fixes one reading that a vehicle-dynamics reader can check:

* **band**: flat displacement spectrum between ``f_min`` and ``f_max`` (default 0.5-10 Hz),
  which covers the body mode (about 1.1 Hz) and the wheel-hop mode (about 9 Hz) of the
  paper's quarter car, as a shaker-rig random test would;
* **amplitude**: ``amplitude = crest_factor * RMS`` with ``crest_factor = 3`` by default, i.e.
  the 3-sigma excursion.  The realisation is close to Gaussian, so the road stays within
  +-amplitude 99.7 % of the time, the same band a sine of that amplitude sweeps; its RMS is
  amplitude / 3 (30 mm for 9 cm).  ``crest_factor=1.4142135623730951`` instead gives the RMS
  of a sine of that amplitude.  The RMS is exact over one period, not merely on average.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from semiactive.base.errors import ConfigError, check_positive
from semiactive.roads.profiles import _as_times, _check_seed, _fmt, _interp_periodic

__all__ = ["RandomRoad"]

# Grid step <= 1 / (64 f_max): linear interpolation then stays within 0.1 % of the RMS of the
# exact multisine (it loses 0.1 % of the amplitude at f_max).
_OVERSAMPLING = 64
_MAX_GRID = 2**23
_TAG_RANDOM = 1


@dataclass(frozen=True)
class RandomRoad:
    """Band-limited random road zr(t) with a flat spectrum and a stated amplitude.

    zr(t) = sum_k a cos(2 pi f_k t + phi_k) over every harmonic f_k = k / period inside
    [f_min, f_max], with one common amplitude a = sqrt(2 / K) * amplitude / crest_factor
    (K harmonics) and phases phi_k uniform on [0, 2 pi), drawn per harmonic index k.  This
    random-phase multisine has, over each period, an RMS of exactly
    ``amplitude / crest_factor`` and a one-sided PSD of (amplitude / crest_factor)^2 /
    (f_max - f_min) [m^2/Hz] inside the band and none outside; with thousands of harmonics
    its values are Gaussian to a good approximation, so with the default crest factor 3 the
    road exceeds +-amplitude only about 0.3 % of the time.

    The realisation depends on the parameters and the seed only (``seed=None`` means 0).  It
    is evaluated by inverse FFT on a periodic grid of N = 2^m samples over one period (the
    smallest power of two with step period / N <= 1 / (64 f_max)) and interpolated
    linearly, so at equal times the values are bitwise equal whatever the time grid.  The
    road repeats after ``period`` (default 600 s); it never switches realisation.

    Parameters
    ----------
    amplitude : float
        Stated amplitude A = crest_factor * RMS [m], >= 0.
    f_min : float
        Lower band edge [Hz], > 0.
    f_max : float
        Upper band edge [Hz], > f_min.
    crest_factor : float
        Ratio amplitude / RMS [-], > 0 (default 3: amplitude is the 3-sigma excursion).
    period : float
        Period of the realisation [s], long enough for one harmonic in the band.
    """

    amplitude: float
    f_min: float = 0.5
    f_max: float = 10.0
    crest_factor: float = 3.0
    period: float = 600.0

    def __post_init__(self) -> None:
        set_ = functools.partial(object.__setattr__, self)
        set_("amplitude", check_positive("random.amplitude", self.amplitude, "m", allow_zero=True))
        set_("f_min", check_positive("random.f_min", self.f_min, "Hz"))
        f_max = check_positive("random.f_max", self.f_max, "Hz")
        if f_max <= self.f_min:
            raise ConfigError("random.f_max", self.f_max, f"> f_min = {self.f_min:g} [Hz]")
        set_("f_max", f_max)
        set_("crest_factor", check_positive("random.crest_factor", self.crest_factor))
        period = check_positive("random.period", self.period, "s")
        set_("period", period)
        hi = _MAX_GRID / (_OVERSAMPLING * self.f_max)
        if self._band[1] < self._band[0] or period > hi:
            lo = 1.0 / (self.f_max - self.f_min)
            raise ConfigError(
                "random.period", self.period, f"[{lo:g}, {hi:g}] s for these f_min, f_max"
            )

    @property
    def _band(self) -> tuple[int, int]:
        k_lo = max(math.ceil(self.f_min * self.period - 1e-9), 1)
        return k_lo, math.floor(self.f_max * self.period + 1e-9)

    @property
    def is_random(self) -> bool:
        """Always True."""
        return True

    @property
    def rms(self) -> float:
        """RMS elevation over one period, amplitude / crest_factor [m]."""
        return self.amplitude / self.crest_factor

    @property
    def n_harmonics(self) -> int:
        """Number K of harmonics in the band."""
        k_lo, k_hi = self._band
        return k_hi - k_lo + 1

    @property
    def psd_level(self) -> float:
        """One-sided displacement PSD inside the band, rms^2 / (K / period) [m^2/Hz]."""
        return self.rms**2 * self.period / self.n_harmonics

    @property
    def n_samples(self) -> int:
        """Samples N of the periodic grid (power of two)."""
        need = self.period * _OVERSAMPLING * self.f_max
        return 1 << max(int(math.ceil(math.log2(need) - 1e-12)), 4)

    @property
    def time_step(self) -> float:
        """Step of the synthesis grid [s]."""
        return self.period / self.n_samples

    @property
    def spec(self) -> str:
        """Spec string reproducing this road."""
        parts = [f"random:amplitude={_fmt(self.amplitude)}"]
        defaults = {"f_min": 0.5, "f_max": 10.0, "crest_factor": 3.0, "period": 600.0}
        for key, default in defaults.items():
            value = getattr(self, key)
            if value != default:
                parts.append(f"{key}={_fmt(value)}")
        return ",".join(parts)

    def to_config(self) -> dict[str, Any]:
        """JSON-serialisable parameters."""
        return {
            "type": "random",
            "amplitude": self.amplitude,
            "f_min": self.f_min,
            "f_max": self.f_max,
            "crest_factor": self.crest_factor,
            "period": self.period,
        }

    def harmonics(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Components of zr(t) = sum a_k cos(2 pi f_k t + phi_k).

        Returns
        -------
        f : ndarray
            Frequencies f_k [Hz].
        amplitude : ndarray
            a_k [m] (all equal).
        phase : ndarray
            phi_k [rad].
        """
        seed = _check_seed(seed)
        k_lo, k_hi = self._band
        k = np.arange(k_lo, k_hi + 1)
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_TAG_RANDOM,)))
        phase = rng.uniform(0.0, 2.0 * np.pi, size=k_hi + 1)[k]
        a = math.sqrt(2.0 / k.size) * self.rms
        return k / self.period, np.full(k.size, a), phase

    def elevation(self, t: np.ndarray, seed: int | None = None) -> np.ndarray:
        """Road elevation [m] at times ``t`` [s] (any finite values); ``seed=None`` means 0."""
        t = _as_times(t)
        seed = _check_seed(seed)
        if t.size == 0:
            return np.zeros_like(t)
        return _interp_periodic(_random_grid(self, seed), self.time_step, t)


@functools.lru_cache(maxsize=4)
def _random_grid(road: RandomRoad, seed: int) -> np.ndarray:
    """One period of the road on its grid (read-only, cached)."""
    f, amplitude, phase = road.harmonics(seed)
    size = road.n_samples
    spectrum = np.zeros(size // 2 + 1, dtype=complex)
    spectrum[np.rint(f * road.period).astype(np.intp)] = 0.5 * size * amplitude * np.exp(1j * phase)
    grid = np.fft.irfft(spectrum, size)
    grid.flags.writeable = False
    return grid
