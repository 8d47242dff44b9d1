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


@numba.njit(cache=True)
def _sosfilt_rows(sos, x, y):
    n_sec = sos.shape[0]
    for r in range(x.shape[0]):
        for i in range(x.shape[1]):
            y[r, i] = x[r, i]
        for s in range(n_sec):
            b0, b1, b2 = sos[s, 0], sos[s, 1], sos[s, 2]
            a1, a2 = sos[s, 4], sos[s, 5]
            z1 = 0.0
            z2 = 0.0
            for i in range(x.shape[1]):
                xi = y[r, i]
                yi = b0 * xi + z1
                z1 = b1 * xi - a1 * yi + z2
                z2 = b2 * xi - a2 * yi
                y[r, i] = yi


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
