"""Batches of independent closed-loop runs in one compiled call (seed sweeps, grids).

All runs of a batch share the duration, control rate and integration step; vehicles,
dampers, roads, seeds and built-in controllers may differ.  Runs are distributed over
threads with numba's ``prange`` (``jobs`` threads), so a batch scales across local cores
without process start-up or pickling; large studies go through the same function per
worker (for example one batch per Dask task).

The runs of one controller kind go through one compiled call: the closed loop is compiled
per kind (:mod:`semiactive.control.dispatch`), so a mixed batch makes one call per kind.
Within a call, each run's parameter and state vectors are padded with zeros to the longest;
every controller reads its vectors from the front (named layouts), so padding is inert.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numba
import numpy as np

from semiactive.base.clock import tick_seconds
from semiactive.base.errors import ConfigError, SimulationDiverged
from semiactive.control.kinds import Kind
from semiactive.models.kernels import dp_row
from semiactive.simulation import kernels as K
from semiactive.simulation.assembly import RunPlan, plan, prepare
from semiactive.simulation.config import SimulationConfig
from semiactive.simulation.plant import STATE_NAMES
from semiactive.simulation.result import SimulationResult


@numba.njit(cache=True, parallel=True)
def _batch_kernel(s, vp, dp, road, n_ctrl, n_sub, h, v_max, kind, fp, ip, cstate, out, log_out,
                  lat, lim, status, ideal, sfp, sst, srng, efp, est,
                  counts, dp_like):  # fmt: skip
    # kind is one scalar for the call (runs grouped by kind): the loop compiles per kind.
    # dp_like is one damper of the group (grouped by layout too): a DamperVh tuple makes the
    # rows tuples of its length, which compiles the vh model (semiactive.models.kernels);
    # None (the passive car) compiles the loop without the MR damper, as a single run does.
    for r in numba.prange(s.shape[0]):
        status[r] = K.closed_loop(
            s[r], vp[r], dp_row(dp, r, dp_like), road[r], n_ctrl, n_sub, h, v_max[r], kind,
            fp[r], ip[r],
            cstate[r], out[r], log_out[r], lat[r], lim[r], ideal[r], sfp[r],
            sst[r], srng[r], efp[r], est[r], counts[r],
        )  # fmt: skip


def _pad(arrays: list[np.ndarray], dtype) -> np.ndarray:
    width = max(1, max(a.size for a in arrays))
    out = np.zeros((len(arrays), width), dtype=dtype)
    for i, a in enumerate(arrays):
        out[i, : a.size] = a
    return out


def simulate_batch(
    configs: list[SimulationConfig | RunPlan], *, jobs: int | None = None, sensors: Any = None
) -> list[SimulationResult]:
    """Run many configurations in one compiled, multi-threaded call.

    Parameters
    ----------
    configs : list of SimulationConfig or RunPlan
        Runs (configurations, or plans a caller has made already with
        :func:`semiactive.simulation.assembly.plan`); they must share ``duration`` and
        ``control_rate``, and use built-in (compiled) controllers.  The batch integrates
        with the smallest step any run needs.
    jobs : int, optional
        Threads (default: numba's default, all cores).
    sensors : str or SensorSet, optional
        Sensor set for every run, replacing each configuration's ``sensors``.

    Returns
    -------
    list of SimulationResult
        In the order of ``configs``.
    """
    if not configs:
        return []
    if sensors is not None:
        if any(isinstance(c, RunPlan) for c in configs):
            raise ConfigError("sensors", "with plans", "None (a RunPlan has its sensing)")
        configs = [c.model_copy(update={"sensors": sensors}) for c in configs]  # checked at resolve
    c0 = configs[0].config if isinstance(configs[0], RunPlan) else configs[0]
    plans = []
    for i, c in enumerate(configs):
        p = c if isinstance(c, RunPlan) else None
        c = p.config if p is not None else c
        if (c.duration, c.control_rate) != (c0.duration, c0.control_rate):
            raise ConfigError(f"configs[{i}]", "duration/control_rate", "the same as configs[0]")
        p = p if p is not None else plan(c)
        if not p.compiled:
            raise ConfigError(
                f"configs[{i}].controller", p.controller.name, "a built-in (compiled) controller"
            )
        plans.append(p)
    period = plans[0].period
    n_ctrl = plans[0].n_ctrl
    # One step for the batch: the smallest any run needs.
    h, n_sub = min(((p.h, p.n_sub) for p in plans), key=lambda x: x[0])
    plans = [p.with_step(h, n_sub) for p in plans]
    n_threads = max(1, int(jobs) if jobs is not None else numba.config.NUMBA_NUM_THREADS)
    # Road synthesis (FFTs, which release the GIL) dominates short runs: spread it on threads.
    with ThreadPoolExecutor(max_workers=n_threads) as pool:
        roads = list(pool.map(lambda p: p.road_samples(), plans))
    runs = [prepare(p, road_samples=zr) for p, zr in zip(plans, roads, strict=True)]
    setups = [(r.plant, r.controller, r.road) for r in runs]
    sensing = [r.sensing for r in runs]
    fps, ips, sts = zip(*(r.controller_arrays for r in runs), strict=True)
    logs = [len(r.controller.log_names) for r in runs]
    n = len(configs)
    s = np.stack([r.state for r in runs])
    sense = [r.sensing_arrays for r in runs]
    ideal, sfp, sst, srng, efp, est = (np.stack(a) for a in zip(*sense, strict=True))
    ideal = ideal.astype(np.int64)
    vp = np.stack([p.vp for p, _, _ in setups])
    dps = [p.dp for p, _, _ in setups]  # arrays, or DamperVh tuples (grouped apart below)
    # One damper of each run in the form the loop compiles for (Plant.loop_dp): None for the
    # passive car (no MR damper code, as in single runs: the same bits), a DamperVh tuple.
    likes = [p.loop_dp for p, _, _ in setups]
    v_max = np.array([p.v_max for p, _, _ in setups])
    lim = np.stack([r.limits for r in runs])
    counts = np.zeros((len(configs), K.RunCount.size), dtype=np.int64)
    fp, ip, cst = (
        _pad(list(fps), np.float64),
        _pad(list(ips), np.int64),
        _pad(list(sts), np.float64),
    )
    groups: dict[tuple[int, str], list[int]] = {}
    for i, (_, c, _) in enumerate(setups):
        layout = "none" if likes[i] is None else "vh" if isinstance(likes[i], tuple) else "dp"
        groups.setdefault((int(c.kind), layout), []).append(i)
    # out[r] is (n_ctrl, N_OUT) with contiguous columns, as in single runs: results are views.
    out = np.zeros((n, K.N_OUT, n_ctrl)).transpose(0, 2, 1)
    log_out = np.zeros((n, n_ctrl, max(logs)))
    lat = np.zeros((n, n_ctrl), dtype=np.int64)
    status = np.zeros(n, dtype=np.int64)
    old = numba.get_num_threads()
    if jobs is not None:
        numba.set_num_threads(max(1, min(int(jobs), numba.config.NUMBA_NUM_THREADS)))
    try:
        wall0 = time.perf_counter()
        for (kind_id, _layout), idx in groups.items():
            g = np.array(idx)
            # Fancy indexing copies; the group's results are written back below.
            sg, og, lg, tg, stg = s[g], out[g], log_out[g], lat[g], status[g]
            sstg, cg = sst[g], counts[g]
            dpg = np.array([dps[i] for i in idx], float)
            _batch_kernel(
                sg, vp[g], dpg, np.stack([roads[i] for i in idx]), n_ctrl, n_sub, h, v_max[g],
                Kind(kind_id),  # a member: the loop compiles for this kind only
                fp[g], ip[g], cst[g], og, lg, tg, lim[g], stg, ideal[g],
                sfp[g], sstg, srng[g], efp[g], est[g], cg, likes[idx[0]],
            )  # fmt: skip
            s[g], out[g], log_out[g], lat[g], status[g], sst[g] = sg, og, lg, tg, stg, sstg
            counts[g] = cg
        wall = time.perf_counter() - wall0
    finally:
        numba.set_num_threads(old)
    tick = tick_seconds()
    for i in range(n):
        if status[i] != K.STATUS_OK:
            raise SimulationDiverged(
                (status[i] + 1) * period, dict(zip(STATE_NAMES, s[i].tolist(), strict=True)),
                hint=f"run {i} of the batch",
            )  # fmt: skip

    def assemble(i: int) -> SimulationResult:
        (plant, ctrl, road), c = setups[i], runs[i].config
        return SimulationResult.from_run(
            config=c, plant=plant, controller=ctrl, road=road, out=out[i],
            log_out=log_out[i, :, : len(ctrl.log_names)], latency_s=lat[i] * tick, step=h,
            n_sub=n_sub, stride=runs[i].stride, wall_time=wall / n, sensing=sensing[i],
            capped_steps=int(counts[i, K.RunCount.capped_steps]),
        )  # fmt: skip

    with ThreadPoolExecutor(max_workers=n_threads) as pool:
        return list(pool.map(assemble, range(n)))
