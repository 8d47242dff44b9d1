"""One documented tuning of the Fuzzy-PID gain ranges, on a road that is in no table.

Procedure (run by ``semiactive tune``; its result is fixed in
:data:`semiactive.studies.paper.TUNED_RANGES`):

* road: ISO 8608 class D at 15 m/s (a rougher road than any in the study's tables), seeds
  101 and 102 (not the study's seeds), 20 s each, metrics after 2 s.  (On a smooth road such
  as class B the MR damper stays in its stiff pre-yield regime, every MR setting is worse
  than the passive car, and the search degenerates to the smallest gains.);
* vehicle ``paper-sim`` with the ``paper`` damper, control at 1 kHz, clipped-optimal law;
* decision variables: the upper ends of the three gain ranges (kp_max, ki_max, kd_max; the
  lower ends stay 0), searched in log space over kp_max in [1e3, 3e5] N/m,
  ki_max in [1e2, 1e5] N/(m s), kd_max in [1e2, 3e4] N s/m;
* objective: the usual normalised comfort/handling compromise
  J = (a/a_p + x/x_p + f/f_p)/3 of RMS body acceleration a, RMS suspension travel x and RMS
  dynamic tyre load f, each divided by the passive car's value on the same road and seeds
  (J = 1 for the passive car), averaged over the seeds, plus a penalty 10*(peak travel/0.1 m
  - 1) where the peak suspension travel exceeds the 0.1 m limit.  (RMS body acceleration
  alone is minimised by the softest damper, which would tune the controller into "0 V
  always" at the cost of travel and road holding.);
* optimiser: ``scipy.optimize.differential_evolution`` (seed 0, popsize 8, maxiter 12,
  polish off).

Fuzzy-DE-PID uses the same ranges (its DE refines gains inside them online), so nothing is
tuned with the online DE in the loop and nothing is tuned to the paper's numbers.

At scale: :func:`tune_fuzzy_pid` takes a Dask client (``semiactive tune --scheduler ...``)
and evaluates each DE generation's population on the cluster
(``differential_evolution(workers=<Dask map>, updating="deferred")``; for the same seed the
result equals a serial run with ``updating="deferred"``, tested).  :func:`save_tuned` writes the result as
a TOML with its provenance (roads, seeds, duration, objective, result, source hash,
versions); a controller spec loads it by name or path, ``fuzzy-pid:tuned=NAME|PATH``
(:func:`load_tuned`).  The tuned Fuzzy-PID is the fair baseline the online DE must beat.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import differential_evolution

from semiactive.simulation.batch import simulate_batch
from semiactive.simulation.config import SimulationConfig

TUNING_ROAD = "iso8608:class=D,speed=15"
TUNING_SEEDS = (101, 102)
BOUNDS_LOG10 = [(3.0, np.log10(3e5)), (2.0, 5.0), (2.0, np.log10(3e4))]


#: Folder of the shipped tuning results (``fuzzy-pid:tuned=NAME``).
TUNED_DIR = Path(__file__).resolve().parent / "tuned"
OBJECTIVE_TEXT = ("J = mean over seeds of (a/a_p + x/x_p + f/f_p)/3 (RMS body acceleration, "
                  "suspension travel, dynamic tyre load over the passive car's) "
                  "+ 10*max(0, peak travel/0.1 m - 1)")  # fmt: skip


def _configs(
    x_log: np.ndarray, road: str, seeds: tuple[int, ...], duration: float
) -> list[SimulationConfig]:
    kp, ki, kd = 10.0 ** np.asarray(x_log)
    spec = f"fuzzy-pid:kp_min=0,kp_max={kp:.6g},ki_min=0,ki_max={ki:.6g},kd_min=0,kd_max={kd:.6g}"
    return [SimulationConfig.build(vehicle="paper-sim", damper="paper", controller=spec, road=road,
                                   duration=duration, settle=2.0, seed=s) for s in seeds]  # fmt: skip


KEYS = ("rms_body_acc", "rms_susp_travel", "rms_tyre_load")


def passive_reference(road: str = TUNING_ROAD, seeds: tuple[int, ...] = TUNING_SEEDS,
                      duration: float = 20.0) -> np.ndarray:  # fmt: skip
    """Passive car's (a, x, f) per seed, shape (n_seeds, 3)."""
    cfgs = [SimulationConfig.build(vehicle="paper-sim", controller="passive", road=road,
                                   duration=duration, settle=2.0, seed=s) for s in seeds]  # fmt: skip
    return np.array([[r.metrics[k] for k in KEYS] for r in simulate_batch(cfgs)])


def objective(x_log: np.ndarray, ref: np.ndarray, road: str = TUNING_ROAD,
              seeds: tuple[int, ...] = TUNING_SEEDS, duration: float = 20.0,
              jobs: int | None = None) -> float:  # fmt: skip
    """Normalised compromise J plus the stroke penalty (module docstring)."""
    res = simulate_batch(_configs(x_log, road, seeds, duration), jobs=jobs)
    vals = np.array([[r.metrics[k] for k in KEYS] for r in res])
    j = float(np.mean(vals / ref))
    peak = max(r.metrics["peak_susp_travel"] for r in res)
    return j + 10.0 * max(0.0, peak / 0.1 - 1.0)


class DaskMap:
    """``map(func, iterable)`` on a Dask client, for ``differential_evolution(workers=...)``."""

    def __init__(self, client: Any) -> None:
        self.client = client

    def __call__(self, func: Any, iterable: Any) -> list[Any]:
        futs = self.client.map(func, list(iterable), pure=False)
        return self.client.gather(futs)


