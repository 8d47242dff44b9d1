"""Figures of the paper study, drawn from its saved runs only (no simulation).

:func:`make_figures` reads ``<out>/runs/*.h5`` (written by
:func:`semiactive.studies.runner.run_study`) and writes PNGs into ``<out>/figures/``: the
paper's Figures 18-21 redrawn from our runs, body-acceleration spectra, RMS bar charts and
figures of the online DE.  A figure whose runs are missing is skipped (its name and the
reason are reported through ``skipped``) instead of failing the whole set, and a stale PNG
of a skipped figure is removed so that the folder always matches the report.

Every controller keeps one colour in every figure (:data:`CONTROLLER_COLORS`).  Figures are
built on :class:`matplotlib.figure.Figure` with an Agg canvas, never through ``pyplot``.
"""

from __future__ import annotations

import functools
import zlib
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from matplotlib.ticker import NullFormatter

from semiactive.io.atomic import atomic_path
from semiactive.io.results import ResultTable, read_table
from semiactive.metrics.spectral import MIN_SAMPLES, psd
from semiactive.plotting import COLORS
from semiactive.studies.paper import PAPER_CONTROLLERS, ROADS, controllers
from semiactive.studies.tables import load_runs, summary

__all__ = [
    "CAPTIONS",
    "CONTROLLER_COLORS",
    "CONTROLLER_LABELS",
    "CONTROLLER_LINESTYLES",
    "DPI",
    "FIGURES_DIR",
    "FIGURE_NAMES",
    "controller_color",
    "controller_label",
    "make_figures",
]

#: Sub-folder of the study folder that receives the PNGs.
FIGURES_DIR = "figures"

#: Resolution of the PNGs [dots per inch].
DPI = 150

#: One fixed colour per controller, used by every figure of the study.
CONTROLLER_COLORS: dict[str, str] = {
    "passive": "#4d4d4d",
    "fuzzy-pid": "#1f77b4",
    "fuzzy-de-pid": "#d62728",
    "skyhook": "#2ca02c",
    "groundhook": "#ff7f0e",
    "hybrid": "#9467bd",
    "mr-0V": "#8c564b",
    "mr-vmax": "#e377c2",
    "fuzzy-de-pid-acc": "#17becf",
}

#: Line styles that differ from solid: Fuzzy-PID is dashed and drawn on top, so that it stays
#: visible where it overlays Fuzzy-DE-PID.
CONTROLLER_LINESTYLES: dict[str, tuple[str | tuple, int]] = {
    "fuzzy-pid": ((0, (5, 2)), 3),
}

#: Display names of the controller keys.
CONTROLLER_LABELS: dict[str, str] = {
    "passive": "Passive",
    "fuzzy-pid": "Fuzzy-PID",
    "fuzzy-de-pid": "Fuzzy-DE-PID",
    "skyhook": "Skyhook",
    "groundhook": "Groundhook",
    "hybrid": "Hybrid",
    "mr-0V": "MR 0 V",
    "mr-vmax": "MR v_max",
    "fuzzy-de-pid-acc": "Fuzzy-DE-PID (acc. objective)",
}

#: Figure file names in report order.
FIGURE_NAMES = (
    "fig18_susp_travel_time.png",
    "fig19_susp_travel_spectra.png",
    "fig20_random_time.png",
    "fig21_random_psd.png",
    "body_acc_psd.png",
    "rms_bar.png",
    "rms_bar_rig.png",
    "de_gains.png",
    "de_improved.png",
    "de_generations.png",
    "de_latency.png",
)

