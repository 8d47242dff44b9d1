"""Cascaded biquad filtering (second-order sections), compiled.

The same recursion as :func:`scipy.signal.sosfilt` (transposed direct form II, starting
from rest), written here because importing :mod:`scipy.signal` costs about a second of
start-up (it imports :mod:`scipy.stats`), and every simulation computes its weighted
metrics with it.  ``tests/metrics/test_sos.py`` checks it against scipy.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray


@numba.njit(cache=True, error_model="numpy")
def _sosfilt_rows(sos, x, y):
    # Samples outer, sections inner: each section's recursion is a chain of dependent
    # multiply-adds, and the chains of different sections are independent, so the
    # processor overlaps them (3x faster than a section at a time, the same operations
    # on the same values, so the same bits).
    n_sec = sos.shape[0]
    z1 = np.zeros(n_sec)
    z2 = np.zeros(n_sec)
    for r in range(x.shape[0]):
        z1[:] = 0.0
        z2[:] = 0.0
        for i in range(x.shape[1]):
            v = x[r, i]
            for s in range(n_sec):
                yi = sos[s, 0] * v + z1[s]
                z1[s] = sos[s, 1] * v - sos[s, 4] * yi + z2[s]
                z2[s] = sos[s, 2] * v - sos[s, 5] * yi
                v = yi
            y[r, i] = v


def sosfilt(sos: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Filter ``x`` along its last axis with the sections ``sos`` (shape (n, 6), a0 = 1).

    Parameters
    ----------
    sos : ndarray, shape (n_sections, 6)
        ``[b0, b1, b2, a0, a1, a2]`` per section, normalised so that a0 = 1.
    x : ndarray
        Signal(s) [any unit], filtered along the last axis.

    Returns
    -------
    ndarray
        Filtered signal, same shape as ``x`` (float64).
    """
    sos = np.ascontiguousarray(sos, dtype=np.float64)
    if not np.all(sos[:, 3] == 1.0):
        sos = sos / sos[:, 3:4]
    x = np.asarray(x, dtype=np.float64)
    if x.size == 0:
        return x.copy()
    flat = np.ascontiguousarray(x.reshape(-1, x.shape[-1]) if x.ndim else x.reshape(1, 1))
    y = np.empty_like(flat)
    _sosfilt_rows(sos, flat, y)
    return y.reshape(x.shape)
