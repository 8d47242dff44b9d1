"""How far physical runs stay from the divergence bound (Plant.disp_limit), on harsh roads.

For every vehicle x road x controller below, a 6 s run and its largest suspension travel and
tyre compression (and tyre extension for the linear tyre; a flying wheel is not bounded) as a
multiple of the length scale max(stroke, static tyre deflection, road range); the bound is
DIVERGENCE_FACTOR (20) times that scale.  Usage: ``python benchmarks/divergence_margin.py``
(about a minute on 2 cores); prints the rows above 1 and the worst ratio.
"""

from __future__ import annotations

import itertools

import numpy as np

from semiactive.simulation import SimulationConfig, run
from semiactive.simulation.plant import DIVERGENCE_FACTOR, resolve

ROADS = ("bump:height=0.1,length=0.5,speed=10,start=1", "bump:height=0.1,length=2,speed=10,start=1",
         "random:amplitude=0.09", "iso8608:class=D,speed=20", "iso8608:class=E,speed=20",
         "sine:amplitude=0.12,frequency=2", "sine:amplitude=0.12,frequency=1.2")  # fmt: skip
VEHICLES = ("paper-sim", "paper-sim-physical", "paper-rig",
            "paper-rig:contact=unilateral,stops=progressive")  # fmt: skip
CONTROLLERS = ("passive", "constant:voltage=0", "constant:voltage=2.25", "skyhook")


def main() -> None:
    worst = 0.0
    for veh, road, ctrl in itertools.product(VEHICLES, ROADS, CONTROLLERS):
        cfg = SimulationConfig.build(vehicle=veh, road=road, controller=ctrl, duration=6, seed=1)
        res = run(cfg)
        car = resolve(cfg)[0].vehicle
        scale = max(car.stroke, car.static_tyre_deflection, float(np.ptp(res["road"])))
        travel = float(np.max(np.abs(res["susp_travel"])))
        tyre = float(np.max(-res["tyre_defl"]))
        if car.contact == "linear":
            tyre = max(tyre, float(np.max(res["tyre_defl"])))
        ratio = max(travel, tyre) / scale
        worst = max(worst, ratio)
        if ratio > 1.0:
            print(f"{veh:48s} {road:46s} {ctrl:22s} {ratio:.2f}")
    print(f"worst {worst:.2f} of the length scale; bound {DIVERGENCE_FACTOR:g}: "
          f"margin {DIVERGENCE_FACTOR / worst:.1f}x")  # fmt: skip


if __name__ == "__main__":
    main()
