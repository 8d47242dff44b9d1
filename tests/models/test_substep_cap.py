"""The sub-step cap MAX_SPLIT is counted and reported, never silent."""

import warnings

import numpy as np
import pytest

from semiactive.simulation.damper_bench import simulate_damper


def _motion():
    t = np.arange(50) / 20.0
    w = 2 * np.pi * 2.0
    return t, 0.02 * np.sin(w * t), 0.02 * w * np.cos(w * t)


def test_capped_steps_warn_with_their_count():
    t, x, xd = _motion()
    with pytest.warns(RuntimeWarning, match=r"\d+ integration steps hit the sub-step cap"):
        simulate_damper("spencer1997", t, x, xd, 2.25, dt=0.05)  # one 50 ms step per sample


def test_default_step_rule_stays_below_the_cap():
    t, x, xd = _motion()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        simulate_damper("spencer1997", t, x, xd, 2.25)
