"""Run a study: every run saved atomically under ``runs/``, missing runs only, in parallel.

Provenance: every run file records its full spec (``study_run``, duration included) and the
source hash (:func:`semiactive.base.provenance.source_hash`); a saved run is reused only
when both match.  ``study.json`` is the study's manifest: its tables use only the runs it
lists (:func:`semiactive.studies.tables.load_runs`), so a full study followed by
``--quick`` in the same folder reports the quick study alone.

A run interrupted half way (Ctrl-C, a crash) leaves no partial file, because every result is
written to a temporary file and renamed; rerunning the study simulates only the runs whose
complete result file is missing.  Any table or figure is rebuilt from the saved runs without
simulating (:func:`semiactive.studies.report.build_report`).
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

import numpy as np

from semiactive.base import numba_cache as _numba_cache
from semiactive.base.provenance import same_provenance, source_hash
from semiactive.io.atomic import atomic_write_text
from semiactive.io.results import read_metadata, versions, write_table
from semiactive.studies.paper import RunSpec, StudySettings, figure_series, paper_study

# Imports inside functions here: start-up (importing this module stays light; a function imports
# what only it needs: llvmlite, numba, rich).

RUNS = "runs"
STUDY_FILE = "study.json"


def run_path(out: Path, spec: RunSpec) -> Path:
    """Result file of one run."""
    return out / RUNS / f"{spec.run_id}.h5"


def is_complete(path: Path, spec: RunSpec, keep_series: bool = False) -> bool:
    """True when ``path`` holds a complete result of exactly this run made by this source
    (with every series when ``keep_series``; a file of before the ``series`` key has all)."""
    if not path.is_file():
        return False
    try:
        meta = read_metadata(path)
    except Exception:  # noqa: BLE001 - any unreadable file counts as missing
        return False
    if keep_series and meta.get("series", SERIES_ALL) != SERIES_ALL:
        return False
    return same_provenance(meta, spec.to_dict())


#: ``series`` metadata of a run file keeping every column at full precision.
SERIES_ALL = "all"
#: ``series`` metadata of a compact run file: the figures' columns (float32), or none.
SERIES_FIGURES = "figures"


def save_run(
    result: Any, path: str | Path, spec: RunSpec, source: str, *, keep_series: bool
) -> Path:
    """Save one study run: metadata (configuration, metrics, provenance) always; the series
    in full (``keep_series``) or only :func:`~semiactive.studies.paper.figure_series` of the
    run, float columns but ``t`` as float32 (a run no figure reads keeps no rows).

    The metrics are those of ``result``, computed from the full-precision run before any
    column is dropped or rounded.
    """
    extra = {"study_run": spec.to_dict(), "source_hash": source}
    if keep_series:
        return result.save(path, extra_metadata={**extra, "series": SERIES_ALL})
    wanted = figure_series(spec)
    full = result.output_columns()
    if wanted:
        cols = {c: full[c] for c in wanted if c in full}
        cols = {c: a.astype(np.float32) if a.dtype.kind == "f" and c != "t" else a
                for c, a in cols.items()}  # fmt: skip
    else:
        cols = {"t": full["t"][:0]}
    meta = {**result.metadata(), **extra, "series": SERIES_FIGURES}
    return write_table(path, cols, {c: result.units[c] for c in cols}, meta)


def _run_one(
    spec_dict: dict[str, Any], path: str, source: str, keep_series: bool = False
) -> tuple[str, float]:
    from semiactive.simulation import run

    spec = RunSpec(**spec_dict)
    t0 = time.perf_counter()
    result = run(spec.config())
    save_run(result, path, spec, source, keep_series=keep_series)
    return spec.run_id, time.perf_counter() - t0


def _warm_up() -> None:
    # Compile (or load) the kernels once before the workers start, so each worker only
    # loads them from the on-disk cache; on a cold cache the controllers compile side by
    # side in worker processes (semiactive.studies.warmup.warmup).
    # A warm cache loads in this process (worker processes would cost their start-up).
    from semiactive.studies.warmup import warmup

    specs = ("fuzzy-de-pid", "fuzzy-pid", "passive", "constant:voltage=1", "skyhook")
    warmup(progress=False, steps=[f"simulate --controller {c}" for c in specs],
           jobs=1 if _numba_cache.cache_is_warm() else None)  # fmt: skip


def run_study(
    out: str | Path,
    *,
    quick: bool = False,
    jobs: int | None = None,
    progress: bool = True,
    runs: list[RunSpec] | None = None,
    keep_series: bool = False,
) -> dict[str, Any]:
    """Simulate every missing run of the paper study into ``out/runs``.

    Parameters
    ----------
    out : path
        Study folder.
    quick : bool
        The reduced ``--quick`` study (3 seeds, shorter runs).
    jobs : int, optional
        Parallel worker processes (default: the number of CPU cores).
    progress : bool
        Show a progress bar on stderr.
    runs : list of RunSpec, optional
        Override the run list (tests).
    keep_series : bool
        Keep every column of every run at full precision (about 3 MB per run of the full
        study); by default a run keeps its metrics and the series the figures read
        (:func:`save_run`).

    Returns
    -------
    dict
        ``{"total": n, "simulated": k, "skipped": n - k, "wall_s": ...}``.
    """
    out = Path(out)
    settings = StudySettings.quick() if quick else StudySettings()
    specs = runs if runs is not None else paper_study(settings)
    (out / RUNS).mkdir(parents=True, exist_ok=True)
    study = {"settings": settings.__dict__, "quick": quick, "runs": [s.to_dict() for s in specs],
             "source_hash": source_hash(), "versions": versions(),
             "series": SERIES_ALL if keep_series else SERIES_FIGURES}  # fmt: skip
    atomic_write_text(out / STUDY_FILE, json.dumps(study, indent=1))
    todo = [s for s in specs if not is_complete(run_path(out, s), s, keep_series)]
    # Longest first (online DE) for load balance.
    todo.sort(key=lambda s: (not s.controller_key.startswith("fuzzy-de-pid"), -s.duration))
    t0 = time.perf_counter()
    if todo:
        _warm_up()
        n_jobs = max(1, min(jobs or os.cpu_count() or 1, len(todo)))
        _execute(out, todo, n_jobs, progress, keep_series)
    return {"total": len(specs), "simulated": len(todo), "skipped": len(specs) - len(todo),
            "wall_s": time.perf_counter() - t0}  # fmt: skip


def _execute(
    out: Path, todo: list[RunSpec], n_jobs: int, progress: bool, keep_series: bool = False
) -> None:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    src = source_hash()
    bar = Progress("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
                   TimeElapsedColumn(), transient=False, disable=not progress)  # fmt: skip
    with bar:
        task = bar.add_task("simulating", total=len(todo))
        if n_jobs == 1:
            for s in todo:
                _run_one(s.to_dict(), str(run_path(out, s)), src, keep_series)
                bar.advance(task)
            return
        ctx = mp.get_context("spawn")
        ex = ProcessPoolExecutor(max_workers=n_jobs, mp_context=ctx)
        try:
            pending = {ex.submit(_run_one, s.to_dict(), str(run_path(out, s)), src, keep_series)
                       for s in todo}  # fmt: skip
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    f.result()  # re-raise a worker's error here
                    bar.advance(task)
        except BaseException:
            ex.shutdown(wait=True, cancel_futures=True)
            raise
        ex.shutdown(wait=True)
