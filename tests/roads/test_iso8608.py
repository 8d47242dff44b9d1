"""ISO 8608 roads against the standard's closed forms and tabulated values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.signal import welch

from semiactive.base.errors import ConfigError
from semiactive.roads import (
    ISO8608_CLASSES,
    Iso8608Road,
    iso8608_gd0,
    iso8608_psd,
    iso8608_rms,
    iso8608_temporal_psd,
)
from semiactive.roads import iso8608 as iso_module

N0 = 0.1  # ISO 8608 reference spatial frequency [cycles/m]


def class_line(n: np.ndarray, gd0: float) -> np.ndarray:
    """Gd(n) = Gd(n0) (n/n0)^-2 written out independently of the package."""
    return gd0 * (N0 / n) ** 2


def band_ratio(freq: np.ndarray, pxx: np.ndarray, ref: np.ndarray, lo: float, hi: float) -> float:
    sel = (freq >= lo) & (freq <= hi)
    return float(np.mean(pxx[sel] / ref[sel]))


# -- tabulated values and closed forms ---------------------------------------------------------


def test_class_c_rms_is_15_2_mm():
    assert iso8608_rms(iso8608_gd0("C"), 0.011, 2.83) == pytest.approx(15.2e-3, abs=0.1e-3)


def test_class_values_are_geometric_means_of_bounds():
    assert iso8608_gd0("C") == 256e-6
    for i, name in enumerate("ABCDEFGH"):
        lower, upper = 8e-6 * 4.0**i, 32e-6 * 4.0**i  # ISO 8608 class bounds [m^3]
        assert iso8608_gd0(name) == pytest.approx(math.sqrt(lower * upper), rel=1e-12)
        assert iso8608_gd0(name.lower()) == iso8608_gd0(name)
        # the popular mistake: the upper bound used as the class value
        assert iso8608_gd0(name) != pytest.approx(upper, rel=0.1)
    assert list(ISO8608_CLASSES) == list("ABCDEFGH")


def test_unknown_class_rejected():
    with pytest.raises(ConfigError, match="class.*'Z'.*A, B"):
        iso8608_gd0("Z")


@pytest.mark.parametrize("w", [1.0, 2.0, 2.5])
def test_rms_closed_form_equals_psd_integral(w):
    gd0 = 64e-6
    var, _ = quad(lambda n: float(iso8608_psd(n, gd0, w)), 0.02, 3.0, limit=200)
    assert iso8608_rms(gd0, 0.02, 3.0, w) == pytest.approx(math.sqrt(var), rel=1e-8)


def test_psd_and_temporal_scaling_formulas():
    gd0 = 256e-6
    assert iso8608_psd(N0, gd0) == pytest.approx(gd0)
    assert iso8608_psd(2 * N0, gd0) == pytest.approx(gd0 / 4)
    v = 25.0
    f = np.array([0.5, 2.0, 10.0])
    np.testing.assert_allclose(iso8608_temporal_psd(f, gd0, v), class_line(f / v, gd0) / v)
    with pytest.raises(ConfigError, match="n"):
        iso8608_psd(np.array([0.1, 0.0]), gd0)
    with pytest.raises(ConfigError, match="n2"):
        iso8608_rms(gd0, 1.0, 0.5)


# -- synthesis: spectra and variance -----------------------------------------------------------

DX = 0.05  # spatial sampling of the tests [m], Nyquist 10 cycles/m > n_max


@pytest.mark.parametrize(("road_class", "seed"), [("A", 1), ("C", 2), ("E", 3)])
def test_harmonics_spatial_psd_matches_class_line(road_class, seed):
    road = Iso8608Road.from_class(road_class, speed=20.0)
    x = np.arange(0.0, road.length, DX)
    freq, pxx = welch(road.profile(x, seed), fs=1.0 / DX, nperseg=4096)
    ratio = band_ratio(freq, pxx, class_line(np.maximum(freq, 1e-9), road.gd0), 0.05, 2.0)
    assert ratio == pytest.approx(1.0, abs=0.10)
    # nothing outside the band (beyond window leakage)
    above = (freq > 4.0) & (freq < 9.0)
    assert np.all(pxx[above] < 1e-3 * class_line(np.array(2.83), road.gd0))


def test_filter_spatial_psd_matches_class_line():
    road = Iso8608Road.from_class("C", speed=20.0, method="filter")
    x = np.arange(0.0, 20_000.0, DX)
    freq, pxx = welch(road.profile(x, 5), fs=1.0 / DX, nperseg=4096)
    ratio = band_ratio(freq, pxx, class_line(np.maximum(freq, 1e-9), road.gd0), 0.05, 2.0)
    assert ratio == pytest.approx(1.0, abs=0.10)
    # at n0 the level is Gd(n0): using n0 instead of n00 in the filter would halve it
    near_n0 = (freq > 0.08) & (freq < 0.125)
    assert np.mean(pxx[near_n0] / class_line(freq[near_n0], road.gd0)) == pytest.approx(1, abs=0.15)


def test_temporal_psd_is_spatial_over_speed():
    v = 20.0
    road = Iso8608Road.from_class("D", speed=v)
    fs = 200.0  # [Hz] > 2 n_max v
    t = np.arange(0.0, road.length / v, 1.0 / fs)
    freq, pxx = welch(road.elevation(t, 4), fs=fs, nperseg=4096)
    ref = class_line(np.maximum(freq, 1e-9) / v, road.gd0) / v  # G(f) = Gd(f/v)/v [m^2/Hz]
    assert band_ratio(freq, pxx, ref, 0.05 * v, 2.0 * v) == pytest.approx(1.0, abs=0.10)


def test_harmonics_rms_matches_closed_form():
    road = Iso8608Road.from_class("C", speed=10.0)
    x = np.arange(0.0, road.length, DX)  # one full period
    expected = math.sqrt(256e-6 * N0**2 * (1 / 0.011 - 1 / 2.83))
    assert np.std(road.profile(x, 7)) == pytest.approx(expected, rel=0.02)
    assert road.rms == pytest.approx(expected, rel=1e-12)


def test_filter_rms_matches_stationary_variance():
    road = Iso8608Road.from_class("B", speed=30.0, method="filter")
    x = np.arange(0.0, 100_000.0, 0.5)
    # stationary variance of dh/dx = -2 pi n00 h + 2 pi n0 sqrt(Gd0) w, one-sided PSD(w) = 1
    alpha, beta = 2 * math.pi * 0.011, 2 * math.pi * N0 * math.sqrt(64e-6)
    expected = math.sqrt(beta**2 / (4 * alpha))
    assert np.std(road.profile(x, 11)) == pytest.approx(expected, rel=0.05)
    # x < 0 is the same stationary process
    assert np.std(road.profile(-x, 11)) == pytest.approx(expected, rel=0.08)


def test_harmonics_are_the_documented_sum():
    road = Iso8608Road.from_class("C", speed=15.0, length=1000.0)
    n, a, phi = road.harmonics(3)
    assert np.allclose(np.diff(n), 1.0 / road.length)
    assert n[0] >= 0.011 - 1e-12 and n[-1] <= 2.83 + 1e-12
    np.testing.assert_allclose(a, np.sqrt(2 * class_line(n, road.gd0) / road.length))
    x = np.random.default_rng(0).uniform(-500.0, 3000.0, 400)
    direct = np.cos(2 * np.pi * np.outer(x, n) + phi) @ a
    err = road.profile(x, 3) - direct  # linear interpolation error only
    assert np.max(np.abs(err)) < 1e-3 * road.rms
    assert np.allclose(road.elevation(x / road.speed, 3), direct, atol=1e-3 * road.rms)


# -- reproducibility ---------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["harmonics", "filter"])
def test_same_seed_identical_different_seed_different(method):
    road = Iso8608Road.from_class("C", speed=20.0, method=method)
    t = np.linspace(0.0, 30.0, 3001)
    z1 = road.elevation(t, 42)
    iso_module._harmonic_block.cache_clear()
    iso_module._chirps.cache_clear()
    iso_module._filter_chain.cache_clear()
    z2 = Iso8608Road.from_class("C", speed=20.0, method=method).elevation(t, 42)
    assert np.array_equal(z1, z2)
    assert np.array_equal(road.elevation(t), road.elevation(t, 0))
    z3 = road.elevation(t, 43)
    assert np.max(np.abs(z3 - z1)) > 0.5 * road.rms
    assert abs(np.corrcoef(z1, z3)[0, 1]) < 0.9


@pytest.mark.parametrize("method", ["harmonics", "filter"])
def test_independent_of_time_grid_and_request_length(method):
    road = Iso8608Road.from_class("C", speed=20.0, method=method)
    coarse = road.elevation(np.arange(10_001) * 1e-3, 9)  # 1 kHz
    fine = road.elevation(np.arange(100_001) * 1e-4, 9)  # 10 kHz
    assert np.max(np.abs(fine[::10] - coarse)) < 1e-9 * road.rms
    # a longer request does not change the start of the road
    long = road.elevation(np.arange(600_001) * 1e-3, 9)
    assert np.max(np.abs(long[:10_001] - coarse)) < 1e-12 * road.rms


def test_harmonic_road_is_periodic_in_length():
    road = Iso8608Road.from_class("C", speed=20.0, length=2000.0)
    x = np.linspace(0.0, 50.0, 501)
    np.testing.assert_allclose(road.profile(x + road.length, 1), road.profile(x, 1), atol=1e-12)


def test_class_and_gd0_must_agree():
    with pytest.raises(ConfigError, match="gd0"):
        Iso8608Road(gd0=512e-6, speed=10.0, road_class="C")
    with pytest.raises(ConfigError, match="length"):
        Iso8608Road(gd0=1e-4, speed=10.0, length=100.0)
    with pytest.raises(ConfigError, match="length.*harmonics"):
        Iso8608Road(gd0=1e-4, speed=10.0, method="filter", length=5000.0)


def test_filter_road_is_continuous_across_zero_and_two_sided():
    road = Iso8608Road.from_class("C", speed=20.0, method="filter")
    dx = road.spatial_step
    x3 = np.array([-dx, 0.0, dx])
    # the far point makes the request build a long chain on the x < 0 side
    steps = np.concatenate(
        [np.diff(road.profile(np.append(x3, -2000.0), s)[:3]) for s in range(30)]
    )
    # AR(1) increments over one step: var = 2 var(h) (1 - exp(-2 pi n00 dx))
    var_h = math.pi * 256e-6 * N0**2 / (2 * 0.011)
    expected = math.sqrt(2 * var_h * (1 - math.exp(-2 * math.pi * 0.011 * dx)))
    assert np.sqrt(np.mean(steps**2)) == pytest.approx(expected, rel=0.3)
    # x < 0 is not a mirror image of x > 0
    x = np.arange(100.0, 5000.0, 1.0)
    assert abs(np.corrcoef(road.profile(x, 0), road.profile(-x, 0))[0, 1]) < 0.4


@pytest.mark.parametrize(("length", "n_max"), [(10_000.0, 2.83), (2000.0, 2.83), (1000.0, 0.5)])
def test_blocks_equal_the_whole_periods_inverse_fft(length, n_max):
    """The block synthesis (Bluestein) against the N-point inverse FFT of the whole period
    (the former method, an independent reference) and the direct sum of the harmonics."""
    road = Iso8608Road.from_class("C", speed=20.0, length=length, n_max=n_max)
    n, a, phi = road.harmonics(3)
    size = road.n_samples
    spectrum = np.zeros(size // 2 + 1, dtype=complex)
    spectrum[np.rint(n * road.length).astype(int)] = 0.5 * size * a * np.exp(1j * phi)
    full = np.fft.irfft(spectrum, size)
    block = min(iso_module._BLOCK, size)
    blocks = np.concatenate([iso_module._harmonic_block(road, 3, b) for b in range(size // block)])
    assert np.max(np.abs(blocks - full)) < 1e-14 * road.rms
    j = np.random.default_rng(2).integers(0, size, 50)
    k = np.rint(n * road.length).astype(np.int64)  # phases reduced exactly (integers)
    direct = np.cos(2 * np.pi * (np.outer(j, k) % size) / size + phi) @ a
    np.testing.assert_allclose(blocks[j], direct, rtol=0, atol=1e-12 * road.rms)
    # a request across blocks and the period's end: the one-block and general paths agree
    x = np.concatenate([np.linspace(0.0, 200.0, 2001), [road.length - 0.001, -3.0, 1e5]])
    u = x / road.spatial_step
    i = np.mod(np.floor(u), size).astype(int)
    frac = u - np.floor(u)
    ref = full[i] * (1 - frac) + full[(i + 1) % size] * frac
    np.testing.assert_allclose(road.profile(x, 3), ref, rtol=0, atol=1e-14 * road.rms)
    np.testing.assert_allclose(road.profile(x[:2001], 3), ref[:2001], rtol=0, atol=1e-14 * road.rms)
