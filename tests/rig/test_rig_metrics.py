"""Rig metrics come only from what the recording supports (issue 24)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tests.rig.fake_rig import CFG

from semiactive.io.recording import METRICS_FROM, to_result_table
from semiactive.io.results import ResultTable

N = 3000  # 3 s at 1 kHz
T = np.arange(N) * 1e-3
KT = CFG.vehicle.kt


def _rec(truth: bool) -> ResultTable:
    """A recording: a 2 Hz plate, the wheel following it with a tyre deflection of 1 mm at
    3 Hz, an estimate of wheel_disp that drifts (no absolute reference), measured channels."""
    plate = 0.01 * (1 - np.cos(2 * np.pi * 2 * T))
    defl = 1e-3 * np.sin(2 * np.pi * 3 * T)
    wheel = plate + defl
    cols = {
        "t": T, "road": plate, "body_disp": np.zeros(N), "wheel_disp": wheel + 0.02 * T,
        "body_vel": np.zeros(N), "wheel_vel": np.zeros(N),
        "body_acc": 2.0 * np.sin(2 * np.pi * 2 * T), "susp_travel": 5e-3 * np.sin(2 * np.pi * T),
        "damper_force": np.zeros(N), "voltage": np.zeros(N),
        "true_wheel_disp": wheel if truth else np.full(N, np.nan),
        "true_plate_pos": plate if truth else np.full(N, np.nan),
    }  # fmt: skip
    meta = {"rig_config": {"vehicle": CFG.vehicle.to_dict()}}
    return ResultTable(columns=cols, units={}, metadata=meta)


def test_with_the_truth_block_the_tyre_load_is_the_true_one():
    tab = to_result_table(_rec(truth=True))
    m = tab.metadata["metrics"]
    defl = 1e-3 * np.sin(2 * np.pi * 3 * T)
    np.testing.assert_allclose(tab["tyre_defl"], defl, atol=1e-15)
    assert m["rms_tyre_load"] == pytest.approx(KT * 1e-3 / math.sqrt(2), rel=1e-3)
    assert m["max_tyre_load_ratio"] > 0 and m["sources"]["tyre_defl"] == "truth"
    assert m["missing"] == {}


def test_without_the_truth_block_the_tyre_metrics_are_missing_not_wrong():
    tab = to_result_table(_rec(truth=False))
    m = tab.metadata["metrics"]
    assert np.isnan(tab["tyre_defl"]).all()  # not wheel_disp (an estimate) - road
    for k in METRICS_FROM["tyre_defl"]:
        assert math.isnan(m[k]) and "truth block" in m["missing"][k], k
    assert m["sources"]["tyre_defl"] is None
    # what the channels support is still computed, from the channels
    assert m["rms_body_acc"] == pytest.approx(2.0 / math.sqrt(2), rel=1e-3)
    assert m["peak_susp_travel"] == pytest.approx(5e-3, rel=1e-3)
    assert set(m["missing"]) == set(METRICS_FROM["tyre_defl"])


def test_a_channel_not_recorded_marks_its_metrics_missing():
    rec = _rec(truth=True)
    rec.columns["susp_travel"] = np.full(N, np.nan)  # no LVDT
    m = to_result_table(rec).metadata["metrics"]
    assert math.isnan(m["rms_susp_travel"]) and math.isnan(m["peak_susp_travel"])
    assert "no susp_travel channel" in m["missing"]["rms_susp_travel"]
    assert not math.isnan(m["rms_tyre_load"])


def test_a_result_without_the_tyre_deflection_still_plots(tmp_path):
    # hardware: tyre_defl is all NaN; the PSD says "not measured" instead of failing
    from semiactive.io.results import write_table
    from semiactive.plotting import plot_result_file

    tab = to_result_table(_rec(truth=False))
    p = write_table(tmp_path / "hw.h5", tab.columns, tab.units, tab.metadata)
    paths = plot_result_file(p, tmp_path / "fig")
    assert all(q.is_file() for q in paths)
