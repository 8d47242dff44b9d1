"""Companion recording: ring-buffer drain, crash-cut files, conversion to a result."""

import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.io.results import ResultFileError, read_table
from semiactive.rig.recording import Recorder, Ring, read_recording, recover


def _fill(ring, start, n):
    for k in range(start, start + n):
        ring.rows[ring.written % ring.capacity] = [k, 2.0 * k]
        ring.written += 1


def test_drain_wraps_around_and_counts_overruns(tmp_path):
    ring = Ring(2, capacity=8)
    rec = Recorder(ring, tmp_path / "r.rec", ["t", "x"], {"t": "s", "x": "m"}, {"a": 1})
    _fill(ring, 0, 5)
    assert rec.drain() == 5
    _fill(ring, 5, 7)  # wraps the 8-row ring
    assert rec.drain() == 7
    _fill(ring, 12, 11)  # more than the capacity before a drain: 3 rows overwritten
    rec.drain()
    rec.close()
    assert rec.overruns == 3
    t = read_recording(tmp_path / "r.rec")
    expect = np.r_[np.arange(12), np.arange(15, 23)]
    assert np.array_equal(t["t"], expect) and np.array_equal(t["x"], 2 * expect)
    assert t.units["x"] == "m" and t.metadata["a"] == 1


def test_a_cut_file_reads_its_complete_rows(tmp_path):
    ring = Ring(3, capacity=16)
    rec = Recorder(ring, tmp_path / "r.rec", ["t", "a", "b"], {}, {})
    for k in range(10):
        ring.rows[k] = [k, k, k]
    ring.written = 10
    rec.close()
    data = (tmp_path / "r.rec").read_bytes()
    (tmp_path / "cut.rec").write_bytes(data[:-13])  # a crash in the middle of the last row
    t = read_recording(tmp_path / "cut.rec")
    assert len(t["t"]) == 9 and t["t"][-1] == 8
    (tmp_path / "bad.rec").write_bytes(b"not a recording")
    with pytest.raises(ResultFileError):
        read_recording(tmp_path / "bad.rec")
    with pytest.raises(ConfigError):
        read_recording(tmp_path / "missing.rec")


def test_recover_writes_a_result_file(tmp_path):
    from semiactive.io.recording import RESULT_FROM_RECORDING

    cols = [c for c in RESULT_FROM_RECORDING.values() if c] + ["lost"]
    ring = Ring(len(cols), capacity=4096)
    meta = {"rig_config": {"vehicle": {"ms": 150.0, "mu": 73.0, "kt": 150000.0}}}
    rec = Recorder(ring, tmp_path / "r.rec", cols, {}, meta)
    t = np.arange(2000) * 1e-3
    for k in range(2000):
        row = dict.fromkeys(cols, 0.0)
        row.update(t=t[k], body_acc=np.sin(2 * np.pi * 2 * t[k]))
        if k == 7:
            row["body_acc"] = np.nan  # a lost tick: interpolated in the result columns
        ring.rows[k] = [row[c] for c in cols]
    ring.written = 2000
    rec.close()
    out = recover(tmp_path / "r.rec", tmp_path / "r.h5")
    tab = read_table(out)
    assert tab.metadata["kind"] == "rig"
    assert np.isfinite(tab["body_acc"]).all()
    assert tab.metadata["metrics"]["rms_body_acc"] == pytest.approx(np.sqrt(0.5), rel=2e-3)


def _recording(path, n=1500):
    """A companion file of ``n`` ticks with the result columns (body_acc a 2 Hz sine)."""
    from semiactive.io.recording import RESULT_FROM_RECORDING

    cols = [c for c in RESULT_FROM_RECORDING.values() if c] + ["lost", "ai0"]
    ring = Ring(len(cols), capacity=4096)
    meta = {"rig_config": {"vehicle": {"ms": 150.0, "mu": 73.0, "kt": 150000.0}},
            "run": {"settle": 0.25}}  # fmt: skip
    rec = Recorder(ring, path, cols, {"body_acc": "m/s^2", "t": "s"}, meta)
    t = np.arange(n) * 1e-3
    for k in range(n):
        row = dict.fromkeys(cols, 0.0)
        row.update(t=t[k], body_acc=np.sin(2 * np.pi * 2 * t[k]), susp_travel=1e-3 * t[k])
        ring.rows[k] = [row[c] for c in cols]
    ring.written = n
    rec.close()
    return path


def test_read_table_reads_a_recording_cut_mid_row(tmp_path):
    # What kill -9 leaves: the header and complete rows, then part of one row.
    data = _recording(tmp_path / "full.rec").read_bytes()
    cut = tmp_path / "run.h5.rec"
    row = 8 * 12  # 12 float64 columns
    cut.write_bytes(data[: -row - 40])  # the last row lost, the one before cut mid-row
    tab = read_table(cut)
    assert tab.n_rows == 1498 and tab["t"][-1] == pytest.approx(1.497)
    assert tab.metadata["recording"]["partial_row_bytes"] == row - 40
    assert tab.metadata["kind"] == "rig" and tab.units["body_acc"] == "m/s^2"
    # the result contract of ``simulate`` (tyre_defl derived), with its metrics from 0.25 s on
    assert {"t", "body_acc", "susp_travel", "tyre_defl", "voltage"} <= set(tab.columns)
    t = tab["t"]
    ref = np.sqrt(np.mean(np.sin(2 * np.pi * 2 * t[t >= 0.25]) ** 2))
    assert tab.metadata["metrics"]["rms_body_acc"] == pytest.approx(ref, rel=2e-3)
    # the same table as ``semiactive rig recover`` writes
    rec = read_table(recover(cut, tmp_path / "rec.h5"))
    assert np.array_equal(rec["body_acc"], tab["body_acc"])
    assert rec.metadata["metrics"]["rms_body_acc"] == tab.metadata["metrics"]["rms_body_acc"]
    # the io package's public reader as well
    from semiactive import io

    assert io.read_table(cut).n_rows == 1498


def test_semiactive_plot_reads_a_recording(tmp_path):
    from typer.testing import CliRunner

    from semiactive.cli.main import app

    data = _recording(tmp_path / "full.rec", n=600).read_bytes()
    (tmp_path / "x.rec").write_bytes(data[:-3])
    r = CliRunner().invoke(app, ["plot", str(tmp_path / "x.rec"), "--out", str(tmp_path / "f")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "f" / "timeseries.png").stat().st_size > 1000
    assert (tmp_path / "f" / "psd.png").stat().st_size > 1000
    r = CliRunner().invoke(app, ["plot", str(tmp_path / "missing.rec")])
    assert r.exit_code == 2 and "error: path" in r.output


def test_read_table_names_rec_among_the_valid_suffixes(tmp_path):
    with pytest.raises(ConfigError, match=r"\.rec"):
        read_table(tmp_path / "x.txt")