#: Captions of the figures (the report adds run-dependent details).
CAPTIONS: dict[str, str] = {
    "fig18_susp_travel_time.png": (
        "Suspension travel after settling on the 2 Hz sine roads of 4, 8 and 12 cm "
        "(vehicle paper-sim), passive against Fuzzy-PID and Fuzzy-DE-PID; dashed lines: "
        "the +-0.1 m travel limit (cf. the paper's Figure 18)."
    ),
    "fig19_susp_travel_spectra.png": (
        "Amplitude spectra of the settled suspension travel on the sine roads (Hann window, "
        "amplitude-corrected, so a line's height is the amplitude of that harmonic) "
        "(cf. the paper's Figure 19)."
    ),
    "fig20_random_time.png": (
        "Random road (9 cm, seed 1, paper-sim): road elevation, body acceleration and "
        "suspension travel after settling (cf. the paper's Figure 20)."
    ),
    "fig21_random_psd.png": (
        "Welch PSDs of the suspension travel and the body acceleration on the random road "
        "(seed 1, settled part) (cf. the paper's Figure 21)."
    ),
    "body_acc_psd.png": (
        "PSDs of the body acceleration per road (paper-sim, settled part; Welch averages "
        "over segments and seeds on random roads, one Hann segment over the record on the "
        "periodic sine roads); shaded: the 4-8 Hz band where ISO 2631-1 weights vertical "
        "vibration most."
    ),
    "rms_bar.png": (
        "RMS body acceleration per road and controller (paper-sim): mean over seeds with "
        "95 % Student-t confidence intervals (sine roads are deterministic: one run, no "
        "interval)."
    ),
    "rms_bar_rig.png": (
        "As the previous figure for the test-rig vehicle (paper-rig), with the paper's "
        "damper model."
    ),
    "de_gains.png": (
        "Gains on the 4 cm sine (paper-sim, settled part): those applied by Fuzzy-DE-PID "
        "(DE result, or the fuzzy gains when DE finds nothing better) against the "
        "Fuzzy-PID schedule."
    ),
    "de_improved.png": (
        "Fraction of control steps in which the online DE found gains with a lower "
        "predicted IAE than the fuzzy gains, per road (mean over runs and seeds)."
    ),
    "de_generations.png": (
        "Histogram of DE generations per control step, pooled over all Fuzzy-DE-PID runs "
        "of paper-sim (0: the initial population already held a better candidate, or "
        "the objective was flat over the population)."
    ),
    "de_latency.png": (
        "Controller step latency per controller (paper-sim): median over runs of the "
        "per-run p50, and the largest per-run p99 and maximum; dashed line: the control "
        "period (deadline).  These are wall-clock figures of the machine that ran the "
        "study, not properties of the algorithm."
    ),
}

_SIM = "paper-sim"
_RIG = "paper-rig"
_SINES = ("sine-4cm", "sine-8cm", "sine-12cm")
_RANDOM = "random-9cm"
_PSD_CONTROLLERS = ("passive", "fuzzy-pid", "fuzzy-de-pid", "skyhook")
_TIME_WINDOW = 2.0  # shown after settling on sines [s]: four periods at 2 Hz
_RANDOM_WINDOW = 4.0  # shown after settling on the random road [s]
_F_MAX = 50.0  # upper frequency of spectra [Hz]
_WIDTH = 8.0  # figure width [in]
_MM = 1e3  # m -> mm


class _Missing(Exception):
    """The runs a figure needs are not in the study folder."""


def controller_color(key: str) -> str:
    """Fixed colour of a controller key.

    Parameters
    ----------
    key : str
        Controller key of the study, e.g. ``"fuzzy-pid"``.

    Returns
    -------
    str
        Hex colour; keys outside :data:`CONTROLLER_COLORS` get a colour derived from the
        key's CRC, so it is the same in every figure and every session.
    """
    if key in CONTROLLER_COLORS:
        return CONTROLLER_COLORS[key]
    return COLORS[zlib.crc32(key.encode()) % len(COLORS)]


def controller_label(key: str) -> str:
    """Display name of a controller key (the key itself if unknown)."""
    return CONTROLLER_LABELS.get(key, key)


def _ordered(keys: Iterable[str], order: Iterable[str]) -> list[str]:
    """``keys`` sorted by their position in ``order``, unknown keys last (alphabetically)."""
    order = list(order)
    keys = set(keys)
    return [k for k in order if k in keys] + sorted(keys - set(order))


