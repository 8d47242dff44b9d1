"""The compiled biquad cascade against scipy.signal.sosfilt (the independent reference)."""

import numpy as np
import pytest
from scipy import signal

from semiactive.metrics._sos import sosfilt
from semiactive.metrics.iso2631 import weighting_sos


@pytest.mark.parametrize("fs,w", [(1000.0, "wk"), (500.0, "wd"), (200.0, "wk")])
def test_sosfilt_matches_scipy_on_the_weighting_filters(fs, w):
    rng = np.random.default_rng(3)
    x = rng.standard_normal(5000)
    sos = weighting_sos(fs, w)
    np.testing.assert_allclose(sosfilt(sos, x), signal.sosfilt(sos, x), rtol=1e-12, atol=1e-13)


def test_sosfilt_filters_the_last_axis_and_normalises_a0():
    rng = np.random.default_rng(4)
    x = rng.standard_normal((3, 400))
    sos = signal.butter(4, 0.1, output="sos")
    sos_unnorm = sos.copy()
    sos_unnorm[:, :3] *= 2.0
    sos_unnorm[:, 3:] *= 2.0  # same filter, a0 = 2
    ref = signal.sosfilt(sos, x, axis=-1)
    np.testing.assert_allclose(sosfilt(sos, x), ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(sosfilt(sos_unnorm, x), ref, rtol=1e-12, atol=1e-14)
    assert sosfilt(sos, np.zeros((2, 0))).shape == (2, 0)
