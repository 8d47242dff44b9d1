"""Suspension performance measures (REFERENCE section 7) and the per-run metrics dict.

All signals are deviations from static equilibrium (REFERENCE section 1): suspension
travel x = zs - zu and tyre deflection zu - zr.  The dynamic tyre load kt*(zu - zr) is
positive when the tyre unloads, so the wheel lifts off where it reaches the static load.
"""

from __future__ import annotations

import math
from types import MappingProxyType

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from semiactive.base.errors import ConfigError, check_positive
from semiactive.base.layout import layout
from semiactive.metrics.iso2631 import (
    MIN_FS,
    _finite_array,
    _signal_1d,
    apply_weighting,
    comfort_label,
    mtvv,
    rms,
    vdv,
)

__all__ = [
    "G_STANDARD",
    "METRIC_UNITS",
    "RUN_METRIC_UNITS",
    "RUNNING_RMS_WINDOW",
    "UNIFORM_RTOL",
    "compute_metrics",
    "dynamic_tyre_load",
    "improvement",
    "static_tyre_load",
]

G_STANDARD = 9.80665
"""Standard gravity [m/s^2]."""

RUNNING_RMS_WINDOW = 1.0
"""Integration time of the running RMS behind ``mtvv_wk`` [s] (ISO 2631-1)."""

UNIFORM_RTOL = 1e-3
"""Largest accepted deviation of a time step from the mean step, relative to it [-]."""

METRIC_UNITS = MappingProxyType(
    {
        "rms_body_acc": "m/s^2",
        "rms_body_acc_wk": "m/s^2",
        "vdv_wk": "m/s^1.75",
        "mtvv_wk": "m/s^2",
        "crest_factor_wk": "-",
        "comfort": "label",
        "rms_susp_travel": "m",
        "peak_susp_travel": "m",
        "rms_tyre_load": "N",
        "tyre_load_ratio": "-",
        "max_tyre_load_ratio": "-",
        "lift_off_count": "-",
        "lift_off_time": "s",
        "stroke_exceeded": "bool",
    }
)
"""Unit of every key :func:`compute_metrics` can return, in its order of keys."""

RUN_METRIC_UNITS = MappingProxyType(
    {
        "controller_step_us": "us",
        "deadline_misses": "-",
        "capped_steps": "-",
        "realtime_factor": "-",
    }
)
"""Units of the metrics a simulation result adds to :data:`METRIC_UNITS`
(:meth:`semiactive.simulation.SimulationResult.from_run`): controller step latency
percentiles, deadline misses, integration steps whose subdivision hit ``MAX_SPLIT``, and the
kernel's real-time factor."""


def dynamic_tyre_load(tyre_defl: ArrayLike, kt: float) -> NDArray[np.float64]:
    """Dynamic tyre load kt*(zu - zr).

    Parameters
    ----------
    tyre_defl : array_like
        Tyre deflection zu - zr from static equilibrium [m].
    kt : float
        Tyre vertical stiffness [N/m], > 0.

    Returns
    -------
    ndarray
        Dynamic tyre load [N]; positive values unload the tyre.
    """
    kt = check_positive("kt", kt, "N/m")
    return kt * _finite_array("tyre_defl", tyre_defl)


def tyre_load(
    tyre_defl: ArrayLike, kt: float, ms: float, mu: float, *, unilateral: bool = True
) -> NDArray[np.float64]:
    """Total tyre contact force (ms + mu) g - kt*(zu - zr) [N].

    Parameters
    ----------
    tyre_defl : array_like
        Tyre deflection zu - zr from static equilibrium [m].
    kt : float
        Tyre stiffness [N/m].
    ms, mu : float
        Sprung and unsprung mass [kg].
    unilateral : bool
        Clip at zero (a tyre cannot pull: the wheel has lifted off).  ``False`` gives the
        linear tyre's force, negative where it would pull.
    """
    f = static_tyre_load(ms, mu) - float(kt) * np.asarray(tyre_defl, dtype=float)
    return np.maximum(f, 0.0) if unilateral else f


