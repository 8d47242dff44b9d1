"""The spencer-vh damper (voltage-dependent hysteresis shape) in every kernel that runs it.

The kernels choose the vh code from the type of the packed damper (a DamperVh tuple,
:meth:`SpencerDamper.kernel_dp`); these tests check that every front end passes it on, so
that the vh terms really act (not silently dropped), and that the internal model of the
online DE is the plant's damper.
"""

import numpy as np
import pytest

from semiactive.models import SpencerDamper
from semiactive.models.damper import DamperDp, DamperVh
from semiactive.models.kernels import (
    N_DP,
    N_DP_VH,
    dp_row,
    dp_tuple,
    has_vh,
    hysteresis_shape,
    spencer_rates,
    z_ratio,
)
from semiactive.simulation import SimulationConfig, simulate

VH = SpencerDamper.preset("dyke-fit")
FLAT = VH.replace(gamma_b=0.0, beta_b=0.0, A_b=0.0, name="dyke-fit-flat")
ROAD = "iso8608:class=C,speed=20"


def test_layouts_and_kernel_form():
    assert VH.model == "spencer-vh" and FLAT.model == "spencer-ext"
    assert DamperVh._fields[: DamperDp.size] == DamperDp._fields[: DamperDp.size]
    assert VH.layout is DamperVh and FLAT.layout is DamperDp
    assert VH.packed().size == N_DP_VH and FLAT.packed().size == N_DP
    assert isinstance(VH.kernel_dp(), tuple) and isinstance(FLAT.kernel_dp(), np.ndarray)
    np.testing.assert_array_equal(VH.packed()[:N_DP], FLAT.packed())
    # The plain (Python) versions of the selectors decide by length, like the compiled ones
    # by type.
    assert has_vh(VH.kernel_dp()) and not has_vh(FLAT.packed())
    assert hysteresis_shape(1.0, VH.packed()) == pytest.approx(VH.hysteresis(1.0), rel=1e-15)
    assert hysteresis_shape(1.0, FLAT.packed()) == (FLAT.gamma, FLAT.beta, FLAT.A)
    assert z_ratio(VH.packed()) ** (1 / VH.n) == pytest.approx(
        min(VH.z_bound(0.0), VH.z_bound(VH.v_max)), rel=1e-12
    )
    assert dp_tuple(FLAT.packed()) == tuple(FLAT.packed())
    rows = np.stack([VH.packed(), VH.packed()])
    assert dp_row(rows, 1, VH.kernel_dp()) == VH.kernel_dp()


def test_compiled_rates_select_the_model_by_type():
    # The same values as a DamperVh tuple and, with the slopes dropped, as a DamperDp
    # array: only the tuple sees the voltage-dependent shape.
    x, xd, y, u = 0.01, 0.2, 0.0, 2.0
    z = 0.5 * VH.z_bound(u)
    vh = spencer_rates(x, xd, y, z, u, u, VH.kernel_dp())
    flat = spencer_rates(x, xd, y, z, u, u, FLAT.packed())
    assert abs(vh[1] - flat[1]) > 1e-3 * abs(flat[1])
    # At u = 0 the slopes contribute nothing.
    vh0 = spencer_rates(x, xd, y, 0.5 * VH.z_bound(0.0), 0.0, 0.0, VH.kernel_dp())
    flat0 = spencer_rates(x, xd, y, 0.5 * VH.z_bound(0.0), 0.0, 0.0, FLAT.packed())
    np.testing.assert_allclose(vh0, flat0, rtol=1e-13)


def test_simulation_runs_the_vh_model_and_it_acts():
    kw = dict(controller="skyhook", road=ROAD, duration=1.0, seed=2)
    r_vh = simulate(damper=VH, **kw)
    r_flat = simulate(damper=FLAT, **kw)
    assert r_vh.config["damper"]["gamma_b"] == VH.gamma_b
    assert np.all(np.isfinite(r_vh["damper_force"]))
    # Not the same damper: the shape changes the force (the voltage is mostly > 0).
    diff = np.abs(r_vh["damper_force"] - r_flat["damper_force"]).max()
    assert diff > 0.01 * np.abs(r_flat["damper_force"]).max()
    # z stays within the largest bound over [0, v_max].
    assert np.abs(r_vh["damper_z"]).max() <= VH.z_max * (1 + 1e-9)


