"""Run the benchmark suite and save its figures with the machine and package versions."""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path

from semiactive.benchmarks.suite import BENCHMARKS, run_benchmarks
from semiactive.io.atomic import atomic_write_text
from semiactive.io.results import versions


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("bench.json"), help="JSON file to write")
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    ap.add_argument("--only", action="append", choices=sorted(BENCHMARKS), help="subset")
    args = ap.parse_args()
    figures = run_benchmarks(quick=args.quick, only=args.only)
    doc = {"figures": figures, "versions": versions(), "cpus": os.cpu_count(),
           "machine": platform.processor() or platform.machine()}  # fmt: skip
    atomic_write_text(args.out, json.dumps(doc, indent=1, default=str))
    print(args.out)


if __name__ == "__main__":
    main()
