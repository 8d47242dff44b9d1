"""Rig recordings (``<record>.rec``, the rig's crash-safe companion file): the format and its readers.

The rig writes the file while it runs (:class:`semiactive.rig.recording.Recorder`); this
module owns the format and reads it, complete or cut short by a crash, so that
:func:`semiactive.io.results.read_table` reads a ``.rec`` path directly (through
:func:`read_as_result`) without importing the rig.  The format:

=======  ==========================================================================
bytes    content
=======  ==========================================================================
0-7      magic ``b"SARIGREC"``
8-11     header length H (u32, little-endian)
12..     H bytes of UTF-8 JSON: ``format``, ``columns``, ``units``, ``metadata``
then     rows of ``len(columns)`` little-endian float64, appended; a partial last row
         (a crash mid-write) is ignored by the reader
=======  ==========================================================================
"""

from __future__ import annotations

import json
import math
import os
import struct
from pathlib import Path
from typing import Any

import numpy as np

from semiactive.base.errors import ConfigError
from semiactive.io.results import ResultFileError, ResultTable
from semiactive.metrics import compute_metrics

MAGIC = b"SARIGREC"
FORMAT = "semiactive.rig-recording/1"


def companion_path(record: str | os.PathLike[str]) -> Path:
    """The companion file of a ``--record`` path: ``<record>.rec``."""
    p = Path(record)
    return p.with_name(p.name + ".rec")


