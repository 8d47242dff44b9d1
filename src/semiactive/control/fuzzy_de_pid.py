"""Fuzzy-DE-PID: online differential evolution on top of the fuzzy PID gains (paper II.B).

At every control step (or every ``every`` steps):

1. a damper-state observer advances the controller's internal damper model with the measured
   suspension travel and the previous command (y and z of Spencer's model are not
   measurable);
2. the fuzzy system schedules gains g_f = (kp, ki, kd) from (e, de) as in Fuzzy-PID;
3. DE/rand/1/bin (population 30, F = 0.1, CR = 0.9 by default, the paper's Table 1) starts
   from g_f plus random perturbations and minimises the IAE of the body displacement over a
   prediction horizon, obtained by rolling out the controller's *internal model* (quarter
   car + Spencer damper + this PID law with the candidate gains held) from the current
   state estimate;
4. DE stops at the first generation holding a candidate whose IAE is below that of g_f and
   applies it; after ``max_gen`` generations or the per-step time ``budget`` it falls back
   to g_f (the fuzzy gains are always computed first, so a late DE never leaves the loop
   without a safe output).  Compiled code cannot be pre-empted: the budget is checked before
   every objective evaluation, so a step overruns it by at most one rollout.

Internal model: its vehicle and damper parameters are separate from the plant's
(``model_vehicle``, ``model_damper``; default the plant's), so model mismatch can be studied.
The road over the horizon is held at its last measured value by default;
``preview=True`` gives the true future road (simulation only).  The rollout integrates with
ROS2 at ``model_dt`` (default 1 ms, one step per 1 kHz control period: four times coarser
than the plant's accuracy rule, which is what makes 30 rollouts fit in a fraction of a
millisecond; the W matrix of the integrator keeps the stiff hysteresis and the damper's
pre-yield mode L-stable at that step, and the kernel still sub-steps where z moves fast.
Its prediction error against the plant over the horizon is reported by ``semiactive bench``).

Default horizon: 50 ms (50 control steps).  A gain change acts on the body through the
damper force, whose effect on displacement grows like t^2, and the clipped-optimal law is
bang-bang, so over short horizons most candidates produce the very same voltage sequence:
with 20 ms the objective was flat around the fuzzy gains in about half of the steps (DE
improved 47 % of steps on the 4 cm, 2 Hz sine), with 50 ms in 96 %.  50 ms stays short
against the body period (~0.9 s) and keeps the held-road assumption tolerable (a 2 Hz road
turns by 36 degrees of phase); ``preview=true`` removes that assumption in simulation.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from semiactive.control import measurements as M
from semiactive.control.base import ControlContext
from semiactive.control.de import de_minimize
from semiactive.control.fuzzy_pid import FuzzyPID, fuzzy_gains
from semiactive.control.pid import (
    N_PID_STATE,
    P_DIRECT,
    P_DT,
    P_FGAIN,
    P_ILIM,
    P_TF,
    P_VMAX,
    filtered_derivative,
    force_to_voltage,
    pid_apply,
)
from semiactive.control.rng import rng_seed
from semiactive.errors import ConfigError, check_positive, check_range
from semiactive.models.damper import SpencerDamper
from semiactive.models.kernels import (
    DZ_LIM,
    N_DP,
    N_STATE,
    N_VP,
    VS,
    VU,
    ZS,
    U,
    Z,
    _ros2_vehicle_from_k1,
    damper_ros2_step,
    n_split,
    pack_vehicle,
    ros2_step,
    vehicle_rhs,
)
from semiactive.models.kernels import ETA as ETA_
from semiactive.models.vehicle import QuarterCar
from semiactive.simulation.clock import tick_seconds, ticks

# ---- rollout data block (float64), a slice of the controller state -----------------------
D_S0 = 0  # 7: initial state estimate
D_ZR = 7  # held road [m]
D_T0 = 8  # current time [s] (preview index)
D_DE0 = 9  # current filtered de [m/s]
D_PID = 10  # 4: PID state at the start
D_VP = 14  # N_VP: model vehicle (pack_vehicle)
D_DP = D_VP + N_VP  # N_DP: model damper
D_DT = D_DP + N_DP  # control period [s]
D_H = D_DT + 1  # model step [s]
D_NH = D_DT + 2  # horizon [control steps]
D_MSUB = D_DT + 3  # model steps per control step
D_TF, D_ILIM, D_FGAIN, D_VMAX, D_DIRECT = range(D_DT + 4, D_DT + 9)
D_PREV = D_DT + 9  # preview flag
D_RDT = D_DT + 10  # preview road grid step [s]
D_RLEN = D_DT + 11  # preview road length
D_OBJ = D_DT + 12  # objective: 0 IAE of body displacement (paper), 1 of body acceleration
SCR = D_DT + 13  # scratch: s, k1, k2, tmp (7 each), pid state (4)
D_ROAD = SCR + 4 * N_STATE + N_PID_STATE  # preview road samples start here
N_DATA_FIXED = D_ROAD


@numba.njit(cache=True, inline="always")
def _road_at(data, t):
    if data[D_PREV] == 0.0:
        return data[D_ZR]
    n = int(data[D_RLEN])
    pos = t / data[D_RDT]
    i = int(pos)
    if i >= n - 1:
        return data[D_ROAD + n - 1]
    a = pos - i
    return (1.0 - a) * data[D_ROAD + i] + a * data[D_ROAD + i + 1]


@numba.njit(cache=True)
def rollout_iae(x, data):
    """IAE over the horizon with gains x = (kp, ki, kd).

    The objective is the integral of |body displacement| [m s] (the paper's) or, with
    ``objective=acc``, of |body acceleration| [m/s].  Rolls out the internal model from the
    state in ``data`` (see the D_* layout) under the PID + force-to-voltage law with the
    candidate gains held.
    """
    s = data[SCR : SCR + N_STATE]
    k1 = data[SCR + N_STATE : SCR + 2 * N_STATE]
    k2 = data[SCR + 2 * N_STATE : SCR + 3 * N_STATE]
    tmp = data[SCR + 3 * N_STATE : SCR + 4 * N_STATE]
    pst = data[SCR + 4 * N_STATE : SCR + 4 * N_STATE + N_PID_STATE]
    for i in range(N_STATE):
        s[i] = data[D_S0 + i]
    for i in range(N_PID_STATE):
        pst[i] = data[D_PID + i]
    vp = data[D_VP : D_VP + N_VP]
    dp = data[D_DP : D_DP + N_DP]
    dt = data[D_DT]
    h = data[D_H]
    nh = int(data[D_NH])
    msub = int(data[D_MSUB])
    t0 = data[D_T0]
    kp, ki, kd = x[0], x[1], x[2]
    on_acc = data[D_OBJ] != 0.0
    iae = 0.0
    for n in range(nh):
        t = t0 + n * dt
        zr = _road_at(data, t)
        # One right-hand side serves the measurement and the first ROS2 stage: only u' depends
        # on the voltage, which is patched in once the law has chosen it.
        force, jzz, cz, fz = vehicle_rhs(s, zr, 0.0, vp, dp, k1)
        e = -s[ZS]
        if n == 0:
            de = data[D_DE0]
        else:
            de = filtered_derivative(e, pst, data[D_TF], dt)
        fd = pid_apply(kp, ki, kd, e, de, pst, s[VS] - s[VU], data[D_ILIM], dt)
        v = force_to_voltage(fd, force, data[D_VMAX], data[D_FGAIN], data[D_DIRECT])
        k1[U] = -dp[ETA_] * (s[U] - v)
        if on_acc:
            iae += abs(k1[VS]) * dt  # body acceleration at the start of the interval
        if msub == 1 and n_split(h, jzz, k1[Z], vp[DZ_LIM]) == 1:
            _ros2_vehicle_from_k1(s, jzz, cz, fz, _road_at(data, t + h), v, h, vp, dp, k1, k2, tmp)
        else:
            for k in range(msub):
                za = _road_at(data, t + k * h)
                zb = _road_at(data, t + (k + 1) * h)
                ros2_step(s, za, zb, v, h, vp, dp, k1, k2, tmp)
        if not on_acc:
            iae += abs(s[ZS]) * dt
    if not np.isfinite(iae):
        return np.inf
    return iae


# ---- controller state layout ------------------------------------------------------------
C_PID = 0  # 4
C_EST = 4  # 3: damper observer y, z, u
C_XPREV, C_XDPREV, C_VPREV, C_INIT = 7, 8, 9, 10
C_DELTA = 11  # 3: last DE correction of the gains
C_COUNT = 14
C_RNG = 15  # 4 (uint64 view)
C_OUTX = 19  # 3
C_LO = 22  # 3
C_HI = 25  # 3
C_GF = 28  # 3 fuzzy gains of this step
C_WORK = 31  # work_fit (pop) then work_pop (pop*3) then the data block

# ---- float block of the DE options (at fp offset stored in ip) ---------------------------
E_F, E_CR, E_SPREAD, E_BUDGET, E_TICK, E_HOBS = range(6)
N_E = 6
# ip tail (last N_IT entries): [e_off, pop, max_gen, every, work_off, data_off]
N_IT = 6

LOG_NAMES = ("kp", "ki", "kd", "de_improved", "de_generations", "de_evaluations", "de_fallback")


@numba.njit(cache=True)
def fuzzy_de_pid_step(fp, ip, state, meas, log):
    """Fuzzy-DE-PID step (see module docstring); returns voltage [V]."""
    t_start = ticks()
    n_ip = ip.shape[0]
    e_off = ip[n_ip - 6]
    pop = ip[n_ip - 5]
    max_gen = ip[n_ip - 4]
    every = ip[n_ip - 3]
    w_off = ip[n_ip - 2]
    d_off = ip[n_ip - 1]
    dt = fp[P_DT]
    data = state[d_off:]
    dp = data[D_DP : D_DP + N_DP]
    x = meas[M.TRAVEL]
    xd = meas[M.TRAVEL_VEL]
    est = state[C_EST : C_EST + 3]
    # 1. damper observer (internal model driven by the measured travel)
    if state[C_INIT] == 0.0:
        state[C_INIT] = 1.0
        est[0] = x  # static equilibrium: y = x (deviation coordinates)
        est[1] = 0.0
        est[2] = meas[M.U_EFF] if np.isfinite(meas[M.U_EFF]) else 0.0
    else:
        nsub = int(data[D_MSUB])
        h = dt / nsub
        x0 = state[C_XPREV]
        v0 = state[C_XDPREV]
        for k in range(nsub):
            a = k / nsub
            b = (k + 1) / nsub
            damper_ros2_step(est, x0 + a * (x - x0), v0 + a * (xd - v0), x0 + b * (x - x0),
                             v0 + b * (xd - v0), state[C_VPREV], h, dp)  # fmt: skip
    # 2. fuzzy gains
    pid = state[C_PID : C_PID + N_PID_STATE]
    e = -meas[M.ZS]
    de = filtered_derivative(e, pid, fp[P_TF], dt)
    gf = state[C_GF : C_GF + 3]
    fis_out = np.empty(3)
    fuzzy_gains(fp, ip, e, de, fis_out, gf)
    lo = state[C_LO : C_LO + 3]
    hi = state[C_HI : C_HI + 3]
    gains = np.empty(3)
    improved = 0.0
    n_gen = 0
    n_eval = 0
    fallback = 0.0
    count = int(state[C_COUNT])
    state[C_COUNT] = count + 1
    if count % every == 0:
        for i in range(4):
            data[D_S0 + i] = meas[M.ZS + i]
        data[D_S0 + 4] = est[0]
        data[D_S0 + 5] = est[1]
        data[D_S0 + 6] = est[2]
        zr = meas[M.ROAD]
        data[D_ZR] = zr if np.isfinite(zr) else 0.0
        data[D_T0] = meas[M.T]
        data[D_DE0] = de
        for i in range(N_PID_STATE):
            data[D_PID + i] = pid[i]
        f_ref = rollout_iae(gf, data)
        n_eval = 1
        spent = (ticks() - t_start) * fp[e_off + E_TICK]
        remaining = fp[e_off + E_BUDGET] - spent
        if remaining > 0.0:
            work_fit = state[w_off : w_off + pop]
            work_pop = state[w_off + pop : w_off + 4 * pop].reshape((pop, 3))
            out_x = state[C_OUTX : C_OUTX + 3]
            rng = state[C_RNG : C_RNG + 4].view(np.uint64)
            n_gen, ne, imp, f_best, status = de_minimize(
                rollout_iae, data, gf, f_ref, lo, hi, pop, fp[e_off + E_F], fp[e_off + E_CR],
                max_gen, fp[e_off + E_SPREAD], rng, work_pop, work_fit, out_x, 0, remaining, 0.0,
            )  # fmt: skip
            n_eval += ne
            if imp:
                improved = 1.0
                for g in range(3):
                    gains[g] = out_x[g]
                    state[C_DELTA + g] = out_x[g] - gf[g]
            else:
                fallback = 1.0
        else:
            fallback = 1.0
        if improved == 0.0:
            for g in range(3):
                gains[g] = gf[g]
                state[C_DELTA + g] = 0.0
    else:
        for g in range(3):
            gains[g] = min(max(gf[g] + state[C_DELTA + g], lo[g]), hi[g])
    fd = pid_apply(gains[0], gains[1], gains[2], e, de, pid, meas[M.TRAVEL_VEL], fp[P_ILIM], dt)
    v = force_to_voltage(fd, meas[M.FORCE], fp[P_VMAX], fp[P_FGAIN], fp[P_DIRECT])
    v = min(max(v, 0.0), fp[P_VMAX])
    state[C_XPREV] = x
    state[C_XDPREV] = xd
    state[C_VPREV] = v
    log[0] = gains[0]
    log[1] = gains[1]
    log[2] = gains[2]
    log[3] = improved
    log[4] = n_gen
    log[5] = n_eval
    log[6] = fallback
    return v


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
        Time budget of one control step [s] (default 80 % of the control period).
    spread : float
        Initial population perturbation, fraction of each gain range [-].
    preview : bool
        Give the internal model the true future road (simulation only).
    model_vehicle, model_damper : preset name, TOML path or object, optional
        Internal-model parameters (default: the plant's).
    objective : {"iae", "acc"}
        What DE minimises over the horizon: the IAE of the body displacement (the paper's)
        or the integral of |body acceleration| (a comfort-aligned extension).
    **fuzzy_kwargs
        Options of :class:`~semiactive.control.fuzzy_pid.FuzzyPID`.
    """

    name = "fuzzy-de-pid"
    kind = 7
    log_names = LOG_NAMES
    log_units = {"kp": "N/m", "ki": "N/(m s)", "kd": "N s/m", "de_improved": "-",
                 "de_generations": "-", "de_evaluations": "-", "de_fallback": "-"}  # fmt: skip

    def __init__(self, *, pop: int = 30, F: float = 0.1, CR: float = 0.9, max_gen: int = 5,
                 every: int = 1, horizon: float = 0.05, model_dt: float = 1e-3,
                 budget: float | None = None, spread: float = 0.1, preview: bool = False,
                 model_vehicle: Any = None, model_damper: Any = None, objective: str = "iae",
                 **fuzzy_kwargs: Any) -> None:  # fmt: skip
        super().__init__(**fuzzy_kwargs)
        if objective not in ("iae", "acc"):
            raise ConfigError(
                "controller.objective",
                objective,
                "iae (body displacement, the paper's) or acc (body acceleration)",
            )
        self.objective = objective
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

    def pack(self, ctx: ControlContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if ctx.damper is None:
            raise ConfigError(
                "controller", self.name, "a controller for the MR damper (not passive)"
            )
        if self.preview and ctx.road_preview is None:
            raise ConfigError("controller.preview", True, "false (no road preview on this system)")
        fp_fz, ip_fz = self._fp_ip(ctx)
        veh = self.model_vehicle or ctx.vehicle
        dmp = self.model_damper or ctx.damper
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
        budget = self.budget if self.budget is not None else 0.8 * ctx.period
        e_off = fp_fz.size
        efp = np.zeros(N_E)
        efp[[E_F, E_CR, E_SPREAD, E_BUDGET, E_TICK, E_HOBS]] = [
            self.F,
            self.CR,
            self.spread,
            budget,
            tick_seconds(),
            h,
        ]
        fp = np.concatenate([fp_fz, efp])
        road = ctx.road_preview if self.preview else np.zeros(0)
        pop = self.pop
        w_off = C_WORK
        d_off = C_WORK + 4 * pop
        state = np.zeros(d_off + N_DATA_FIXED + road.size)
        data = state[d_off:]
        data[D_VP : D_VP + N_VP] = pack_vehicle(
            veh.ms, veh.mu, veh.ks, veh.kt, 0.0, True, dmp.packed()
        )
        data[D_DP : D_DP + N_DP] = dmp.packed()
        data[D_DT], data[D_H], data[D_NH], data[D_MSUB] = ctx.period, h, nh, msub
        data[D_TF], data[D_ILIM], data[D_FGAIN], data[D_VMAX], data[D_DIRECT] = (
            fp_fz[P_TF], fp_fz[P_ILIM], fp_fz[P_FGAIN], fp_fz[P_VMAX], fp_fz[P_DIRECT])  # fmt: skip
        data[D_PREV] = 1.0 if self.preview else 0.0
        data[D_OBJ] = 1.0 if self.objective == "acc" else 0.0
        data[D_RDT] = ctx.road_dt
        data[D_RLEN] = road.size
        data[D_ROAD : D_ROAD + road.size] = road
        lo = [self.ranges[k][0] for k in ("kp", "ki", "kd")]
        hi = [self.ranges[k][1] for k in ("kp", "ki", "kd")]
        state[C_LO : C_LO + 3] = lo
        state[C_HI : C_HI + 3] = hi
        rng_seed(state[C_RNG : C_RNG + 4].view(np.uint64), int(ctx.seed))
        tail = np.array([e_off, pop, self.max_gen, self.every, w_off, d_off], dtype=np.int64)
        assert tail.size == N_IT
        return fp, np.concatenate([ip_fz, tail]), state

    def config(self) -> dict[str, Any]:
        d = super().config()
        d.update(type=self.name, pop=self.pop, F=self.F, CR=self.CR, max_gen=self.max_gen,
                 every=self.every, horizon=self.horizon, model_dt=self.model_dt,
                 budget=self.budget, spread=self.spread, preview=self.preview,
                 objective=self.objective,
                 model_vehicle=self.model_vehicle.to_dict() if self.model_vehicle else "plant",
                 model_damper=self.model_damper.to_dict() if self.model_damper else "plant")  # fmt: skip
        return d

    def summary(self, columns: dict[str, np.ndarray]) -> dict[str, Any]:
        """The ``de`` figures of a run: steps, improved/fallback fractions, means per step."""
        ran = columns["de_evaluations"] > 0
        n = int(np.count_nonzero(ran))
        if n == 0:
            return {"de": {"steps": 0}}
        return {
            "de": {
                "steps": n,
                "improved_fraction": float(np.mean(columns["de_improved"][ran])),
                "generations_mean": float(np.mean(columns["de_generations"][ran])),
                "fallback_fraction": float(np.mean(columns["de_fallback"][ran])),
                "evaluations_mean": float(np.mean(columns["de_evaluations"][ran])),
            }
        }
