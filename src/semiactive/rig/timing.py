"""Waiting for absolute deadlines on a desktop OS (used by the virtual rig and the runtime).

``time.sleep`` overshoots by the kernel's timer slack (50 us by default on Linux) plus the
scheduling delay; :func:`sleep_until` sleeps to shortly before the deadline and spins the
rest, and :func:`tune_process` lowers the timer slack to 1 ns (``prctl(PR_SET_TIMERSLACK)``)
and, only when asked, requests ``SCHED_FIFO`` and locks memory (Linux; silently skipped
where not permitted -- the result says what was granted).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
import time

SPIN = 100_000  # [ns] spun before a deadline instead of sleeping
_PR_SET_TIMERSLACK = 29


def sleep_until(deadline_ns: int) -> int:
    """Return at ``deadline_ns`` (``time.perf_counter_ns`` clock) or later; returns the time."""
    while True:
        now = time.perf_counter_ns()
        left = deadline_ns - now
        if left <= 0:
            return now
        if left > SPIN:
            time.sleep((left - SPIN) * 1e-9)


def tune_process(realtime: bool = False) -> dict[str, bool]:
    """Lower the timer slack; with ``realtime`` try SCHED_FIFO and mlockall (Linux).

    Returns
    -------
    dict
        ``timerslack``, ``sched_fifo``, ``mlockall``: what was granted.
    """
    out = {"timerslack": False, "sched_fifo": False, "mlockall": False}
    if not sys.platform.startswith("linux"):
        return out
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        out["timerslack"] = libc.prctl(_PR_SET_TIMERSLACK, 1, 0, 0, 0) == 0
        if realtime:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
                out["sched_fifo"] = True
            except (OSError, AttributeError):
                pass
            out["mlockall"] = libc.mlockall(3) == 0  # MCL_CURRENT | MCL_FUTURE
    except OSError:
        pass
    return out