def test_batch_with_vh_and_spencer_dampers_equals_single_runs():
    from semiactive.simulation.batch import simulate_batch

    cfgs = [SimulationConfig.build(damper=d, controller=c, road=ROAD, duration=1.0, seed=s)
            for s, (d, c) in enumerate([(VH, "skyhook"), ("paper", "skyhook"),
                                        (VH, "constant:voltage=1"), (FLAT, "skyhook")])]  # fmt: skip
    batch = simulate_batch(cfgs, jobs=1)
    for cfg, b in zip(cfgs, batch, strict=True):
        single = simulate(cfg)
        np.testing.assert_array_equal(single["body_acc"], b["body_acc"])
        np.testing.assert_array_equal(single["damper_force"], b["damper_force"])


def test_internal_model_of_the_online_de_is_the_vh_plant(pid_from_rest_below_step):
    """The DE rollout with a vh damper equals an independent simulation of the PID on the
    plant with that damper (the stepper, from rest below a held 1 cm road step)."""
    from semiactive.control.base import ControlContext
    from semiactive.control.fuzzy_de_pid import (
        FuzzyDEPID,
        RolloutData,
        rollout_iae,
        rollout_iae_vh,
    )
    from semiactive.control.kinds import Kind
    from semiactive.models import QuarterCar

    gains = np.array([15000.0, 1500.0, 2500.0])
    zs, _ = pid_from_rest_below_step(gains, damper=VH)
    iae_plant = np.sum(np.abs(np.array(zs)[1:51])) * 1e-3

    def model_iae(damper):
        ctrl = FuzzyDEPID(horizon=0.05)
        ctrl.setup(ControlContext(QuarterCar.preset("paper-sim"), damper, 1e-3, 2.25))
        _, _, st = ctrl.packed_arrays()
        data = ctrl.rollout_data(st)
        assert data[RolloutData.vh] == (1.0 if damper is VH else 0.0)
        # The kind, and with it the compiled step, follows the internal damper.
        assert ctrl.kind == (Kind.FUZZY_DE_PID_VH if damper is VH else Kind.FUZZY_DE_PID)
        ctrl.set_rollout_start(data, s0=np.zeros(7), road=0.01, t0=0.0, de0=0.0,
                               pid_state=[0.0, 0.0, 0.0, 1.0])  # fmt: skip
        return (rollout_iae_vh if damper is VH else rollout_iae)(gains, data)

    assert model_iae(VH) == pytest.approx(iae_plant, rel=1e-9)
    assert model_iae(FLAT) != pytest.approx(iae_plant, rel=1e-6)  # the shape matters here


def test_fuzzy_de_pid_runs_with_the_vh_damper():
    """A closed-loop Fuzzy-DE-PID run with dyke-fit: the vh kind, and every DE step ran."""
    r = simulate(damper=VH, controller="fuzzy-de-pid:pop=8,max_gen=2", road=ROAD, duration=1.0,
                 seed=1)  # fmt: skip
    assert np.all(np.isfinite(r["voltage"])) and r.metrics["de"]["steps"] == 1000


def test_estimator_model_damper_is_the_vh_damper():
    """With a realistic sensor set (``car``) the estimator predicts the damper force with the
    plant's damper, vh terms included: replaying the run's sensor outputs through the
    estimator with the vh model gives the estimates the controller saw, bit for bit; without
    the vh terms (the ``like`` argument omitted) other estimates."""
    from semiactive.sensing.channels import CHANNEL_NAMES, MEAS_COLUMNS
    from semiactive.sensing.estimator import N_EST_OUT, EstOut, estimator_step
    from semiactive.simulation.assembly import plan

    cfg = SimulationConfig.build(damper=VH, controller="skyhook", road=ROAD, duration=1.0,
                                 seed=2, sensors="car")  # fmt: skip
    r = simulate(cfg)
    sensing = plan(cfg).sensing
    assert sensing.estimator is not None and not sensing.estimator.force_measured
    y = np.column_stack([r[MEAS_COLUMNS[c]] for c in CHANNEL_NAMES])
    v = r["voltage"]

    def replay(*like):
        efp, est = sensing.estimator.packed(), sensing.estimator.new_state()
        out = np.zeros(N_EST_OUT)
        vel = np.zeros(len(v))
        for k in range(len(v)):
            estimator_step(efp, est, y[k], v[k - 1] if k else 0.0, out, *like)
            vel[k] = out[EstOut.body_vel]
        return vel

    np.testing.assert_array_equal(replay(VH.kernel_dp()), r["est_body_vel"])
    assert not np.array_equal(replay(), r["est_body_vel"])
