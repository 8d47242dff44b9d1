"""Sweep scaling on local Dask workers: 1 vs N workers, overhead, estimate to 100 workers.

    python benchmarks/sweep_scaling.py --runs 200 --workers 2 --out sweep_bench.json

See :mod:`semiactive.benchmarks.sweep` for what is measured.  Nothing is asserted: the
figures are ratios measured in this invocation, printed and saved with the machine load.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from semiactive.benchmarks.sweep import run
from semiactive.io.atomic import atomic_write_text
from semiactive.io.results import versions


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=200, help="runs of the sweep (about)")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated time per run [s]")
    ap.add_argument("--workers", type=int, default=2, help="workers of the parallel case")
    ap.add_argument("--task-seconds", type=float, default=2.0, help="target task size [s]")
    ap.add_argument("--out", type=Path, default=Path("sweep_bench.json"), help="JSON to write")
    a = ap.parse_args()
    fig = run(a.runs, a.duration, a.workers, a.task_seconds)
    fig["versions"] = versions()
    atomic_write_text(a.out, json.dumps(fig, indent=1, default=str))
    print(json.dumps(fig, indent=1, default=str))


if __name__ == "__main__":
    main()
