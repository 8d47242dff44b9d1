"""Skyhook family and clipped-optimal law against their truth tables (REFERENCE section 6)."""

import itertools

import numpy as np
import pytest

from semiactive.base.errors import ConfigError, SpecError
from semiactive.control import measurements as M
from semiactive.control.base import ControlContext
from semiactive.control.laws import Hybrid, clipped_optimal, hybrid_step, yield_force_gain
from semiactive.control.registry import parse_controller
from semiactive.models import QuarterCar, SpencerDamper

CTX = ControlContext(QuarterCar.preset("paper-sim"), SpencerDamper.preset("paper"), 1e-3, 2.25)


def meas(vs, vu, force=0.0):
    m = np.zeros(M.N_MEAS)
    m[M.VS], m[M.VU], m[M.TRAVEL_VEL], m[M.FORCE] = vs, vu, vs - vu, force
    return m


def run(ctrl, m):
    ctrl.setup(CTX)
    fp, ip, st = ctrl.packed_arrays()
    return hybrid_step(fp, ip, st, m, np.zeros(1))


VELS = [-0.3, -0.1, 0.1, 0.3]


@pytest.mark.parametrize("vs,vu", list(itertools.product(VELS, VELS)))
def test_onoff_truth_tables(vs, vu):
    vrel = vs - vu
    sky = 2.25 if vs * vrel > 0 else 0.0
    gnd = 2.25 if -vu * vrel > 0 else 0.0
    assert run(parse_controller("skyhook"), meas(vs, vu)) == sky
    assert run(parse_controller("groundhook"), meas(vs, vu)) == gnd
    assert run(parse_controller("hybrid:alpha=0.3"), meas(vs, vu)) == pytest.approx(
        0.3 * sky + 0.7 * gnd
    )


@pytest.mark.parametrize("vs,vu", list(itertools.product(VELS, VELS)))
def test_continuous_variant_with_an_explicit_f_gain(vs, vu):
    """The linear force-to-voltage conversion of the continuous mode with an explicit f_gain
    (without it the force is tracked through the inverse model: test_force_tracking.py)."""
    vrel = vs - vu
    g = yield_force_gain(CTX.damper)
    c = parse_controller(f"hybrid:alpha=0.5,mode=continuous,c_sky=3000,c_gnd=1000,f_gain={g!r}")
    force = 0.5 * 3000 * abs(vs) * (vs * vrel > 0) + 0.5 * 1000 * abs(vu) * (-vu * vrel > 0)
    assert run(c, meas(vs, vu)) == pytest.approx(min(force / g, 2.25))


def test_clipped_optimal_truth_table():
    for f_des, f in itertools.product([-500.0, -100.0, 100.0, 500.0], [-300.0, 300.0]):
        expect = 2.25 if (f_des - f) * f > 0 else 0.0
        assert clipped_optimal(f_des, f, 2.25) == expect


def test_yield_force_gain_is_physical():
    d = SpencerDamper.preset("spencer1997")
    # alpha_b * z_max * c1/(c0+c1): ~410 N/V, a few hundred newtons per volt.
    assert yield_force_gain(d) == pytest.approx(69500 * d.z_max * 28300 / 30400, rel=1e-12)


def test_option_errors():
    with pytest.raises(ConfigError, match=r"controller\.alpha: value 1\.5"):
        Hybrid(alpha=1.5)
    with pytest.raises(ConfigError, match=r"controller\.mode"):
        Hybrid(mode="sometimes")
    with pytest.raises(SpecError, match="alpha"):
        parse_controller("skyhook:alpha=0.5")
    with pytest.raises(SpecError, match="missing option 'alpha='"):
        parse_controller("hybrid")
