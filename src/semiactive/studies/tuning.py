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
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from scipy.optimize import differential_evolution

from semiactive.simulation.batch import simulate_batch
from semiactive.simulation.config import SimulationConfig

TUNING_ROAD = "iso8608:class=D,speed=15"
TUNING_SEEDS = (101, 102)
BOUNDS_LOG10 = [(3.0, np.log10(3e5)), (2.0, 5.0), (2.0, np.log10(3e4))]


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
              seeds: tuple[int, ...] = TUNING_SEEDS, duration: float = 20.0) -> float:  # fmt: skip
    """Normalised compromise J plus the stroke penalty (module docstring)."""
    res = simulate_batch(_configs(x_log, road, seeds, duration))
    vals = np.array([[r.metrics[k] for k in KEYS] for r in res])
    j = float(np.mean(vals / ref))
    peak = max(r.metrics["peak_susp_travel"] for r in res)
    return j + 10.0 * max(0.0, peak / 0.1 - 1.0)


def tune_fuzzy_pid(*, road: str = TUNING_ROAD, seeds: tuple[int, ...] = TUNING_SEEDS,
                   duration: float = 20.0, maxiter: int = 12, popsize: int = 8,
                   seed: int = 0) -> dict[str, Any]:  # fmt: skip
    """Run the tuning procedure; returns the ranges and the objective before and after."""
    t0 = time.perf_counter()
    ref = passive_reference(road, seeds, duration)
    base = objective(np.log10([40_000.0, 4_000.0, 6_000.0]), ref, road, seeds, duration)
    res = differential_evolution(objective, BOUNDS_LOG10, args=(ref, road, seeds, duration),
                                 maxiter=maxiter, popsize=popsize, seed=seed, polish=False,
                                 tol=1e-3)  # fmt: skip
    kp, ki, kd = (float(f"{v:.3g}") for v in 10.0**res.x)
    return {
        "ranges": {"kp": (0.0, kp), "ki": (0.0, ki), "kd": (0.0, kd)},
        "objective_default_ranges": base,
        "objective_tuned": float(res.fun),
        "evaluations": int(res.nfev),
        "road": road,
        "seeds": list(seeds),
        "wall_s": time.perf_counter() - t0,
    }