def read_recording(path: str | os.PathLike[str]) -> ResultTable:
    """Read a companion file (complete or cut by a crash) as a result table.

    Raises
    ------
    ConfigError
        The file does not exist (field ``path``).
    ResultFileError
        Not a rig recording.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError("path", str(p), "an existing rig recording (.rec)")
    data = p.read_bytes()
    if data[:8] != MAGIC or len(data) < 12:
        raise ResultFileError(f"{p}: not a rig recording (magic {data[:8]!r})")
    (hlen,) = struct.unpack_from("<I", data, 8)
    try:
        header = json.loads(data[12 : 12 + hlen])
    except ValueError:
        raise ResultFileError(f"{p}: damaged header") from None
    cols = header["columns"]
    body = data[12 + hlen :]
    n = len(body) // (8 * len(cols))
    arr = np.frombuffer(body[: n * 8 * len(cols)], dtype="<f8").reshape(n, len(cols))
    columns = {c: np.ascontiguousarray(arr[:, i]) for i, c in enumerate(cols)}
    meta = dict(header.get("metadata", {}))
    meta["recording"] = {"format": header.get("format"), "rows": n, "complete": False,
                         "partial_row_bytes": len(body) - n * 8 * len(cols)}  # fmt: skip
    return ResultTable(columns=columns, units=header.get("units", {}), metadata=meta)


def read_as_result(path: str | os.PathLike[str]) -> ResultTable:
    """A companion file (complete or cut by a crash) as a result table in ``simulate``'s format.

    The conversion of :func:`recover` without writing a file: what
    :func:`semiactive.io.results.read_table` returns for a ``.rec`` path, so
    ``semiactive plot runs/x.h5.rec`` and the Python API read a recording directly.  The
    metrics use the run's ``settle`` (clipped to the recorded length) and carry no ``loop``
    block (the loop statistics are only known at the end of a run).

    Raises
    ------
    ConfigError
        The file does not exist (field ``path``).
    ResultFileError
        Not a rig recording.
    """
    rec = read_recording(path)
    settle = float(rec.metadata.get("run", {}).get("settle", 0.0) or 0.0)
    t = rec["t"] if "t" in rec.columns else np.zeros(0)
    span = float(t[-1] - t[0]) if len(t) >= 2 else 0.0
    return to_result_table(rec, settle=min(settle, max(span - 1.0, 0.0)), stroke=None)


#: Result columns (``simulate``'s contract names) and where each comes from in a recording.
RESULT_FROM_RECORDING = {
    "t": "t", "road": "road", "body_disp": "body_disp", "wheel_disp": "wheel_disp",
    "body_vel": "body_vel", "wheel_vel": "wheel_vel", "body_acc": "body_acc",
    "susp_travel": "susp_travel", "tyre_defl": None, "damper_force": "damper_force",
    "voltage": "voltage",
}  # fmt: skip


def _fill_gaps(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    # Ticks without a valid sample (lost packets, NaN inputs; flagged in the ``lost`` and
    # ``faults`` columns) are interpolated linearly in the contract columns, so metrics and
    # spectra run; the raw ``ai*`` columns keep the NaN.
    ok = np.isfinite(x)
    if ok.all() or not ok.any():
        return x
    return np.interp(t, t[ok], x[ok])


#: Metrics of :func:`semiactive.metrics.compute_metrics` by the recorded signal they need.
METRICS_FROM = {
    "body_acc": ("rms_body_acc", "rms_body_acc_wk", "vdv_wk", "mtvv_wk", "crest_factor_wk",
                 "comfort"),
    "susp_travel": ("rms_susp_travel", "peak_susp_travel", "stroke_exceeded"),
    "tyre_defl": ("rms_tyre_load", "tyre_load_ratio", "max_tyre_load_ratio", "lift_off_count",
                  "lift_off_time"),
}  # fmt: skip


def _tyre_deflection(rec: ResultTable) -> tuple[np.ndarray, str | None]:
    # The tyre deflection zu - zr needs the wheel's absolute position: only the virtual
    # rig's truth block has it (true_wheel_disp - true_plate_pos, both from static
    # equilibrium).  An estimate of wheel_disp has no absolute reference (a Kalman filter
    # on accelerometers and the travel drifts in position), so its difference with the
    # plate position is not a tyre deflection: without the truth block it is missing.
    cols = rec.columns
    if "true_wheel_disp" in cols and "true_plate_pos" in cols:
        x = np.asarray(rec["true_wheel_disp"], float) - np.asarray(rec["true_plate_pos"], float)
        if np.isfinite(x).any():
            return x, "truth"
    return np.full(len(rec["t"]), np.nan), None


def to_result_table(rec: ResultTable, settle: float = 0.0, stroke: float | None = None,
                    extra_metrics: dict[str, Any] | None = None) -> ResultTable:  # fmt: skip
    """Result table in ``simulate``'s column contract, with its metrics, from a recording.

    Metrics come only from what the recording supports: ``body_acc`` and ``susp_travel``
    are the calibrated channels (the accelerometer, the LVDT); ``tyre_defl`` = true wheel
    displacement - true plate position from the virtual rig's truth block, and NaN without
    one (hardware: no sensor measures it, and the estimates have no absolute position).
    The metrics of a missing signal are NaN and listed in ``metrics["missing"]`` (metric ->
    reason); ``metrics["sources"]`` names the source of each signal.  Every recorded column
    follows.  Non-finite values of the contract columns (ticks without a valid sample) are
    interpolated linearly; the ``lost``/``faults`` columns say where.
    """
    tyre, tyre_src = _tyre_deflection(rec)
    cols: dict[str, np.ndarray] = {}
    for name, src in RESULT_FROM_RECORDING.items():
        x = rec[src] if src else tyre
        cols[name] = _fill_gaps(rec["t"], x) if name != "t" else x
    for c in rec.columns:
        if c not in cols:
            cols[c] = rec[c]
    units = {c: rec.units.get(c, "m" if c == "tyre_defl" else "-") for c in cols}
    meta = dict(rec.metadata)
    rig = meta.get("rig_config", {})
    veh = rig.get("vehicle", {})
    metrics: dict[str, Any] = {}
    if len(cols["t"]) >= 2 and veh:
        sources = {"body_acc": "channel body_acc", "susp_travel": "channel susp_travel",
                   "tyre_defl": tyre_src}  # fmt: skip
        missing: dict[str, str] = {}
        for sig in METRICS_FROM:
            if sources[sig] is None or not np.isfinite(cols[sig]).any():
                why = ("no tyre deflection without the truth block (the wheel's absolute "
                       "position is not measured)" if sig == "tyre_defl"
                       else f"no {sig} channel recorded")  # fmt: skip
                sources[sig] = None
                missing.update({m: why for m in METRICS_FROM[sig]})
        try:
            metrics = dict(compute_metrics(
                cols["t"], np.nan_to_num(cols["body_acc"]), np.nan_to_num(cols["susp_travel"]),
                np.nan_to_num(cols["tyre_defl"]), kt=veh["kt"], ms=veh["ms"], mu=veh["mu"],
                settle=settle, stroke=stroke,
            ))  # fmt: skip
            for m in missing:
                if m in metrics:
                    metrics[m] = math.nan
            metrics["missing"] = missing
            metrics["sources"] = sources
        except Exception as exc:  # noqa: BLE001 - a short or cut record still converts
            metrics = {"error": f"metrics unavailable: {exc}"}
    metrics.update(extra_metrics or {})
    meta["metrics"] = metrics
    meta["kind"] = "rig"
    return ResultTable(columns=cols, units=units, metadata=meta)
