"""Compiled right-hand sides against the independent plain-Python reference."""

import numpy as np
import pytest

from semiactive.models import QuarterCar, SpencerDamper
from semiactive.models.damper import DamperVh
from semiactive.models.kernels import pack_vehicle, spencer_rates, vehicle_rhs
from semiactive.models.reference import spencer_rhs_reference, vehicle_ode


@pytest.mark.parametrize("name", ["spencer1997", "paper", "vehicle-scale"])
def test_spencer_rates_match_reference(name):
    d = SpencerDamper.preset(name)
    dp = d.packed()
    rng = np.random.default_rng(1)
    for _ in range(200):
        x, xd, y = rng.normal(0, [0.02, 0.3, 0.02])
        z = rng.uniform(-1, 1) * d.z_max
        u, v = rng.uniform(0, d.v_max, 2)
        yd, zd, ud, c1yd, jzz, dzd_dxd, dfd_dz = spencer_rates(x, xd, y, z, u, v, dp)
        ref = spencer_rhs_reference(d, x, xd, y, z, u, v)
        np.testing.assert_allclose([yd, zd, ud], ref[:3], rtol=1e-12, atol=1e-12)
        assert c1yd + d.k1 * (x - d.x0) == pytest.approx(ref[3], rel=1e-12)
        # jzz is d z'/d z: compare with a central difference of the reference.
        eps = 1e-9 * d.z_max
        zp = spencer_rhs_reference(d, x, xd, y, z + eps, u, v)[1]
        zm = spencer_rhs_reference(d, x, xd, y, z - eps, u, v)[1]
        assert jzz == pytest.approx((zp - zm) / (2 * eps), rel=1e-4, abs=1e-3)
        # Couplings used by the integrator's W matrix, against central differences.
        ev = 1e-7
        zdp = spencer_rhs_reference(d, x, xd + ev, y, z, u, v)[1]
        zdm = spencer_rhs_reference(d, x, xd - ev, y, z, u, v)[1]
        assert dzd_dxd == pytest.approx((zdp - zdm) / (2 * ev), rel=1e-4, abs=1e-6)
        ef = 1e-3 * d.z_max  # the force is linear in z
        fp_ = spencer_rhs_reference(d, x, xd, y, z + ef, u, v)[3]
        fm_ = spencer_rhs_reference(d, x, xd, y, z - ef, u, v)[3]
        assert dfd_dz == pytest.approx((fp_ - fm_) / (2 * ef), rel=1e-8)


def test_general_exponent_matches_reference():
    d = SpencerDamper.preset("spencer1997").replace(n=1.5)
    dp = d.packed()
    out = spencer_rates(0.01, 0.2, 0.002, 0.3 * d.z_max, 1.0, 2.0, dp)
    ref = spencer_rhs_reference(d, 0.01, 0.2, 0.002, 0.3 * d.z_max, 1.0, 2.0)
    np.testing.assert_allclose(out[:3], ref[:3], rtol=1e-12)


@pytest.mark.parametrize("mr", [False, True])
def test_vehicle_rhs_matches_reference(mr):
    car = QuarterCar.preset("paper-sim")
    d = SpencerDamper.preset("paper")
    cpar = 300.0 if mr else car.cs
    vp = pack_vehicle(car.ms, car.mu, car.ks, car.kt, cpar, mr, d.packed())
    f = vehicle_ode(car, d if mr else None, lambda t: 0.01, lambda t: 1.2, parallel_damping=300.0)
    rng = np.random.default_rng(2)
    out = np.zeros(7)
    for _ in range(50):
        s = rng.normal(0, [0.02, 0.01, 0.2, 0.4, 0.01, 0.003, 0.5])
        if not mr:
            s[4:] = 0
        vehicle_rhs(s, 0.01, 1.2, vp, d.packed(), out)
        # Reference gives the absolute Spencer force; the vehicle balances the preload.
        np.testing.assert_allclose(out, f(0.0, s), rtol=1e-11, atol=1e-9)


@pytest.mark.parametrize("eta_down", [0.0, 60.0])
def test_extensions_match_reference(eta_down):
    # Shear thinning and the asymmetric driver against the plain reference; inertia is a
    # force term (tests/models/test_contact_stops.py, tests/identification/test_fit.py).
    d = SpencerDamper.preset("spencer1997").replace(q=0.4, v_c=0.15, eta_down=eta_down)
    dp = d.packed()
    rng = np.random.default_rng(7)
    for _ in range(100):
        x, xd, y = rng.normal(0, [0.02, 0.3, 0.02])
        z = rng.uniform(-1, 1) * d.z_max
        u, v = rng.uniform(0, d.v_max, 2)
        out = spencer_rates(x, xd, y, z, u, v, dp)
        ref = spencer_rhs_reference(d, x, xd, y, z, u, v)
        np.testing.assert_allclose(out[:3], ref[:3], rtol=1e-12, atol=1e-12)
        rate = eta_down if (v < u and eta_down > 0) else d.eta
        assert out[2] == pytest.approx(-rate * (u - v), rel=1e-12)