def tune_fuzzy_pid(*, road: str = TUNING_ROAD, seeds: tuple[int, ...] = TUNING_SEEDS,
                   duration: float = 20.0, maxiter: int = 12, popsize: int = 8,
                   seed: int = 0, client: Any = None,
                   updating: str | None = None) -> dict[str, Any]:  # fmt: skip
    """Run the tuning procedure; returns the ranges and the objective before and after.

    Parameters
    ----------
    road, seeds, duration
        Tuning road spec, its seeds and the run duration [s].
    maxiter, popsize, seed
        Settings of :func:`scipy.optimize.differential_evolution`.
    client : distributed.Client, optional
        Evaluate each generation's population on this Dask cluster (one thread per
        evaluation); default: serially in this process (all threads of the batch kernel).
    updating : {"immediate", "deferred"}, optional
        DE's population update (default: ``deferred`` with a client, else ``immediate``,
        the setting of the documented tuning).
    """
    from semiactive.studies.provenance import source_hash

    t0 = time.perf_counter()
    src = source_hash()  # the code that runs the tuning, taken before it starts
    ref = passive_reference(road, seeds, duration)
    base = objective(np.log10([40_000.0, 4_000.0, 6_000.0]), ref, road, seeds, duration)
    extra: dict[str, Any] = {"updating": updating or ("deferred" if client else "immediate")}
    jobs = None
    if client is not None:
        # Deferred updating evaluates whole generations, which is what a map parallelises.
        if extra["updating"] != "deferred":
            from semiactive.errors import ConfigError

            raise ConfigError("updating", extra["updating"], "deferred (with a Dask client)")
        extra["workers"] = DaskMap(client)
        jobs = 1
    res = differential_evolution(objective, BOUNDS_LOG10, args=(ref, road, seeds, duration, jobs),
                                 maxiter=maxiter, popsize=popsize, seed=seed, polish=False,
                                 tol=1e-3, **extra)  # fmt: skip
    kp, ki, kd = (float(f"{v:.3g}") for v in 10.0**res.x)
    return {
        "ranges": {"kp": (0.0, kp), "ki": (0.0, ki), "kd": (0.0, kd)},
        "objective_default_ranges": base,
        "objective_tuned": float(res.fun),
        "evaluations": int(res.nfev),
        "road": road,
        "seeds": list(seeds),
        "duration": duration,
        "optimizer": {
            "method": "scipy.optimize.differential_evolution",
            "seed": seed,
            "popsize": popsize,
            "maxiter": maxiter,
            "polish": False,
            "tol": 1e-3,
            "updating": extra["updating"],
        },  # fmt: skip
        "source_hash": src,
        "wall_s": time.perf_counter() - t0,
    }


def save_tuned(
    result: dict[str, Any], path: str | os.PathLike[str], name: str | None = None
) -> Path:
    """Write a tuning result as TOML with its provenance (atomically).

    The file has ``[fuzzy_pid]`` (the gain ranges, SI: kp [N/m], ki [N/(m s)], kd [N s/m])
    and ``[provenance]`` (road, seeds, duration [s], objective, result, optimiser, source
    hash, versions).
    """
    import tomli_w

    from semiactive.io.atomic import atomic_write_text
    from semiactive.io.results import versions
    from semiactive.studies.provenance import source_hash

    p = Path(path)
    r = result["ranges"]
    doc = {
        "name": name or p.stem,
        "controller": "fuzzy-pid",
        "fuzzy_pid": {f"{g}_{e}": float(r[g][i]) for g in ("kp", "ki", "kd")
                      for i, e in enumerate(("min", "max"))},  # fmt: skip
        "provenance": {
            "roads": [result["road"]], "seeds": list(result["seeds"]),
            "duration": float(result.get("duration", 20.0)), "objective": OBJECTIVE_TEXT,
            "objective_default_ranges": float(result["objective_default_ranges"]),
            "objective_tuned": float(result["objective_tuned"]),
            "evaluations": int(result["evaluations"]),
            "optimizer": result.get("optimizer", {}),
            "source_hash": result.get("source_hash") or source_hash(),
            "versions": {k: v for k, v in versions().items() if v is not None},
        },
    }  # fmt: skip
    atomic_write_text(p, tomli_w.dumps(doc))
    return p


def load_tuned(name_or_path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a tuning result by path (``*.toml``) or by name (a file of :data:`TUNED_DIR`).

    Returns
    -------
    dict
        ``ranges`` ({gain: (lo, hi)}) and ``provenance``.
    """
    import tomllib

    from semiactive.errors import ConfigError

    text = str(name_or_path)
    p = Path(text) if text.lower().endswith(".toml") else TUNED_DIR / f"{text}.toml"
    if not p.is_file():
        names = sorted(q.stem for q in TUNED_DIR.glob("*.toml"))
        raise ConfigError(
            "controller.tuned", text, "a tuning TOML file or one of " + ", ".join(names)
        )
    with open(p, "rb") as f:
        doc = tomllib.load(f)
    fp = doc.get("fuzzy_pid", {})
    try:
        ranges = {g: (float(fp[f"{g}_min"]), float(fp[f"{g}_max"])) for g in ("kp", "ki", "kd")}
    except (KeyError, TypeError, ValueError):
        raise ConfigError(
            "controller.tuned", text, "a TOML with [fuzzy_pid] kp_min ... kd_max"
        ) from None
    return {"ranges": ranges, "provenance": doc.get("provenance", {}), "path": str(p)}
