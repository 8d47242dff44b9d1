"""Suspension performance measures (REFERENCE section 7) and the per-run metrics dict.

All signals are deviations from static equilibrium (REFERENCE section 1): suspension
travel x = zs - zu and tyre deflection zu - zr.  The dynamic tyre load kt*(zu - zr) is
positive when the tyre unloads, so the wheel lifts off where it reaches the static load.
"""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike, NDArray

from semiactive.errors import ConfigError, check_positive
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
    t, fs = _time_grid(t)
    signals = {}
    for name, x in (("body_acc", body_acc), ("susp_travel", susp_travel), ("tyre_defl", tyre_defl)):
        arr = _signal_1d(name, x)
        if arr.size != t.size:
            raise ConfigError(name, f"{arr.size} samples", f"{t.size} samples (same as t)")
        signals[name] = arr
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