class _Study:
    """Index of a study's saved runs, with a small cache of read result tables."""

    def __init__(self, out: Path, df: pd.DataFrame | None = None) -> None:
        self.runs_dir = out / "runs"
        self.df = load_runs(out) if df is None else df
        # Per-instance cache: figures reuse a few runs, the study may hold hundreds.
        self.read: Callable[[str], ResultTable] = functools.lru_cache(maxsize=16)(self._read)

    def runs(self, vehicle: str, road: str | None = None, ctrl: str | None = None) -> pd.DataFrame:
        d = self.df[self.df.vehicle == vehicle]
        if road is not None:
            d = d[d.road_key == road]
        if ctrl is not None:
            d = d[d.controller_key == ctrl]
        return d

    def roads(self, vehicle: str) -> list[str]:
        return _ordered(self.runs(vehicle).road_key.unique(), ROADS)

    def controllers(self, vehicle: str) -> list[str]:
        return _ordered(self.runs(vehicle).controller_key.unique(), controllers())

    def _read(self, file: str) -> ResultTable:
        return read_table(self.runs_dir / file)

    def table(
        self, vehicle: str, road: str, ctrl: str, seed: int | None = None
    ) -> ResultTable | None:
        """The run's table (``seed=None``: the smallest seed present), None if absent."""
        d = self.runs(vehicle, road, ctrl)
        if seed is not None and (d.seed == seed).any():
            d = d[d.seed == seed]
        if d.empty:
            return None
        return self.read(str(d.sort_values("seed").iloc[0].file))

    def tables(self, vehicle: str, road: str, ctrl: str) -> list[ResultTable]:
        d = self.runs(vehicle, road, ctrl).sort_values("seed")
        return [self.read(str(f)) for f in d.file]


def _settled(table: ResultTable, window: float | None = None) -> np.ndarray:
    """Mask of the rows after the settle time (at most ``window`` [s] of them)."""
    t = np.asarray(table["t"], dtype=float)
    run = table.metadata.get("study_run") or {}
    t0 = float(table.metadata.get("config", {}).get("settle", run.get("settle", 0.0)))
    mask = t >= t0 - 1e-9
    if window is not None:
        mask &= t < t0 + window - 1e-9
    return mask


def _fs(table: ResultTable) -> float:
    """Sample rate [Hz] of the table's time column."""
    return 1.0 / float(np.median(np.diff(np.asarray(table["t"], dtype=float))))


def _signal(table: ResultTable, column: str, window: float | None = None) -> np.ndarray:
    if column not in table.columns:
        raise _Missing(f"column {column!r} is not in the saved runs")
    return np.asarray(table[column], dtype=float)[_settled(table, window)]


def _psd(table: ResultTable, column: str) -> tuple[np.ndarray, np.ndarray]:
    x = _signal(table, column)
    if x.size < MIN_SAMPLES:
        raise _Missing(f"settled record shorter than {MIN_SAMPLES} samples")
    # A periodic (sine) response gains nothing from averaging segments: one Hann segment
    # over the whole settled record gives the finest resolution.
    periodic = table.metadata.get("config", {}).get("road", {}).get("type") == "sine"
    return psd(x, _fs(table), nperseg=int(x.size) if periodic else None)


