"""Benchmark suite behind ``semiactive bench``: every figure is a ratio measured in-process.

Timings are best-of-N wall times on the current machine; the figures that matter are the
ratios (against real time, against scipy's LSODA on the same model, batch against single
runs, compiled fuzzy against scikit-fuzzy), which are far less sensitive to the machine
than absolute seconds.  Nothing here is asserted in the unit tests.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from semiactive.sensing.bench import bench_sensing


def _best(fn: Callable[[], Any], repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return float(best)


def bench_mr_quarter_car(repeat: int = 5) -> dict[str, Any]:
    """MR quarter car, 10 s simulated, road and metrics included: real-time factor and the
    speed-up over scipy's LSODA (rtol 1e-6) on the same model in the same invocation."""
    from scipy.integrate import solve_ivp

    from semiactive.models import QuarterCar, SpencerDamper
    from semiactive.models.kernels import vehicle_rhs
    from semiactive.simulation import simulate
    from semiactive.simulation.plant import Plant

    kw = dict(vehicle="paper-sim", damper="spencer1997", controller="constant:voltage=1.0",
              road="sine:amplitude=0.04,frequency=2", duration=10.0)  # fmt: skip
    r = simulate(**kw)  # compile / warm
    t_ours = _best(lambda: simulate(**kw), repeat)
    iso = dict(kw, road="iso8608:class=C,speed=20")
    simulate(**iso)
    # A new seed at every repetition: the road is synthesised (the 200 m of a 10 s run at
    # 20 m/s: one block of 2^15 grid samples of the 10 km period, roads.iso8608); then the
    # same seed again: the blocks are cached per seed, as in a study's repeated runs.
    seeds = iter(range(1_000_001, 1_000_001 + repeat))
    t_iso = _best(lambda: simulate(**iso, seed=next(seeds)), repeat)
    t_iso_cached = _best(lambda: simulate(**iso, seed=1_000_001), repeat)

    car, d = QuarterCar.preset("paper-sim"), SpencerDamper.preset("spencer1997")
    plant = Plant(car, d, 0.0)
    vp, dp = plant.vp, plant.dp
    out = np.zeros(7)
    w = 2 * np.pi * 2.0

    def rhs(t, s):
        vehicle_rhs(s, 0.04 * np.sin(w * t), 1.0, vp, dp, out)
        return out.copy()

    t_eval = r.t
    sol_holder = {}

    def lsoda():
        sol_holder["sol"] = solve_ivp(rhs, (0, t_eval[-1]), np.zeros(7), method="LSODA", rtol=1e-6,
                                      atol=1e-9, t_eval=t_eval)  # fmt: skip

    # Warm first: the first Python call of vehicle_rhs loads (or compiles) its standalone
    # entry point, about 0.7 s that a single timed LSODA run used to include (the speed-up
    # was then overstated 4-5 times).
    rhs(0.0, np.zeros(7))
    t_lsoda = _best(lsoda, max(2, repeat // 2))
    sol = sol_holder["sol"]
    err = float(np.sqrt(np.mean((sol.y[0] - r["body_disp"]) ** 2)) / np.std(r["body_disp"]))
    acc_ref = np.array([rhs(t, sol.y[:, i])[2] for i, t in enumerate(t_eval)])
    rms_ref = float(np.sqrt(np.mean(acc_ref**2)))
    rms_err = abs(float(np.sqrt(np.mean(r["body_acc"] ** 2))) / rms_ref - 1.0)
    return {
        "simulated_s": 10.0,
        "wall_s": t_ours,
        "realtime_factor": 10.0 / t_ours,
        "realtime_factor_iso_road": 10.0 / t_iso,
        "realtime_factor_iso_road_cached": 10.0 / t_iso_cached,
        "lsoda_wall_s": t_lsoda,
        "lsoda_nfev": int(sol.nfev),
        "speedup_vs_lsoda": t_lsoda / t_ours,
        "body_disp_nrmse_vs_lsoda": err,
        "rms_body_acc_error_vs_lsoda": rms_err,
        "integration_step_s": r.config["integration"]["dt"],
    }


def bench_batch(n_runs: int = 64, repeat: int = 3) -> dict[str, Any]:
    """64 seeds of an ISO 8608 road: batch (1 thread, all threads) against single runs."""
    import numba

    from semiactive.simulation import SimulationConfig, simulate
    from semiactive.simulation.batch import simulate_batch

    base = dict(vehicle="paper-sim", damper="paper", controller="constant:voltage=1.0",
                road="iso8608:class=C,speed=20", duration=5.0)  # fmt: skip
    cfgs = [SimulationConfig.build(**base, seed=s) for s in range(n_runs)]
    simulate(**base)
    simulate_batch(cfgs[:2], jobs=1)
    n_single = min(n_runs, 16)
    t_single = _best(lambda: [simulate(**base, seed=s) for s in range(n_single)], repeat) / n_single
    t_b1 = _best(lambda: simulate_batch(cfgs, jobs=1), repeat) / n_runs
    threads = numba.config.NUMBA_NUM_THREADS
    t_bn = _best(lambda: simulate_batch(cfgs, jobs=threads), repeat) / n_runs
    return {
        "runs": n_runs,
        "single_run_s": t_single,
        "batch_per_run_1_thread_s": t_b1,
        "batch_per_run_all_threads_s": t_bn,
        "threads": threads,
        "throughput_per_core_ratio_vs_single": t_single / t_b1,
        "parallel_speedup": t_b1 / t_bn,
    }


def bench_startup() -> dict[str, Any]:
    """``semiactive --help``, cold (empty numba cache) and warm ``simulate --controller
    passive`` as subprocesses."""
    run = [sys.executable, "-m", "semiactive"]
    args = [*run, "simulate", "--controller", "passive", "--duration", "2", "--json"]
    with tempfile.TemporaryDirectory() as cache:
        # PYTHONDONTWRITEBYTECODE left out: an installed package has its bytecode (pip writes
        # it), and the cold run below writes it for a source checkout; with the variable set
        # every start recompiles ~50 modules (70 ms).
        drop = ("SEMIACTIVE_NUMBA_BASE", "PYTHONDONTWRITEBYTECODE")
        env = {k: v for k, v in os.environ.items() if k not in drop}
        env["NUMBA_CACHE_DIR"] = cache
        times = []
        for cmd in (args, args, [*run, "--help"], [*run, "--help"]):
            t0 = time.perf_counter()
            subprocess.run(cmd, env=env, check=True, capture_output=True)
            times.append(time.perf_counter() - t0)
    return {
        "cold_start_s": times[0],
        "warm_start_s": times[1],
        "help_s": min(times[2:]),
        "cold_over_warm": times[0] / times[1],
    }


def bench_fuzzy_engine(quick: bool) -> dict[str, Any]:
    """Compiled fuzzy inference against scikit-fuzzy's ControlSystemSimulation.compute()."""
    try:
        from semiactive.control.fuzzy.bench import bench_fuzzy
    except ImportError as exc:  # pragma: no cover
        return {"skipped": str(exc)}
    try:
        return bench_fuzzy(n=50_000 if quick else 200_000, n_skfuzzy=50 if quick else 300)
    except ImportError as exc:
        return {"skipped": f"scikit-fuzzy not installed ({exc})"}


def bench_fuzzy_de_pid(duration: float = 10.0) -> dict[str, Any]:
    """Closed-loop Fuzzy-DE-PID at 1 kHz with the paper's DE settings: latency and speed.

    Measured with the ``car`` sensors, i.e. with the Kalman estimator in the loop, and with
    the ``ideal`` set on the ISO road for comparison.  The top-level figures are the worst
    over the ``car`` runs (what the targets are about).
    """
    from semiactive.simulation import simulate

    out: dict[str, Any] = {}
    cases = [("sine:amplitude=0.04,frequency=2", "car"), ("iso8608:class=C,speed=20", "car"),
             ("iso8608:class=C,speed=20", "ideal")]  # fmt: skip
    for road, sensors in cases:
        kw = dict(vehicle="paper-sim", damper="paper", controller="fuzzy-de-pid", road=road,
                  duration=duration, seed=1, sensors=sensors)  # fmt: skip
        simulate(**{**kw, "duration": 1.0})  # compile / warm
        t0 = time.perf_counter()
        r = simulate(**kw)
        wall = time.perf_counter() - t0
        out[f"{road} [{sensors}]"] = {
            "controller_step_us": r.metrics["controller_step_us"],
            "deadline_misses": r.metrics["deadline_misses"],
            "de": r.metrics["de"],
            "realtime_factor": duration / wall,
        }
    car = [v for k, v in out.items() if k.endswith("[car]")]
    out["step_p50_us"] = max(v["controller_step_us"]["p50"] for v in car)
    out["step_p99_us"] = max(v["controller_step_us"]["p99"] for v in car)
    out["realtime_factor"] = min(v["realtime_factor"] for v in car)
    return out


def bench_mpc(duration: float = 10.0, horizon: float = 0.05) -> dict[str, Any]:
    """Closed-loop MPC at 1 kHz (``mpc``, default 50 ms horizon), ``car`` sensors, ISO C at
    20 m/s: controller step latency and the closed loop's real-time factor."""
    from semiactive.simulation import simulate

    kw = dict(vehicle="paper-sim", damper="paper", controller=f"mpc:horizon={horizon:g}",
              road="iso8608:class=C,speed=20", duration=duration, seed=1, sensors="car")  # fmt: skip
    simulate(**{**kw, "duration": 1.0})  # compile / warm
    t0 = time.perf_counter()
    r = simulate(**kw)
    wall = time.perf_counter() - t0
    st = r.metrics["controller_step_us"]
    return {"step_p50_us": st["p50"], "step_p99_us": st["p99"], "step_max_us": st["max"],
            "deadline_misses": r.metrics["deadline_misses"],
            "realtime_factor": duration / wall, "horizon_s": horizon}  # fmt: skip


def bench_internal_model(n_starts: int = 200, horizon: float = 0.05) -> dict[str, Any]:
    """Prediction error of the Fuzzy-DE-PID internal model against the plant over the horizon.

    From ``n_starts`` instants of a plant run (Fuzzy-PID, ISO 8608 class C at 20 m/s), the
    internal model (ROS2 at 1 ms, the controller's default) starts from the plant's true state
    and is driven with the voltages the plant received, (a) with the true road and (b) with
    the road held at its value at the start (the controller's default assumption).  Error:
    RMS of the predicted minus true body displacement over the horizon, divided by the RMS
    body displacement of the run.
    """
    from semiactive.models.kernels import N_STATE, ros2_step
    from semiactive.roads import parse_road
    from semiactive.simulation import simulate
    from semiactive.simulation.config import SimulationConfig
    from semiactive.simulation.plant import STATE_NAMES, Plant, resolve

    cfg = SimulationConfig.build(vehicle="paper-sim", damper="paper", controller="fuzzy-pid",
                                 road="iso8608:class=C,speed=20", duration=12.0, seed=4)  # fmt: skip
    r = simulate(cfg)
    plant, _, _ = resolve(cfg)
    vp, dp = Plant(plant.vehicle, plant.damper, 0.0).vp, plant.dp
    road = parse_road(cfg.road)
    nh = int(round(horizon * cfg.control_rate))
    dt = 1.0 / cfg.control_rate
    cols = STATE_NAMES  # result columns holding the plant state, in state order
    rng = np.random.default_rng(0)
    starts = rng.integers(2000, r.t.size - nh - 1, n_starts)
    scale = float(np.sqrt(np.mean(r["body_disp"][2000:] ** 2)))
    k1, k2, tmp = (np.zeros(N_STATE) for _ in range(3))
    errs = {"true_road": [], "held_road": []}
    for k in starts:
        t_h = r.t[k] + np.arange(nh + 1) * dt
        zr_true = road.elevation(t_h, seed=cfg.seed)
        for mode in errs:
            s = np.array([r[c][k] for c in cols])
            zr = zr_true if mode == "true_road" else np.full(nh + 1, zr_true[0])
            pred = np.empty(nh)
            for n in range(nh):
                ros2_step(s, zr[n], zr[n + 1], r["voltage"][k + n], dt, vp, dp, k1, k2, tmp)
                pred[n] = s[0]
            true = r["body_disp"][k + 1 : k + 1 + nh]
            errs[mode].append(float(np.sqrt(np.mean((pred - true) ** 2)) / scale))
    return {
        "horizon_s": horizon,
        "model_dt_s": dt,
        "starts": int(n_starts),
        **{f"{m}_nrmse_median": float(np.median(e)) for m, e in errs.items()},
        **{f"{m}_nrmse_p95": float(np.percentile(e, 95)) for m, e in errs.items()},
    }


BENCHMARKS: dict[str, Callable[[bool], dict[str, Any]]] = {
    "mr_quarter_car": lambda q: bench_mr_quarter_car(repeat=2 if q else 5),
    "batch": lambda q: bench_batch(n_runs=16 if q else 64, repeat=1 if q else 3),
    "startup": lambda q: bench_startup(),
    "fuzzy": bench_fuzzy_engine,
    "fuzzy_de_pid": lambda q: bench_fuzzy_de_pid(duration=3.0 if q else 10.0),
    "internal_model": lambda q: bench_internal_model(n_starts=50 if q else 200),
    "mpc": lambda q: bench_mpc(duration=3.0 if q else 10.0),
    "de_need": lambda q: _de_bench().de_need(duration=3.0 if q else 10.0),
    "de_prediction": lambda q: _de_bench().de_prediction(
        duration=3.0 if q else 6.0, n_starts=40 if q else 200
    ),
    "sensing": bench_sensing,
}


def _de_bench() -> Any:
    from semiactive.control import de_bench

    return de_bench


COMPILE_ESTIMATE_PASSIVE_S = 5
"""Rough duration of a first passive simulation's compilation on 2 cores [s] (printed, never
asserted; measured 3.3-5.0 s for ``simulate --controller passive`` on a 2-core VM, the
helper process of :mod:`semiactive._compile_ahead` included)."""
COMPILE_ESTIMATE_S = 10
"""The same with an MR damper [s] (measured 6.4 s with skyhook, 8.9 s with fuzzy-pid)."""
COMPILE_ESTIMATE_DE_S = 25
"""The same with the online DE (``fuzzy-de-pid``: its internal model and DE loop) [s]
(measured 24 s)."""


def _warmup_steps() -> list[str]:
    """The steps of :func:`warmup`, longest first (the online DE, then the fuzzy PID), so
    that parallel workers finish together."""
    from semiactive.control.registry import EXAMPLE_SPECS

    specs = sorted(EXAMPLE_SPECS.values(), key=lambda c: (not c.startswith("fuzzy-de-pid"),
                                                          not c.startswith("fuzzy")))  # fmt: skip
    return [f"simulate --controller {c}" for c in specs] + ["damper", "identify"]


def _warmup_step(name: str) -> float:
    """Run one step of :func:`warmup` (in a worker process or here); its wall time [s]."""
    t0 = time.perf_counter()
    if name.startswith("simulate --controller "):
        from semiactive.simulation import simulate

        simulate(controller=name.removeprefix("simulate --controller "), duration=1.0)
    elif name == "damper":
        from semiactive.simulation.damper_bench import run_damper_test

        run_damper_test("spencer1997", "sine:amplitude=0.01,frequency=2", 1.0, 0.1)
    elif name == "identify":
        from semiactive.identification.data import make_record
        from semiactive.identification.fit import FitProblem, batch_loss
        from semiactive.models import SpencerDamper

        t = np.arange(200) / 1000.0
        rec = make_record(t, 0.01 * np.sin(20 * t), np.full(t.size, 1.0), np.sin(20 * t) * 100.0)
        d = SpencerDamper.preset("spencer1997")
        batch_loss(FitProblem(rec), d.packed()[None, :], np.zeros(1))
    else:
        raise ValueError(f"unknown warmup step {name!r}")
    return time.perf_counter() - t0


def warmup(
    progress: bool = True, jobs: int | None = None, steps: list[str] | None = None
) -> dict[str, float]:
    """Compile every kernel a command can use, once, into the on-disk cache.

    Runs one short simulation per built-in controller
    (:data:`~semiactive.control.registry.EXAMPLE_SPECS`: the compiled closed loop of each
    kind), the damper bench and a tiny identification batch.  numba compiles one function
    at a time per process, so the steps run in ``jobs`` worker processes (default: the
    usable cores, at most 2 on a 2-core machine), which share the cache: a kernel one of
    them wrote is loaded by the others.  ``steps`` runs a subset (names as in
    :func:`_warmup_steps`, e.g. ``"simulate --controller skyhook"``; the study's warm-up).

    Returns
    -------
    dict
        Wall time of each step [s] (in its worker).
    """
    steps = _warmup_steps() if steps is None else list(steps)
    if jobs is None:
        from semiactive._compile_ahead import usable_cores

        jobs = usable_cores()
    jobs = max(1, min(int(jobs), len(steps)))
    times: dict[str, float] = {}

    def done(name: str, dt: float) -> None:
        times[name] = dt
        if progress:
            print(f"compiled {name} ({dt:.1f} s)", file=sys.stderr, flush=True)

    if jobs == 1:
        for name in steps:
            done(name, _warmup_step(name))
        return times
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # The workers compile side by side: no helper process each (semiactive._compile_ahead).
    old = os.environ.get("SEMIACTIVE_COMPILE_AHEAD")
    os.environ["SEMIACTIVE_COMPILE_AHEAD"] = "0"
    try:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as ex:
            futures = {ex.submit(_warmup_step, name): name for name in steps}
            for f in as_completed(futures):
                done(futures[f], f.result())
    finally:
        if old is None:
            os.environ.pop("SEMIACTIVE_COMPILE_AHEAD", None)
        else:
            os.environ["SEMIACTIVE_COMPILE_AHEAD"] = old
    return {name: times[name] for name in steps}


TARGETS: dict[tuple[str, str], tuple[str, float, str]] = {
    ("mr_quarter_car", "realtime_factor"): (">=", 3000.0, "MR quarter car, 10 s, real-time factor"),
    ("mr_quarter_car", "realtime_factor_iso_road"): (
        ">=", 3000.0, "same, ISO 8608 road, a new seed (synthesised)"),
    ("mr_quarter_car", "speedup_vs_lsoda"): (">=", 150.0, "speed-up over LSODA rtol 1e-6"),
    ("mr_quarter_car", "rms_body_acc_error_vs_lsoda"): (
        "<=", 0.003, "RMS body acc. error vs LSODA [-]"),
    ("startup", "cold_start_s"): ("<=", 8.0, "cold start, simulate --controller passive [s]"),
    ("startup", "warm_start_s"): ("<=", 1.0, "warm start [s]"),
    ("startup", "help_s"): ("<=", 0.5, "semiactive --help [s]"),
    ("fuzzy_de_pid", "step_p50_us"): ("<=", 250.0, "Fuzzy-DE-PID step p50, car sensors [us]"),
    ("fuzzy_de_pid", "step_p99_us"): ("<=", 1000.0, "Fuzzy-DE-PID step p99, car sensors [us]"),
    ("fuzzy_de_pid", "realtime_factor"): (">=", 5.0, "Fuzzy-DE-PID closed loop, real-time factor"),
    ("mpc", "step_p50_us"): ("<=", 250.0, "MPC step p50, car sensors [us]"),
    ("mpc", "step_p99_us"): ("<=", 1000.0, "MPC step p99, car sensors [us]"),
    ("mpc", "realtime_factor"): (">=", 5.0, "MPC closed loop, real-time factor"),
}  # fmt: skip
"""Targets shown by ``semiactive bench``: (benchmark, figure) -> (op, target, label).
Other benchmarks register theirs with one line each."""


def summary_rows(results: dict[str, Any]) -> list[tuple[str, str, str, str]]:
    """(figure, value, target, met) rows of the figures with a target, then the others."""
    rows: list[tuple[str, str, str, str]] = []
    seen: set[tuple[str, str]] = set()
    for (bench, key), (op, target, label) in TARGETS.items():
        if bench not in results or key not in results[bench]:
            continue
        v = results[bench][key]
        seen.add((bench, key))
        met = v >= target if op == ">=" else v <= target
        rows.append((label, f"{v:.4g}", f"{op} {target:g}", "yes" if met else "NO"))
    for bench, figs in results.items():
        for key, v in _flat(figs):
            if (bench, key) not in seen:
                val = f"{v:.4g}" if isinstance(v, float) else str(v)
                rows.append((f"{bench}.{key}", val, "", ""))
    return rows


def _flat(d: Any, prefix: str = "") -> list[tuple[str, Any]]:
    if not isinstance(d, dict):
        return [(prefix, d)]
    out: list[tuple[str, Any]] = []
    for k, v in d.items():
        out += _flat(v, f"{prefix}.{k}" if prefix else str(k))
    return out


def run_benchmarks(
    *, quick: bool = False, progress: bool = True, only: list[str] | None = None
) -> dict[str, Any]:
    """Run the suite; returns {benchmark: figures}."""
    results: dict[str, Any] = {}
    for name, fn in BENCHMARKS.items():
        if only and name not in only:
            continue
        if progress:
            print(f"running {name} ...", file=sys.stderr, flush=True)
        results[name] = fn(quick)
    return results
