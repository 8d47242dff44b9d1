"""The suite behind ``semiactive bench``: its benchmarks by name, their targets, the table.

One module of :mod:`semiactive.benchmarks` per family (simulation, startup, fuzzy,
online DE, sensing); every figure is a ratio measured in-process.

Timings are best-of-N wall times on the current machine; the figures that matter are the
ratios (against real time, against scipy's LSODA on the same model, batch against single
runs, compiled fuzzy against scikit-fuzzy), which are far less sensitive to the machine
than absolute seconds.  Nothing here is asserted in the unit tests.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

from semiactive.benchmarks import online_de
from semiactive.benchmarks.fuzzy import bench_fuzzy_engine
from semiactive.benchmarks.sensing import bench_sensing
from semiactive.benchmarks.simulation import (
    bench_batch,
    bench_fuzzy_de_pid,
    bench_internal_model,
    bench_mpc,
    bench_mr_quarter_car,
)
from semiactive.benchmarks.startup import bench_startup

BENCHMARKS: dict[str, Callable[[bool], dict[str, Any]]] = {
    "mr_quarter_car": lambda q: bench_mr_quarter_car(repeat=2 if q else 5),
    "batch": lambda q: bench_batch(n_runs=16 if q else 64, repeat=1 if q else 3),
    "startup": lambda q: bench_startup(),
    "fuzzy": bench_fuzzy_engine,
    "fuzzy_de_pid": lambda q: bench_fuzzy_de_pid(duration=3.0 if q else 10.0),
    "internal_model": lambda q: bench_internal_model(n_starts=50 if q else 200),
    "mpc": lambda q: bench_mpc(duration=3.0 if q else 10.0),
    "de_need": lambda q: online_de.de_need(duration=3.0 if q else 10.0),
    "de_prediction": lambda q: online_de.de_prediction(
        duration=3.0 if q else 6.0, n_starts=40 if q else 200
    ),
    "sensing": bench_sensing,
}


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
