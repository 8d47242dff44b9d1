"""Compiled right-hand sides of the MR damper and the quarter car.

Packed vectors keep the kernels free of Python objects; every offset is a named layout
(:mod:`semiactive.base.layout`):

* damper ``dp``: :data:`semiactive.models.damper.DamperDp` (SI): Spencer's 15 parameters,
  then the fluid inertia ``m_e``, the shear thinning ``v_c``, ``q`` and the falling driver
  rate ``eta_down`` of the identified models (no-op values reduce the kernel to Spencer's
  model exactly); or :data:`semiactive.models.damper.DamperVh`, the same followed by the
  slopes ``gamma_b, beta_b, A_b`` of a voltage-dependent hysteresis shape (``spencer-vh``),
  passed as a tuple of that length (:meth:`SpencerDamper.kernel_dp`).  The model is chosen
  when a kernel is COMPILED, from the length of the tuple (a constant of its type), never by
  a run-time test: an array or a tuple of ``DamperDp.size`` compiles Spencer's hysteresis
  (:func:`hysteresis_shape`), so the other models' code, speed and bits stay what they are
  without the voltage-dependent terms, and the vh code exists only where a vh damper runs.
* vehicle ``vp``: :data:`VehicleVp`: ``ms, mu, ks, kt``, ``c_visc`` (the viscous damping
  acting on the suspension: the passive ``cs``, or the optional parallel damping beside an
  MR damper), ``mr`` (1.0 with the MR damper, 0.0 for the passive car), then values derived
  by :func:`pack_vehicle` (reciprocal masses, the per-step z movement limit DZ_LIMIT*z_max,
  the fluid inertia and its mass-matrix factor), and the large-amplitude options: unilateral
  tyre contact (``contact`` 1.0, static tyre deflection ``tyre_static`` [m]) and progressive
  bump/rebound stops (``stops`` 1.0, ``stroke`` [m], ``stop_k`` [N/m], ``stop_k3`` [N/m^3]).

Vehicle state ``s``, layout :data:`State` (deviations from static equilibrium, SI):
``[zs, zu, vs, vu, y, z, u]`` = body/wheel displacement [m], body/wheel velocity [m/s],
damper internal displacement y (deviation) [m], hysteretic variable z [m], effective
(driver-lagged) voltage u [V].  At static equilibrium the damper's preload k1*x0 is balanced
by the spring deflection, so the vehicle uses the dynamic damper force c1*y' + k1*x.

The plain-Python twins in :mod:`semiactive.models.reference` are cross-tested against these.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import types
from numba.extending import overload
from numba.np.unsafe.ndarray import to_fixed_tuple

from semiactive.base.layout import layout, pack
from semiactive.models.damper import DamperDp, DamperVh

# No fast-math.  The flags once used here ({"nsz", "arcp", "contract", "afn", "reassoc"})
# let LLVM reassociate and fuse operations differently depending on where a kernel is
# inlined, and a kernel compiled in a process is inlined otherwise than the same kernel
# loaded from numba's on-disk cache: the model-based laws (clipped-lq, the force-tracking
# skyhook: the inverse damper model and the damper observer) gave other last bits cold
# than cached (1e-15 in the voltage, then a different on/off decision), so a result
# depended on the state of the cache.  Measured without them (20 s ISO C runs, best of 5,
# same machine): passive, skyhook and fuzzy-pid within 5 %, fuzzy-de-pid about 10 %
# slower; tests/models/test_vh_cold_cached.py checks that cold and cached runs agree.
FASTMATH = False
# The kernels of control/, sensing/, metrics/, identification/ and rig/ are compiled with
# error_model="numpy" (a float division by zero gives inf/NaN, which the divergence checks
# catch, instead of raising).  This module's and the simulation loop's keep Python's, except
# the integration step of the voltage-independent dampers (ros2_select): with numpy's
# model the vh closed loop gave other last bits cold than loaded from numba's cache; see
# ros2_select for what was measured.

N_DP = DamperDp.size
N_DP_VH = DamperVh.size
VehicleVp = layout(
    "VehicleVp", ms=1, mu=1, ks=1, kt=1, c_visc=1, mr=1, inv_ms=1, inv_mu=1, dz_lim=1, z_max=1,
    m_e=1, inertia_gain=1, contact=1, tyre_static=1, stops=1, stroke=1, stop_k=1, stop_k3=1,
)  # fmt: skip
"""Named layout of the packed vehicle vector."""
N_VP = VehicleVp.size
State = layout("State", zs=1, zu=1, vs=1, vu=1, y=1, z=1, u=1)
"""Named layout of the vehicle state."""
N_STATE = State.size

# Short aliases of the layouts' offsets (module-level integer constants, read by other
# packages' kernels; they are the layouts' values, never counted by hand).
C0A, C0B, K0, C1A, C1B, K1, X0 = (DamperDp.c0a, DamperDp.c0b, DamperDp.k0, DamperDp.c1a,
                                  DamperDp.c1b, DamperDp.k1, DamperDp.x0)  # fmt: skip
ALPHA_A, ALPHA_B, GAMMA, BETA = DamperDp.alpha_a, DamperDp.alpha_b, DamperDp.gamma, DamperDp.beta
A_, N_, ETA, VMAX = DamperDp.A, DamperDp.n, DamperDp.eta, DamperDp.v_max
M_E, V_C, Q_, ETA_DOWN = DamperDp.m_e, DamperDp.v_c, DamperDp.q, DamperDp.eta_down
GAMMA_B, BETA_B, A_B = DamperVh.gamma_b, DamperVh.beta_b, DamperVh.A_b
assert all(getattr(DamperVh, k) == getattr(DamperDp, k) for k in DamperDp._fields[:-1])
MS, MU, KS, KT, CVISC, MR = (VehicleVp.ms, VehicleVp.mu, VehicleVp.ks, VehicleVp.kt,
                             VehicleVp.c_visc, VehicleVp.mr)  # fmt: skip
INV_MS, INV_MU, DZ_LIM, ZMAX = VehicleVp.inv_ms, VehicleVp.inv_mu, VehicleVp.dz_lim, VehicleVp.z_max
ZS, ZU, VS, VU, Y, Z, U = State.zs, State.zu, State.vs, State.vu, State.y, State.z, State.u


@numba.njit(cache=True, inline="always", fastmath=FASTMATH)
def driver_rate(u, v, dp):
    """Rate of the current driver's first-order lag [1/s]: ``eta`` while the effective
    voltage rises (v >= u), ``eta_down`` while it falls if given (> 0), else ``eta``."""
    if v < u and dp[ETA_DOWN] > 0.0:
        return dp[ETA_DOWN]
    return dp[ETA]


def has_vh(dp) -> bool:
    """Whether the packed damper ``dp`` has the voltage-dependent hysteresis shape
    (:data:`DamperVh` length); in compiled code a constant of the tuple type."""
    return len(dp) == N_DP_VH


@overload(has_vh, inline="always")
def _has_vh_overload(dp):
    # Decided from the type: a UniTuple's length is part of it; an array is a DamperDp.
    vh = isinstance(dp, types.UniTuple) and dp.count == N_DP_VH
    return (lambda dp: True) if vh else (lambda dp: False)


def hysteresis_shape(u, dp):
    """(gamma, beta, A) of the Bouc-Wen element at effective voltage ``u`` [V].

    ``X + X_b*u`` for a :data:`DamperVh` damper (``spencer-vh``), the constants
    ``dp[GAMMA], dp[BETA], dp[A_]`` otherwise.  In compiled code the choice is made from the
    type of ``dp`` (module docstring) and the selected body is inlined into the caller
    (numba IR, the caller's fast-math flags): for the other models the rates compile to
    exactly the code they had before the vh model existed.
    """
    if len(dp) == N_DP_VH:
        return dp[GAMMA] + dp[GAMMA_B] * u, dp[BETA] + dp[BETA_B] * u, dp[A_] + dp[A_B] * u
    return dp[GAMMA], dp[BETA], dp[A_]


@numba.njit(cache=True, fastmath=FASTMATH)
def _vh_shape(u, dp):
    # Not inlined at the numba level on purpose: inlined (numba IR, like the rest of
    # spencer_rates), the vehicle kernels compiled in a process gave other last bits
    # (1e-14) than the same kernels loaded from numba's cache; as a function of its own
    # (LLVM still inlines it) cold and cached runs agree (tests/models/
    # test_vh_cold_cached.py; docs/guide/damper-models.md).
    return dp[GAMMA] + dp[GAMMA_B] * u, dp[BETA] + dp[BETA_B] * u, dp[A_] + dp[A_B] * u


@overload(hysteresis_shape, inline="always")
def _hysteresis_shape_overload(u, dp):
    if isinstance(dp, types.UniTuple) and dp.count == N_DP_VH:
        return lambda u, dp: _vh_shape(u, dp)
    return lambda u, dp: (dp[GAMMA], dp[BETA], dp[A_])


def _ratio_ends_plain(dp):
    r0 = dp[A_] / (dp[BETA] + dp[GAMMA])
    return r0, r0


def _ratio_ends_vh(dp):
    vm = dp[VMAX]
    r1 = (dp[A_] + dp[A_B] * vm) / (dp[BETA] + dp[GAMMA] + (dp[BETA_B] + dp[GAMMA_B]) * vm)
    return dp[A_] / (dp[BETA] + dp[GAMMA]), r1


def z_ratio_ends(dp):
    """A/(beta + gamma) at u = 0 and at u = v_max [m^n] (equal without the vh terms).

    With a voltage-dependent shape A(u)/(beta(u) + gamma(u)) is monotone in u (a ratio of
    linear functions), so its extremes over [0, v_max] are these two values.
    """
    return _ratio_ends_vh(dp) if len(dp) == N_DP_VH else _ratio_ends_plain(dp)


@overload(z_ratio_ends, inline="always")
def _z_ratio_ends_overload(dp):
    if isinstance(dp, types.UniTuple) and dp.count == N_DP_VH:
        return _ratio_ends_vh
    return _ratio_ends_plain


def z_ratio(dp):
    """Smallest A/(beta + gamma) over [0, v_max] [m^n] (z_max^n of :func:`z_move_limit`)."""
    r0, r1 = z_ratio_ends(dp)
    return r1 if r1 < r0 else r0


def z_ratio_max(dp):
    """Largest A/(beta + gamma) over [0, v_max] [m^n] (z_max^n of :func:`z_bound`)."""
    r0, r1 = z_ratio_ends(dp)
    return r1 if r1 > r0 else r0


# Compiled callers get the same bodies (z_ratio_ends resolves to its overload there).
overload(z_ratio, inline="always")(lambda dp: z_ratio)
overload(z_ratio_max, inline="always")(lambda dp: z_ratio_max)


def dp_tuple(dp):
    """The packed damper as a tuple (values the compiler keeps in registers).

    An array is a :data:`DamperDp` (``to_fixed_tuple`` of that length, the code of every
    voltage-independent model); a tuple, e.g. a :data:`DamperVh` one, is returned as it is.
    """
    return tuple(dp)


@overload(dp_tuple, inline="always")
def _dp_tuple_overload(dp):
    if isinstance(dp, (types.UniTuple, types.NoneType)):
        return lambda dp: dp  # None: no MR damper (see mr_rates)
    return lambda dp: to_fixed_tuple(dp, N_DP)


def dp_row(rows, r, like):
    """Row ``r`` of packed dampers ``rows`` in the form of ``like`` (one damper of them).

    With a :data:`DamperVh` tuple as ``like`` the row as a tuple of its length (the vh code),
    otherwise the row itself (an array view, the code of the other models).  For batch
    kernels over a 2-D array of dampers of one layout.
    """
    return tuple(rows[r]) if isinstance(like, tuple) else rows[r]


@overload(dp_row, inline="always")
def _dp_row_overload(rows, r, like):
    if isinstance(like, types.NoneType):
        return lambda rows, r, like: None  # no MR damper (mr_rates)
    if isinstance(like, types.UniTuple):
        n = like.count
        return lambda rows, r, like: to_fixed_tuple(rows[r], n)
    return lambda rows, r, like: rows[r]


@numba.njit(cache=True, inline="always", fastmath=FASTMATH)
def spencer_rates(x, xd, y, z, u, v, dp):
    """Damper model rates at one instant (Spencer's model, shear thinning if q > 0, a
    voltage-dependent hysteresis shape for a :data:`DamperVh` tuple).

    Parameters
    ----------
    x, xd : float
        Piston displacement [m] and velocity [m/s] (deviation coordinates allowed:
        only x - y enters the rates).
    y, z, u : float
        Internal displacement [m], hysteretic variable [m], effective voltage [V].
    v : float
        Commanded voltage [V].
    dp : ndarray or tuple
        Packed damper parameters (:data:`DamperDp`, or a :data:`DamperVh` tuple).

    Returns
    -------
    yd, zd, ud : float
        Rates [m/s], [m/s], [V/s].
    c1yd : float
        Viscous part of the force c1*y' [N] (the caller adds the k1 spring term).
    jzz : float
        d z'/d z including the coupling through y' [1/s] (used by the integrator).
    dzd_dxd : float
        d z'/d x' [1/m] (coupling of z to the piston velocity; used by the integrator).
    dfd_dz : float
        d F/d z = c1*alpha/(c0 + c1) [N/m] (used by the integrator).

    The fluid-inertia force m_e*x'' is not a rate: the callers add it (:func:`vehicle_rhs`
    through the mass matrix, :func:`simulate_damper_kernel` from the sampled x'').
    """
    alpha = dp[ALPHA_A] + dp[ALPHA_B] * u
    c0 = dp[C0A] + dp[C0B] * u
    if dp[Q_] != 0.0:
        # Shear thinning of the post-yield damping (Yang et al. 2002); its velocity
        # dependence is left out of the Jacobian outputs (a W-method keeps order 2 for any W).
        c0 *= (1.0 + abs(xd) / dp[V_C]) ** (-dp[Q_])
    c1 = dp[C1A] + dp[C1B] * u
    inv = 1.0 / (c0 + c1)
    yd = (alpha * z + c0 * xd + dp[K0] * (x - y)) * inv
    w = xd - yd
    gamma, beta, amp = hysteresis_shape(u, dp)  # constants unless dp is a DamperVh tuple
    n = dp[N_]
    az = abs(z)
    if n == 2.0:
        zn1 = az
        zn = az * az
    elif n == 1.0:
        zn1 = 1.0
        zn = az
    else:
        zn1 = az ** (n - 1.0)
        zn = zn1 * az
    zd = -gamma * abs(w) * z * zn1 - beta * w * zn + amp * w
    ud = -driver_rate(u, v, dp) * (u - v)
    # d zd / d z: direct part plus the part through w (dw/dz = -alpha/(c0+c1)).
    sz = 1.0 if z >= 0.0 else -1.0
    sw = 1.0 if w >= 0.0 else -1.0
    direct = -n * zn1 * (gamma * abs(w) + beta * w * sz)
    dzd_dw = -gamma * sw * z * zn1 - beta * zn + amp
    jzz = direct - dzd_dw * alpha * inv
    return yd, zd, ud, c1 * yd, jzz, dzd_dw * c1 * inv, c1 * alpha * inv


@numba.njit(cache=True, inline="always", fastmath=FASTMATH)
def mr_rates(x, xd, y, z, u, v, dp):
    """The MR damper's part of :func:`vehicle_rhs`: :func:`spencer_rates` with the spring
    term of the force added, ``(yd, zd, ud, c1*yd + k1*x, jzz, dzd_dxd, dfd_dz)``.

    ``dp=None`` stands for "no MR damper" (the passive car): zeros.  numba prunes the other
    branch when ``dp`` is None, so the compiled code of that car holds none of the damper
    model (about a third of a cold start's compile time: the damper's right-hand side is
    inlined three times in the closed loop).
    """
    if dp is None:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    yd, zd, ud, c1yd, jzz, cz, fz = spencer_rates(x, xd, y, z, u, v, dp)
    return yd, zd, ud, c1yd + dp[K1] * x, jzz, cz, fz


@numba.njit(cache=True, inline="always", fastmath=FASTMATH)
def lag_rate(u, v, dp):
    """:func:`driver_rate`, or 0 for ``dp=None`` (no MR damper, see :func:`mr_rates`)."""
    if dp is None:
        return 0.0
    return driver_rate(u, v, dp)


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def suspension_stop_force(x, vp):
    """Force of the progressive bump/rebound stops at suspension travel ``x`` [m] -> [N].

    Zero inside the stroke |x| <= stroke; beyond it k*e + k3*e^3 with e = |x| - stroke,
    pushing back towards the stroke (a force on the body of sign -sign(x), like the spring).
    """
    # Branch-free (max, select, the 0/1 flag as a factor): see vehicle_rhs.
    e = max(abs(x) - vp[VehicleVp.stroke], 0.0)
    f = vp[VehicleVp.stops] * e * (vp[VehicleVp.stop_k] + vp[VehicleVp.stop_k3] * e * e)
    return f if x > 0.0 else -f


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def tyre_force(zu, zr, vp):
    """Dynamic tyre force on the wheel, deviation from the static load [N].

    Linear contact: -kt*(zu - zr).  Unilateral contact: the total load
    kt*(tyre_static - (zu - zr)) cannot become negative (the wheel lifts off), so the
    deviation is bounded below by -kt*tyre_static.
    """
    f = -vp[KT] * (zu - zr)
    lo = -vp[KT] * vp[VehicleVp.tyre_static]
    return max(f, lo) if vp[VehicleVp.contact] != 0.0 else f  # a select, not a branch


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def vehicle_rhs(s, zr, v, vp, dp, out):
    """Quarter-car state derivative; writes ``out``.

    Returns (damper force [N], jzz [1/s], dz'/dx' [1/m], dF/dz [N/m]); the last three are
    zero for the passive car.  The damper force includes the fluid inertia m_e*(zs'' - zu''),
    solved with the accelerations in closed form (the 2x2 mass matrix), and excludes the
    stop force.

    Parameters
    ----------
    s : ndarray (7,)
        State (see module docstring).
    zr : float
        Road elevation [m].
    v : float
        Commanded voltage [V] (ignored for the passive car).
    vp, dp : ndarray
        Packed vehicle and damper parameters.
    out : ndarray (7,)
        Derivative, written in place.
    """
    x = s[ZS] - s[ZU]
    xd = s[VS] - s[VU]
    force = vp[CVISC] * xd
    jzz = 0.0
    cz = 0.0
    fz = 0.0
    if vp[MR] != 0.0:
        yd, zd, ud, fmr, jzz, cz, fz = mr_rates(x, xd, s[Y], s[Z], s[U], v, dp)
        force += fmr
        out[Y] = yd
        out[Z] = zd
        out[U] = ud
    else:
        out[Y] = 0.0
        out[Z] = 0.0
        out[U] = 0.0
    spring = vp[KS] * x + suspension_stop_force(x, vp)
    out[ZS] = s[VS]
    out[ZU] = s[VU]
    fs = -spring - force
    fu = spring + force + tyre_force(s[ZU], zr, vp)
    # ms*as = fs - me*r, mu*au = fu + me*r, r = as - au  =>  r in closed form.  Computed
    # without a branch (me = 0 adds exact zeros): a branch here, like those of the stops and
    # the contact, cost the online DE's rollout a third of its speed.
    r = vp[VehicleVp.m_e] * ((fs * vp[INV_MS] - fu * vp[INV_MU]) * vp[VehicleVp.inertia_gain])
    fs -= r
    fu += r
    force += r
    out[VS] = fs * vp[INV_MS]
    out[VU] = fu * vp[INV_MU]
    return force, jzz, cz, fz


_GAMMA_ROS2 = 1.0 + 1.0 / np.sqrt(2.0)
# Where d z'/d z > 0 (beta > gamma while z turns round) the hysteresis locally expands and
# the implicit treatment does not help; a step with h*jzz above this is subdivided.
SPLIT_LIMIT = 0.3
# A step may move z by at most this fraction of z_max: the Jacobian at the start of a step
# cannot see the saturation of z, so a larger move overshoots (at a velocity reversal z
# sweeps from -z_max to +z_max within the "yield" displacement 2*z_max/A).
DZ_LIMIT = 0.5
MAX_SPLIT = 256


@numba.njit(cache=True, inline="always", fastmath=FASTMATH)
def z_bound(dp):
    """Bound of the hysteretic variable over [0, v_max], z_max = (A/(beta + gamma))^(1/n) [m]
    (the larger bound of the two ends of [0, v_max] with a voltage-dependent shape).

    At a fixed voltage the interval |z| <= z_max(u) is invariant under the exact flow (at
    z = +-z_max moving outwards z' = 0, moving inwards z' points inwards, for gamma >= 0,
    beta + gamma > 0), so the integrators project z back onto the union over u after each
    step (:func:`clip_z`): never a state the exact flow can reach.
    """
    ratio = z_ratio_max(dp)
    if dp[N_] == 2.0:
        return np.sqrt(ratio)
    return ratio ** (1.0 / dp[N_])


@numba.njit(cache=True, inline="always", fastmath=FASTMATH)
def z_move_limit(dp):
    """Largest z movement accepted in one step, DZ_LIMIT*z_max [m].

    z_max from :func:`z_ratio`: with a voltage-dependent shape the smaller bound of the
    two ends of [0, v_max], so the limit holds at every voltage.
    """
    ratio = z_ratio(dp)
    if dp[N_] == 2.0:
        zmax = np.sqrt(ratio)
    else:
        zmax = ratio ** (1.0 / dp[N_])
    return DZ_LIMIT * zmax


@numba.njit(cache=True, inline="always", fastmath=FASTMATH)
def clip_z(z, zmax):
    """``z`` projected onto its invariant interval [-zmax, zmax] [m].

    A fixed step taken at a velocity reversal (z sweeping from -z_max to +z_max within the
    yield displacement) can overshoot z_max; outside the interval the z-equation is no
    longer contracting (beta > gamma: |z| grows without bound), so an overshoot left in
    place can diverge.  The exact solution never leaves the interval, so the projection
    removes only integration error.
    """
    return min(max(z, -zmax), zmax)


@numba.njit(cache=True, inline="always", fastmath=FASTMATH)
def n_split(h, jzz, zd, dz_lim):
    """Sub-steps needed for a step h: expansion (h*jzz) and z movement (h*|z'|) limits."""
    ratio = jzz * h * (1.0 / SPLIT_LIMIT)
    r2 = abs(zd) * h / dz_lim
    if r2 > ratio:
        ratio = r2
    if ratio <= 1.0:
        return 1
    return min(int(np.ceil(ratio)), MAX_SPLIT)


def pack_vehicle(ms: float, mu: float, ks: float, kt: float, c_visc: float, mr: bool,
                 dp: np.ndarray, *, contact: bool = False, tyre_static: float = 0.0,
                 stops: bool = False, stroke: float = 1.0, stop_k: float = 0.0,
                 stop_k3: float = 0.0) -> np.ndarray:  # fmt: skip
    """Packed vehicle vector (:data:`VehicleVp`) with its derived entries.

    Parameters
    ----------
    ms, mu, ks, kt, c_visc : float
        Masses [kg], stiffnesses [N/m], viscous suspension damping [N s/m].
    mr : bool
        Whether the MR damper ``dp`` is fitted.
    dp : ndarray
        Packed damper (its z_max and fluid inertia enter the derived entries).
    contact : bool
        Unilateral tyre contact (the wheel can lift off).
    tyre_static : float
        Static tyre deflection (ms + mu)*g/kt [m].
    stops : bool
        Progressive bump/rebound stops beyond ``stroke``.
    stroke, stop_k, stop_k3 : float
        Travel limit [m], linear [N/m] and cubic [N/m^3] stop stiffness.
    """
    m_e = float(dp[M_E]) if mr else 0.0
    return pack(
        VehicleVp, ms=ms, mu=mu, ks=ks, kt=kt, c_visc=c_visc, mr=1.0 if mr else 0.0,
        inv_ms=1.0 / ms, inv_mu=1.0 / mu, dz_lim=z_move_limit.py_func(dp),
        z_max=z_bound.py_func(dp) if mr else np.inf, m_e=m_e,
        inertia_gain=1.0 / (1.0 + m_e * (1.0 / ms + 1.0 / mu)), contact=1.0 if contact else 0.0,
        tyre_static=tyre_static, stops=1.0 if stops else 0.0, stroke=stroke, stop_k=stop_k,
        stop_k3=stop_k3,
    )  # fmt: skip


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _w_solve(k, gh, inv_den, cz, fz, inv_ms, inv_mu, wu):
    """Solve (I - gh*J) k = r in place for the block J of (z, vs, vu) and the u lag.

    J holds d z'/d z (clipped <= 0), d z'/d vs = -d z'/d vu = cz and d vs'/d z = -fz/ms,
    d vu'/d z = fz/mu: the pre-yield mode of the damper (its stiff Bouc-Wen element against
    the wheel mass) becomes L-stable, so coarse steps (the online DE's internal model) stay
    stable.  ``inv_den`` = 1/(1 - gh*jzz + gh^2*cz*fz*(1/ms + 1/mu)), the Schur complement
    of the block; ``wu`` = 1/(1 + gh*eta).  Other states: W = I.
    """
    kz = (k[Z] + gh * cz * (k[VS] - k[VU])) * inv_den
    k[Z] = kz
    k[VS] -= gh * fz * inv_ms * kz
    k[VU] += gh * fz * inv_mu * kz
    k[U] *= wu


@numba.njit(cache=True, fastmath=FASTMATH, inline="always")
def _ros2_vehicle_from_k1(s, jzz, cz, fz, zr1, v, h, vp, dp, k1, k2, tmp):
    g = _GAMMA_ROS2
    if jzz > 0.0:
        jzz = 0.0
    gh = g * h
    inv_ms = vp[INV_MS]
    inv_mu = vp[INV_MU]
    inv_den = 1.0 / (1.0 - gh * jzz + gh * gh * cz * fz * (inv_ms + inv_mu))
    wu = 1.0 / (1.0 + gh * lag_rate(s[U], v, dp)) if vp[MR] != 0.0 else 1.0
    _w_solve(k1, gh, inv_den, cz, fz, inv_ms, inv_mu, wu)
    for i in range(N_STATE):
        tmp[i] = s[i] + h * k1[i]
    vehicle_rhs(tmp, zr1, v, vp, dp, k2)
    for i in range(N_STATE):
        k2[i] -= 2.0 * k1[i]
    _w_solve(k2, gh, inv_den, cz, fz, inv_ms, inv_mu, wu)
    for i in range(N_STATE):
        s[i] += h * (1.5 * k1[i] + 0.5 * k2[i])


@numba.njit(cache=True, fastmath=FASTMATH)
def ros2_step(s, zr0, zr1, v, h, vp, dp, k1, k2, tmp):
    """One step of the two-stage Rosenbrock-W method ROS2 (Verwer et al. 1999).

    The W matrix holds the exact driver lag u (-eta), d z'/d z for the stiff hysteretic
    variable (clipped at <= 0 so the step never amplifies) and the coupling of z with the
    body and wheel velocities (:func:`_w_solve`); it is the identity for the other, non-stiff
    states, where the scheme reduces to Heun's second-order method.  ROS2 keeps
    order two for any W, so the approximation costs no accuracy order while making the
    z-equation L-stable.  A step that would move z by more than DZ_LIMIT*z_max, or where
    d z'/d z > 0 with h*jzz > SPLIT_LIMIT, is split into equal sub-steps (road interpolated
    linearly), never silently accepted (:func:`n_split`).

    Parameters
    ----------
    s : ndarray (7,)
        State, advanced in place from t to t + h.
    zr0, zr1 : float
        Road elevation at t and t + h [m].
    v : float
        Commanded voltage held over the step [V].
    h : float
        Step [s].
    vp, dp : ndarray
        Packed parameters.
    k1, k2, tmp : ndarray (7,)
        Work arrays.

    Returns
    -------
    int
        Number of sub-steps used (1 when not split).
    """
    return ros2_select(s, zr0, zr1, v, h, vp, dp, k1, k2, tmp)


def _ros2_body(s, zr0, zr1, v, h, vp, dp, k1, k2, tmp):
    """The body of :func:`ros2_step`, compiled through :func:`ros2_select`."""
    # One loop for the plain and the split step, with the right-hand side once at its top:
    # the inlined right-hand side is compiled twice (here and in the second stage), not
    # three or four times (compile time of the cold start).  The sub-step count m follows
    # from the derivative of the first pass (the same state and road as an unsplit step).
    m = 1
    hs = h
    q = 0
    while q < m:
        za = zr0 if q == 0 else zr0 + (zr1 - zr0) * (q / m)
        _, jzz, cz, fz = vehicle_rhs(s, za, v, vp, dp, k1)
        if q == 0:
            m = n_split(h, jzz, k1[Z], vp[DZ_LIM]) if vp[MR] != 0.0 else 1
            hs = h if m == 1 else h / m
        zb = zr1 if m == 1 else zr0 + (zr1 - zr0) * ((q + 1) / m)
        _ros2_vehicle_from_k1(s, jzz, cz, fz, zb, v, hs, vp, dp, k1, k2, tmp)
        if m < MAX_SPLIT:
            # Back onto |z| <= z_max (clip_z).  Not on a capped step: there z moves by many
            # z_max per sub-step, the velocities were updated with that movement (the W
            # coupling), and cutting z alone would leave them inconsistent.
            s[Z] = clip_z(s[Z], vp[ZMAX])
        q += 1
    return m


def ros2_select(s, zr0, zr1, v, h, vp, dp, k1, k2, tmp):  # pragma: no cover - typing stub
    """:func:`ros2_step` for compiled callers, without its wrapper call (compiled code
    only): the step compiled with the error model of the damper's layout (below)."""
    raise NotImplementedError("compiled code only: call ros2_step")


# The step with numpy's error model (a division by zero gives inf/NaN, which the divergence
# checks catch, instead of raising): without the zero tests and their exception exits numba
# prunes the reference counting of the four array arguments, an atomic increment and
# decrement each per call; the step runs 26 % faster, the closed loop 15 % (measured).  For
# a spencer-vh damper (a DamperVh tuple) the step keeps Python's error model: compiled with
# numpy's, the vh closed loop gave other last bits cold than loaded from numba's cache
# (tests/models/test_vh_cold_cached.py), which the DamperDp code does not.
@overload(ros2_select, jit_options={"fastmath": FASTMATH, "error_model": "numpy"})
def _ros2_select_dp(s, zr0, zr1, v, h, vp, dp, k1, k2, tmp):
    if not (isinstance(dp, types.UniTuple) and dp.count == N_DP_VH):
        return _ros2_body
    return None


@overload(ros2_select, jit_options={"fastmath": FASTMATH})
def _ros2_select_vh(s, zr0, zr1, v, h, vp, dp, k1, k2, tmp):
    if isinstance(dp, types.UniTuple) and dp.count == N_DP_VH:
        return _ros2_body
    return None


@numba.njit(cache=True, fastmath=FASTMATH)
def _damper_ros2(st, x0_, xd0, x1, xd1, v, h, dp, yd, zd, ud, jzz):
    g = _GAMMA_ROS2
    y, z, u = st[0], st[1], st[2]
    if jzz > 0.0:
        jzz = 0.0
    wz = 1.0 / (1.0 - g * h * jzz)
    wu = 1.0 / (1.0 + g * h * driver_rate(u, v, dp))
    a1 = yd
    b1 = zd * wz
    c1_ = ud * wu
    yd2, zd2, ud2, _, _, _, _ = spencer_rates(x1, xd1, y + h * a1, z + h * b1, u + h * c1_, v, dp)
    a2 = yd2 - 2.0 * a1
    b2 = (zd2 - 2.0 * b1) * wz
    c2 = (ud2 - 2.0 * c1_) * wu
    st[0] = y + h * (1.5 * a1 + 0.5 * a2)
    st[1] = clip_z(z + h * (1.5 * b1 + 0.5 * b2), z_bound(dp))
    st[2] = u + h * (1.5 * c1_ + 0.5 * c2)


@numba.njit(cache=True, fastmath=FASTMATH)
def damper_ros2_step(st, x0_, xd0, x1, xd1, v, h, dp):
    """One ROS2 step of the damper alone under prescribed motion (see :func:`ros2_step`).

    ``st`` = [y, z, u] is advanced in place; x0_, xd0 / x1, xd1 are the piston
    displacement [m] and velocity [m/s] at t and t + h.  Returns the number of sub-steps.
    """
    yd, zd, ud, _, jzz, _, _ = spencer_rates(x0_, xd0, st[0], st[1], st[2], v, dp)
    m = n_split(h, jzz, zd, z_move_limit(dp))
    if m == 1:
        _damper_ros2(st, x0_, xd0, x1, xd1, v, h, dp, yd, zd, ud, jzz)
        return 1
    hs = h / m
    for q in range(m):
        a = q / m
        b = (q + 1) / m
        xa = x0_ + a * (x1 - x0_)
        va = xd0 + a * (xd1 - xd0)
        yd, zd, ud, _, jq, _, _ = spencer_rates(xa, va, st[0], st[1], st[2], v, dp)
        _damper_ros2(
            st, xa, va, x0_ + b * (x1 - x0_), xd0 + b * (xd1 - xd0), v, hs, dp, yd, zd, ud, jq
        )
    return m


@numba.njit(cache=True, fastmath=FASTMATH)
def damper_force(x, xd, y, z, u, dp):
    """Force c1*y' + k1*(x - x0) [N] at one instant, without the fluid inertia m_e*x''."""
    yd, _, _, c1yd, _, _, _ = spencer_rates(x, xd, y, z, u, u, dp)
    return c1yd + dp[K1] * (x - dp[X0])


@numba.njit(cache=True, fastmath=FASTMATH)
def advance_inputs(a, lead, out):
    """``out[i] = a(t_i + lead)``: samples read ``lead`` sample intervals later [-].

    Linear interpolation between samples; past the end the last sample is held.  Used to
    align a record whose measured motion lags its measured force (``sensor_delay``).
    """
    m = a.shape[0]
    k = int(np.floor(lead))
    f = lead - k
    for i in range(m):
        j = i + k
        if j >= m - 1:
            out[i] = a[m - 1]
        elif j < 0:
            out[i] = a[0]
        else:
            out[i] = a[j] + f * (a[j + 1] - a[j])


@numba.njit(cache=True, fastmath=FASTMATH)
def simulate_damper_kernel(x, xd, xdd, v, n_sub, h, dp, st, force):
    """Drive the damper with sampled motion; linear interpolation inside each sample.

    The one forward model of the damper bench, the identification and the validation.

    Parameters
    ----------
    x, xd, xdd, v : ndarray (m,)
        Displacement [m], velocity [m/s], acceleration [m/s^2] (read only where
        m_e > 0) and commanded voltage [V] at the samples (voltage held over each
        sample interval).
    n_sub : int
        Integration steps per sample interval.
    h : float
        Integration step [s] (sample interval / n_sub).
    dp : ndarray
        Packed damper parameters.
    st : ndarray (3,)
        Initial [y, z, u], advanced in place.
    force : ndarray (m,)
        Output force at the samples [N].

    Returns
    -------
    int
        Index of the first sample with a non-finite state, or -1.  ``st`` has room for a
        fourth entry: when given, the number of steps that hit :data:`MAX_SPLIT` is added.
    """
    m = x.shape[0]
    me = dp[M_E]
    capped = 0
    for i in range(m):
        force[i] = damper_force(x[i], xd[i], st[0], st[1], st[2], dp)
        if me != 0.0:
            force[i] += me * xdd[i]
        if not (np.isfinite(force[i]) and np.isfinite(st[1])):
            return i
        if i == m - 1:
            break
        for k in range(n_sub):
            a = k / n_sub
            b = (k + 1) / n_sub
            xa = x[i] + a * (x[i + 1] - x[i])
            xb = x[i] + b * (x[i + 1] - x[i])
            va = xd[i] + a * (xd[i + 1] - xd[i])
            vb = xd[i] + b * (xd[i + 1] - xd[i])
            if damper_ros2_step(st, xa, va, xb, vb, v[i], h, dp) >= MAX_SPLIT:
                capped += 1
    if st.shape[0] > 3:
        st[3] += capped
    return -1
