"""The LQ/MPC design model against independent references.

* the state-space Wk filter against scipy's ``sosfilt`` of the metric's sections;
* the zero-order-hold discretisation against ``solve_ivp`` of the continuous car;
* the LQ gain against python-control's ``dlqr``;
* the MPC's stacked cost against a direct rollout of the model, and its unconstrained first
  move against the LQ force (the terminal cost is the Riccati solution).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import sosfilt

from semiactive.base.errors import ConfigError
from semiactive.control.lq import (
    LqWeights,
    augmented_model,
    discretise,
    horizon_matrices,
    linear_quarter_car,
    lq_design,
    wk_state_space,
)
from semiactive.metrics import weighting_sos
from semiactive.models.vehicle import QuarterCar

CAR = QuarterCar.preset("paper-sim")


@pytest.mark.parametrize("fs", [200.0, 500.0, 1000.0])
def test_wk_state_space_is_the_metric_filter(fs):
    Aw, Bw, Cw, Dw = wk_state_space(fs)
    a = np.random.default_rng(3).normal(size=4000)
    ref = sosfilt(weighting_sos(fs), a)
    x = np.zeros(Bw.size)
    out = np.empty_like(a)
    for k, ak in enumerate(a):
        out[k] = Cw @ x + Dw * ak
        x = Aw @ x + Bw * ak
    assert np.max(np.abs(out - ref)) <= 1e-10 * np.max(np.abs(ref))


def test_discretisation_against_solve_ivp():
    A, B, E, C, D = linear_quarter_car(CAR, parallel_damping=300.0)
    T = 2e-3
    Ad, Bd, Ed = discretise(A, B, E, T)
    x0 = np.array([0.01, -0.002, 0.1, -0.4])
    f, w = 350.0, 0.2
    sol = solve_ivp(lambda t, x: A @ x + B * f + E * w, (0, T), x0, rtol=1e-12, atol=1e-14,
                    method="DOP853")  # fmt: skip
    np.testing.assert_allclose(Ad @ x0 + Bd * f + Ed * w, sol.y[:, -1], rtol=1e-9, atol=1e-13)
    # Body acceleration output: ms*zs'' = -ks*travel - c*(vs - vu) - f.
    ref = (-CAR.ks * x0[0] - 300.0 * (x0[2] - x0[3]) - f) / CAR.ms
    assert C @ x0 + D * f == pytest.approx(ref, rel=1e-12)


def test_lq_gain_against_python_control():
    control = pytest.importorskip("control", reason="python-control is a test dependency")
    m = augmented_model(CAR, 0.0, 1e-3)
    w = LqWeights(q_travel=3e3, q_tyre=1e-6, r=1e-9)
    K, P = lq_design(m, w)
    Q, R, N = m.cost(w)
    K2, P2, _ = control.dlqr(m.Phi, m.Gam[:, None], Q, R, N[:, None])
    np.testing.assert_allclose(K, np.asarray(K2)[0], rtol=1e-7)
    np.testing.assert_allclose(P, P2, rtol=1e-7, atol=1e-12 * np.abs(P).max())
    # The closed loop is stable (the Wk high-pass pole is not controllable, |z| < 1 still).
    assert np.abs(np.linalg.eigvals(m.Phi - np.outer(m.Gam, K))).max() < 1.0


def test_augmented_cost_output_is_the_weighted_acceleration():
    # Rolling the augmented model with zero weights but comfort: z_0 is the Wk output of
    # the body acceleration that the car part produces, as sosfilt gives it.
    m = augmented_model(CAR, 0.0, 1e-3)
    Cz, Dz = m.outputs(LqWeights())
    rng = np.random.default_rng(5)
    f = rng.normal(size=3000) * 300.0
    wr = rng.normal(size=3000) * 0.05
    X = np.zeros(m.n)
    aw, acc = np.empty(f.size), np.empty(f.size)
    for k in range(f.size):
        acc[k] = m.Ca @ X + m.Da * f[k]
        aw[k] = Cz[0] @ X + Dz[0] * f[k]
        X = m.Phi @ X + m.Gam * f[k] + m.Gw * wr[k]
    ref = sosfilt(weighting_sos(1000.0), acc)
    np.testing.assert_allclose(aw, ref, rtol=1e-8, atol=1e-10 * np.abs(ref).max())


def test_horizon_cost_equals_a_rollout_and_first_move_is_lq():
    m = augmented_model(CAR, 150.0, 1e-3)
    w = LqWeights(q_travel=1e4, q_tyre=2e-7, r=1e-9)
    K, P = lq_design(m, w)
    n_h = 15
    hm = horizon_matrices(m, w, P, n_h)
    Q, R, N = m.cost(w)
    rng = np.random.default_rng(7)
    X0 = np.concatenate([[0.01, -0.003, 0.2, -0.5], rng.normal(size=m.n - 4) * 0.01])

    def rollout(F):
        X, J = X0.copy(), 0.0
        xs, vs = [], []
        for j in range(n_h):
            xs.append(X[0])
            vs.append(X[2] - X[3])
            J += X @ Q @ X + 2 * X @ N * F[j] + R * F[j] ** 2
            X = m.Phi @ X + m.Gam * F[j]
        return J + X @ P @ X, np.array(xs), np.array(vs)

    def stacked(F):
        return F @ hm["A"] @ F + 2 * (hm["B"] @ X0) @ F

    F1, F2 = rng.normal(size=n_h) * 500, rng.normal(size=n_h) * 500
    J1, xs, vs = rollout(F1)
    J2, _, _ = rollout(F2)
    # The stacked form drops the F-free constant: compare differences.
    assert stacked(F1) - stacked(F2) == pytest.approx(J1 - J2, rel=1e-8)
    np.testing.assert_allclose(hm["Sx"] @ X0 + hm["Tx"] @ F1, xs, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(hm["Sv"] @ X0 + hm["Tv"] @ F1, vs, rtol=1e-10, atol=1e-14)
    F_opt = -np.linalg.solve(hm["A"], hm["B"] @ X0)
    assert F_opt[0] == pytest.approx(-K @ X0, rel=1e-6)


def test_bad_weights_and_steps_are_one_line_errors():
    with pytest.raises(ConfigError, match="q_travel"):
        LqWeights(q_travel=-1.0)
    with pytest.raises(ConfigError, match="r"):
        LqWeights(r=0.0)
    with pytest.raises(ConfigError, match="model_dt"):
        augmented_model(CAR, 0.0, 0.02)