def lift_offs(load: ArrayLike, fs: float) -> tuple[int, float]:
    """Number and total duration [s] of the intervals where the tyre load is <= 0.

    Parameters
    ----------
    load : array_like
        Total tyre load [N] on a uniform grid (:func:`tyre_load`).
    fs : float
        Sample rate [Hz].
    """
    off = np.asarray(load, dtype=float) <= 0.0
    if off.size == 0:
        return 0, 0.0
    starts = int(off[0]) + int(np.count_nonzero(off[1:] & ~off[:-1]))
    return starts, float(np.count_nonzero(off)) / float(fs)


def static_tyre_load(ms: float, mu: float, g: float = G_STANDARD) -> float:
    """Static tyre load (ms + mu)*g.

    Parameters
    ----------
    ms : float
        Sprung mass [kg], > 0.
    mu : float
        Unsprung mass [kg], > 0.
    g : float
        Gravitational acceleration [m/s^2], > 0.

    Returns
    -------
    float
        Static tyre load [N].
    """
    ms = check_positive("ms", ms, "kg")
    mu = check_positive("mu", mu, "kg")
    g = check_positive("g", g, "m/s^2")
    return (ms + mu) * g


def improvement(baseline: float, controlled: float) -> float:
    """Improvement of a smaller-is-better measure: (baseline - controlled)/baseline*100.

    Parameters
    ----------
    baseline : float
        Measure of the reference system (e.g. passive) [any unit], > 0.
    controlled : float
        Same measure of the controlled system [same unit], >= 0.

    Returns
    -------
    float
        Improvement [%]; negative when the controlled system is worse.
    """
    baseline = check_positive("baseline", baseline)
    controlled = check_positive("controlled", controlled, allow_zero=True)
    return (baseline - controlled) / baseline * 100.0


def _time_grid(t: ArrayLike) -> tuple[NDArray[np.float64], float]:
    """Validate a uniform increasing time grid and return it with its sample rate [Hz]."""
    t = _signal_1d("t", t)
    if t.size < 2:
        raise ConfigError("t", f"{t.size} samples", ">= 2 samples")
    dt = (t[-1] - t[0]) / (t.size - 1)
    steps = np.diff(t)
    if not dt > 0.0 or np.max(np.abs(steps - dt)) > UNIFORM_RTOL * dt:
        raise ConfigError(
            "t",
            f"steps {steps.min():.6g} to {steps.max():.6g} s",
            f"a uniform increasing grid (steps within {UNIFORM_RTOL:g} of their mean)",
        )
    fs = 1.0 / dt
    if fs < MIN_FS:
        raise ConfigError("t", f"sample rate {fs:g} Hz", f">= {MIN_FS:g} Hz (ISO weighting)")
    return t, fs


def _checked_record(t, body_acc, susp_travel, tyre_defl, scan=True):
    """Validated record of :func:`compute_metrics`: (t, fs, signals by name).

    With ``scan``, one compiled scan checks the grid and that every value is finite; only
    when it finds a fault do the plain validators run, to name it (their messages).
    Without, the plain validators run (:func:`compute_metrics_plain`).
    """
    named = (("body_acc", body_acc), ("susp_travel", susp_travel), ("tyre_defl", tyre_defl))
    try:
        arrs = [np.asarray(x, dtype=float) for x in (t, body_acc, susp_travel, tyre_defl)]
    except (TypeError, ValueError):
        arrs = None
    fast = (
        scan
        and arrs is not None
        and all(a.ndim == 1 for a in arrs)
        and len({a.size for a in arrs}) == 1
        and arrs[0].size >= 2
    )
    if fast:
        tt = arrs[0]
        dt = float((tt[-1] - tt[0]) / (tt.size - 1))
        ok, dev = _scan_record(tt, arrs[1], arrs[2], arrs[3], dt)
        if ok and dt > 0.0 and dev <= UNIFORM_RTOL * dt and 1.0 / dt >= MIN_FS:
            return (
                tt,
                1.0 / dt,
                dict(zip(("body_acc", "susp_travel", "tyre_defl"), arrs[1:], strict=True)),
            )
    t, fs = _time_grid(t)
    signals = {}
    for name, x in named:
        arr = _signal_1d(name, x)
        if arr.size != t.size:
            raise ConfigError(name, f"{arr.size} samples", f"{t.size} samples (same as t)")
        signals[name] = arr
    return t, fs, signals


