"""Linear quarter car with the ISO 2631 Wk filter as states: the design model of LQ and MPC.

The model-based controllers (clipped-optimal LQ, :mod:`semiactive.control.clipped_lq`, and
the MPC, :mod:`semiactive.control.mpc`) design on the linear quarter car with the MR damper
replaced by its force ``f`` (the force of the plant's damper, ``c1*y' + k1*x``, positive
resisting extension) as the input and the road velocity ``w = zr'`` as the disturbance::

    x = [zs - zu, zu - zr, zs', zu']          (travel, tyre deflection, body and wheel velocity)
    ms*zs'' = -ks*(zs - zu) - c_p*(zs' - zu') - f
    mu*zu'' =  ks*(zs - zu) + c_p*(zs' - zu') + f - kt*(zu - zr)

(``c_p`` the viscous damping in parallel with the MR damper).  It is discretised exactly at
the model step ``T`` with the force and the road velocity held over a step (zero-order hold,
:func:`discretise`).  The comfort term of the cost is the metric itself: the body
acceleration ``a_k = C x_k + D f_k`` drives the digital Wk filter that
:func:`semiactive.metrics.weighting_sos` designs for the sample rate ``1/T``, written in
state-space form (:func:`wk_state_space`, the sections in series), so that its output is
the ``a_w`` of :func:`semiactive.metrics.compute_metrics` sample for sample.  The augmented
state ``X = [x, x_w]`` and the per-step cost

    J = sum_k  a_w,k^2 + q_travel*(zs - zu)_k^2 + q_tyre*(kt*(zu - zr))_k^2 + r*f_k^2

make a standard discrete LQ problem with a cross term (:func:`lq_design`); the weights are in
units of (m/s^2)^2 per unit of the weighted quantity: ``q_travel`` [(m/s^2)^2/m^2],
``q_tyre`` and ``r`` [(m/s^2)^2/N^2].
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from semiactive.base.errors import ConfigError, check_positive
from semiactive.metrics.iso2631 import weighting_sos
from semiactive.models.vehicle import QuarterCar

#: Names of the car's linear states, in order.
CAR_STATES = ("susp_travel", "tyre_defl", "body_vel", "wheel_vel")
N_CAR = len(CAR_STATES)


def linear_quarter_car(
    vehicle: QuarterCar, parallel_damping: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Continuous-time linear quarter car with the damper force as input.

    Parameters
    ----------
    vehicle : QuarterCar
        Masses [kg] and stiffnesses [N/m] (``cs`` is not used: the damper is the input).
    parallel_damping : float
        Viscous damping in parallel with the controlled damper [N s/m].

    Returns
    -------
    A (4, 4), B (4,), E (4,), C (4,), D : ndarray and float
        ``x' = A x + B f + E w`` with ``x`` of :data:`CAR_STATES`, ``f`` the damper force
        [N], ``w`` the road velocity [m/s]; body acceleration ``zs'' = C x + D f`` [m/s^2].
    """
    ms, mu, ks, kt = vehicle.ms, vehicle.mu, vehicle.ks, vehicle.kt
    c = check_positive("parallel_damping", parallel_damping, "N s/m", allow_zero=True)
    A = np.array(
        [
            [0.0, 0.0, 1.0, -1.0],
            [0.0, 0.0, 0.0, 1.0],
            [-ks / ms, 0.0, -c / ms, c / ms],
            [ks / mu, -kt / mu, c / mu, -c / mu],
        ]
    )
    B = np.array([0.0, 0.0, -1.0 / ms, 1.0 / mu])
    E = np.array([0.0, -1.0, 0.0, 0.0])
    return A, B, E, A[2].copy(), float(B[2])


