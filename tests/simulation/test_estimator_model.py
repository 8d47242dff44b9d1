"""The estimator's model is set apart from the plant (``estimator_vehicle``, ``estimator_damper``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from semiactive import simulate
from semiactive.base.errors import ConfigError
from semiactive.models import QuarterCar

KW = dict(controller="skyhook", road="iso8608:class=C,speed=20", duration=3.0, seed=1,
          sensors="car")  # fmt: skip


def test_default_is_the_plant_and_naming_it_changes_nothing():
    a = simulate(**KW)
    b = simulate(**KW, estimator_vehicle="paper-sim", estimator_damper="paper")
    np.testing.assert_array_equal(a["est_body_vel"], b["est_body_vel"])
    est = a.config["sensing"]["estimator"]
    assert est["model_vehicle"]["name"] == "paper-sim" and est["model_damper"]["name"] == "paper"


def test_a_mismatched_model_is_designed_on_and_recorded():
    heavy = dataclasses.replace(QuarterCar.preset("paper-sim"), name="heavy")
    heavy = dataclasses.replace(heavy, ms=1.2 * heavy.ms)
    ref = simulate(**KW, damper="dyke-fit")
    r = simulate(**KW, damper="dyke-fit", estimator_damper="paper", estimator_vehicle=heavy)
    est = r.config["sensing"]["estimator"]
    assert est["model_damper"]["name"] == "paper" and est["model_vehicle"]["ms"] == heavy.ms
    assert r.config["damper"]["name"] == "dyke-fit"  # the plant is unchanged
    assert not np.array_equal(r["est_body_vel"], ref["est_body_vel"])
    # still a usable estimate (the figures with mismatch: benchmarks/estimator_mismatch.py)
    err = np.sqrt(np.mean((r["est_body_vel"][1000:] - r["body_vel"][1000:]) ** 2))
    assert err < 0.25 * np.sqrt(np.mean(r["body_vel"][1000:] ** 2))


def test_a_bad_estimator_model_names_its_field():
    with pytest.raises(ConfigError, match=r"^estimator_damper: value 'nope'"):
        simulate(**KW, estimator_damper="nope")
    with pytest.raises(ConfigError, match=r"^estimator_vehicle"):
        simulate(**KW, estimator_vehicle="no-such-car")
