"""Runs of the panel: requests, backends, a one-at-a-time run queue, decimated telemetry.

A run request is the JSON form of a :class:`~semiactive.simulation.SimulationConfig` (its
fields as strings and numbers) plus ``out`` (a name inside the results folder) and
``backend``.  :func:`parse_request` turns it into a validated configuration or raises the
same one-line :class:`~semiactive.errors.SemiactiveError` as the CLI.  The
:class:`RunManager` executes one run at a time in a worker thread through the backend's
``execute``; the simulation backend calls :func:`semiactive.simulation.run` with a progress
callback, so a panel run is the CLI's run, bit for bit.

Telemetry is decimated to :data:`TELEMETRY_RATE` in the progress callback (between spans of
the compiled loop, never inside it) and kept in append-only buffers that the page and the
API read incrementally.
"""

from __future__ import annotations

import itertools
import math
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from semiactive.app.paths import output_stem
from semiactive.errors import ConfigError, RunStopped, SemiactiveError

#: Rows per second published to the page [Hz].
TELEMETRY_RATE = 100.0
#: Control steps per span of the compiled loop between two progress calls (50 ms at 1 kHz).
SPAN_STEPS = 50
#: States of a run.
STATES = ("queued", "running", "done", "failed", "stopped")
#: Telemetry channels: name -> (source, unit); source is an output column or a log column.
CHANNELS: dict[str, str] = {
    "t": "s", "body_acc": "m/s^2", "wheel_acc": "m/s^2", "susp_travel": "m", "voltage": "V",
    "kp": "N/m", "ki": "N/(m s)", "kd": "N s/m", "de_improved": "-", "step_us": "us",
}  # fmt: skip
_CONFIG_FIELDS = ("vehicle", "damper", "controller", "road", "duration", "settle", "seed",
                  "control_rate", "dt", "parallel_damping", "sample_rate", "stroke",
                  "sensors")  # fmt: skip
_REQUEST_FIELDS = (*_CONFIG_FIELDS, "out", "backend")


def _number(field: str, value: Any, kind: type) -> Any:
    if value is None or (isinstance(value, str) and value.strip() == ""):
        return None
    if isinstance(value, bool):
        raise ConfigError(field, value, "a number")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(field, value, "a number") from None
    if kind is int:
        if not math.isfinite(v) or v != int(v):
            raise ConfigError(field, value, "an integer")
        return int(v)
    return v


def parse_request(data: Any, results: Path) -> tuple[Any, Path, str]:
    """Validate a run request; returns ``(SimulationConfig, output stem, backend name)``.

    Raises
    ------
    ConfigError, SpecError
        The CLI's one-line message for the first invalid field.
    """
    from semiactive.simulation import SimulationConfig
    from semiactive.simulation.closed_loop import resolve

    if not isinstance(data, dict):
        raise ConfigError("request", type(data).__name__, "a JSON object")
    unknown = sorted(set(data) - set(_REQUEST_FIELDS))
    if unknown:
        raise ConfigError(
            unknown[0], data[unknown[0]], "known fields: " + ", ".join(_REQUEST_FIELDS)
        )
    kwargs: dict[str, Any] = {}
    for f in ("vehicle", "damper", "controller", "road", "sensors"):
        if f in data:
            if not isinstance(data[f], str) or not data[f].strip():
                raise ConfigError(f, data[f], "a spec string (preset, TOML path or name:key=value)")
            kwargs[f] = data[f].strip()
    for f in ("duration", "settle", "control_rate", "dt", "parallel_damping", "sample_rate",
              "stroke"):  # fmt: skip
        if f in data:
            v = _number(f, data[f], float)
            if v is not None or f in ("dt", "sample_rate"):
                kwargs[f] = v
    if "seed" in data:
        v = _number("seed", data["seed"], int)
        if v is not None:
            kwargs["seed"] = v
    cfg = SimulationConfig.build(**kwargs)
    resolve(cfg)  # models, controller and road specs: errors now, not in the worker
    backend = str(data.get("backend", "simulation"))
    out = data.get("out")
    if out is None or (isinstance(out, str) and not out.strip()):
        out = "run-" + time.strftime("%Y%m%d-%H%M%S")  # a name only, never fed to a result
    return cfg, output_stem(results, out), backend


