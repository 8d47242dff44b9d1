"""Clipped-optimal LQ and MPC: their compiled steps against plain numpy/scipy references.

* clipped LQ: the desired force is ``-K X`` of the design (numpy), the command is the inverse
  model's voltage for that force clipped to the reachable band;
* MPC: with many solver sweeps the first force equals the box-constrained QP optimum that
  ``scipy.optimize.lsq_linear`` finds for the same quadratic and the same bands;
* both as controllers of a closed-loop run, registry options and one-line errors.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from semiactive import simulate
from semiactive.base.errors import ConfigError, SpecError
from semiactive.control import measurements as M
from semiactive.control.base import ControlContext
from semiactive.control.clipped_lq import ClippedLQ, ClqState, clipped_lq_step
from semiactive.control.lq import augmented_model, horizon_matrices, lq_design
from semiactive.control.model_based import N_AUG, reachable_band
from semiactive.control.mpc import MPC, MpcIp, MpcState, mpc_step
from semiactive.control.registry import parse_controller
from semiactive.models import QuarterCar, SpencerDamper
from semiactive.models.inverse import command_for, effective_voltage_for

CAR = QuarterCar.preset("paper-sim")
DAMPER = SpencerDamper.preset("paper")
CTX = ControlContext(CAR, DAMPER, 1e-3, DAMPER.v_max)


def measurement(rng):
    m = np.full(M.N_MEAS, np.nan)
    m[M.T], m[M.DT] = 0.0, 1e-3
    m[M.ZS], m[M.ZU] = rng.normal() * 0.01, rng.normal() * 0.003
    m[M.VS], m[M.VU] = rng.normal() * 0.1, rng.normal() * 0.3
    m[M.TRAVEL] = m[M.ZS] - m[M.ZU]
    m[M.TRAVEL_VEL] = m[M.VS] - m[M.VU]
    m[M.ROAD] = rng.normal() * 0.003
    m[M.AS] = rng.normal()
    return m


def steps(ctrl, ms):
    """Run the compiled step over measurement vectors; returns (voltages, logs, state)."""
    ctrl.setup(CTX)
    fp, ip, st = ctrl.packed_arrays()
    step = clipped_lq_step if isinstance(ctrl, ClippedLQ) else mpc_step
    vs, logs = [], []
    for m in ms:
        log = np.zeros(3)
        vs.append(step(fp, ip, st, m, log))
        logs.append(log)
    return np.array(vs), np.array(logs), (fp, ip, st)


def test_clipped_lq_force_and_voltage():
    rng = np.random.default_rng(11)
    ms = [measurement(rng) for _ in range(30)]
    ctrl = ClippedLQ(q_travel=2e3)
    v, logs, (fp, ip, st) = steps(ctrl, ms)
    m = augmented_model(CAR, 0.0, 1e-3)
    K, _ = lq_design(m, ctrl.weights)
    # Replay in numpy: the car state from the vector, the Wk states from the filter.
    xw = np.zeros(m.n - 4)
    for k, mk in enumerate(ms):
        X = np.concatenate([[mk[M.TRAVEL], mk[M.ZU] - mk[M.ROAD], mk[M.VS], mk[M.VU]], xw])
        assert logs[k, 0] == pytest.approx(-K @ X, rel=1e-9, abs=1e-6)
        xw = m.Aw @ xw + m.Bw * mk[M.AS]
    assert np.all((v >= 0.0) & (v <= DAMPER.v_max))


def test_clipped_lq_voltage_is_the_inverse_of_the_clipped_force():
    rng = np.random.default_rng(3)
    ms = [measurement(rng) for _ in range(2)]
    ctrl = ClippedLQ()
    ctrl.setup(CTX)
    fp, ip, st = ctrl.packed_arrays()
    log = np.zeros(3)
    clipped_lq_step(fp, ip, st, ms[0], log)
    # Second step: the observer is initialised; check against the inverse functions.
    obs = st[ClqState.obs :].copy()
    v = clipped_lq_step(fp, ip, st, ms[1], log)
    y, z, u = st[ClqState.obs], st[ClqState.obs + 1], st[ClqState.obs + 2]
    x, xd = ms[1][M.TRAVEL], ms[1][M.TRAVEL_VEL]
    dp = DAMPER.packed()
    lo, hi = reachable_band(1e-3, u, x, xd, y, z, dp)
    assert (log[1], log[2]) == pytest.approx((lo, hi))
    f = min(max(log[0], lo), hi)
    assert v == pytest.approx(command_for(effective_voltage_for(f, x, xd, y, z, dp), u, 1e-3, dp))
    assert obs.size  # the observer block is part of the state


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_mpc_first_move_is_the_box_qp_optimum(seed):
    rng = np.random.default_rng(seed)
    n_h = 20
    ctrl = MPC(horizon=n_h * 1e-3, iters=400, outer=1)
    ms = [measurement(rng) for _ in range(3)]
    _, logs, (fp, ip, st) = steps(ctrl, ms)
    assert ip[MpcIp.n_h] == n_h
    # The QP of the last step: its bands and linear term are in the state.
    m = augmented_model(CAR, 0.0, 1e-3)
    K, P = lq_design(m, ctrl.weights)
    hm = horizon_matrices(m, ctrl.weights, P, n_h)
    lo = st[MpcState.lo : MpcState.lo + n_h]
    hi = st[MpcState.hi : MpcState.hi + n_h]
    b = st[MpcState.b : MpcState.b + n_h]
    X = st[MpcState.X : MpcState.X + N_AUG]
    # b was computed from the state before the Wk filter advanced: compare with B X, X of
    # the car part and the filter state it had (recomputed from the measurements).
    xw = np.zeros(m.n - 4)
    for mk in ms[:-1]:
        xw = m.Aw @ xw + m.Bw * mk[M.AS]
    mk = ms[-1]
    X0 = np.concatenate([[mk[M.TRAVEL], mk[M.ZU] - mk[M.ROAD], mk[M.VS], mk[M.VU]], xw])
    np.testing.assert_allclose(b, hm["B"] @ X0, rtol=1e-9, atol=1e-9 * np.abs(b).max())
    assert X.size == N_AUG
    L = np.linalg.cholesky(hm["A"])
    ref = lsq_linear(L.T, -np.linalg.solve(L, b), bounds=(lo, hi), tol=1e-13, method="bvls")
    scale = max(abs(lo[0]), abs(hi[0]), 1.0)
    assert logs[-1, 0] == pytest.approx(ref.x[0], abs=1e-3 * scale)


def test_registry_and_errors():
    c = parse_controller("mpc:horizon=0.03,q_travel=500,iters=5,outer=1")
    assert isinstance(c, MPC) and c.horizon == 0.03 and c.weights.q_travel == 500.0
    assert isinstance(parse_controller("clipped-lq:q_tyre=1e-7"), ClippedLQ)
    with pytest.raises(SpecError, match="iters"):
        parse_controller("mpc:iters=2.5")
    with pytest.raises(SpecError):
        parse_controller("mpc:bogus=1")
    with pytest.raises(ConfigError, match="horizon"):
        MPC(horizon=0.0105).steps(1e-3)
    with pytest.raises(ConfigError, match="horizon"):
        MPC(horizon=0.2).steps(1e-3)
    with pytest.raises(ConfigError, match="q_travel"):
        parse_controller("clipped-lq:q_travel=-1")


def test_closed_loop_runs_finite_and_within_the_voltage_range():
    for spec in ("clipped-lq", "mpc:horizon=0.02"):
        r = simulate(vehicle="paper-sim", damper="paper", controller=spec,
                     road="iso8608:class=C,speed=20", duration=2.0, settle=0.5, seed=1)  # fmt: skip
        v = r.to_pandas()["voltage"].to_numpy()
        assert np.all(np.isfinite(v)) and v.min() >= 0.0 and v.max() <= DAMPER.v_max
        assert np.isfinite(r.metrics["rms_body_acc_wk"])
        # It switches: a model-based law is not stuck at one end.
        assert 0.05 < np.mean(v > 0.5 * DAMPER.v_max) < 0.95
