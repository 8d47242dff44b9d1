"""Plain numpy twins of the compiled sensing kernels (independent, loop-free where possible)."""

from __future__ import annotations

import numpy as np

from semiactive.base.rng import rng_new_reference, rng_normal_reference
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


def kalman_sequence(est, y_seq: np.ndarray, f_seq: np.ndarray) -> dict[str, np.ndarray]:
    """Plain numpy steady-state Kalman filter of :mod:`semiactive.sensing.estimator`.

    ``y_seq`` (n, N_CHANNELS) sensor outputs, ``f_seq`` (n,) the force input of each step
    (taken as given, so the filter algebra is checked on its own).  Matrices with numpy's
    ``@``; the displacement outputs with scipy's ``lfilter`` (:func:`highpass`) on the
    cumulative trapezoid of the body velocity.
    """
    from scipy.integrate import cumulative_trapezoid

    from semiactive.sensing.estimator import ROW_CHANNEL, KfX, KfY, highpass

    n = y_seq.shape[0]
    rows = [getattr(KfY, r) for r in est.rows]
    chans = [ROW_CHANNEL[r] for r in est.rows]
    k = est.gain[:, rows]
    c = est.c[rows]
    d = est.d[rows]
    x = np.zeros(est.ad.shape[0])
    if "road" in est.rows:
        x[[KfX.zs, KfX.zu, KfX.zr]] = y_seq[0, ROW_CHANNEL["road"]]
    for row, at, cnt, _, _ in est.lags:  # sensor states: steady on the first sample
        x[at : at + cnt] = y_seq[0, ROW_CHANNEL[row]]
    xs = np.empty((n, x.size))
    for i in range(n):
        if i:
            x = est.ad @ x + est.bd * f_seq[i - 1]
        nu = y_seq[i, chans] - (c @ x + d * f_seq[i])
        x = x + k @ nu
        xs[i] = x
    dt = est.dt
    pos = cumulative_trapezoid(xs[:, KfX.vs], dx=dt, initial=0.0)
    zu = pos - (xs[:, KfX.zs] - xs[:, KfX.zu])
    zr = zu - (xs[:, KfX.zu] - xs[:, KfX.zr])
    fc = est.disp_cutoff_hz
    return {
        "x": xs,
        "body_disp": highpass(pos, fc, dt),
        "wheel_disp": highpass(zu, fc, dt),
        "road": highpass(zr, fc, dt),
        "body_vel": xs[:, KfX.vs],
        "wheel_vel": xs[:, KfX.vu],
        "susp_vel": xs[:, KfX.vs] - xs[:, KfX.vu],
        "damper_force": f_seq + est.c_lin * (xs[:, KfX.vs] - xs[:, KfX.vu]),
    }


def riccati_doubling(a, c, q, r, n_iter: int = 60) -> np.ndarray:
    """A-priori covariance of the steady-state Kalman filter, the stabilising solution of
    P = A P A' - A P C' (C P C' + R)^-1 C P A' + Q, by the structured doubling algorithm
    (Chu, Fan, Lin 2005) applied to the dual control form (A', C'): independent of scipy's
    solve_discrete_are (a Schur method)."""
    ak = a.T.copy()
    g = c.T @ np.linalg.solve(r, c)
    h = q.copy()
    eye = np.eye(a.shape[0])
    for _ in range(n_iter):
        w = np.linalg.inv(eye + g @ h)
        a_next = ak @ w @ ak
        g = g + ak @ w @ g @ ak.T
        h = h + ak.T @ h @ w @ ak
        ak = a_next
        if np.max(np.abs(ak)) < 1e-300:
            break
    return 0.5 * (h + h.T)


def sensor_augmented(ad, bd, c, d, sensors, dt):
    """The filter's model with the sensors' low-pass and delay, built from the definition.

    Per used row, in row order, the sensor states of the row are the low-passed outputs
    ``s_{k-1} .. s_{k-m}``, ``m = max(delay, 1 if filtered)``: ``s_k = (1-a) s_{k-1} + a
    (c x_k + d F_k)`` then a shift register (``np.eye(m, k=-1)``); the row reads ``s_{k-delay}``
    (delay >= 1) or ``s_k`` itself (delay 0).  Written with ``np.block`` from scratch, not
    from :func:`semiactive.sensing.estimator.augment_sensors`.
    """
    from semiactive.sensing.estimator import KfY

    nx = ad.shape[0]
    a_blocks, b_parts, c_new, d_new = [ad], [bd], c.copy(), d.copy()
    couple = []  # (rows of the sensor block's dependence on x)
    for row in KfY._fields[:-1]:
        if not sensors.has(row):
            continue
        ch = sensors.channels[row]
        a = 1.0 if ch.cutoff_hz is None else 1.0 - np.exp(-2 * np.pi * ch.cutoff_hz * dt)
        m = max(ch.delay, 1 if ch.cutoff_hz is not None else 0)
        if m == 0:
            continue
        r = getattr(KfY, row)
        blk = np.eye(m, k=-1)
        blk[0, 0] = 1.0 - a
        first = np.zeros((m, 1))
        first[0, 0] = 1.0
        a_blocks.append(blk)
        couple.append((first * a) @ c[r : r + 1])
        b_parts.append(first[:, 0] * a * d[r])
        read = np.zeros(m)
        if ch.delay >= 1:
            read[ch.delay - 1] = 1.0
            c_row, d_r = np.zeros(nx), 0.0
        else:
            read[0] = 1.0 - a
            c_row, d_r = a * c[r], a * d[r]
        c_new = np.hstack([c_new, np.zeros((c_new.shape[0], m))])
        c_new[r] = np.concatenate([c_row, np.zeros(c_new.shape[1] - nx - m), read])
        d_new[r] = d_r
    sizes = [b.shape[0] for b in a_blocks]
    n = sum(sizes)
    big = np.zeros((n, n))
    big[:nx, :nx] = ad
    pos = nx
    for blk, cpl in zip(a_blocks[1:], couple, strict=True):
        m = blk.shape[0]
        big[pos : pos + m, pos : pos + m] = blk
        big[pos : pos + m, :nx] = cpl
        pos += m
    return big, np.concatenate(b_parts), c_new, d_new