class Telemetry:
    """Append-only decimated channels (see :data:`CHANNELS`), safe to read from any thread."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._cols: dict[str, list[float]] = {c: [] for c in CHANNELS}

    def append(self, rows: dict[str, np.ndarray]) -> None:
        """Append equally long arrays, one per channel (missing channels get NaN)."""
        n = len(rows["t"])
        with self._lock:
            for c, buf in self._cols.items():
                v = rows.get(c)
                buf.extend(np.full(n, np.nan).tolist() if v is None else np.asarray(v).tolist())

    def __len__(self) -> int:
        with self._lock:
            return len(self._cols["t"])

    def since(self, k: int, limit: int | None = None) -> dict[str, list[float | None]]:
        """Rows ``[k, k + limit)`` as lists (NaN as None, for JSON)."""
        with self._lock:
            end = len(self._cols["t"]) if limit is None else min(len(self._cols["t"]), k + limit)
            return {c: [None if x != x else x for x in buf[k:end]] for c, buf in self._cols.items()}


@dataclass
class RunRecord:
    """One run of the panel (current or finished in this server session).

    Attributes
    ----------
    id : str
        Run id (``r1``, ``r2``, ...).
    request : dict
        The request as given (JSON).
    config : SimulationConfig
        The validated configuration.
    stem : Path
        Output path without suffix (``.h5`` and ``.csv`` are written).
    backend : str
        Backend name.
    state : str
        One of :data:`STATES`.
    progress : float
        Fraction of the run done [-].
    """

    id: str
    request: dict[str, Any]
    config: Any
    stem: Path
    backend: str
    state: str = "queued"
    progress: float = 0.0
    message: str = ""
    metrics: dict[str, Any] | None = None
    files: list[str] = field(default_factory=list)
    safety: str = ""
    telemetry: Telemetry = field(default_factory=Telemetry)
    stop_event: threading.Event = field(default_factory=threading.Event)
    result: Any = field(default=None, repr=False)

    def summary(self, results: Path) -> dict[str, Any]:
        """JSON state of the run (the ``GET /api/runs/{id}`` body)."""
        out = {
            "id": self.id, "state": self.state, "progress": self.progress,
            "backend": self.backend, "message": self.message,
            "out": str(self.stem.relative_to(results.resolve())),
            "files": self.files, "request": self.request,
        }  # fmt: skip
        if self.safety:
            out["safety"] = self.safety
        if self.metrics is not None:
            out["metrics"] = json_safe(self.metrics)
        return out


def json_safe(obj: Any) -> Any:
    """Numbers, strings, lists and dicts only; NaN and inf become None (strict JSON)."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if hasattr(obj, "item"):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    return str(obj)


class Backend:
    """Where a run executes.  Subclasses set :attr:`name`, :attr:`label` and implement
    :meth:`execute`; :meth:`unavailable` returns the reason a backend cannot be used here."""

    name = "backend"
    label = "backend"

    def unavailable(self) -> str:
        """'' when usable, else the reason (shown on the page, returned by the API)."""
        return ""

    def execute(self, run: RunRecord, publish: Callable[[Any], bool]) -> Any:
        """Run ``run.config``; call ``publish(span)`` between spans; return the result."""
        raise NotImplementedError


class SimulationBackend(Backend):
    """The simulation: :func:`semiactive.simulation.run`, as ``semiactive simulate``."""

    name = "simulation"
    label = "simulation"

    def execute(self, run: RunRecord, publish: Callable[[Any], bool]) -> Any:
        from semiactive.simulation import run as simulate_run

        return simulate_run(run.config, progress=publish, chunk=SPAN_STEPS)