def _prepared(t, body_acc, susp_travel, tyre_defl, kt, ms, mu, settle, stroke, scan=True):
    """The checks both :func:`compute_metrics` and its plain twin make, in one place.

    Returns (t, fs, signals, f_static, kt, stroke, n_window, keep): the validated record
    (:func:`_checked_record`), static tyre load [N], the checked kt [N/m] and stroke [m],
    the running-RMS window [samples] and the mask of the samples at or after ``settle``.
    """
    t, fs, signals = _checked_record(t, body_acc, susp_travel, tyre_defl, scan=scan)
    f_static = static_tyre_load(ms, mu)
    kt = check_positive("kt", kt, "N/m")
    settle = check_positive("settle", settle, "s", allow_zero=True)
    if stroke is not None:
        stroke = check_positive("stroke", stroke, "m")

    n_window = round(RUNNING_RMS_WINDOW * fs)
    if t.size < n_window:
        raise ConfigError("t", f"duration {t[-1] - t[0]:g} s", f">= {RUNNING_RMS_WINDOW:g} s")
    # Tolerance so that a settle time on a grid point keeps that point despite rounding.
    keep = t >= settle - 1e-6 / fs
    if np.count_nonzero(keep) < n_window:
        latest = t[t.size - n_window]
        raise ConfigError(
            "settle",
            settle,
            f"[0, {latest:g}] [s] (at least {RUNNING_RMS_WINDOW:g} s of record must follow)",
        )
    return t, fs, signals, f_static, kt, stroke, n_window, keep


@numba.njit(cache=True, error_model="numpy")
def _scan_record(t, a, b, c, dt):
    """(all values finite, largest deviation of a time step from ``dt`` [s])."""
    ok = True
    dev = 0.0
    for i in range(t.shape[0]):
        ok &= np.isfinite(t[i]) and np.isfinite(a[i]) and np.isfinite(b[i]) and np.isfinite(c[i])
        if i > 0:
            dev = max(dev, abs((t[i] - t[i - 1]) - dt))
    return ok, dev


Stats = layout(
    "Stats", rms_acc=1, rms_aw=1, sum_aw4=1, mtvv=1, max_abs_aw=1, rms_travel=1,
    peak_travel=1, rms_fdyn=1, max_fdyn=1, lift_offs=1, lift_samples=1,
)  # fmt: skip
"""Named layout of the statistics vector of :func:`_record_stats`."""


@numba.njit(cache=True, error_model="numpy")
def _record_stats(acc, aw, travel, tyre_defl, i0, n_window, kt, f_static):
    """The statistics of :func:`compute_metrics` over samples ``i0:`` in one pass.

    ``aw`` is the weighted acceleration over the whole record; the running RMS uses
    windows of ``n_window`` samples lying inside ``i0:`` (the same full windows as
    :func:`semiactive.metrics.iso2631.running_rms`, by the same cumulative sum).  The
    tyre is lifted off where the total load f_static - kt*tyre_defl <= 0.  Returns a
    vector in the :data:`Stats` layout.
    """
    n = acc.shape[0] - i0
    s_acc = 0.0
    s_aw = 0.0
    s_aw4 = 0.0
    s_tr = 0.0
    s_f = 0.0
    max_aw = 0.0
    peak_tr = 0.0
    max_f = -np.inf
    lifts = 0
    lift_n = 0
    was_off = False
    cum = np.empty(n + 1)
    cum[0] = 0.0
    for k in range(n):
        i = i0 + k
        a = acc[i]
        s_acc += a * a
        w = aw[i]
        w2 = w * w
        s_aw += w2
        s_aw4 += w2 * w2
        cum[k + 1] = cum[k] + w2
        max_aw = max(max_aw, abs(w))
        x = travel[i]
        s_tr += x * x
        peak_tr = max(peak_tr, abs(x))
        f = kt * tyre_defl[i]
        s_f += f * f
        max_f = max(max_f, f)
        off = f_static - f <= 0.0
        lift_n += off
        lifts += off and not was_off
        was_off = off
    run = 0.0
    for k in range(n - n_window + 1):
        # Differences of the cumulative sum may round slightly below 0 after a quiet stretch.
        run = max(run, (cum[k + n_window] - cum[k]) / n_window)
    out = np.empty(Stats.size)
    out[Stats.rms_acc] = np.sqrt(s_acc / n)
    out[Stats.rms_aw] = np.sqrt(s_aw / n)
    out[Stats.sum_aw4] = s_aw4
    out[Stats.mtvv] = np.sqrt(run)
    out[Stats.max_abs_aw] = max_aw
    out[Stats.rms_travel] = np.sqrt(s_tr / n)
    out[Stats.peak_travel] = peak_tr
    out[Stats.rms_fdyn] = np.sqrt(s_f / n)
    out[Stats.max_fdyn] = max_f
    out[Stats.lift_offs] = lifts
    out[Stats.lift_samples] = lift_n
    return out


