"""The platform-floor reference of ``rig bench`` and the deadline wait (loopback only)."""

import time

import numpy as np

from semiactive.benchmarks.floor import platform_floor
from semiactive.rig import timing


def test_platform_floor_runs_a_bounded_loopback_loop():
    out = platform_floor(duration=0.2, period=1e-3)
    assert out["ticks"] == 200  # every datagram of the clock arrived (loopback)
    for key in ("period_error_us", "latency_us"):
        q = out[key]
        assert np.isfinite([q["p50"], q["p99"], q["max"]]).all()
        assert 0.0 <= q["p50"] <= q["p99"] <= q["max"]
    assert 0.0 <= out["late_fraction"] <= 1.0


def test_sleep_until_never_returns_early():
    for spin in (0, 200_000, None):
        due = time.perf_counter_ns() + 2_000_000
        now = timing.sleep_until(due, spin)
        assert now >= due and time.perf_counter_ns() >= due
