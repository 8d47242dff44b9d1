"""The online DE's ISO-weighted objectives (``objective=wk`` and ``weighted``)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from semiactive import simulate
from semiactive.base.errors import ConfigError
from semiactive.control import measurements as M
from semiactive.control.fuzzy_de_pid import RolloutData as D
from semiactive.control.model_based import N_WK
from semiactive.control.registry import parse_controller
from semiactive.metrics.iso2631 import weighting_sos
from semiactive.models import QuarterCar, SpencerDamper
from semiactive.simulation.assembly import configure_controller

ROAD = "iso8608:class=C,speed=20"


def test_the_running_wk_filter_is_the_metrics_weighting():
    # Feed a recorded run's measurements through the compiled step; the running Wk filter
    # (state at the horizon's start) gives, for the next sample, scipy's sosfilt of the
    # same sections: the objective weights as the comfort metric does.
    from semiactive.control.dispatch import controller_step

    r = simulate(controller="skyhook", road=ROAD, duration=1.0, seed=2)
    ctrl = parse_controller("fuzzy-de-pid:objective=wk,pop=4,max_gen=1,every=50")
    fp, ip, st = configure_controller(ctrl, QuarterCar.preset("paper-sim"),
                                      SpencerDamper.preset("paper"), 1e-3, 2.25, 0)  # fmt: skip
    data = ctrl.rollout_data(st)
    a = r["body_acc"]
    ref = scipy.signal.sosfilt(weighting_sos(1000.0, "wk"), a)
    log = np.zeros(len(ctrl.log_names))
    meas = np.zeros(M.N_MEAS)
    cw, dw = data[D.wk_c : D.wk_c + N_WK], data[D.wk_d]
    got = []
    for k in range(300):
        meas[:] = 0.0
        meas[M.T], meas[M.DT] = k * 1e-3, 1e-3
        for name in ("body_disp", "wheel_disp", "body_vel", "wheel_vel", "body_acc",
                     "susp_travel", "susp_vel", "damper_force", "road"):  # fmt: skip
            meas[getattr(M.Meas, name)] = r[name][k]
        meas[M.U_EFF] = r["voltage_eff"][k]
        got.append(cw @ data[D.wk0 : D.wk0 + N_WK] + dw * a[k])  # before step k filters a[k]
        controller_step(ctrl.kind, fp, ip, st, meas, log)
    np.testing.assert_allclose(got, ref[:300], rtol=1e-9, atol=1e-12 * np.abs(ref).max())


def test_weighted_with_zero_weights_is_wk_and_the_objectives_differ():
    kw = dict(road=ROAD, duration=1.5, seed=3, sensors="car")
    base = "fuzzy-de-pid:pop=8,max_gen=2"
    wk = simulate(controller=f"{base},objective=wk", **kw)
    same = simulate(controller=f"{base},objective=weighted,q_travel=0,q_tyre=0", **kw)
    np.testing.assert_array_equal(wk["voltage"], same["voltage"])
    iae = simulate(controller=f"{base},objective=iae", **kw)
    heavy = simulate(controller=f"{base},objective=weighted,q_travel=1e7", **kw)
    assert not np.array_equal(wk["voltage"], iae["voltage"])
    assert not np.array_equal(wk["voltage"], heavy["voltage"])
    assert wk.config["controller"]["objective"] == "wk"
    assert heavy.config["controller"]["q_travel"] == 1e7


def test_bad_objective_and_weights_are_one_line_errors():
    with pytest.raises(ConfigError, match=r"controller\.objective.*wk"):
        parse_controller("fuzzy-de-pid:objective=comfort")
    with pytest.raises(ConfigError, match=r"controller\.q_travel"):
        parse_controller("fuzzy-de-pid:objective=weighted,q_travel=-1")
