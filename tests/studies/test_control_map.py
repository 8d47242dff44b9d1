"""The control map's arithmetic: fronts, equal-travel ratios, gap closed, CIs."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from semiactive.base.errors import ConfigError
from semiactive.studies.control_map import Front, control_map, pair_rows


def test_front_keeps_the_lower_envelope_and_interpolates_log_log():
    # Points on wk = 0.02 / travel (a straight line in log-log) plus dominated ones.
    t = np.array([0.005, 0.008, 0.01, 0.02, 0.009, 0.015])
    v = 0.02 / t
    v[4] = 3.0  # dominated by (0.008, 2.5)
    f = Front.from_points(t, v)
    assert list(f.travel) == [0.005, 0.008, 0.01, 0.015, 0.02]  # 0.009 (3.0) is dominated
    assert f.at(0.0125)[0] == pytest.approx(0.02 / 0.0125, rel=1e-12)
    assert np.isnan(f.at(0.001)[0]) and np.isnan(f.at(0.05)[0])  # never extrapolated
    with pytest.raises(ConfigError, match="front"):
        Front.from_points([0.01], [1.0])


def _rows():
    recs = []
    for seed in (1, 2, 3, 4):
        s = 1.0 + 0.01 * seed  # each seed's road a little rougher: pairs matter
        for cs, (x, a) in {1000: (0.016, 1.0), 2500: (0.010, 1.6), 5000: (0.0064, 2.5)}.items():
            recs.append(
                dict(
                    road="r",
                    seed=seed,
                    vehicle="v",
                    damper="d",
                    controller="passive",
                    controller_spec="passive",
                    **{"vehicle.cs": cs},
                    rms_susp_travel=x,
                    rms_body_acc_wk=a * s,
                    rms_tyre_load=800.0 * s,
                )
            )
        # A controller 10 % below the passive front at travel 0.010, tyre as passive.
        recs.append(dict(road="r", seed=seed, vehicle="v", damper="d", controller="good",
                         controller_spec="mpc", rms_susp_travel=0.010,
                         rms_body_acc_wk=1.6 * s * (0.9 + 0.01 * (seed - 2.5)),
                         rms_tyre_load=800.0 * s))  # fmt: skip
    rows = pd.DataFrame(recs)
    bounds = pd.DataFrame(
        [dict(road="r", seed=seed, vehicle="v", damper="d", kind="semi-active", w_travel=w,
              rms_susp_travel=x, rms_body_acc_wk=a * (1.0 + 0.01 * seed), rms_tyre_load=700.0)
         for seed in (1, 2, 3, 4) for w, x, a in ((0.0, 0.02, 0.8), (1e4, 0.008, 1.2))]
    )  # fmt: skip
    return rows, bounds


def test_pair_rows_equal_travel_and_gap():
    rows, bounds = _rows()
    mr = pair_rows(rows, bounds).to_pandas()
    assert len(mr) == 4 and set(mr["controller"]) == {"good"}
    s = 1.0 + 0.01 * mr["seed"]
    np.testing.assert_allclose(mr["passive_wk"], 1.6 * s, rtol=1e-12)
    np.testing.assert_allclose(mr["rel_wk"], 0.9 + 0.01 * (mr["seed"] - 2.5), rtol=1e-12)
    np.testing.assert_allclose(mr["rel_tyre"], 1.0, rtol=1e-12)
    # The bound at 0.010: log-log between (0.008, 1.2 s) and (0.02, 0.8 s).
    b = np.exp(np.interp(np.log(0.010), np.log([0.008, 0.02]), np.log([1.2, 0.8]))) * s
    np.testing.assert_allclose(mr["bound_wk"], b, rtol=1e-12)
    np.testing.assert_allclose(mr["gap_closed"], (1.6 * s - mr["rms_body_acc_wk"]) / (1.6 * s - b))
    assert not mr["beyond_bound"].any()


def test_control_map_summary_has_student_t_intervals():
    rows, bounds = _rows()
    tab = control_map(pair_rows(rows, bounds), ("controller",))
    r = tab.iloc[0]
    x = 0.9 + 0.01 * (np.array([1, 2, 3, 4]) - 2.5)
    h = stats.t.ppf(0.975, 3) * x.std(ddof=1) / 2.0
    assert r["n"] == 4
    assert r["rel_wk"] == pytest.approx(x.mean())
    assert (r["rel_wk_ci_low"], r["rel_wk_ci_high"]) == pytest.approx((x.mean() - h, x.mean() + h))
    assert r["beyond_bound"] == 0 and r["outside_passive_range"] == 0


def test_a_run_below_the_bound_is_flagged():
    rows, bounds = _rows()
    rows.loc[rows["controller"] == "good", "rms_body_acc_wk"] = 0.5
    mr = pair_rows(rows, bounds).to_pandas()
    assert mr["beyond_bound"].all()


def test_the_bound_front_is_flat_past_its_comfort_only_point():
    rows, bounds = _rows()
    rows.loc[rows["controller"] == "good", "rms_susp_travel"] = 0.015  # inside the passive range
    bounds.loc[bounds["w_travel"] == 0.0, "rms_susp_travel"] = 0.012  # comfort point at 12 mm
    mr = pair_rows(rows, bounds).to_pandas()
    np.testing.assert_allclose(mr["bound_wk"], 0.8 * (1.0 + 0.01 * mr["seed"]), rtol=1e-12)


def test_compute_bounds_writes_a_front_per_pair_and_resumes(tmp_path):
    from semiactive.studies.control_map import BOUNDS_FILE, compute_bounds

    pair = dict(vehicle="paper-sim", damper="paper", road="iso8608:class=C,speed=20", seed=1,
                duration=2.0, settle=0.5)  # fmt: skip
    rows = pd.DataFrame([
        {**pair, "controller": "passive", "controller_spec": "passive", "rms_susp_travel": 0.01,
         "rms_body_acc_wk": 1.0, "rms_tyre_load": 800.0},
        {**pair, "controller": "mpc", "controller_spec": "mpc", "rms_susp_travel": 0.01,
         "rms_body_acc_wk": 1.0, "rms_tyre_load": 800.0},
    ])  # fmt: skip
    b = compute_bounds(rows, tmp_path, travel_weights=(0.0, 1e5), iterations=3)
    assert set(b["kind"]) == {"semi-active", "active-lq"}
    assert sorted(set(b["w_travel"])) == [0.0, 1e5] and len(b) == 4
    assert (b["road"] == pair["road"]).all() and (b["seed"] == 1).all()
    sa = b[b["kind"] == "semi-active"].sort_values("w_travel")
    # A travel weight buys travel: the weighted point has less travel than the comfort one.
    assert sa["rms_susp_travel"].iloc[1] < sa["rms_susp_travel"].iloc[0]
    path = tmp_path / BOUNDS_FILE
    stamp = path.stat().st_mtime_ns
    again = compute_bounds(rows, tmp_path, travel_weights=(0.0, 1e5), iterations=3)
    assert path.stat().st_mtime_ns == stamp  # nothing recomputed
    pd.testing.assert_frame_equal(again.reset_index(drop=True), b.reset_index(drop=True))