class RigBackend(Backend):
    """A rig backend (virtual or NI) through the rig runtime's safety state machine.

    The rig runtime (issue 9) is not part of this build; :meth:`unavailable` says so.
    """

    def __init__(self, name: str, label: str) -> None:
        self.name = name
        self.label = label

    def unavailable(self) -> str:
        try:
            import semiactive.rig  # noqa: F401
        except ImportError:
            return "the rig runtime (semiactive.rig, issue 9) is not installed in this build"
        return "the rig runtime exists but the panel does not drive it yet"

    def execute(self, run: RunRecord, publish: Callable[[Any], bool]) -> Any:
        raise ConfigError("backend", self.name, "an available backend (" + self.unavailable() + ")")


def default_backends() -> dict[str, Backend]:
    """Simulation, virtual rig and NI rig backends."""
    return {
        "simulation": SimulationBackend(),
        "virtual-rig": RigBackend("virtual-rig", "virtual rig"),
        "ni-rig": RigBackend("ni-rig", "NI rig"),
    }


def decimate(span: Any, stride: int, start: int) -> tuple[dict[str, np.ndarray], int]:
    """Rows ``start, start + stride, ...`` below ``span.done`` as telemetry channels.

    Returns the channels and the next row to take.
    """
    from semiactive.simulation.kernels import OUT_COLUMNS

    idx = np.arange(start, span.done, stride)
    col = {c: i for i, c in enumerate(OUT_COLUMNS)}
    rows = {c: span.out[idx, col[c]] for c in ("t", "body_acc", "wheel_acc", "susp_travel",
                                               "voltage")}  # fmt: skip
    names = span.log_names
    for src, dst in (("kp", "kp"), ("ki", "ki"), ("kd", "kd"), ("de_improved", "de_improved")):
        if src in names:
            rows[dst] = span.log[idx, names.index(src)]
    # Step time of every decimated row: the worst step since the previous row (a miss
    # between two published rows must not vanish in the decimation).
    lat_us = span.latency_s * 1e6
    worst = np.empty(idx.size)
    for q, i in enumerate(idx):
        lo = max(int(i) - stride + 1, span.i0) - span.i0
        worst[q] = lat_us[lo : int(i) - span.i0 + 1].max() if int(i) >= span.i0 else np.nan
    rows["step_us"] = worst
    nxt = int(idx[-1]) + stride if idx.size else start
    return rows, nxt


