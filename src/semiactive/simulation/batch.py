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
from semiactive.control.base import CompiledController, ControlContext
from semiactive.control.kinds import Kind
from semiactive.models.kernels import dp_row
from semiactive.roads.profiles import elevation_on_grid
from semiactive.simulation import kernels as K
from semiactive.simulation.config import SimulationConfig
from semiactive.simulation.integrators import choose_step
from semiactive.simulation.plant import (
    STATE_NAMES,
    equilibrium_state,
    resolve,
    resolve_sensing,
)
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
    configs: list[SimulationConfig], *, jobs: int | None = None, sensors: Any = None
) -> list[SimulationResult]:
    """Run many configurations in one compiled, multi-threaded call.

    Parameters
    ----------
    configs : list of SimulationConfig
        Runs; they must share ``duration``, ``control_rate`` and the integration step, and
        use built-in (compiled) controllers.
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
        configs = [c.model_copy(update={"sensors": sensors}) for c in configs]  # checked at resolve
    c0 = configs[0]
    setups, sensing = [], []
    for i, c in enumerate(configs):
        if (c.duration, c.control_rate) != (c0.duration, c0.control_rate):
            raise ConfigError(f"configs[{i}]", "duration/control_rate", "the same as configs[0]")
        plant, ctrl, road = resolve(c)
        if not isinstance(ctrl, CompiledController):
            raise ConfigError(
                f"configs[{i}].controller", ctrl.name, "a built-in (compiled) controller"
            )
        setups.append((plant, ctrl, road))
        sensing.append(resolve_sensing(c, plant, ctrl))
    period = 1.0 / c0.control_rate
    n_ctrl = int(round(c0.duration * c0.control_rate))
    steps = [
        choose_step(period, p.vehicle, p.damper, c.dt)
        for (p, _, _), c in zip(setups, configs, strict=True)
    ]
    # One step for the batch: the smallest any run needs.
    h, n_sub = min(steps, key=lambda x: x[0])
    n_threads = max(1, int(jobs) if jobs is not None else numba.config.NUMBA_NUM_THREADS)
    # Road synthesis (FFTs, which release the GIL) dominates short runs: spread it on threads.
    with ThreadPoolExecutor(max_workers=n_threads) as pool:
        roads = list(pool.map(lambda sc: elevation_on_grid(sc[0][2], n_ctrl * n_sub + 1, h,
                                                           seed=sc[1].seed),
                              zip(setups, configs, strict=True)))  # fmt: skip
    fps, ips, sts, logs = [], [], [], []
    for (plant, ctrl, _road), c, zr in zip(setups, configs, roads, strict=True):
        ctrl.setup(ControlContext(plant.vehicle, plant.damper, period, plant.v_max, c.seed, zr, h,
                                  parallel_damping=plant.parallel_damping))  # fmt: skip
        ctrl.reset(c.seed)
        fp, ip, st = ctrl.packed_arrays()
        fps.append(fp)
        ips.append(ip)
        sts.append(st)
        logs.append(len(ctrl.log_names))
    n = len(configs)
    s = np.stack([equilibrium_state(zr[0]) for zr in roads])
    sense = [sn.arrays(c.seed) for sn, c in zip(sensing, configs, strict=True)]
    ideal, sfp, sst, srng, efp, est = (np.stack(a) for a in zip(*sense, strict=True))
    ideal = ideal.astype(np.int64)
    vp = np.stack([p.vp for p, _, _ in setups])
    dps = [p.dp for p, _, _ in setups]  # arrays, or DamperVh tuples (grouped apart below)
    # One damper of each run in the form the loop compiles for (Plant.loop_dp): None for the
    # passive car (no MR damper code, as in single runs: the same bits), a DamperVh tuple.
    likes = [p.loop_dp for p, _, _ in setups]
    v_max = np.array([p.v_max for p, _, _ in setups])
    lim = np.stack([p.limits(zr) for (p, _, _), zr in zip(setups, roads, strict=True)])
    counts = np.zeros((len(configs), K.RunCount.size), dtype=np.int64)
    fp, ip, cst = _pad(fps, np.float64), _pad(ips, np.int64), _pad(sts, np.float64)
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
        (plant, ctrl, road), c = setups[i], configs[i]
        return SimulationResult.from_run(
            config=c, plant=plant, controller=ctrl, road=road, out=out[i],
            log_out=log_out[i, :, : len(ctrl.log_names)], latency_s=lat[i] * tick, step=h,
            n_sub=n_sub, stride=1, wall_time=wall / n, sensing=sensing[i],
            capped_steps=int(counts[i, K.RunCount.capped_steps]),
        )  # fmt: skip

    with ThreadPoolExecutor(max_workers=n_threads) as pool:
        return list(pool.map(assemble, range(n)))
