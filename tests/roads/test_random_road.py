"""The paper's random road: its stated statistic, band, and reproducibility."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import welch
from scipy.stats import norm

from semiactive.base.errors import ConfigError
from semiactive.roads import RandomRoad
from semiactive.roads import random_road as random_module


def test_amplitude_is_three_rms_over_a_period():
    road = RandomRoad(amplitude=0.09)
    t = np.arange(0.0, road.period, 1e-3)  # off the synthesis grid
    z = road.elevation(t, 1)
    assert 3.0 * np.sqrt(np.mean(z**2)) == pytest.approx(0.09, rel=5e-3)
    assert abs(np.mean(z)) < 1e-3 * road.rms
    # and over a shorter record, as a simulation would see it
    assert 3.0 * np.std(z[:60_000]) == pytest.approx(0.09, rel=0.10)


def test_values_gaussian_so_amplitude_is_exceeded_0_3_percent():
    road = RandomRoad(amplitude=0.09)
    z = road.elevation(np.arange(0.0, road.period, 5e-3), 2)
    expected = 2 * norm.sf(3.0)  # 0.27 % for a Gaussian
    assert np.mean(np.abs(z) > 0.09) == pytest.approx(expected, rel=0.6)
    # the quartiles of a Gaussian sit at +-0.674 sigma
    q1, q3 = np.quantile(z, [0.25, 0.75])
    assert (q3 - q1) / 2 == pytest.approx(norm.ppf(0.75) * 0.03, rel=0.05)


def test_crest_factor_option():
    road = RandomRoad(amplitude=0.09, crest_factor=math.sqrt(2.0))
    z = road.elevation(np.arange(0.0, road.period, 2e-3), 0)
    assert np.std(z) == pytest.approx(0.09 / math.sqrt(2.0), rel=5e-3)


@pytest.mark.parametrize(("f_min", "f_max"), [(0.5, 10.0), (1.0, 4.0)])
def test_spectrum_flat_inside_band_and_empty_outside(f_min, f_max):
    road = RandomRoad(amplitude=0.06, f_min=f_min, f_max=f_max)
    fs = 100.0
    z = road.elevation(np.arange(0.0, road.period, 1.0 / fs), 3)
    freq, pxx = welch(z, fs=fs, nperseg=2048)
    level = (0.06 / 3.0) ** 2 / (f_max - f_min)  # sigma^2 / bandwidth [m^2/Hz]
    df = freq[1]
    inside = (freq >= f_min + 4 * df) & (freq <= f_max - 4 * df)
    assert np.mean(pxx[inside]) == pytest.approx(level, rel=0.05)
    assert np.max(pxx[inside]) < 2.0 * level
    outside = (freq < f_min - 4 * df) | (freq > f_max + 4 * df)
    assert np.sum(pxx[outside]) * df < 1e-4 * np.var(z)


def test_is_the_documented_multisine():
    road = RandomRoad(amplitude=0.09, period=100.0)
    f, a, phi = road.harmonics(4)
    assert np.allclose(np.diff(f), 1.0 / road.period)
    assert f[0] >= 0.5 and f[-1] <= 10.0
    assert np.sum(a**2 / 2) == pytest.approx(0.03**2, rel=1e-12)
    t = np.random.default_rng(1).uniform(-50.0, 250.0, 300)
    direct = np.cos(2 * np.pi * np.outer(t, f) + phi) @ a
    assert np.max(np.abs(road.elevation(t, 4) - direct)) < 1e-3 * 0.09


def test_reproducible_and_grid_independent():
    road = RandomRoad(amplitude=0.09)
    coarse = road.elevation(np.arange(10_001) * 1e-3, 5)
    fine = road.elevation(np.arange(100_001) * 1e-4, 5)
    assert np.max(np.abs(fine[::10] - coarse)) < 1e-9 * road.rms
    random_module._random_grid.cache_clear()
    assert np.array_equal(RandomRoad(amplitude=0.09).elevation(np.arange(10_001) * 1e-3, 5), coarse)
    assert np.array_equal(
        road.elevation(np.arange(10_001) * 1e-3), road.elevation(np.arange(10_001) * 1e-3, 0)
    )
    other = road.elevation(np.arange(10_001) * 1e-3, 6)
    assert abs(np.corrcoef(coarse, other)[0, 1]) < 0.2


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"amplitude": -0.1}, "amplitude"),
        ({"amplitude": float("nan")}, "amplitude"),
        ({"amplitude": 0.1, "f_min": 0.0}, "f_min"),
        ({"amplitude": 0.1, "f_max": 0.4}, "f_max"),
        ({"amplitude": 0.1, "crest_factor": 0.0}, "crest_factor"),
        ({"amplitude": 0.1, "period": 0.01}, "period"),
    ],
)
def test_invalid_parameters_name_the_field(kwargs, field):
    with pytest.raises(ConfigError, match=f"random.{field}"):
        RandomRoad(**kwargs)
