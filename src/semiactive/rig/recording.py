"""Crash-safe recording of a rig run (the writer; the format and its readers:
:mod:`semiactive.io.recording`).

While the loop runs, every tick's row (float64) goes into a preallocated ring buffer; a
:class:`Recorder` thread drains it every ``flush_interval`` (50 ms) and appends the rows to
the companion file ``<record>.rec`` with one ``os.write`` (the data is then in the kernel's
page cache: a kill -9 of the runtime loses only the rows not yet drained, at most
``flush_interval`` plus one drain).  The companion format is described (and read) in
:mod:`semiactive.io.recording`.

:func:`~semiactive.io.recording.read_recording` reads it as a :class:`~semiactive.io.results.ResultTable` (so
:func:`semiactive.plotting.plot_timeseries` and pandas work on it), and
:func:`recover` converts it to the regular result file (``semiactive rig recover``);
:func:`semiactive.io.results.read_table` reads a ``.rec`` path directly (through
:func:`~semiactive.io.recording.read_as_result`), so ``semiactive plot runs/NAME.h5.rec`` and the Python API work on
a recording, also one cut short by kill -9.  At the
end of a normal run the runtime writes the ``--record`` file itself (same format as
``simulate``: :func:`semiactive.io.results.write_table`) and keeps the companion.
"""

from __future__ import annotations

import json
import os
import struct
import threading
from pathlib import Path
from typing import Any

import numpy as np

# The format and its readers live in the io layer (read_table reads .rec files without the
# rig); the readers the rig's modules use stay importable from here.
from semiactive.io.recording import (  # noqa: F401
    FORMAT,
    MAGIC,
    companion_path,
    read_as_result,
    read_recording,
    to_result_table,
)
from semiactive.io.results import write_table

FLUSH_INTERVAL = 0.05  # [s]


class Ring:
    """Preallocated ring buffer of float64 rows shared by the loop and the recorder.

    The loop writes ``rows[written % capacity]`` then increments :attr:`written` (a plain
    int: under the GIL its update is atomic); the recorder only reads rows below it.
    """

    def __init__(self, n_cols: int, capacity: int = 8192) -> None:
        self.rows = np.zeros((capacity, n_cols))
        self.capacity = capacity
        self.written = 0


class Recorder(threading.Thread):
    """Drains a :class:`Ring` to the companion file every ``flush_interval`` seconds."""

    def __init__(self, ring: Ring, path: Path, columns: list[str], units: dict[str, str],
                 metadata: dict[str, Any], flush_interval: float = FLUSH_INTERVAL) -> None:  # fmt: skip
        super().__init__(name="rig-recorder", daemon=True)
        self.ring = ring
        self.path = Path(path)
        self.flush_interval = flush_interval
        self.read = 0
        self.overruns = 0  # rows overwritten before they were drained
        self._halt = threading.Event()
        header = json.dumps({"format": FORMAT, "columns": columns, "units": units,
                             "metadata": metadata}, default=_json_default).encode()  # fmt: skip
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.write(self._fd, MAGIC + struct.pack("<I", len(header)) + header)

    def drain(self) -> int:
        """Append every row written since the last drain; returns the number of rows."""
        w = self.ring.written
        cap = self.ring.capacity
        if w - self.read > cap:
            self.overruns += w - self.read - cap
            self.read = w - cap
        n = w - self.read
        if n <= 0:
            return 0
        a, b = self.read % cap, w % cap
        if a < b:
            chunk = self.ring.rows[a:b].tobytes()
        else:
            chunk = self.ring.rows[a:].tobytes() + self.ring.rows[:b].tobytes()
        os.write(self._fd, chunk)
        self.read = w
        return n

    def run(self) -> None:  # noqa: D102 - thread body
        while not self._halt.wait(self.flush_interval):
            self.drain()

    def close(self) -> None:
        """Stop the thread, drain the rest, fsync and close the file."""
        self._halt.set()
        if self.is_alive():
            self.join()
        self.drain()
        os.fsync(self._fd)
        os.close(self._fd)


def _json_default(o: Any) -> Any:
    if hasattr(o, "item"):
        return o.item()
    if hasattr(o, "tolist"):
        return o.tolist()
    return str(o)


def recover(rec_path: str | os.PathLike[str], out: str | os.PathLike[str]) -> Path:
    """Convert a companion file (e.g. after a crash) to a result file (.h5/.csv/.parquet)."""
    table = read_as_result(rec_path)
    return write_table(out, table.columns, table.units, table.metadata)
