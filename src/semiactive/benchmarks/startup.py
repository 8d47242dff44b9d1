"""Start-up benchmark of ``semiactive bench`` (``--only startup``): ``semiactive --help`` and
cold and warm ``simulate`` as subprocesses."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from typing import Any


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
