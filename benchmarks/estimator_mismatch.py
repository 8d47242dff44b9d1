"""Estimation error with the estimator's model set apart from the plant (issue 24's figures).

ISO 8608 class C at 20 m/s, ``car`` sensors, on-off skyhook, 20 s, seeds 1-3, NRMSE after
2 s: body velocity, wheel velocity and body displacement above the estimator's cut-off, for
the matched filter and for two mismatches: a ``dyke-fit`` plant damper with a ``paper``
estimator damper, and a plant whose sprung mass is 20 % above the estimator's.

    python benchmarks/estimator_mismatch.py
"""

from __future__ import annotations

import dataclasses

import numpy as np

from semiactive import simulate
from semiactive.models import QuarterCar
from semiactive.sensing.estimator import highpass

ROAD = "iso8608:class=C,speed=20"


def _nrmse(est: np.ndarray, true: np.ndarray, skip: int) -> float:
    e, t = est[skip:], true[skip:]
    return float(np.sqrt(np.mean((e - t) ** 2)) / np.sqrt(np.mean(t**2)))


def figures(seeds=(1, 2, 3), duration: float = 20.0) -> dict[str, dict[str, float]]:
    """NRMSE per case (mean over seeds)."""
    car = QuarterCar.preset("paper-sim")
    heavy = dataclasses.replace(car, ms=1.2 * car.ms, name="paper-sim-ms+20%")
    cases = {
        "matched (paper damper)": {},
        "matched (dyke-fit damper)": {"damper": "dyke-fit"},
        "plant dyke-fit, estimator paper": {"damper": "dyke-fit", "estimator_damper": "paper"},
        "plant ms +20 %, estimator nominal": {"vehicle": heavy, "estimator_vehicle": car},
    }
    out = {}
    for name, kw in cases.items():
        rows = []
        for seed in seeds:
            r = simulate(controller="skyhook", road=ROAD, duration=duration, seed=seed,
                         sensors="car", **kw)  # fmt: skip
            fc = r.config["sensing"]["estimator"]["disp_cutoff_hz"]
            skip = int(2.0 / 1e-3)
            rows.append((
                _nrmse(r["est_body_vel"], r["body_vel"], skip),
                _nrmse(r["est_wheel_vel"], r["wheel_vel"], skip),
                _nrmse(r["est_body_disp"], highpass(r["body_disp"], fc, 1e-3), skip),
            ))  # fmt: skip
        m = np.mean(rows, axis=0)
        out[name] = {"body_vel": m[0], "wheel_vel": m[1], "body_disp_hp": m[2]}
    return out


if __name__ == "__main__":
    print(f"{'case':36s} {'body vel':>9s} {'wheel vel':>9s} {'disp (hp)':>9s}")
    for name, f in figures().items():
        print(f"{name:36s} {f['body_vel']:9.4f} {f['wheel_vel']:9.4f} {f['body_disp_hp']:9.4f}")
