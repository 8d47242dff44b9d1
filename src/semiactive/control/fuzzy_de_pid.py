"""Fuzzy-DE-PID: online differential evolution on top of the fuzzy PID gains (paper II.B).

At every control step (or every ``every`` steps):

1. a damper-state observer advances the controller's internal damper model with the measured
   suspension travel and the previous command (y and z of Spencer's model are not
   measurable); where the sensor set measures the damper force (a load cell: the
   measurement vector's measured-force slot :data:`FORCE_SLOT` is finite; NaN means "not
   measured", and the loop then runs open loop) the observer then corrects z
   so that the model's force moves a fraction ``obs_gain`` of the way to the measured one
   (the force is linear in z at fixed y, so ``obs_gain=1`` matches it exactly, smaller
   values average sensor noise; 0 runs the observer open loop).  A measured effective
   voltage (``voltage_eff``, the command feedback) replaces the modelled one likewise;
2. the fuzzy system schedules gains g_f = (kp, ki, kd) from (e, de) as in Fuzzy-PID;
3. DE/rand/1/bin (population 30, F = 0.1, CR = 0.9 by default, the paper's Table 1) starts
   from g_f plus random perturbations and minimises the IAE of the body displacement over a
   prediction horizon, obtained by rolling out the controller's *internal model* (quarter
   car + Spencer damper + parallel damping + this PID law with the candidate gains held)
   from the current state estimate;
4. each step ends with one of four outcomes, logged as ``de_status`` and counted in the
   run's ``de`` metrics:

   * ``improved`` -- a generation held a candidate whose objective is below that of g_f:
     it is applied (the paper's early stop);
   * ``max_gen`` -- no improvement within ``max_gen`` generations: g_f is applied;
   * ``flat`` -- the population's objective values are all equal (the ``tol = 0`` exit of
     :func:`~semiactive.base.de.de_minimize`): the clipped-optimal law is bang-bang, so
     near g_f many gains give the very same voltage sequence and DE cannot improve; g_f is
     applied;
   * ``timed_out`` -- only with the opt-in ``budget``: the wall-clock budget ran out;
     g_f (or the best candidate so far, if it improves) is applied.

Reproducibility: by default the search stops on generation and evaluation counts only and
never reads a clock, so voltages follow from the configuration and the seed, bit for bit,
whatever the machine's load.  ``budget=SECONDS`` adds a wall-clock limit for rigs, where a
late voltage is worse than a weaker one; the results then depend on the machine.  Compiled
code cannot be pre-empted: the budget is checked before every objective evaluation, so a
step overruns it by at most one rollout.  ``semiactive bench`` (``de_need``) measures how
long the search needs without a budget.

Internal model: its vehicle, damper and parallel damping are separate from the plant's
(``model_vehicle``, ``model_damper``, ``model_parallel_damping``; default the plant's), so
model mismatch can be studied.
The road over the horizon is held at its last measured value by default;
``preview=True`` gives the true future road (simulation only).  The rollout integrates with
ROS2 at ``model_dt`` (default 1 ms, one step per 1 kHz control period: four times coarser
than the plant's accuracy rule, which is what makes 30 rollouts fit in a fraction of a
millisecond; the W matrix of the integrator keeps the stiff hysteresis and the damper's
pre-yield mode L-stable at that step, and the kernel still sub-steps where z moves fast.
Its prediction error over the horizon, from the controller's own estimate, with and without
the force correction, is reported by ``semiactive bench`` (``de_prediction``)).

Default horizon: 50 ms (50 control steps).  A gain change acts on the body through the
damper force, whose effect on displacement grows like t^2, and the clipped-optimal law is
bang-bang, so over short horizons most candidates produce the very same voltage sequence:
with 20 ms the objective was flat around the fuzzy gains in about half of the steps (DE
improved 47 % of steps on the 4 cm, 2 Hz sine), with 50 ms in 96 %.  50 ms stays short
against the body period (~0.9 s) and keeps the held-road assumption tolerable (a 2 Hz road
turns by 36 degrees of phase); ``preview=true`` removes that assumption in simulation.

Packed vectors (named layouts, :mod:`semiactive.base.layout`): ``fp`` is :data:`DeFp` (the
fuzzy block, then the DE options) followed by the flattened fuzzy system; ``ip`` is
:data:`DeIp` followed by the fuzzy system's ints; ``state`` is :data:`DeState`, the DE work
arrays, then the rollout data block :data:`RolloutData` (and the preview road after it).
Every field is read from the front.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numba import types
from numba.extending import overload
from numba.np.unsafe.ndarray import to_fixed_tuple

from semiactive.base.clock import tick_seconds, ticks
from semiactive.base.de import STOP_MAX_GEN, STOP_MAX_TIME, STOP_TARGET, STOP_TOL, de_minimize
from semiactive.base.errors import ConfigError, check_positive, check_range
from semiactive.base.layout import layout, pack, unpack
from semiactive.base.rng import rng_seed
from semiactive.control import measurements as M
from semiactive.control.base import ControlContext
from semiactive.control.fuzzy_pid import FuzzyFp, FuzzyIp, FuzzyPID, fuzzy_gains
from semiactive.control.kinds import Kind
from semiactive.control.model_based import N_WK, wk_advance
from semiactive.control.pid import (
    PidFp,
    PidState,
    filtered_derivative,
    force_to_voltage,
    pid_apply,
    pid_voltage,
)
from semiactive.models.damper import SpencerDamper
from semiactive.models.kernels import (
    DZ_LIM,
    K1,
    KT,
    N_DP,
    N_DP_VH,
    N_STATE,
    N_VP,
    VS,
    VU,
    ZMAX,
    ZS,
    ZU,
    U,
    Y,
    Z,
    _ros2_vehicle_from_k1,
    clip_z,
    damper_ros2_step,
    n_split,
    pack_vehicle,
    ros2_select,
    spencer_rates,
    vehicle_rhs,
)
from semiactive.models.kernels import ETA as ETA_
from semiactive.models.vehicle import QuarterCar

# Slot of the *measured* damper force (a load cell; NaN without one).  Where the measurement
# layout has a separate load-cell slot (``FORCE_MEAS``, sensor sets of issue 8) that is the
# one; a force slot that carries a model prediction must not correct the model.
FORCE_SLOT = getattr(M, "FORCE_MEAS", M.FORCE)

RolloutData = layout(
    "RolloutData",
    s0=N_STATE, zr=1, t0=1, de0=1, pid=PidState.size, vp=N_VP, dp=N_DP_VH, dt=1, h=1, nh=1,
    msub=1, tf=1, i_limit=1, f_gain=1, v_max=1, direct=1, preview=1, road_dt=1, road_len=1,
    objective=1, scr_s=N_STATE, scr_k1=N_STATE, scr_k2=N_STATE, scr_tmp=N_STATE,
    scr_pid=PidState.size, vh=1, wk0=N_WK, wk_a=N_WK * N_WK, wk_b=N_WK, wk_c=N_WK, wk_d=1,
    q_travel=1, q_tyre=1, scr_wk=N_WK, scr_wk2=N_WK,
)  # fmt: skip
"""The rollout's data block (the ``data`` of the DE objective): start state [SI], held road
[m], time [s], filtered de [m/s], PID state, model vehicle and damper (a DamperDp, zero-padded,
or a DamperVh; ``vh`` 1 records which, the compiled step is chosen by the controller's kind),
control period and
model step [s], horizon [control steps], model steps per control step, the PID law's
parameters, preview flag, road grid step [s] and length, objective (:data:`OBJECTIVES`), then
scratch; then the ISO 2631 Wk filter of the ``wk`` and ``weighted`` objectives: its state at
the start of the horizon (the measured body acceleration filtered up to the previous step),
its matrices (``xw' = Aw xw + Bw a``, ``a_w = Cw xw + Dw a`` at the control rate,
:func:`semiactive.control.lq.wk_state_space`), the travel and tyre-load weights
[(m/s^2)^2/m^2, (m/s^2)^2/N^2] and scratch.  The preview road follows it."""

#: DE objectives over the horizon: code in the data block, what is integrated [unit].
OBJECTIVES = {
    "iae": (0, "|body displacement| [m s] (the paper's)"),
    "acc": (1, "|body acceleration| [m/s]"),
    "wk": (2, "squared ISO 2631 Wk-weighted body acceleration [m^2/s^3] (the metric's weighting)"),
    "weighted": (3, "a_w^2 + q_travel*travel^2 + q_tyre*(dynamic tyre load)^2, the clipped-lq "
                    "cost without its force term"),
}  # fmt: skip

DeState = layout(
    "DeState",
    pid=PidState.size, est=3, x_prev=1, xd_prev=1, v_prev=1, init=1, delta=3, count=1,
    rng=4, out_x=3, lo=3, hi=3, gf=3,
)  # fmt: skip
"""Controller state: PID state, damper observer (y [m], z [m], u [V]), previous travel [m],
travel rate [m/s] and command [V], initialised flag, last DE correction of the gains, step
count, xoshiro256** state (4 uint64 words), DE result, gain bounds, fuzzy gains.  The DE
work arrays (``pop`` objective values, then ``pop*3`` population) follow at
``DeIp.work``, the rollout data block at ``DeIp.data``."""

DeFp = layout(
    "DeFp", fuzzy=FuzzyFp.size, F=1, CR=1, spread=1, budget=1, tick=1, obs_gain=1, z_max=1,
    c_par=1,
)  # fmt: skip
"""Float parameters: the fuzzy block, DE scale factor and crossover rate [-], initial
spread [-], wall-clock budget [s] (0: none), tick length [s], observer gain [-], z bound of
the model damper [m], model parallel damping [N s/m].  The fuzzy system follows."""

DeIp = layout("DeIp", fuzzy=FuzzyIp.size, pop=1, max_gen=1, every=1, work=1, data=1)
"""Int parameters: the fuzzy block, population, generation cap, DE period [steps], offsets
of the DE work arrays and of the rollout data block in the state.  The fuzzy ints follow."""

assert FuzzyFp.pid == 0 and DeFp.fuzzy == 0 and DeIp.fuzzy == 0  # fields read from the front

# Outcome codes of ``de_status`` (-1: DE did not run this step, see ``every``).
OUTCOMES = {"improved": STOP_TARGET, "max_gen": STOP_MAX_GEN, "flat": STOP_TOL,
            "timed_out": STOP_MAX_TIME}  # fmt: skip


@numba.njit(cache=True, error_model="numpy", inline="always")
def _road_at(data, t):
    if data[RolloutData.preview] == 0.0:
        return data[RolloutData.zr]
    n = int(data[RolloutData.road_len])
    pos = t / data[RolloutData.road_dt]
    i = int(pos)
    r0 = RolloutData.size
    if i >= n - 1:
        return data[r0 + n - 1]
    a = pos - i
    return (1.0 - a) * data[r0 + i] + a * data[r0 + i + 1]


@numba.njit(cache=True, error_model="numpy")
def rollout_iae(x, data):
    """IAE over the horizon with gains x = (kp, ki, kd).

    The objective is the integral of |body displacement| [m s] (the paper's) or, with
    ``objective=acc``, of |body acceleration| [m/s].  Rolls out the internal model from the
    state in ``data`` (layout :data:`RolloutData`) under the PID + force-to-voltage law with
    the candidate gains held.  The model damper is a DamperDp; :func:`rollout_iae_vh` is the
    same for a ``spencer-vh`` model damper (the kernels compile the vh code for a tuple of
    the DamperVh length, :mod:`semiactive.models.kernels`).
    """
    D = RolloutData
    return _rollout_iae(x, data, to_fixed_tuple(data[D.dp : D.dp + N_DP], N_DP))


@numba.njit(cache=True, error_model="numpy")
def rollout_iae_vh(x, data):
    """:func:`rollout_iae` with a ``spencer-vh`` model damper (a DamperVh in ``data``)."""
    D = RolloutData
    return _rollout_iae(x, data, to_fixed_tuple(data[D.dp : D.dp + N_DP_VH], N_DP_VH))


@numba.njit(cache=True, error_model="numpy", inline="always")
def _rollout_iae(x, data, dp):
    # Inlined (numba IR): rollout_iae compiles to the code it had as one function.
    D = RolloutData
    s = data[D.scr_s : D.scr_s + N_STATE]
    k1 = data[D.scr_k1 : D.scr_k1 + N_STATE]
    k2 = data[D.scr_k2 : D.scr_k2 + N_STATE]
    tmp = data[D.scr_tmp : D.scr_tmp + N_STATE]
    pst = data[D.scr_pid : D.scr_pid + PidState.size]
    for i in range(N_STATE):
        s[i] = data[D.s0 + i]
    for i in range(PidState.size):
        pst[i] = data[D.pid + i]
    # Parameters as tuples (values, not memory): the compiler then knows they cannot change
    # while the scratch rows of ``data`` are written, hoists every model option's test out of
    # the loop and keeps the parameters in registers (3x faster than reading the array).
    vp = to_fixed_tuple(data[D.vp : D.vp + N_VP], N_VP)
    dt = data[D.dt]
    h = data[D.h]
    nh = int(data[D.nh])
    msub = int(data[D.msub])
    t0 = data[D.t0]
    kp, ki, kd = x[0], x[1], x[2]
    obj = data[D.objective]
    on_acc = obj == 1.0
    on_wk = obj >= 2.0  # wk or weighted: the ISO-weighted acceleration
    on_iae = obj == 0.0
    q_travel = data[D.q_travel] if obj == 3.0 else 0.0
    q_tyre = data[D.q_tyre] if obj == 3.0 else 0.0
    xw = data[D.scr_wk : D.scr_wk + N_WK]
    if on_wk:
        for i in range(N_WK):
            xw[i] = data[D.wk0 + i]
    iae = 0.0
    for n in range(nh):
        t = t0 + n * dt
        zr = _road_at(data, t)
        # One right-hand side serves the measurement and the first ROS2 stage: only u' depends
        # on the voltage, which is patched in once the law has chosen it.
        force, jzz, cz, fz = vehicle_rhs(s, zr, 0.0, vp, dp, k1)
        e = -s[ZS]
        if n == 0:
            de = data[D.de0]
        else:
            de = filtered_derivative(e, pst, data[D.tf], dt)
        fd = pid_apply(kp, ki, kd, e, de, pst, s[VS] - s[VU], data[D.i_limit], dt)
        v = force_to_voltage(fd, force, data[D.v_max], data[D.f_gain], data[D.direct])
        k1[U] = -dp[ETA_] * (s[U] - v)
        if on_acc:
            iae += abs(k1[VS]) * dt  # body acceleration at the start of the interval
        elif on_wk:
            a = k1[VS]
            aw = data[D.wk_d] * a
            for i in range(N_WK):
                aw += data[D.wk_c + i] * xw[i]
            tyre = vp[KT] * (s[ZU] - zr)
            trav = s[ZS] - s[ZU]
            iae += (aw * aw + q_travel * trav * trav + q_tyre * tyre * tyre) * dt
            wk_advance(xw, a, data, D.wk_a, D.wk_b, data[D.scr_wk2 : D.scr_wk2 + N_WK])
        if msub == 1 and n_split(h, jzz, k1[Z], vp[DZ_LIM]) == 1:
            _ros2_vehicle_from_k1(s, jzz, cz, fz, _road_at(data, t + h), v, h, vp, dp, k1, k2, tmp)
            s[Z] = clip_z(s[Z], vp[ZMAX])  # as ros2_step does after an unsplit step
        else:
            for k in range(msub):
                za = _road_at(data, t + k * h)
                zb = _road_at(data, t + (k + 1) * h)
                ros2_select(s, za, zb, v, h, vp, dp, k1, k2, tmp)
        if on_iae:
            iae += abs(s[ZS]) * dt
    if not np.isfinite(iae):
        return np.inf
    return iae


@numba.njit(cache=True, error_model="numpy")
def observer_force(est, x, xd, dp, c_par):
    """Damper force the observer's model predicts, c_par*x' + c1*y' + k1*x [N], and dF/dz.

    Same convention as the measured ``damper_force`` (dynamic force, preload balanced,
    parallel damping included).
    """
    _, _, _, c1yd, _, _, dfdz = spencer_rates(x, xd, est[0], est[1], est[2], est[2], dp)
    return c_par * xd + c1yd + dp[K1] * x, dfdz


@numba.njit(cache=True, error_model="numpy", inline="always")
def travel(meas):
    """Suspension travel [m]: the travel sensor, else the difference of the displacements."""
    x = meas[M.TRAVEL]
    return x if np.isfinite(x) else meas[M.ZS] - meas[M.ZU]


@numba.njit(cache=True, error_model="numpy")
def observer_update(est, state, meas, fp, data, dt):
    """Advance the damper observer ``est`` = (y, z, u) to this step; correct with measurements.

    Prediction: the internal damper model driven by the measured travel (linear between
    control steps) under the previous command.  Correction (where measured): u from the
    effective-voltage feedback, then z from the damper force (see the module docstring).
    The model damper is a DamperDp; :func:`observer_update_vh` for a ``spencer-vh`` one.
    """
    D = RolloutData
    _observer_update(est, state, meas, fp, data, dt, data[D.dp : D.dp + N_DP])


@numba.njit(cache=True, error_model="numpy")
def observer_update_vh(est, state, meas, fp, data, dt):
    """:func:`observer_update` with a ``spencer-vh`` model damper (a DamperVh tuple)."""
    D = RolloutData
    dpt = to_fixed_tuple(data[D.dp : D.dp + N_DP_VH], N_DP_VH)
    _observer_update(est, state, meas, fp, data, dt, dpt)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _observer_update(est, state, meas, fp, data, dt, dp):
    # Inlined (numba IR), as _rollout_iae.
    x = travel(meas)
    xd = meas[M.TRAVEL_VEL]
    if state[DeState.init] == 0.0:
        state[DeState.init] = 1.0
        est[0] = x  # static equilibrium: y = x (deviation coordinates)
        est[1] = 0.0
        est[2] = 0.0
    else:
        nsub = int(data[RolloutData.msub])
        h = dt / nsub
        x0 = state[DeState.x_prev]
        v0 = state[DeState.xd_prev]
        for k in range(nsub):
            a = k / nsub
            b = (k + 1) / nsub
            damper_ros2_step(est, x0 + a * (x - x0), v0 + a * (xd - v0), x0 + b * (x - x0),
                             v0 + b * (xd - v0), state[DeState.v_prev], h, dp)  # fmt: skip
    if np.isfinite(meas[M.U_EFF]):
        est[2] = meas[M.U_EFF]
    gain = fp[DeFp.obs_gain]
    f_meas = meas[FORCE_SLOT]
    if gain > 0.0 and np.isfinite(f_meas):
        f_pred, dfdz = observer_force(est, x, xd, dp, fp[DeFp.c_par])
        if dfdz > 0.0:
            zm = fp[DeFp.z_max]
            z = est[1] + gain * (f_meas - f_pred) / dfdz
            est[1] = min(max(z, -zm), zm)


@numba.njit(cache=True, error_model="numpy")
def fuzzy_de_pid_step(fp, ip, state, meas, log):
    """Fuzzy-DE-PID step (see module docstring); returns voltage [V].

    Logs kp, ki, kd, de_improved, de_generations, de_evaluations, de_fallback, de_status.
    The internal model's damper is a DamperDp (kind ``FUZZY_DE_PID``).
    """
    return _fuzzy_de_pid(fp, ip, state, meas, log, 0)


@numba.njit(cache=True, error_model="numpy")
def fuzzy_de_pid_vh_step(fp, ip, state, meas, log):
    """:func:`fuzzy_de_pid_step` with a ``spencer-vh`` model damper (kind
    ``FUZZY_DE_PID_VH``, chosen by :meth:`FuzzyDEPID.setup`): the vh code is compiled
    only for a run whose model damper has it."""
    return _fuzzy_de_pid(fp, ip, state, meas, log, 1)


def _fuzzy_de_pid(fp, ip, state, meas, log, vh):
    """Typing stub of :func:`_fuzzy_de_pid_overload` (compiled code only)."""
    raise NotImplementedError  # pragma: no cover


@overload(_fuzzy_de_pid, prefer_literal=True)
def _fuzzy_de_pid_overload(fp, ip, state, meas, log, vh):
    # The literal vh flag picks the rollout and the observer of the model damper's layout
    # (closures over module-level dispatchers, like the kinds dispatcher: cacheable; a
    # function passed as an argument made the step uncacheable, measured).
    if not isinstance(vh, types.IntegerLiteral):
        raise TypeError("_fuzzy_de_pid: vh must be a literal 0 or 1")
    if vh.literal_value:
        return _step_impl(rollout_iae_vh, observer_update_vh)
    return _step_impl(rollout_iae, observer_update)


def _step_impl(rollout, observe):
    def impl(fp, ip, state, meas, log, vh):
        budget = fp[DeFp.budget]
        timed = budget > 0.0
        t_start = ticks() if timed else 0  # the default never reads a clock
        pop = ip[DeIp.pop]
        max_gen = ip[DeIp.max_gen]
        every = ip[DeIp.every]
        w_off = ip[DeIp.work]
        d_off = ip[DeIp.data]
        dt = fp[PidFp.dt]
        data = state[d_off:]
        est = state[DeState.est : DeState.est + 3]
        # 1. damper observer (internal model driven by the measured travel)
        observe(est, state, meas, fp, data, dt)
        # 2. fuzzy gains
        pid = state[DeState.pid : DeState.pid + PidState.size]
        e = -meas[M.ZS]
        de = filtered_derivative(e, pid, fp[PidFp.tf], dt)
        gf = state[DeState.gf : DeState.gf + 3]
        fis_out = np.empty(ip[FuzzyIp.n_out])
        fuzzy_gains(fp, ip, e, de, fis_out, gf)
        lo = state[DeState.lo : DeState.lo + 3]
        hi = state[DeState.hi : DeState.hi + 3]
        delta = state[DeState.delta : DeState.delta + 3]
        gains = np.empty(3)
        improved = 0.0
        n_gen = 0
        n_eval = 0
        fallback = 0.0
        status = -1
        count = int(state[DeState.count])
        state[DeState.count] = count + 1
        if count % every == 0:
            D = RolloutData
            data[D.s0 + ZS] = meas[M.ZS]
            data[D.s0 + ZU] = meas[M.ZU]
            data[D.s0 + VS] = meas[M.VS]
            data[D.s0 + VU] = meas[M.VU]
            data[D.s0 + Y] = est[0]  # the observer's (y, z, u): est is laid out in state order
            data[D.s0 + Z] = est[1]
            data[D.s0 + U] = est[2]
            zr = meas[M.ROAD]
            data[D.zr] = zr if np.isfinite(zr) else 0.0
            data[D.t0] = meas[M.T]
            data[D.de0] = de
            for i in range(PidState.size):
                data[D.pid + i] = pid[i]
            f_ref = rollout(gf, data)
            n_eval = 1
            remaining = 0.0  # 0: no wall-clock budget in de_minimize
            if timed:
                remaining = budget - (ticks() - t_start) * fp[DeFp.tick]
            if timed and remaining <= 0.0:
                status = STOP_MAX_TIME
                fallback = 1.0
            else:
                work_fit = state[w_off : w_off + pop]
                work_pop = state[w_off + pop : w_off + 4 * pop].reshape((pop, 3))
                out_x = state[DeState.out_x : DeState.out_x + 3]
                rng = state[DeState.rng : DeState.rng + 4].view(np.uint64)
                n_gen, ne, imp, f_best, status = de_minimize(
                    rollout, data, gf, f_ref, lo, hi, pop, fp[DeFp.F], fp[DeFp.CR], max_gen,
                    fp[DeFp.spread], rng, work_pop, work_fit, out_x, 0, remaining, 0.0,
                )  # fmt: skip
                n_eval += ne
                if imp:
                    improved = 1.0
                    status = STOP_TARGET  # a budget stop that still improved counts as improved
                    for g in range(3):
                        gains[g] = out_x[g]
                        delta[g] = out_x[g] - gf[g]
                else:
                    fallback = 1.0
            if improved == 0.0:
                for g in range(3):
                    gains[g] = gf[g]
                    delta[g] = 0.0
        else:
            for g in range(3):
                gains[g] = min(max(gf[g] + delta[g], lo[g]), hi[g])
        fd = pid_apply(gains[0], gains[1], gains[2], e, de, pid, meas[M.TRAVEL_VEL],
                       fp[PidFp.i_limit], dt)  # fmt: skip
        v = pid_voltage(fp, fd, meas)
        v = min(max(v, 0.0), fp[PidFp.v_max])
        state[DeState.x_prev] = travel(meas)
        state[DeState.xd_prev] = meas[M.TRAVEL_VEL]
        state[DeState.v_prev] = v
        if data[RolloutData.objective] >= 2.0:
            # the running Wk filter of the measured body acceleration: the next horizon's start
            a = meas[M.AS]
            if np.isfinite(a):
                wk_advance(data[RolloutData.wk0 : RolloutData.wk0 + N_WK], a, data,
                           RolloutData.wk_a, RolloutData.wk_b,
                           data[RolloutData.scr_wk2 : RolloutData.scr_wk2 + N_WK])  # fmt: skip
        log[0] = gains[0]
        log[1] = gains[1]
        log[2] = gains[2]
        log[3] = improved
        log[4] = n_gen
        log[5] = n_eval
        log[6] = fallback
        log[7] = status
        return v

    return impl


LOG_NAMES = ("kp", "ki", "kd", "de_improved", "de_generations", "de_evaluations", "de_fallback",
             "de_status")  # fmt: skip


class FuzzyDEPID(FuzzyPID):
    """The paper's Fuzzy-DE-PID controller (see module docstring).

    Parameters
    ----------
    pop : int
        DE population size [-] (paper: 30).
    F : float
        DE scale factor [-] (paper: 0.1).
    CR : float
        DE crossover rate [-] (paper: 0.9).
    max_gen : int
        Generation cap per step before falling back to the fuzzy gains [-].
    every : int
        Run DE every ``every`` control steps; in between the last DE correction of the
        gains is added to the fuzzy gains [-].
    horizon : float
        Prediction horizon [s] (rounded to control steps).
    model_dt : float
        Integration step of the internal model [s].
    budget : float, optional
        Wall-clock budget of one control step [s] (opt-in, for rigs).  Default None: no
        clock is read and results depend on configuration and seed only.
    spread : float
        Initial population perturbation, fraction of each gain range [-].
    preview : bool
        Give the internal model the true future road (simulation only).
    model_vehicle, model_damper : preset name, TOML path or object, optional
        Internal-model parameters (default: the plant's).
    model_parallel_damping : float, optional
        Parallel viscous damping of the internal model [N s/m] (default: the plant's).
    obs_gain : float
        Fraction of the damper-force residual the observer corrects per step, in [0, 1]
        [-] (0: open-loop observer; used only where the damper force is measured).
    objective : {"iae", "acc", "wk", "weighted"}
        What DE minimises over the horizon (:data:`OBJECTIVES`): the IAE of the body
        displacement (the paper's), the integral of |body acceleration|, the integral of the
        squared ISO 2631 Wk-weighted body acceleration (the comfort metric's own weighting,
        filtered from the measured acceleration up to the horizon's start), or that plus
        ``q_travel`` times the squared travel and ``q_tyre`` times the squared dynamic tyre
        load (the ``clipped-lq`` cost, comfort, travel and road holding).
    q_travel : float
        Travel weight of ``objective=weighted`` [(m/s^2)^2/m^2], >= 0 (default 1e4, the
        ``clipped-lq`` default).
    q_tyre : float
        Tyre-load weight of ``objective=weighted`` [(m/s^2)^2/N^2], >= 0 (default 0).
    **fuzzy_kwargs
        Options of :class:`~semiactive.control.fuzzy_pid.FuzzyPID`.
    """

    name = "fuzzy-de-pid"
    kind = Kind.FUZZY_DE_PID
    log_names = LOG_NAMES
    log_units = {"kp": "N/m", "ki": "N/(m s)", "kd": "N s/m", "de_improved": "-",
                 "de_generations": "-", "de_evaluations": "-", "de_fallback": "-",
                 "de_status": "-"}  # fmt: skip

    def __init__(self, *, pop: int = 30, F: float = 0.1, CR: float = 0.9, max_gen: int = 5,
                 every: int = 1, horizon: float = 0.05, model_dt: float = 1e-3,
                 budget: float | None = None, spread: float = 0.1, preview: bool = False,
                 model_vehicle: Any = None, model_damper: Any = None,
                 model_parallel_damping: float | None = None, obs_gain: float = 0.5,
                 objective: str = "iae", q_travel: float = 1e4, q_tyre: float = 0.0,
                 **fuzzy_kwargs: Any) -> None:  # fmt: skip
        super().__init__(**fuzzy_kwargs)
        if objective not in OBJECTIVES:
            raise ConfigError(
                "controller.objective", objective,
                "iae (body displacement, the paper's), acc (body acceleration), wk "
                "(ISO-weighted acceleration) or weighted (wk, travel and tyre load)",
            )  # fmt: skip
        self.objective = objective
        self.q_travel = check_positive("controller.q_travel", q_travel, "(m/s^2)^2/m^2",
                                       allow_zero=True)  # fmt: skip
        self.q_tyre = check_positive("controller.q_tyre", q_tyre, "(m/s^2)^2/N^2",
                                     allow_zero=True)  # fmt: skip
        if int(pop) != pop or pop < 4:
            raise ConfigError("controller.pop", pop, "an integer >= 4")
        if int(max_gen) != max_gen or max_gen < 1:
            raise ConfigError("controller.max_gen", max_gen, "an integer >= 1")
        if int(every) != every or every < 1:
            raise ConfigError("controller.every", every, "an integer >= 1")
        self.pop, self.max_gen, self.every = int(pop), int(max_gen), int(every)
        self.F = check_range("controller.F", F, 1e-6, 2.0, "-")
        self.CR = check_range("controller.CR", CR, 0.0, 1.0, "-")
        self.horizon = check_positive("controller.horizon", horizon, "s")
        self.model_dt = check_positive("controller.model_dt", model_dt, "s")
        self.budget = None if budget is None else check_positive("controller.budget", budget, "s")
        self.spread = check_range("controller.spread", spread, 0.0, 1.0, "-")
        self.preview = bool(preview)
        self.model_vehicle = None if model_vehicle is None else QuarterCar.resolve(model_vehicle)
        self.model_damper = None if model_damper is None else SpencerDamper.resolve(model_damper)
        self.model_parallel_damping = (
            None
            if model_parallel_damping is None
            else check_positive("controller.model_parallel_damping", model_parallel_damping,
                                "N s/m", allow_zero=True)
        )  # fmt: skip
        self.obs_gain = check_range("controller.obs_gain", obs_gain, 0.0, 1.0, "-")

    def setup(self, ctx: ControlContext) -> None:
        """Bind to a run; the kind follows the internal model's damper: ``FUZZY_DE_PID_VH``
        for a ``spencer-vh`` one (its compiled step runs the vh code), else ``FUZZY_DE_PID``."""
        super().setup(ctx)
        dmp = self.model_damper or ctx.damper
        vh = dmp is not None and dmp.voltage_dependent_shape
        kind = Kind.FUZZY_DE_PID_VH if vh else Kind.FUZZY_DE_PID
        if kind is not self.kind:
            self.kind = kind
            self._step_fn = None

    def pack(self, ctx: ControlContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if ctx.damper is None:
            raise ConfigError(
                "controller", self.name, "a controller for the MR damper (not passive)"
            )
        if self.preview and ctx.road_preview is None:
            raise ConfigError(
                "controller.preview", True,
                "false: the preview is the true road ahead, given only with sensors = ideal "
                "(an upper bound) and never on a rig",
            )  # fmt: skip
        veh = self.model_vehicle or ctx.vehicle
        dmp = self.model_damper or ctx.damper
        c_par = (
            ctx.parallel_damping
            if self.model_parallel_damping is None
            else self.model_parallel_damping
        )
        nh = max(1, int(round(self.horizon / ctx.period)))
        if self.model_dt > ctx.period * (1 + 1e-9):
            raise ConfigError(
                "controller.model_dt", self.model_dt, f"<= control period {ctx.period:g} [s]"
            )
        msub = max(1, int(np.ceil(ctx.period / self.model_dt - 1e-9)))
        h = ctx.period / msub
        h_stable = 0.5 / np.sqrt((veh.ks + veh.kt) / veh.mu)  # explicit wheel mode
        if h > h_stable:
            raise ConfigError(
                "controller.model_dt",
                self.model_dt,
                f"<= {h_stable:.3g} [s] (stability of the internal model)",
            )
        pop = self.pop
        w_off = DeState.size
        d_off = w_off + 4 * pop
        fp_de = pack(DeFp, fuzzy=np.zeros(FuzzyFp.size), F=self.F, CR=self.CR,
                     spread=self.spread, budget=0.0 if self.budget is None else self.budget,
                     tick=tick_seconds() if self.budget is not None else 0.0,
                     obs_gain=self.obs_gain, z_max=dmp.z_max, c_par=c_par)  # fmt: skip
        ip_de = pack(DeIp, np.int64, fuzzy=np.zeros(FuzzyIp.size), pop=pop,
                     max_gen=self.max_gen, every=self.every, work=w_off, data=d_off)  # fmt: skip
        # The DE fields follow the fuzzy block (DeFp.fuzzy/DeIp.fuzzy are that block).
        fp, ip = self._fp_ip(ctx, fp_de[FuzzyFp.size :], ip_de[FuzzyIp.size :])
        road = ctx.road_preview if self.preview else np.zeros(0)
        fz = unpack(PidFp, fp)
        # The metric's digital Wk filter at the control rate (used by wk and weighted only);
        # imported here: control.lq loads scipy.signal, which the paper's objectives never need.
        from semiactive.control.lq import wk_state_space

        aw, bw, cw, dw = wk_state_space(1.0 / ctx.period)
        data = pack(
            RolloutData,
            s0=np.zeros(N_STATE), zr=0.0, t0=0.0, de0=0.0, pid=np.zeros(PidState.size),
            vp=pack_vehicle(veh.ms, veh.mu, veh.ks, veh.kt, c_par, True, dmp.packed()),
            dp=np.pad(dmp.packed(), (0, N_DP_VH - dmp.packed().size)),
            vh=1.0 if dmp.voltage_dependent_shape else 0.0, dt=ctx.period, h=h, nh=nh,
            msub=msub, tf=fz["tf"],
            i_limit=fz["i_limit"], f_gain=fz["f_gain"], v_max=fz["v_max"], direct=fz["direct"],
            preview=1.0 if self.preview else 0.0, road_dt=ctx.road_dt, road_len=road.size,
            objective=float(OBJECTIVES[self.objective][0]), scr_s=np.zeros(N_STATE),
            scr_k1=np.zeros(N_STATE), scr_k2=np.zeros(N_STATE), scr_tmp=np.zeros(N_STATE),
            scr_pid=np.zeros(PidState.size), wk0=np.zeros(N_WK), wk_a=aw.ravel(), wk_b=bw,
            wk_c=cw, wk_d=dw, q_travel=self.q_travel, q_tyre=self.q_tyre,
            scr_wk=np.zeros(N_WK), scr_wk2=np.zeros(N_WK),
        )  # fmt: skip
        state = np.zeros(d_off + RolloutData.size + road.size)
        state[d_off : d_off + RolloutData.size] = data
        state[d_off + RolloutData.size :] = road
        lo = [self.ranges[k][0] for k in ("kp", "ki", "kd")]
        hi = [self.ranges[k][1] for k in ("kp", "ki", "kd")]
        state[DeState.lo : DeState.lo + 3] = lo
        state[DeState.hi : DeState.hi + 3] = hi
        rng_seed(state[DeState.rng : DeState.rng + 4].view(np.uint64), int(ctx.seed))
        return fp, ip, state

    def rollout_data(self, state: np.ndarray) -> np.ndarray:
        """View of the rollout data block (:data:`RolloutData`) in a packed ``state``."""
        return state[DeState.size + 4 * self.pop :]

    @staticmethod
    def set_rollout_start(data: np.ndarray, *, s0: Any, road: float, t0: float, de0: float,
                          pid_state: Any) -> None:  # fmt: skip
        """Write the start of a rollout into ``data`` (state [SI], held road [m], time [s],
        filtered de [m/s], PID state), as the step does before it runs DE."""
        D = RolloutData
        data[D.s0 : D.s0 + N_STATE] = s0
        data[D.zr], data[D.t0], data[D.de0] = road, t0, de0
        data[D.pid : D.pid + PidState.size] = pid_state

    def config(self) -> dict[str, Any]:
        d = super().config()
        d.update(type=self.name, pop=self.pop, F=self.F, CR=self.CR, max_gen=self.max_gen,
                 every=self.every, horizon=self.horizon, model_dt=self.model_dt,
                 budget=self.budget, spread=self.spread, preview=self.preview,
                 objective=self.objective, q_travel=self.q_travel, q_tyre=self.q_tyre,
                 obs_gain=self.obs_gain,
                 model_vehicle=self.model_vehicle.to_dict() if self.model_vehicle else "plant",
                 model_damper=self.model_damper.to_dict() if self.model_damper else "plant",
                 model_parallel_damping=("plant" if self.model_parallel_damping is None
                                         else self.model_parallel_damping))  # fmt: skip
        return d

    def summary(self, columns: dict[str, np.ndarray]) -> dict[str, Any]:
        """The ``de`` figures of a run: steps, outcome counts and fractions, means per step.

        Outcomes (module docstring): ``n_improved``, ``n_max_gen``, ``n_flat``,
        ``n_timed_out`` (they sum to ``steps``); ``fallback_fraction`` is the share of
        steps that applied the fuzzy gains (every outcome but ``improved``).
        """
        ran = columns["de_evaluations"] > 0
        n = int(np.count_nonzero(ran))
        if n == 0:
            return {"de": {"steps": 0}}
        status = columns["de_status"][ran]
        counts = {f"n_{k}": int(np.count_nonzero(status == code)) for k, code in OUTCOMES.items()}
        return {
            "de": {
                "steps": n,
                **counts,
                "improved_fraction": float(np.mean(columns["de_improved"][ran])),
                "generations_mean": float(np.mean(columns["de_generations"][ran])),
                "fallback_fraction": float(np.mean(columns["de_fallback"][ran])),
                "evaluations_mean": float(np.mean(columns["de_evaluations"][ran])),
            }
        }