def compute_metrics(
    t: ArrayLike,
    body_acc: ArrayLike,
    susp_travel: ArrayLike,
    tyre_defl: ArrayLike,
    *,
    kt: float,
    ms: float,
    mu: float,
    settle: float = 0.0,
    stroke: float | None = None,
) -> dict[str, float | str | bool]:
    """Ride comfort, working space and road holding measures of one run.

    The Wk filter runs over the whole record, so that its start-up transient dies out
    during the settling time; all statistics use only the samples with t >= ``settle``.

    Parameters
    ----------
    t : array_like
        Uniform time grid [s] (steps within :data:`UNIFORM_RTOL` of their mean), sample
        rate >= 100 Hz, at least 1 s of it at or after ``settle``.
    body_acc : array_like
        Body (sprung mass) vertical acceleration zs'' [m/s^2].
    susp_travel : array_like
        Suspension travel zs - zu from static equilibrium [m].
    tyre_defl : array_like
        Tyre deflection zu - zr from static equilibrium [m].
    kt : float
        Tyre vertical stiffness [N/m].
    ms : float
        Sprung mass [kg].
    mu : float
        Unsprung mass [kg].
    settle : float
        Start of the evaluated part of the record [s], >= 0.
    stroke : float, optional
        Allowed travel from static equilibrium in either direction, ``|zs - zu| <= stroke``
        [m] (the paper's +-0.1 m gives 0.1; a damper centred at rest allows half its total
        stroke).  When given, ``stroke_exceeded`` is added.

    Returns
    -------
    dict
        Keys and units as in :data:`METRIC_UNITS`:

        - ``rms_body_acc``: RMS of body_acc [m/s^2]
        - ``rms_body_acc_wk``: RMS of the Wk-weighted body_acc a_w [m/s^2]
        - ``vdv_wk``: vibration dose value of a_w [m/s^1.75]
        - ``mtvv_wk``: maximum 1 s running RMS of a_w [m/s^2]
        - ``crest_factor_wk``: max|a_w| / RMS a_w [-] (NaN if a_w is identically zero)
        - ``comfort``: ISO 2631-1 Annex C label of ``rms_body_acc_wk``
        - ``rms_susp_travel``, ``peak_susp_travel``: RMS and max of ``|zs - zu|`` [m]
        - ``rms_tyre_load``: RMS of the dynamic tyre load kt*(zu - zr) [N]
        - ``tyre_load_ratio``: rms_tyre_load / ((ms + mu) g) [-]
        - ``max_tyre_load_ratio``: largest unloading max(kt*(zu - zr)) / ((ms + mu) g) [-];
          the wheel lifts off where it is >= 1 (compressive peaks do not count)
        - ``lift_off_count``, ``lift_off_time``: number of lift-offs (a lift-off under way
          at ``settle`` counts) and their total duration [s] (:func:`lift_offs`)
        - ``stroke_exceeded``: peak_susp_travel > stroke (only if ``stroke`` is given)
    """
    t, fs, signals, f_static, kt, stroke, n_window, keep = _prepared(
        t, body_acc, susp_travel, tyre_defl, kt, ms, mu, settle, stroke, scan=True
    )

    # All statistics in one compiled pass over the kept samples (the plain twin,
    # compute_metrics_plain, takes one numpy pass per measure: 10x the time of a 10 s run).
    i0 = int(np.argmax(keep))
    aw = apply_weighting(signals["body_acc"], fs, "wk")
    st = _record_stats(
        signals["body_acc"],
        aw,
        signals["susp_travel"],
        signals["tyre_defl"],
        i0,
        n_window,
        kt,
        f_static,
    ).tolist()  # fmt: skip (Python floats)
    rms_aw = st[Stats.rms_aw]
    crest = st[Stats.max_abs_aw] / rms_aw if rms_aw > 0.0 else math.nan
    out: dict[str, float | str | bool] = {
        "rms_body_acc": st[Stats.rms_acc],
        "rms_body_acc_wk": rms_aw,
        "vdv_wk": (st[Stats.sum_aw4] / fs) ** 0.25,
        "mtvv_wk": st[Stats.mtvv],
        "crest_factor_wk": crest,
        "comfort": comfort_label(rms_aw),
        "rms_susp_travel": st[Stats.rms_travel],
        "peak_susp_travel": st[Stats.peak_travel],
        "rms_tyre_load": st[Stats.rms_fdyn],
        "tyre_load_ratio": st[Stats.rms_fdyn] / f_static,
        "max_tyre_load_ratio": st[Stats.max_fdyn] / f_static,
        "lift_off_count": int(st[Stats.lift_offs]),
        "lift_off_time": st[Stats.lift_samples] / fs,
    }
    if stroke is not None:
        out["stroke_exceeded"] = bool(out["peak_susp_travel"] > stroke)
    return out


