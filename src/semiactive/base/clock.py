"""A monotonic tick counter readable from inside numba-compiled code.

``ticks()`` compiles to LLVM's ``readcyclecounter`` (``rdtsc`` on x86-64, ``cntvct`` on
ARM), which costs a few nanoseconds and, unlike a ctypes call to ``clock_gettime``, keeps
the calling kernels cacheable.  :func:`tick_seconds` calibrates ticks against
:func:`time.perf_counter` once per process.  Used to measure controller step latency and
to enforce per-step time budgets inside the compiled control loop.
"""

from __future__ import annotations

import time
from functools import lru_cache

import numba
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def _readcyclecounter(typingctx):  # pragma: no cover - compiled
    sig = types.int64()

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(64), [])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.readcyclecounter")
        return builder.call(fn, [])

    return sig, codegen


@numba.njit(cache=True, error_model="numpy")
def ticks() -> int:
    """Current value of the processor's monotonic counter [ticks]."""
    return _readcyclecounter()


@lru_cache(maxsize=1)
def tick_seconds() -> float:
    """Duration of one tick [s], calibrated against ``time.perf_counter`` over ~2 ms.

    2 ms bound the relative error by the clock reads at either end (well under 1e-4), and
    keep the calibration out of a command's start-up (it was 20 ms).

    Falls back to treating ticks as nanoseconds if the counter does not advance
    (some virtual machines hide it).
    """
    ticks()  # compile / load before timing
    t0, c0 = time.perf_counter(), ticks()
    while time.perf_counter() - t0 < 0.002:
        pass
    t1, c1 = time.perf_counter(), ticks()
    if c1 <= c0:
        return 1e-9
    return (t1 - t0) / (c1 - c0)
