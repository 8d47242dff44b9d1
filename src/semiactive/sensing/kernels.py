"""Compiled sensor model: one call per control step for every channel of a sensor set.

The plain numpy twin lives in the tests (``tests/sensing/sensing_naive.py``) and is checked against
:func:`sensor_step` sample by sample.
"""

from __future__ import annotations

import numba
import numpy as np

from semiactive.base.rng import rng_normal
from semiactive.sensing.channels import N_CHANNELS, ChannelFp, ChannelState, SensorFp, SensorState


@numba.njit(cache=True, error_model="numpy")
def sensor_step(fp, st, rng, truth, out):
    """Sample every channel once (see :mod:`semiactive.sensing.channels` for the chain).

    Parameters
    ----------
    fp : ndarray (SensorFp.size,)
        Packed sensor set (:meth:`SensorSet.packed`).
    st : ndarray (SensorState.size,)
        Sensor state, advanced in place; zeroed before the first sample.
    rng : ndarray (4,) uint64
        Generator state (:func:`semiactive.base.rng.rng_new`), advanced in place.  One
        normal draw per channel and sample, present or not, in table order: adding a channel
        never changes the noise of another.
    truth : ndarray (N_CHANNELS,)
        True values in channel order (:data:`semiactive.sensing.channels.Ch`) [channel unit].
    out : ndarray (N_CHANNELS,)
        Sensor outputs [channel unit], NaN for absent channels.
    """
    k = int(st[SensorState.k])
    ring_n = ChannelState.size - ChannelState.ring
    for c in range(N_CHANNELS):
        p = SensorFp.body_acc + c * ChannelFp.size  # its SensorFp block (blocks in table order)
        s = SensorState.body_acc + c * ChannelState.size  # its SensorState block
        w = rng_normal(rng)
        if fp[p + ChannelFp.present] == 0.0:
            out[c] = np.nan
            continue
        x = truth[c] + fp[p + ChannelFp.bias] + fp[p + ChannelFp.noise] * w
        if k == 0:
            st[s + ChannelState.lp] = x  # the filter starts in steady state
        a = fp[p + ChannelFp.lp_a]
        # a = 1: no filter, and the value passes bit-exact (s + 1*(x - s) may round).
        lp = x if a == 1.0 else st[s + ChannelState.lp] + a * (x - st[s + ChannelState.lp])
        st[s + ChannelState.lp] = lp
        fs = fp[p + ChannelFp.full_scale]
        y = min(max(lp, -fs), fs)
        lsb = fp[p + ChannelFp.lsb]
        if lsb > 0.0:
            y = np.floor(y / lsb + 0.5) * lsb
        ring = s + ChannelState.ring
        if k == 0:
            for q in range(ring_n):
                st[ring + q] = y
        st[ring + k % ring_n] = y
        d = int(fp[p + ChannelFp.delay])
        out[c] = st[ring + (k - d + ring_n) % ring_n]  # d < ring_n: never negative
    st[SensorState.k] = k + 1