def compute_metrics_plain(
    t: ArrayLike,
    body_acc: ArrayLike,
    susp_travel: ArrayLike,
    tyre_defl: ArrayLike,
    *,
    kt: float,
    ms: float,
    mu: float,
    settle: float = 0.0,
    stroke: float | None = None,
) -> dict[str, float | str | bool]:
    """Plain-numpy twin of :func:`compute_metrics` (same arguments and keys).

    The definitions in numpy vector operations, one measure at a time; the tests check
    the compiled single pass of :func:`compute_metrics` against it.
    """
    t, fs, signals, f_static, kt, stroke, n_window, keep = _prepared(
        t, body_acc, susp_travel, tyre_defl, kt, ms, mu, settle, stroke, scan=False
    )

    aw = apply_weighting(signals["body_acc"], fs, "wk")[keep]
    travel = signals["susp_travel"][keep]
    f_dyn = dynamic_tyre_load(signals["tyre_defl"][keep], kt)
    rms_aw = rms(aw)
    crest = float(np.max(np.abs(aw)) / rms_aw) if rms_aw > 0.0 else math.nan

    out: dict[str, float | str | bool] = {
        "rms_body_acc": rms(signals["body_acc"][keep]),
        "rms_body_acc_wk": rms_aw,
        "vdv_wk": vdv(aw, fs),
        "mtvv_wk": mtvv(aw, fs, RUNNING_RMS_WINDOW),
        "crest_factor_wk": crest,
        "comfort": comfort_label(rms_aw),
        "rms_susp_travel": rms(travel),
        "peak_susp_travel": float(np.max(np.abs(travel))),
        "rms_tyre_load": rms(f_dyn),
        "tyre_load_ratio": rms(f_dyn) / f_static,
        "max_tyre_load_ratio": float(np.max(f_dyn)) / f_static,
    }
    n_lift, t_lift = lift_offs(tyre_load(signals["tyre_defl"][keep], kt, ms, mu), fs)
    out["lift_off_count"] = n_lift
    out["lift_off_time"] = t_lift
    if stroke is not None:
        out["stroke_exceeded"] = bool(out["peak_susp_travel"] > stroke)
    return out
