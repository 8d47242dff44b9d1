"""Plots of result tables: time series and power spectral densities.

Figures are built with :class:`matplotlib.figure.Figure` on an Agg canvas, never through
``pyplot``: nothing is displayed, no global backend is switched, and figures are freed
when dropped, so the functions are safe in scripts, servers, tests and notebooks alike.
Each column keeps the same colour in every figure (the ``tab10`` cycle, by position).
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from scipy.signal import welch

from semiactive.base.errors import ConfigError
from semiactive.io.atomic import atomic_path
from semiactive.io.results import ResultTable, read_table

__all__ = [
    "COLORS",
    "DEFAULT_COLUMNS",
    "DPI",
    "plot_psd",
    "plot_result_file",
    "plot_timeseries",
]

#: Columns plotted by default when present (typical ``simulate`` output).
DEFAULT_COLUMNS = ("road", "body_acc", "susp_travel", "tyre_defl", "damper_force", "voltage")

#: Colour cycle (matplotlib ``tab10``); column ``i`` of a selection gets ``COLORS[i % 10]``.
COLORS = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
)

#: Resolution of saved figures [dots per inch].
DPI = 120

#: Welch segment length [s]: 4 s resolves 0.25 Hz, below the body mode (~1 Hz).
PSD_SEGMENT = 4.0

_TIME = "t"
_WIDTH = 8.0  # figure width [in]
_ROW_HEIGHT = 1.9  # height per subplot [in]
_ROUNDOFF = 1e3  # PSD floor: this many ulps of the signal amplitude


def _select(table: ResultTable, columns: Sequence[str] | None) -> list[str]:
    """Return the columns to plot: explicit ones (validated) or the defaults."""
    if columns is None:
        chosen = [c for c in DEFAULT_COLUMNS if c in table.columns]
        return chosen or [c for c in table.columns if c != _TIME]
    if isinstance(columns, str):
        columns = [columns]
    chosen = list(columns)
    valid = [c for c in table.columns if c != _TIME]
    for name in chosen:
        if name not in valid:
            raise ConfigError("columns", name, f"one of {valid}")
    if not chosen:
        raise ConfigError("columns", columns, f"a non-empty selection of {valid}")
    return chosen


def _unit(table: ResultTable, name: str) -> str:
    return table.units.get(name, "") or "-"


def _squared(unit: str) -> str:
    # "m" -> "m^2", "m/s^2" -> "(m/s^2)^2": parenthesise compound units only.
    return f"{unit}^2" if re.fullmatch(r"[A-Za-z]+", unit) else f"({unit})^2"


def _psd_label(unit: str) -> str:
    return "PSD [1/Hz]" if unit == "-" else f"PSD [{_squared(unit)}/Hz]"


def _new_figure(n_rows: int) -> Figure:
    fig = Figure(figsize=(_WIDTH, 0.6 + _ROW_HEIGHT * n_rows), dpi=DPI, layout="tight")
    FigureCanvasAgg(fig)
    return fig


def _color(chosen: list[str], name: str) -> str:
    return COLORS[chosen.index(name) % len(COLORS)]


def _time_axis(table: ResultTable) -> tuple[np.ndarray, str]:
    if _TIME in table.columns:
        return np.asarray(table.columns[_TIME], dtype=float), "time [s]"
    return np.arange(table.n_rows, dtype=float), "sample [-]"


def _sampling_rate(table: ResultTable) -> float:
    """Return the sampling rate [Hz] of the uniformly sampled column ``t``."""
    if _TIME not in table.columns:
        raise ConfigError("table.columns", list(table.columns), "a table with a 't' column [s]")
    t = np.asarray(table.columns[_TIME], dtype=float)
    dt = np.diff(t)
    if dt.size < 1 or not np.all(np.isfinite(dt)) or np.any(dt <= 0):
        raise ConfigError("table.t", f"{t.size} samples", "at least 2 increasing times [s]")
    step = float(np.median(dt))
    # Welch assumes a uniform grid; 1 % tolerates rounding of printed times.
    if np.max(np.abs(dt - step)) > 0.01 * step:
        raise ConfigError("table.t", "non-uniform time steps", "uniformly sampled times [s]")
    return 1.0 / step


def plot_timeseries(
    table: ResultTable, columns: Sequence[str] | None = None, *, ax: Axes | None = None
) -> Figure:
    """Plot columns against time, one subplot per column.

    Parameters
    ----------
    table : ResultTable
        Result table; column ``t`` [s] is the abscissa (sample index if absent).
    columns : sequence of str, optional
        Columns to plot.  Default: those of :data:`DEFAULT_COLUMNS` present, else every
        column except ``t``.
    ax : matplotlib.axes.Axes, optional
        Draw every column on this axes (legend with units) instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn on.

    Raises
    ------
    ConfigError
        If a requested column does not exist.
    """
    chosen = _select(table, columns)
    t, xlabel = _time_axis(table)
    if ax is not None:
        for name in chosen:
            ax.plot(t, table.columns[name], color=_color(chosen, name), lw=0.8,
                    label=f"{name} [{_unit(table, name)}]")  # fmt: skip
        units = {_unit(table, name) for name in chosen}
        ax.set_xlabel(xlabel)
        ax.set_ylabel(f"value [{units.pop()}]" if len(units) == 1 else "value [mixed]")
        ax.legend(loc="best", fontsize="small")
        ax.grid(True, alpha=0.3)
        return ax.figure

    fig = _new_figure(len(chosen))
    axes = fig.subplots(len(chosen), 1, sharex=True, squeeze=False)[:, 0]
    for a, name in zip(axes, chosen, strict=True):
        a.plot(t, table.columns[name], color=_color(chosen, name), lw=0.8)
        a.set_ylabel(f"{name} [{_unit(table, name)}]")
        a.grid(True, alpha=0.3)
    axes[-1].set_xlabel(xlabel)
    return fig


def plot_psd(table: ResultTable, columns: Sequence[str] | None = None) -> Figure:
    """Plot the one-sided Welch power spectral density of columns on log-log axes.

    The segment length is ``min(n, 4 s * fs)`` samples (Hann window, 50 % overlap,
    linear detrend removed per segment); the zero-frequency bin is not shown.

    Parameters
    ----------
    table : ResultTable
        Result table with a uniformly sampled column ``t`` [s].
    columns : sequence of str, optional
        Columns to plot, default as in :func:`plot_timeseries`.

    Returns
    -------
    matplotlib.figure.Figure
        One subplot per column, labelled ``PSD [unit^2/Hz]`` against ``frequency [Hz]``.

    Raises
    ------
    ConfigError
        If a column does not exist or ``t`` is missing or not uniformly sampled.
    """
    chosen = _select(table, columns)
    fs = _sampling_rate(table)
    nperseg = max(2, min(table.n_rows, round(PSD_SEGMENT * fs)))
    fig = _new_figure(len(chosen))
    axes = fig.subplots(len(chosen), 1, sharex=True, squeeze=False)[:, 0]
    for a, name in zip(axes, chosen, strict=True):
        x = np.asarray(table.columns[name], dtype=float)
        ok = np.isfinite(x)
        if not ok.any():  # a signal not measured (e.g. a rig's tyre deflection on hardware)
            a.text(0.5, 0.5, "not measured (NaN)", transform=a.transAxes, ha="center",
                   va="center", color="0.4")  # fmt: skip
            a.set_xscale("log")
            a.set_yticks([])
            a.set_ylabel(_psd_label(_unit(table, name)))
            a.set_title(name, fontsize="small", loc="left")
            continue
        if not ok.all():  # gaps: interpolated over the finite samples
            i = np.arange(x.size)
            x = np.interp(i, i[ok], x[ok])
        f, pxx = welch(x, fs=fs, nperseg=nperseg, detrend="linear", scaling="density")
        # Below the round-off floor of the data a PSD is numerical noise (e.g. 1e-36 for a
        # constant voltage): hide it, and the DC bin, which log axes cannot show anyway.
        scale = float(np.max(np.abs(x))) if x.size else 0.0
        floor = (_ROUNDOFF * np.finfo(float).eps * scale) ** 2 / fs
        keep = (f > 0) & (pxx > floor) & np.isfinite(pxx)
        a.set_xscale("log")
        if np.any(keep):
            a.plot(f[keep], pxx[keep], color=_color(chosen, name), lw=0.8, label=name)
            a.set_yscale("log")
        else:
            a.text(0.5, 0.5, "no fluctuation (PSD = 0)", transform=a.transAxes,
                   ha="center", va="center", color="0.4")  # fmt: skip
            a.set_yticks([])
        a.set_ylabel(_psd_label(_unit(table, name)))
        a.set_title(name, fontsize="small", loc="left")
        a.grid(True, which="both", alpha=0.3)
    axes[-1].set_xlabel("frequency [Hz]")
    return fig


def _save(fig: Figure, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI)
    return path


def plot_result_file(
    path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    columns: Sequence[str] | None = None,
) -> list[Path]:
    """Read a result file and write ``timeseries.png`` and ``psd.png`` into ``out_dir``.

    Parameters
    ----------
    path : str or os.PathLike
        Result file (``.h5``, ``.hdf5``, ``.csv`` or ``.parquet``), or a rig recording
        (``.rec``, read by :func:`semiactive.io.results.read_table`).
    out_dir : str or os.PathLike
        Output directory, created if needed; existing images are replaced atomically.
    columns : sequence of str, optional
        Columns to plot, default as in :func:`plot_timeseries`.

    Returns
    -------
    list of pathlib.Path
        Paths of ``timeseries.png`` and ``psd.png``.
    """
    table = read_table(path)
    out = Path(out_dir)
    return [
        _save(plot_timeseries(table, columns), out / "timeseries.png"),
        _save(plot_psd(table, columns), out / "psd.png"),
    ]