def discretise(
    A: np.ndarray, B: np.ndarray, E: np.ndarray, T: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of ``x' = A x + B f + E w`` over ``T`` [s].

    Returns ``(Ad, Bd, Ed)`` with ``x_{k+1} = Ad x_k + Bd f_k + Ed w_k`` (matrix exponential
    of the augmented matrix).
    """
    n = A.shape[0]
    M = np.zeros((n + 2, n + 2))
    M[:n, :n] = A
    M[:n, n] = B
    M[:n, n + 1] = E
    Md = scipy.linalg.expm(M * T)
    return Md[:n, :n], Md[:n, n].copy(), Md[:n, n + 1].copy()


@functools.lru_cache(maxsize=16)
def _wk_ss(fs: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    sos = weighting_sos(fs, "wk")
    # Sections in series, each in controllable canonical form: the output of section i is
    # the input of section i + 1 (better conditioned than one high-order polynomial).
    As, Bs, Cs, Ds = [], [], [], []
    for row in sos:
        a, b, c, d = scipy.signal.tf2ss(row[:3], row[3:])
        As.append(a)
        Bs.append(b[:, 0])
        Cs.append(c[0])
        Ds.append(float(d[0, 0]))
    n = sum(a.shape[0] for a in As)
    Aw = np.zeros((n, n))
    Bw = np.zeros(n)
    Cw = np.zeros(n)
    # Build the cascade: x_i' = A_i x_i + B_i u_i, y_i = C_i x_i + D_i u_i, u_{i+1} = y_i.
    # The input of section i in terms of the global state and input u_1:
    # u_i = sum_{j<i} (prod_{j<l<i} D_l) C_j x_j + (prod_{l<i} D_l) u_1.
    offs = np.cumsum([0] + [a.shape[0] for a in As])
    for i, (a, b) in enumerate(zip(As, Bs, strict=True)):
        sl = slice(offs[i], offs[i + 1])
        Aw[sl, sl] = a
        for j in range(i):
            gain = np.prod(Ds[j + 1 : i]) if j + 1 < i else 1.0
            Aw[sl, offs[j] : offs[j + 1]] += np.outer(b, Cs[j]) * gain
        Bw[sl] = b * np.prod(Ds[:i])
    for j in range(len(As)):
        Cw[offs[j] : offs[j + 1]] = Cs[j] * np.prod(Ds[j + 1 :])
    Dw = float(np.prod(Ds))
    return Aw, Bw, Cw, Dw


def wk_state_space(fs: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The digital Wk filter of :func:`semiactive.metrics.weighting_sos` in state space.

    Parameters
    ----------
    fs : float
        Sample rate [Hz] (>= 100 Hz, as for the metric).

    Returns
    -------
    Aw (n, n), Bw (n,), Cw (n,), Dw : ndarray and float
        ``xw_{k+1} = Aw xw_k + Bw a_k``, ``a_w,k = Cw xw_k + Dw a_k``: from rest it gives
        :func:`scipy.signal.sosfilt` of the same sections to rounding.
    """
    Aw, Bw, Cw, Dw = _wk_ss(float(fs))
    return Aw.copy(), Bw.copy(), Cw.copy(), Dw


@dataclass(frozen=True)
class LqWeights:
    """Weights of the quadratic cost (module docstring); comfort is weighted 1.

    Parameters
    ----------
    q_travel : float
        Weight of the squared suspension travel [(m/s^2)^2/m^2], >= 0.
    q_tyre : float
        Weight of the squared dynamic tyre load [(m/s^2)^2/N^2], >= 0.
    r : float
        Weight of the squared damper force [(m/s^2)^2/N^2], > 0 (regularises the LQ problem;
        small against the others).
    """

    q_travel: float = 0.0
    q_tyre: float = 0.0
    r: float = 1e-10

    def __post_init__(self) -> None:
        check_positive("q_travel", self.q_travel, "(m/s^2)^2/m^2", allow_zero=True)
        check_positive("q_tyre", self.q_tyre, "(m/s^2)^2/N^2", allow_zero=True)
        check_positive("r", self.r, "(m/s^2)^2/N^2")


DEFAULT_WEIGHTS = LqWeights(q_travel=1e4)
"""Weights of ``clipped-lq`` and ``mpc`` when none are given (comfort first, with enough
travel weight to keep the travel near the passive car's)."""


@dataclass(frozen=True)
class AugmentedModel:
    """Discrete linear quarter car plus Wk filter at step ``T`` (module docstring).

    Attributes
    ----------
    T : float
        Model step [s].
    Phi, Gam, Gw : ndarray
        ``X_{k+1} = Phi X_k + Gam f_k + Gw w_k``, ``X = [x, xw]`` (4 car states of
        :data:`CAR_STATES`, then the Wk filter's states).
    Ca, Da : ndarray, float
        Body acceleration ``a_k = Ca X_k + Da f_k`` [m/s^2].
    Cz, Dz : ndarray
        Cost outputs ``z_k = Cz X_k + Dz f_k`` (a_w, sqrt(q_travel)*travel,
        sqrt(q_tyre)*kt*tyre_defl) for :class:`LqWeights` of :meth:`cost`.
    kt : float
        Tyre stiffness [N/m].
    """

    T: float
    Phi: np.ndarray
    Gam: np.ndarray
    Gw: np.ndarray
    Ca: np.ndarray
    Da: float
    Aw: np.ndarray
    Bw: np.ndarray
    Cw: np.ndarray
    Dw: float
    kt: float

    @property
    def n(self) -> int:
        """Number of augmented states."""
        return self.Phi.shape[0]

    def outputs(self, w: LqWeights) -> tuple[np.ndarray, np.ndarray]:
        """``(Cz, Dz)``: the weighted cost outputs of the module docstring."""
        n = self.n
        Cz = np.zeros((3, n))
        Dz = np.zeros(3)
        Cz[0, :N_CAR] = self.Dw * self.Ca[:N_CAR]
        Cz[0, N_CAR:] = self.Cw
        Dz[0] = self.Dw * self.Da
        Cz[1, 0] = math.sqrt(w.q_travel)
        Cz[2, 1] = math.sqrt(w.q_tyre) * self.kt
        return Cz, Dz

    def cost(self, w: LqWeights) -> tuple[np.ndarray, float, np.ndarray]:
        """``(Q, R, N)`` of the per-step cost ``X'QX + 2 X'N f + R f^2``."""
        Cz, Dz = self.outputs(w)
        return Cz.T @ Cz, float(Dz @ Dz + w.r), Cz.T @ Dz


def augmented_model(vehicle: QuarterCar, parallel_damping: float, T: float) -> AugmentedModel:
    """The discrete design model at step ``T`` [s] (module docstring).

    Raises
    ------
    ConfigError
        ``1/T`` below the Wk filter's lowest sample rate (100 Hz).
    """
    T = check_positive("model_dt", T, "s")
    if 1.0 / T < 100.0:
        raise ConfigError("model_dt", T, "<= 0.01 [s] (the Wk filter needs >= 100 Hz)")
    A, B, E, C, D = linear_quarter_car(vehicle, parallel_damping)
    Ad, Bd, Ed = discretise(A, B, E, T)
    Aw, Bw, Cw, Dw = wk_state_space(1.0 / T)
    nw = Aw.shape[0]
    n = N_CAR + nw
    Phi = np.zeros((n, n))
    Phi[:N_CAR, :N_CAR] = Ad
    Phi[N_CAR:, :N_CAR] = np.outer(Bw, C)
    Phi[N_CAR:, N_CAR:] = Aw
    Gam = np.concatenate([Bd, Bw * D])
    Gw = np.concatenate([Ed, np.zeros(nw)])
    Ca = np.concatenate([C, np.zeros(nw)])
    return AugmentedModel(T, Phi, Gam, Gw, Ca, D, Aw, Bw, Cw, Dw, vehicle.kt)


def lq_design(model: AugmentedModel, w: LqWeights) -> tuple[np.ndarray, np.ndarray]:
    """Infinite-horizon discrete LQ gain of the force: ``f_k = -K X_k``.

    Returns
    -------
    K (n,), P (n, n) : ndarray
        The gain [N per state unit] and the Riccati solution (the cost-to-go ``X'PX``).
    """
    Q, R, N = model.cost(w)
    B = model.Gam[:, None]
    P = scipy.linalg.solve_discrete_are(model.Phi, B, Q, np.array([[R]]), s=N[:, None])
    K = (B.T @ P @ model.Phi + N[None, :]) / (R + B.T @ P @ B)
    return K[0], P


def horizon_matrices(model: AugmentedModel, weights: LqWeights, P: np.ndarray, n_h: int) -> dict:
    """Stacked prediction and cost of the module docstring for ``n_h`` steps.

    Returns
    -------
    dict
        ``A`` (n_h, n_h) and ``B`` (n_h, n): the cost is ``F'AF + 2 (B X0)'F`` plus terms
        without ``F``; ``Sx``, ``Tx``, ``Sv``, ``Tv``: predicted travel and travel rate at the
        start of each step (rows j = 0 .. n_h-1).
    """
    n = model.n
    Q, R, Nx = model.cost(weights)
    S = np.eye(n)
    T = np.zeros((n, n_h))
    A = R * np.eye(n_h)
    B = np.zeros((n_h, n))
    Sx, Tx, Sv, Tv = (np.zeros((n_h, n)), np.zeros((n_h, n_h)), np.zeros((n_h, n)),
                      np.zeros((n_h, n_h)))  # fmt: skip
    for j in range(n_h):
        Sx[j], Tx[j] = S[0], T[0]
        Sv[j], Tv[j] = S[2] - S[3], T[2] - T[3]
        tn = T.T @ Nx  # d(X_j' Nx)/dF
        A += T.T @ Q @ T
        A[:, j] += tn
        A[j, :] += tn
        B += T.T @ Q @ S
        B[j] += Nx @ S
        T = model.Phi @ T
        T[:, j] += model.Gam
        S = model.Phi @ S
    A += T.T @ P @ T
    B += T.T @ P @ S
    return {"A": A, "B": B, "Sx": Sx, "Tx": Tx, "Sv": Sv, "Tv": Tv}
