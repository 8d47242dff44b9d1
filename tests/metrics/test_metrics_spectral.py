"""Welch PSD against Parseval and the flat spectrum of white noise."""

from __future__ import annotations

import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.metrics import psd


def test_white_noise_level():
    fs, sigma = 200.0, 0.3
    x = np.random.default_rng(1).normal(0.0, sigma, 60_000)
    f, pxx = psd(x, fs)
    # One-sided density of white noise: sigma^2 / (fs/2).
    assert np.mean(pxx[1:-1]) == pytest.approx(2 * sigma**2 / fs, rel=0.03)


def test_sine_power_and_peak_location():
    fs, amp, f0 = 500.0, 1.7, 3.0
    t = np.arange(round(60 * fs)) / fs
    f, pxx = psd(amp * np.sin(2 * np.pi * f0 * t), fs)
    assert f[np.argmax(pxx)] == pytest.approx(f0)
    # Parseval: the integral of the density is the mean power a^2/2.
    assert np.sum(pxx) * (f[1] - f[0]) == pytest.approx(amp**2 / 2, rel=1e-2)


def test_default_segment_length():
    fs = 100.0
    f, _ = psd(np.ones(60_000), fs)  # 600 s: 8 s segments
    assert f[1] == pytest.approx(1 / 8.0)
    assert f[-1] == pytest.approx(fs / 2)
    f, _ = psd(np.ones(2000), fs)  # 20 s: a quarter of the record, 5 s
    assert f[1] == pytest.approx(1 / 5.0)
    f, _ = psd(np.ones(2000), fs, nperseg=500)
    assert f[1] == pytest.approx(fs / 500)


@pytest.mark.parametrize(
    ("x", "kwargs", "field"),
    [
        (np.ones(31), {}, "x"),
        (np.r_[np.ones(100), np.nan], {}, "x"),
        (np.ones(100), {"nperseg": 101}, "nperseg"),
        (np.ones(100), {"nperseg": 1}, "nperseg"),
        (np.ones(100), {"nperseg": 10.5}, "nperseg"),
    ],
)
def test_bad_input(x, kwargs, field):
    with pytest.raises(ConfigError, match=f"^{field}: "):
        psd(x, 100.0, **kwargs)
    with pytest.raises(ConfigError, match="^fs: "):
        psd(np.ones(100), 0.0)
