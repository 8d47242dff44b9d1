"""Fingerprints (SHA-256) of the paper study's distinct configurations, for comparing revisions.

Every distinct (vehicle, road, controller, sensor set) of the quick study, seed 1, shortened
to 2 s, through each face: the single run, the batch (one per car), the stepper (ideal and
car sensors, a hand-written on-off skyhook) and a Python controller.  Run it on two
revisions and compare the files: a change that claims "bit-identical" leaves every line.

    python benchmarks/fingerprint.py before.json   # on the old revision
    python benchmarks/fingerprint.py after.json    # on the new one
    diff before.json after.json
"""

from __future__ import annotations

import hashlib
import json
import sys
from collections import defaultdict

import numpy as np

from semiactive.control.base import Controller
from semiactive.simulation import SimulationConfig, run
from semiactive.simulation.batch import simulate_batch
from semiactive.simulation.stepper import QuarterCarSim
from semiactive.studies.paper import StudySettings, distinct_runs

ROAD = "iso8608:class=C,speed=20"


def _hash(*arrays: np.ndarray) -> str:
    m = hashlib.sha256()
    for a in arrays:
        m.update(np.ascontiguousarray(a).tobytes())
    return m.hexdigest()[:16]


def _columns(r) -> np.ndarray:
    return np.column_stack([r.columns[k] for k in sorted(r.columns)])


class _Sky(Controller):
    """On-off skyhook from Python (the Python path of run)."""

    name = "py-sky"

    def step(self, m):
        return 2.0 if m.body_vel * m.susp_vel > 0 else 0.0


def fingerprints() -> dict[str, str]:
    """Hash of every face's output arrays, keyed ``face:run_id``."""
    specs = distinct_runs(StudySettings.quick(), duration=2.0)
    cfgs = [s.config() for s in specs]
    out = {}
    for s, c in zip(specs, cfgs, strict=True):
        out["run:" + s.run_id] = _hash(_columns(run(c)))
    by_car = defaultdict(list)
    for s, c in zip(specs, cfgs, strict=True):
        by_car[s.vehicle].append((s, c))
    for items in by_car.values():
        results = simulate_batch([c for _, c in items], jobs=2)
        for (s, _), r in zip(items, results, strict=True):
            out["batch:" + s.run_id] = _hash(_columns(r))
    for sensors in ("ideal", "car"):
        sim = QuarterCarSim(road=ROAD, duration=1.0, sensors=sensors, seed=3)
        m, _ = sim.reset(seed=3)
        rows = []
        while not sim.done:
            m = sim.step(2.0 if m.body_vel * m.susp_vel > 0 else 0.0)[0]
            rows.append(sim.measurement_array.copy())
        out[f"stepper:{sensors}"] = _hash(np.array(rows), sim.state)
    cfg = SimulationConfig.build(controller=_Sky(), road=ROAD, duration=1.0, seed=2, sensors="car")
    out["python:sky"] = _hash(_columns(run(cfg)))
    return out


if __name__ == "__main__":
    result = fingerprints()
    with open(sys.argv[1], "w") as f:
        json.dump(result, f, indent=1, sort_keys=True)
    print(len(result), "fingerprints")