class RunManager:
    """Queue of runs executed one at a time in a worker thread.

    Parameters
    ----------
    results : Path
        The results folder; every output lies inside it.
    backends : dict, optional
        Backends by name (default :func:`default_backends`).
    """

    def __init__(self, results: Path, backends: dict[str, Backend] | None = None) -> None:
        self.results = Path(results)
        self.results.mkdir(parents=True, exist_ok=True)
        self.backends = backends if backends is not None else default_backends()
        self.runs: dict[str, RunRecord] = {}
        self._ids = itertools.count(1)
        self._lock = threading.Lock()
        self._queue: list[str] = []
        self._wake = threading.Condition(self._lock)
        self._worker = threading.Thread(target=self._loop, name="panel-runs", daemon=True)
        self._worker.start()

    # -- requests ------------------------------------------------------------------------
    def submit(self, data: dict[str, Any]) -> RunRecord:
        """Validate and queue a run; returns its record.

        Raises
        ------
        SemiactiveError
            Invalid request (the CLI's one-line message).
        """
        cfg, stem, backend = parse_request(data, self.results)
        if backend not in self.backends:
            raise ConfigError("backend", backend, "one of " + ", ".join(self.backends))
        why = self.backends[backend].unavailable()
        if why:
            raise ConfigError("backend", backend, f"an available backend ({why})")
        with self._lock:
            busy = {r.stem for r in self.runs.values() if r.state in ("queued", "running")}
            if stem in busy:
                raise ConfigError("out", data.get("out"), "a name no queued or running run uses")
            run = RunRecord(f"r{next(self._ids)}", dict(data), cfg, stem, backend)
            self.runs[run.id] = run
            self._queue.append(run.id)
            self._wake.notify()
        return run

    def get(self, run_id: str) -> RunRecord:
        """The run ``run_id``; raises :class:`ConfigError` if unknown."""
        with self._lock:
            if run_id not in self.runs:
                raise ConfigError("id", run_id, "the id of a run of this server")
            return self.runs[run_id]

    def stop(self, run_id: str) -> RunRecord:
        """Ask a run to stop (immediately if queued, after the current span if running)."""
        run = self.get(run_id)
        run.stop_event.set()
        with self._lock:
            if run.state == "queued":
                self._queue.remove(run.id)
                run.state = "stopped"
                run.message = "stopped before it started"
        return run

    def stop_all(self) -> None:
        """Stop every queued and running run (server shutdown)."""
        for rid in list(self.runs):
            if self.runs[rid].state in ("queued", "running"):
                self.stop(rid)

    def wait(self, run_id: str, timeout: float = 60.0) -> RunRecord:
        """Block until the run has finished (tests and scripts); bounded by ``timeout`` [s]."""
        run = self.get(run_id)
        end = time.monotonic() + timeout
        while run.state in ("queued", "running") and time.monotonic() < end:
            time.sleep(0.02)
        return run

    # -- worker -------------------------------------------------------------------------
    def _loop(self) -> None:
        while True:
            with self._lock:
                while not self._queue:
                    self._wake.wait()
                run = self.runs[self._queue.pop(0)]
                run.state = "running"
            self._execute(run)

    def _execute(self, run: RunRecord) -> None:
        cfg = run.config
        stride = max(1, int(round(cfg.control_rate / TELEMETRY_RATE)))
        nxt = [0]

        def publish(span: Any) -> bool:
            rows, nxt[0] = decimate(span, stride, nxt[0])
            if rows["t"].size:
                run.telemetry.append(rows)
            run.progress = span.done / span.total
            return not run.stop_event.is_set()

        try:
            result = self.backends[run.backend].execute(run, publish)
            files = self._save(run, result)
        except RunStopped as exc:
            run.state, run.message = "stopped", str(exc)
            return
        except SemiactiveError as exc:
            run.state, run.message = "failed", str(exc)
            return
        except Exception as exc:  # a bug: keep the server alive, report it in the run
            run.state = "failed"
            run.message = f"internal error: {exc!r}"
            traceback.print_exc()
            return
        run.result = result
        run.metrics = result.metrics
        run.files = files
        run.progress = 1.0
        run.state = "done"

    def _save(self, run: RunRecord, result: Any) -> list[str]:
        run.stem.parent.mkdir(parents=True, exist_ok=True)
        extra = {"panel": {"id": run.id, "backend": run.backend, "request": json_safe(run.request)}}
        from semiactive.plotting import plot_result_file

        root = self.results.resolve()
        files = []
        for suffix in (".h5", ".csv"):
            path = run.stem.with_name(run.stem.name + suffix)
            result.save(path, extra_metadata=extra)
            files.append(str(path.relative_to(root)))
        # Time and PSD figures drawn here, in the worker, not in the server's event loop.
        figs = plot_result_file(run.stem.with_name(run.stem.name + ".h5"),
                                run.stem.with_name(run.stem.name + "-figures"))  # fmt: skip
        files += [str(p.resolve().relative_to(root)) for p in figs]
        return files

    # -- past runs ------------------------------------------------------------------------
    def past_runs(self) -> list[dict[str, Any]]:
        """Result files (``.h5``) in the results folder with their configuration and metrics."""
        from semiactive.io.results import read_metadata

        root = self.results.resolve()
        out = []
        for p in sorted(root.rglob("*.h5")):
            if p.is_symlink() or not p.resolve().is_relative_to(root):
                continue
            if (p.parent.parent / "study.json").is_file():
                continue  # a study's own runs: the study view shows them
            try:
                meta = read_metadata(p)
            except (SemiactiveError, OSError, ValueError):
                continue
            cfg = meta.get("config", {})
            ctrl = cfg.get("controller", {})
            road = cfg.get("road", {})
            out.append({
                "path": str(p.relative_to(root)),
                "controller": ctrl.get("type", "") if isinstance(ctrl, dict) else str(ctrl),
                "road": road.get("type", "") if isinstance(road, dict) else str(road),
                "duration": cfg.get("duration"),
                "metrics": json_safe(meta.get("metrics", {})),
                "mtime": p.stat().st_mtime,
            })  # fmt: skip
        return out