@pytest.mark.parametrize("name", ["dyke-fit", "dyke-fit-ext"])
def test_vehicle_rhs_with_the_identified_damper_matches_reference(name):
    # dyke-fit (spencer-vh) and dyke-fit-ext (spencer-ext): fluid inertia through the mass
    # matrix, shear thinning, and for dyke-fit the voltage-dependent shape, in the car.
    car = QuarterCar.preset("paper-sim")
    d = SpencerDamper.preset(name)
    assert d.model == {"dyke-fit": "spencer-vh", "dyke-fit-ext": "spencer-ext"}[name]
    assert d.m_e > 0
    vp = pack_vehicle(car.ms, car.mu, car.ks, car.kt, 0.0, True, d.packed())
    f = vehicle_ode(car, d, lambda t: 0.01, lambda t: 1.2)
    rng = np.random.default_rng(4)
    out = np.zeros(7)
    for _ in range(50):
        s = rng.normal(0, [0.01, 0.005, 0.2, 0.4, 0.005, 0.0, 0.5])
        s[6] = abs(s[6]) % d.v_max
        s[5] = rng.uniform(-1, 1) * d.z_bound(s[6])
        vehicle_rhs(s, 0.01, 1.2, vp, d.kernel_dp(), out)
        np.testing.assert_allclose(out, f(0.0, s), rtol=1e-9, atol=1e-9)


def test_voltage_dependent_hysteresis_matches_reference():
    # gamma(u), beta(u), A(u) linear in u (spencer-vh), with a negative slope too, against
    # the plain reference; jzz against a central difference of the reference.
    d = SpencerDamper.preset("spencer1997").replace(
        n=1.7, gamma_b=-1.0e6, beta_b=2.0e6, A_b=40.0, q=0.3, v_c=0.2
    )
    dp = d.kernel_dp()  # a DamperVh tuple: the kernels compile the vh code for it
    assert isinstance(dp, tuple) and len(dp) == DamperVh.size
    rng = np.random.default_rng(11)
    for _ in range(100):
        x, xd, y = rng.normal(0, [0.02, 0.3, 0.02])
        u, v = rng.uniform(0, d.v_max, 2)
        z = rng.uniform(-1, 1) * d.z_bound(u)
        out = spencer_rates(x, xd, y, z, u, v, dp)
        ref = spencer_rhs_reference(d, x, xd, y, z, u, v)
        np.testing.assert_allclose(out[:3], ref[:3], rtol=1e-12, atol=1e-12)
        eps = 1e-9 * d.z_max
        zp = spencer_rhs_reference(d, x, xd, y, z + eps, u, v)[1]
        zm = spencer_rhs_reference(d, x, xd, y, z - eps, u, v)[1]
        assert out[4] == pytest.approx((zp - zm) / (2 * eps), rel=1e-4, abs=1e-3)
    # The shape really changes with u: at u = 0 and v_max the rates differ from those of
    # the voltage-independent damper.
    flat = d.replace(gamma_b=0.0, beta_b=0.0, A_b=0.0).packed()
    a = spencer_rates(0.01, 0.2, 0.0, 0.5 * d.z_max, 2.0, 2.0, dp)[1]
    b = spencer_rates(0.01, 0.2, 0.0, 0.5 * d.z_max, 2.0, 2.0, flat)[1]
    assert abs(a - b) > 1e-3 * abs(b)


def test_hysteresis_noop_keeps_spencers_step_limit():
    # Zero slopes: the z movement limit is Spencer's DZ_LIMIT*sqrt(A/(beta + gamma)) exactly,
    # and the damper is reported as Spencer's model.
    from semiactive.models.kernels import DZ_LIMIT, z_move_limit

    d = SpencerDamper.preset("paper")
    assert d.model == "spencer"
    assert z_move_limit(d.packed()) == DZ_LIMIT * np.sqrt(d.A / (d.beta + d.gamma))
    # With slopes, the smaller bound of the two ends of [0, v_max].
    vh = d.replace(gamma_b=d.gamma / d.v_max)
    assert z_move_limit(vh.kernel_dp()) == pytest.approx(DZ_LIMIT * vh.z_bound(vh.v_max))
    assert z_move_limit.py_func(vh.packed()) == z_move_limit(vh.kernel_dp())
