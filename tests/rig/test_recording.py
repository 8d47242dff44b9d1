"""Companion recording: ring-buffer drain, crash-cut files, conversion to a result."""

import numpy as np
import pytest

from semiactive.errors import ConfigError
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
    from semiactive.rig.recording import RESULT_FROM_RECORDING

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
