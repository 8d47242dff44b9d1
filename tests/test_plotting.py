"""Tests of semiactive.plotting: labels with units, PSD physics, PNG output."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.io.results import ResultTable, write_table
from semiactive.plotting import COLORS, DEFAULT_COLUMNS, plot_psd, plot_result_file, plot_timeseries

FS = 100.0  # [Hz]
F_BODY = 5.0  # [Hz]

UNITS = {
    "t": "s",
    "road": "m",
    "body_vel": "m/s",
    "body_acc": "m/s^2",
    "susp_travel": "m",
    "tyre_defl": "m",
    "damper_force": "N",
    "voltage": "V",
}


@pytest.fixture
def table() -> ResultTable:
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 20.0, 1.0 / FS)
    cols = {
        "t": t,
        "road": 0.01 * np.sin(2 * np.pi * 1.0 * t),
        "body_vel": rng.standard_normal(t.size),
        "body_acc": np.sin(2 * np.pi * F_BODY * t) + 0.05 * rng.standard_normal(t.size),
        "susp_travel": 0.02 * rng.standard_normal(t.size),
        "tyre_defl": 0.001 * rng.standard_normal(t.size),
        "damper_force": 500.0 * rng.standard_normal(t.size),
        "voltage": np.full(t.size, 1.5),  # constant: PSD identically zero
    }
    return ResultTable(cols, UNITS, {"seed": 0})


def test_timeseries_default_columns_and_labels(table) -> None:
    fig = plot_timeseries(table)
    assert len(fig.axes) == len(DEFAULT_COLUMNS)  # body_vel is not a default column
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels[0] == "road [m]" and "body_acc [m/s^2]" in labels
    assert fig.axes[-1].get_xlabel() == "time [s]"
    assert fig.axes[1].get_lines()[0].get_color() == COLORS[1]


def test_timeseries_on_given_axes(table) -> None:
    from matplotlib.figure import Figure

    fig = Figure()
    ax = fig.add_subplot()
    assert plot_timeseries(table, ["susp_travel", "tyre_defl"], ax=ax) is fig
    assert len(ax.get_lines()) == 2 and ax.get_ylabel() == "value [m]"


def test_fallback_to_all_columns_except_t() -> None:
    t = np.arange(0.0, 2.0, 0.01)
    fig = plot_timeseries(ResultTable({"t": t, "a": t, "b": -t}))
    assert [ax.get_ylabel() for ax in fig.axes] == ["a [-]", "b [-]"]


def test_psd_labels_scales_and_peak(table) -> None:
    fig = plot_psd(table, ["body_acc", "road", "voltage"])
    acc, road, volt = fig.axes
    assert acc.get_ylabel() == "PSD [(m/s^2)^2/Hz]"
    assert road.get_ylabel() == "PSD [m^2/Hz]"
    assert acc.get_xscale() == "log" and acc.get_yscale() == "log"
    assert volt.get_xlabel() == "frequency [Hz]"
    f, pxx = acc.get_lines()[0].get_data()
    assert f[np.argmax(pxx)] == pytest.approx(F_BODY, abs=0.25)  # 4 s segments: 0.25 Hz bins
    assert f.min() == pytest.approx(0.25) and f.max() == pytest.approx(FS / 2)
    # Parseval: a unit sine has mean square 1/2 [(m/s^2)^2].
    assert np.sum(pxx) * (f[1] - f[0]) == pytest.approx(0.5 + 0.05**2, rel=0.05)
    assert volt.get_lines() == []  # constant signal: nothing on log axes


def test_bad_columns_and_time(table) -> None:
    with pytest.raises(ConfigError) as err:
        plot_timeseries(table, ["nope"])
    assert err.value.field == "columns"
    t = np.array([0.0, 0.1, 0.3, 0.35])
    with pytest.raises(ConfigError, match="uniformly"):
        plot_psd(ResultTable({"t": t, "x": t}))
    with pytest.raises(ConfigError, match="'t' column"):
        plot_psd(ResultTable({"x": np.zeros(10)}))


def test_plot_result_file_writes_pngs(tmp_path: Path, table) -> None:
    backend = matplotlib.get_backend()
    src = write_table(tmp_path / "run.h5", table.columns, table.units, table.metadata)
    paths = plot_result_file(src, tmp_path / "figs")
    assert [p.name for p in paths] == ["timeseries.png", "psd.png"]
    for p in paths:
        data = p.read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 10_000
    assert sorted(q.name for q in (tmp_path / "figs").iterdir()) == ["psd.png", "timeseries.png"]
    assert matplotlib.get_backend() == backend  # no global backend switch
