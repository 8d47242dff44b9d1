"""Plain numpy twins of the compiled sensing kernels (independent, loop-free where possible)."""

from __future__ import annotations

import numpy as np

from semiactive.control.rng import rng_new_reference, rng_normal_reference
from semiactive.sensing.channels import CHANNEL_NAMES, SensorSet


def sensor_sequence(sensors: SensorSet, truth: np.ndarray, dt: float, seed: int) -> np.ndarray:
    """Outputs of every channel for a whole record ``truth`` (n, N_CHANNELS), written from the
    signal chain of :mod:`semiactive.sensing.channels` with whole-array numpy operations."""
    n, nc = truth.shape
    rng = rng_new_reference(seed)
    # One normal draw per channel and sample, in table order, as the kernel documents.
    w = np.array([[rng_normal_reference(rng) for _ in range(nc)] for _ in range(n)])
    out = np.full((n, nc), np.nan)
    for c, name in enumerate(CHANNEL_NAMES):
        ch = sensors.channels.get(name)
        if ch is None:
            continue
        x = truth[:, c] + ch.bias + ch.noise_rms * w[:, c]
        if ch.cutoff_hz is None:
            lp = x
        else:
            a = 1.0 - np.exp(-2.0 * np.pi * ch.cutoff_hz * dt)
            lp = np.empty(n)
            y = x[0]
            for i in range(n):
                y = y + a * (x[i] - y)
                lp[i] = y
        if ch.full_scale is not None:
            lp = np.clip(lp, -ch.full_scale, ch.full_scale)
        if ch.bits:
            q = 2.0 * ch.full_scale / 2**ch.bits
            lp = np.floor(lp / q + 0.5) * q
        d = ch.delay
        out[:, c] = np.concatenate([np.full(d, lp[0]), lp[: n - d]]) if d else lp
    return out
