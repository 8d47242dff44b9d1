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

import numba
import numpy as np

from semiactive.control.base import CompiledController, ControlContext
from semiactive.control.kinds import Kind
from semiactive.errors import ConfigError, SimulationDiverged
from semiactive.models.kernels import N_STATE
from semiactive.simulation import kernels as K
from semiactive.simulation.clock import tick_seconds
from semiactive.simulation.closed_loop import DISP_LIMIT, STATE_NAMES, resolve
from semiactive.simulation.config import SimulationConfig
from semiactive.simulation.integrators import choose_step
from semiactive.simulation.result import SimulationResult


@numba.njit(cache=True, parallel=True)
def _batch_kernel(s, vp, dp, road, n_ctrl, n_sub, h, v_max, kind, fp, ip, cstate, out, log_out,
                  lat, disp_limit, z_limit, status):  # fmt: skip
    # kind is one scalar for the call (runs grouped by kind): the loop compiles per kind.
    for r in numba.prange(s.shape[0]):
        status[r] = K.closed_loop(
            s[r], vp[r], dp[r], road[r], n_ctrl, n_sub, h, v_max[r], kind, fp[r], ip[r],
            cstate[r], out[r], log_out[r], lat[r], disp_limit, z_limit[r],
        )  # fmt: skip


def _pad(arrays: list[np.ndarray], dtype) -> np.ndarray:
    width = max(1, max(a.size for a in arrays))
    out = np.zeros((len(arrays), width), dtype=dtype)
    for i, a in enumerate(arrays):
        out[i, : a.size] = a
    return out


def simulate_batch(
    configs: list[SimulationConfig], *, jobs: int | None = None
) -> list[SimulationResult]:
    """Run many configurations in one compiled, multi-threaded call.

    Parameters
    ----------
    configs : list of SimulationConfig
        Runs; they must share ``duration``, ``control_rate`` and the integration step, and
        use built-in (compiled) controllers.
    jobs : int, optional
        Threads (default: numba's default, all cores).

    Returns
    -------
    list of SimulationResult
        In the order of ``configs``.
    """
    if not configs:
        return []
    c0 = configs[0]
    setups = []
    for i, c in enumerate(configs):
        if (c.duration, c.control_rate) != (c0.duration, c0.control_rate):
            raise ConfigError(f"configs[{i}]", "duration/control_rate", "the same as configs[0]")
        plant, ctrl, road = resolve(c)
        if not isinstance(ctrl, CompiledController):
            raise ConfigError(
                f"configs[{i}].controller", ctrl.name, "a built-in (compiled) controller"
            )
        setups.append((plant, ctrl, road))
    period = 1.0 / c0.control_rate
    n_ctrl = int(round(c0.duration * c0.control_rate))
    steps = [
        choose_step(period, p.vehicle, p.damper, c.dt)
        for (p, _, _), c in zip(setups, configs, strict=True)
    ]
    # One step for the batch: the smallest any run needs.
    h, n_sub = min(steps, key=lambda x: x[0])
    t_grid = np.arange(n_ctrl * n_sub + 1) * h
    n_threads = max(1, int(jobs) if jobs is not None else numba.config.NUMBA_NUM_THREADS)
    # Road synthesis (FFTs, which release the GIL) dominates short runs: spread it on threads.
    with ThreadPoolExecutor(max_workers=n_threads) as pool:
        roads = list(pool.map(lambda sc: sc[0][2].elevation(t_grid, seed=sc[1].seed),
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
    groups: dict[int, list[int]] = {}
    for i, (_, c, _) in enumerate(setups):
        groups.setdefault(int(c.kind), []).append(i)
    n_log = max(logs)
    finals: list[np.ndarray] = [np.empty(0)] * n
    outs: list[np.ndarray] = [np.empty(0)] * n
    log_outs: list[np.ndarray] = [np.empty(0)] * n
    lats: list[np.ndarray] = [np.empty(0)] * n
    statuses = np.zeros(n, dtype=np.int64)
    old = numba.get_num_threads()
    if jobs is not None:
        numba.set_num_threads(max(1, min(int(jobs), numba.config.NUMBA_NUM_THREADS)))
    try:
        wall0 = time.perf_counter()
        for kind_id, idx in groups.items():
            kind = Kind(kind_id)  # a member: the loop compiles for this kind only
            ng = len(idx)
            plants = [setups[i][0] for i in idx]
            s = np.zeros((ng, N_STATE))
            # out[r] is (n_ctrl, N_OUT) with contiguous columns, as in single runs: views.
            out = np.zeros((ng, K.N_OUT, n_ctrl)).transpose(0, 2, 1)
            log_out = np.zeros((ng, n_ctrl, n_log))
            lat = np.zeros((ng, n_ctrl), dtype=np.int64)
            status = np.zeros(ng, dtype=np.int64)
            _batch_kernel(
                s, np.stack([p.vp for p in plants]), np.stack([p.dp for p in plants]),
                np.stack([roads[i] for i in idx]), n_ctrl, n_sub, h,
                np.array([p.v_max for p in plants]), kind, _pad([fps[i] for i in idx], np.float64),
                _pad([ips[i] for i in idx], np.int64), _pad([sts[i] for i in idx], np.float64),
                out, log_out, lat, DISP_LIMIT, np.array([p.z_limit for p in plants]), status,
            )  # fmt: skip
            for k, i in enumerate(idx):
                finals[i], outs[i], log_outs[i], lats[i] = s[k], out[k], log_out[k], lat[k]
                statuses[i] = status[k]
        wall = time.perf_counter() - wall0
    finally:
        numba.set_num_threads(old)
    tick = tick_seconds()
    for i in range(n):
        if statuses[i] != K.STATUS_OK:
            raise SimulationDiverged(
                (statuses[i] + 1) * period,
                dict(zip(STATE_NAMES, finals[i].tolist(), strict=True)),
                hint=f"run {i} of the batch",
            )  # fmt: skip

    def assemble(i: int) -> SimulationResult:
        (plant, ctrl, road), c = setups[i], configs[i]
        return SimulationResult.from_run(
            config=c, plant=plant, controller=ctrl, road=road, out=outs[i],
            log_out=log_outs[i][:, : len(ctrl.log_names)], latency_s=lats[i] * tick, step=h,
            n_sub=n_sub, stride=1, wall_time=wall / n,
        )  # fmt: skip

    with ThreadPoolExecutor(max_workers=n_threads) as pool:
        return list(pool.map(assemble, range(n)))