def _amplitude_spectrum(x: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum [u] of ``x`` [u] (Hann window, amplitude-corrected)."""
    w = np.hanning(x.size)
    spec = np.fft.rfft((x - x.mean()) * w)
    amp = 2.0 * np.abs(spec) / w.sum()
    return np.fft.rfftfreq(x.size, 1.0 / fs), amp


def _figure(height: float, width: float = _WIDTH) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI, layout="tight")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI, metadata={"Software": None})
    return path


def _style(ax: Axes) -> None:
    ax.grid(True, which="major", alpha=0.3)


def _line_kw(ctrl: str) -> dict:
    ls, z = CONTROLLER_LINESTYLES.get(ctrl, ("-", 2))
    return {"color": controller_color(ctrl), "label": controller_label(ctrl), "lw": 1.0,
            "ls": ls, "zorder": z}  # fmt: skip


def _line(ax: Axes, x: np.ndarray, y: np.ndarray, ctrl: str) -> None:
    ax.plot(x, y, **_line_kw(ctrl))


def _loglog(ax: Axes, f: np.ndarray, p: np.ndarray, ctrl: str) -> None:
    keep = (f > 0) & (f <= _F_MAX) & (p > 0)
    ax.loglog(f[keep], p[keep], **_line_kw(ctrl))
    ax.xaxis.set_minor_formatter(NullFormatter())


def _floor(ax: Axes, decades: float = 8.0) -> None:
    """Limit a log y axis to ``decades`` below its largest value (hides round-off floors)."""
    tops = [np.nanmax(ln.get_ydata()) for ln in ax.get_lines() if len(ln.get_ydata())]
    if tops:
        top = float(max(tops))
        ax.set_ylim(top * 10.0**-decades, top * 3.0)


def _need(tables: dict[str, ResultTable | None], what: str) -> dict[str, ResultTable]:
    have = {k: v for k, v in tables.items() if v is not None}
    if not have:
        raise _Missing(f"no {what} runs")
    return have


# --------------------------------------------------------------------------------------
# the figures; each returns a Figure or raises _Missing
# --------------------------------------------------------------------------------------


def _sine_panels(st: _Study) -> list[tuple[str, dict[str, ResultTable]]]:
    panels = []
    for road in _SINES:
        tabs = {c: st.table(_SIM, road, c) for c in PAPER_CONTROLLERS}
        have = {k: v for k, v in tabs.items() if v is not None}
        if have:
            panels.append((road, have))
    if not panels:
        raise _Missing("no paper-sim runs on the sine roads")
    return panels


def _road_title(road: str) -> str:
    spec = ROADS.get(road, (road,))[0]
    return f"{road}  ({spec})"


def _fig18(st: _Study) -> Figure:
    panels = _sine_panels(st)
    fig = _figure(0.8 + 2.3 * len(panels))
    axes = fig.subplots(len(panels), 1, squeeze=False)[:, 0]
    for ax, (road, tabs) in zip(axes, panels, strict=True):
        for ctrl, tab in tabs.items():
            m = _settled(tab, _TIME_WINDOW)
            _line(ax, tab["t"][m], tab["susp_travel"][m] * _MM, ctrl)
        stroke = float(next(iter(tabs.values())).metadata["config"].get("stroke", 0.1))
        for s in (stroke, -stroke):
            ax.axhline(s * _MM, color="k", ls="--", lw=0.8)
        ax.set_ylabel("suspension travel [mm]")
        ax.set_title(_road_title(road), fontsize="medium")
        _style(ax)
    axes[0].plot([], [], color="k", ls="--", lw=0.8, label="travel limit")
    axes[0].legend(loc="upper right", fontsize="small", ncol=4)
    axes[-1].set_xlabel("time [s]")
    return fig


def _fig19(st: _Study) -> Figure:
    panels = _sine_panels(st)
    fig = _figure(0.8 + 2.3 * len(panels))
    axes = fig.subplots(len(panels), 1, squeeze=False)[:, 0]
    for ax, (road, tabs) in zip(axes, panels, strict=True):
        for ctrl, tab in tabs.items():
            f, amp = _amplitude_spectrum(_signal(tab, "susp_travel") * _MM, _fs(tab))
            keep = (f <= 20.0) & (amp > 0)
            ax.semilogy(f[keep], amp[keep], **_line_kw(ctrl))
        _floor(ax, 6.0)
        ax.set_xlim(0.0, 20.0)
        ax.set_ylabel("amplitude [mm]")
        ax.set_title(_road_title(road), fontsize="medium")
        _style(ax)
    axes[0].legend(loc="upper right", fontsize="small", ncol=3)
    axes[-1].set_xlabel("frequency [Hz]")
    return fig


def _random_tables(st: _Study) -> dict[str, ResultTable]:
    tabs = {c: st.table(_SIM, _RANDOM, c, seed=1) for c in PAPER_CONTROLLERS}
    return _need(tabs, "paper-sim random-9cm")


def _fig20(st: _Study) -> Figure:
    tabs = _random_tables(st)
    fig = _figure(7.0)
    ax_r, ax_a, ax_x = fig.subplots(3, 1, sharex=True)
    first = next(iter(tabs.values()))
    m = _settled(first, _RANDOM_WINDOW)
    ax_r.plot(first["t"][m], first["road"][m] * _MM, color="k", lw=0.8, label="road")
    ax_r.set_ylabel("road elevation [mm]")
    for ctrl, tab in tabs.items():
        m = _settled(tab, _RANDOM_WINDOW)
        _line(ax_a, tab["t"][m], tab["body_acc"][m], ctrl)
        _line(ax_x, tab["t"][m], tab["susp_travel"][m] * _MM, ctrl)
    ax_a.set_ylabel("body acceleration [m/s²]")
    ax_x.set_ylabel("suspension travel [mm]")
    ax_x.set_xlabel("time [s]")
    ax_a.legend(loc="upper right", fontsize="small", ncol=3)
    for ax in (ax_r, ax_a, ax_x):
        _style(ax)
    return fig


def _fig21(st: _Study) -> Figure:
    tabs = _random_tables(st)
    fig = _figure(3.8, 10.0)
    ax_x, ax_a = fig.subplots(1, 2)
    for ctrl, tab in tabs.items():
        f, p = _psd(tab, "susp_travel")
        _loglog(ax_x, f, p * _MM**2, ctrl)
        f, p = _psd(tab, "body_acc")
        _loglog(ax_a, f, p, ctrl)
    _floor(ax_x)
    _floor(ax_a)
    ax_x.set_ylabel("PSD of suspension travel [mm²/Hz]")
    ax_a.set_ylabel("PSD of body acceleration [(m/s²)²/Hz]")
    for ax in (ax_x, ax_a):
        ax.set_xlabel("frequency [Hz]")
        _style(ax)
    ax_x.legend(loc="lower left", fontsize="small")
    return fig


def _mean_psd(tables: list[ResultTable], column: str) -> tuple[np.ndarray, np.ndarray]:
    """Welch PSD averaged over runs of equal length (the first run's if lengths differ)."""
    spectra = [_psd(t, column) for t in tables]
    f0 = spectra[0][0]
    same = [p for f, p in spectra if f.shape == f0.shape and np.allclose(f, f0)]
    return f0, np.mean(same, axis=0)


def _body_acc_psd(st: _Study) -> Figure:
    roads = [
        r for r in st.roads(_SIM) if any(not st.runs(_SIM, r, c).empty for c in _PSD_CONTROLLERS)
    ]
    if not roads:
        raise _Missing("no paper-sim runs of the paper's controllers or skyhook")
    ncols = min(3, len(roads))
    nrows = -(-len(roads) // ncols)
    fig = _figure(0.6 + 3.0 * nrows, 4.0 * ncols)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax, road in zip(axes, roads, strict=False):
        for ctrl in _PSD_CONTROLLERS:
            tabs = st.tables(_SIM, road, ctrl)
            if tabs:
                _loglog(ax, *_mean_psd(tabs, "body_acc"), ctrl)
        _floor(ax)
        ax.axvspan(4.0, 8.0, color="0.85", zorder=0, label="4-8 Hz (ISO 2631)")
        ax.set_xlim(0.3, _F_MAX)
        ax.set_title(road, fontsize="medium")
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("PSD [(m/s²)²/Hz]")
        _style(ax)
    for ax in axes[len(roads) :]:
        ax.set_axis_off()
    handles, labels = axes[0].get_legend_handles_labels()
    if len(roads) < axes.size:  # a free panel: the legend goes there, off the curves
        axes[len(roads)].legend(handles, labels, loc="center", fontsize="medium")
    else:
        axes[0].legend(handles, labels, loc="lower left", fontsize="x-small")
    return fig


def _rms_bar(st: _Study, vehicle: str) -> Figure:
    d = st.runs(vehicle)
    if d.empty:
        raise _Missing(f"no {vehicle} runs")
    s = summary(d).set_index(["road", "controller"])
    roads, ctrls = st.roads(vehicle), st.controllers(vehicle)
    fig = _figure(4.2, max(_WIDTH, 1.6 * len(roads) + 2.0))
    ax = fig.subplots()
    width = 0.8 / len(ctrls)
    x = np.arange(len(roads), dtype=float)
    for i, ctrl in enumerate(ctrls):
        mean = np.full(len(roads), np.nan)
        err = np.zeros((2, len(roads)))
        for j, road in enumerate(roads):
            if (road, ctrl) in s.index:
                r = s.loc[(road, ctrl)]
                mean[j] = r.rms_body_acc
                if np.isfinite(r.ci95_low):
                    err[:, j] = (r.rms_body_acc - r.ci95_low, r.ci95_high - r.rms_body_acc)
        ax.bar(x - 0.4 + (i + 0.5) * width, mean, width, yerr=err, capsize=2,
               color=controller_color(ctrl), label=controller_label(ctrl),
               error_kw={"lw": 0.8})  # fmt: skip
    ax.set_xticks(x, roads)
    ax.set_xlabel("road")
    ax.set_ylabel("RMS body acceleration [m/s²]")
    ax.set_title(vehicle, fontsize="medium")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize="small", ncol=min(4, len(ctrls)), loc="upper left")
    return fig


def _de_gains(st: _Study) -> Figure:
    tabs = {c: st.table(_SIM, "sine-4cm", c) for c in ("fuzzy-pid", "fuzzy-de-pid")}
    if tabs["fuzzy-de-pid"] is None:
        raise _Missing("no paper-sim fuzzy-de-pid run on sine-4cm")
    have = {k: v for k, v in tabs.items() if v is not None}
    fig = _figure(6.5)
    axes = fig.subplots(3, 1, sharex=True)
    names = {"kp": "K_p", "ki": "K_i", "kd": "K_d"}
    for ax, gain in zip(axes, names, strict=True):
        for ctrl, tab in have.items():
            m = _settled(tab, _TIME_WINDOW)
            y = _signal(tab, gain, _TIME_WINDOW)
            _line(ax, tab["t"][m], y, ctrl)
        unit = have["fuzzy-de-pid"].unit(gain) or "-"
        ax.set_ylabel(f"${names[gain]}$ [{unit}]")
        _style(ax)
    axes[0].legend(loc="upper right", fontsize="small", ncol=2)
    axes[-1].set_xlabel("time [s]")
    return fig


def _de_runs(st: _Study) -> pd.DataFrame:
    d = st.runs(_SIM, ctrl="fuzzy-de-pid")
    if d.empty:
        raise _Missing("no paper-sim fuzzy-de-pid runs")
    return d


def _de_improved(st: _Study) -> Figure:
    d = _de_runs(st)
    if "de_improved_fraction" not in d:
        raise _Missing("the runs store no DE statistics")
    g = d.groupby("road_key")["de_improved_fraction"].mean()
    roads = _ordered(g.index, ROADS)
    fig = _figure(3.6, max(6.0, 1.2 * len(roads) + 2.0))
    ax = fig.subplots()
    vals = [100.0 * g[r] for r in roads]
    bars = ax.bar(roads, vals, color=controller_color("fuzzy-de-pid"), width=0.6)
    ax.bar_label(bars, fmt="%.1f %%", fontsize="small")
    ax.set_ylim(0.0, 110.0)
    ax.set_title(f"{controller_label('fuzzy-de-pid')}, {_SIM}", fontsize="medium")
    ax.set_xlabel("road")
    ax.set_ylabel("steps with DE improvement [%]")
    ax.grid(True, axis="y", alpha=0.3)
    return fig


def _de_generations(st: _Study) -> Figure:
    d = _de_runs(st)
    counts = np.zeros(0, dtype=np.int64)
    for f in d.file:
        tab = st.read(str(f))
        if "de_generations" not in tab.columns:
            continue
        g = np.rint(np.asarray(tab["de_generations"], dtype=float)).astype(np.int64)
        c = np.bincount(g[g >= 0])
        if c.size > counts.size:
            counts = np.pad(counts, (0, c.size - counts.size))
        counts[: c.size] += c
    if counts.sum() == 0:
        raise _Missing("the fuzzy-de-pid runs store no de_generations column")
    fig = _figure(3.6, 6.5)
    ax = fig.subplots()
    gens = np.arange(counts.size)
    ax.bar(gens, 100.0 * counts / counts.sum(), width=0.8, color=controller_color("fuzzy-de-pid"),
           label=f"{controller_label('fuzzy-de-pid')} ({counts.sum()} steps)")  # fmt: skip
    ax.set_yscale("log")
    ax.set_xticks(gens)
    ax.set_xlabel("DE generations in one control step [-]")
    ax.set_ylabel("share of steps [%]")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize="small")
    return fig


def _de_latency(st: _Study) -> Figure:
    d = st.runs(_SIM)
    cols = ("step_us_p50", "step_us_p99", "step_us_max")
    if d.empty or not all(c in d for c in cols):
        raise _Missing("the runs store no controller step latencies")
    d = d.dropna(subset=list(cols))
    if d.empty:
        raise _Missing("the runs store no controller step latencies")
    ctrls = _ordered(d.controller_key.unique(), controllers())
    g = d.groupby("controller_key")
    stats = {"p50 (median over runs)": g.step_us_p50.median(),
             "p99 (largest run)": g.step_us_p99.max(),
             "max (largest run)": g.step_us_max.max()}  # fmt: skip
    styles = ({"alpha": 1.0}, {"alpha": 0.6, "hatch": "//"}, {"alpha": 0.3, "hatch": ".."})
    fig = _figure(4.2, max(_WIDTH, 1.1 * len(ctrls) + 2.0))
    ax = fig.subplots()
    x = np.arange(len(ctrls), dtype=float)
    width = 0.8 / len(stats)
    colors = [controller_color(c) for c in ctrls]
    handles: list = []
    for i, ((label, vals), sty) in enumerate(zip(stats.items(), styles, strict=True)):
        ax.bar(x - 0.4 + (i + 0.5) * width, [vals[c] for c in ctrls], width, color=colors,
               edgecolor="k", linewidth=0.4, **sty)  # fmt: skip
        handles.append(Patch(facecolor="0.5", edgecolor="k", linewidth=0.4, label=label, **sty))
    rate = float(st.read(str(d.file.iloc[0])).metadata["config"].get("control_rate", 1000.0))
    handles.append(ax.axhline(1e6 / rate, color="k", ls="--", lw=1.0,
                              label=f"deadline {1e3 / rate:g} ms"))  # fmt: skip
    ax.set_yscale("log")
    ax.set_xticks(x, [controller_label(c) for c in ctrls], rotation=20)
    ax.set_ylabel("controller step latency [µs]")
    ax.grid(True, axis="y", which="both", alpha=0.3)
    ax.legend(handles=handles, fontsize="small", loc="upper left")
    return fig


_DRAWERS: dict[str, Callable[[_Study], Figure]] = {
    "fig18_susp_travel_time.png": _fig18,
    "fig19_susp_travel_spectra.png": _fig19,
    "fig20_random_time.png": _fig20,
    "fig21_random_psd.png": _fig21,
    "body_acc_psd.png": _body_acc_psd,
    "rms_bar.png": functools.partial(_rms_bar, vehicle=_SIM),
    "rms_bar_rig.png": functools.partial(_rms_bar, vehicle=_RIG),
    "de_gains.png": _de_gains,
    "de_improved.png": _de_improved,
    "de_generations.png": _de_generations,
    "de_latency.png": _de_latency,
}


def make_figures(
    out: str | Path, *, skipped: dict[str, str] | None = None, runs: pd.DataFrame | None = None
) -> dict[str, Path]:
    """Draw every figure of the study from its saved runs into ``<out>/figures/``.

    Parameters
    ----------
    out : path
        Study folder holding ``runs/*.h5``.
    skipped : dict, optional
        Filled with ``figure name -> reason`` for each figure whose runs are missing.
    runs : pandas.DataFrame, optional
        The study's :func:`~semiactive.studies.tables.load_runs` table, if already loaded
        (saves reading every run's metadata again).

    Returns
    -------
    dict of str to pathlib.Path
        Figure file name -> PNG written, in :data:`FIGURE_NAMES` order (skipped figures
        absent).

    Raises
    ------
    FileNotFoundError
        If ``out/runs`` holds no run result.
    """
    out = Path(out)
    st = _Study(out, runs)
    fig_dir = out / FIGURES_DIR
    fig_dir.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    for name in FIGURE_NAMES:
        try:
            fig = _DRAWERS[name](st)
        except _Missing as exc:
            if skipped is not None:
                skipped[name] = str(exc)
            (fig_dir / name).unlink(missing_ok=True)
            continue
        paths[name] = _save(fig, fig_dir / name)
    return paths
