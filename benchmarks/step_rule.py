"""Accuracy of the default integration step across presets, roads and controllers.

Every case runs twice, at the default step (or at ``--dt``) and at a step 40 times smaller
than the control period (25 us at 1 kHz), with the same kernel; the table gives the
relative error of the RMS body acceleration and the NRMSE of the damper force.  The rule
and its constants: :mod:`semiactive.simulation.integrators` and the integrator guide.
Use it before relaxing the rule: at a 1 ms step the harsh cases below (12 cm sines at 0 V,
``random:amplitude=0.09``) overshoot ``|z| <= z_max`` or diverge.

    python benchmarks/step_rule.py              # the table (about a minute)
    python benchmarks/step_rule.py --dt 5e-4    # the same cases at another step
    python benchmarks/step_rule.py --json       # as JSON
"""

from __future__ import annotations

import json
import sys

import numpy as np

from semiactive.base.errors import SimulationDiverged
from semiactive.simulation import simulate

CASES = [
    # (vehicle, damper, controller, road)
    ("paper-sim", "spencer1997", "constant:voltage=2.25", "sine:amplitude=0.12,frequency=2"),
    ("paper-sim", "spencer1997", "constant:voltage=0.0", "sine:amplitude=0.04,frequency=2"),
    ("paper-sim", "spencer1997", "constant:voltage=1.0", "sine:amplitude=0.04,frequency=2"),
    ("paper-sim", "spencer1997", "constant:voltage=2.0", "sine:amplitude=0.12,frequency=3"),
    ("paper-sim", "paper", "constant:voltage=0.0", "sine:amplitude=0.12,frequency=3"),
    ("paper-sim", "paper", "constant:voltage=1.0", "iso8608:class=D,speed=20"),
    ("paper-sim", "paper", "passive", "iso8608:class=C,speed=20"),
    ("paper-sim", "vehicle-scale", "constant:voltage=0.0", "sine:amplitude=0.04,frequency=2"),
    ("paper-sim", "dyke-fit", "constant:voltage=1.0", "iso8608:class=C,speed=20"),
    ("paper-sim:contact=unilateral", "paper", "constant:voltage=0.0", "sine:amplitude=0.12,frequency=3"),
    ("paper-sim:contact=unilateral", "spencer1997", "constant:voltage=2.0", "sine:amplitude=0.12,frequency=3"),
    ("paper-rig", "paper", "constant:voltage=2.0", "sine:amplitude=0.02,frequency=8"),
    ("paper-sim", "paper", "fuzzy-pid", "iso8608:class=C,speed=20"),
    ("paper-sim", "dyke-fit", "skyhook", "iso8608:class=C,speed=20"),
    ("paper-sim-physical", "paper", "constant:voltage=0.0", "sine:amplitude=0.12,frequency=3"),
    ("paper-sim-physical", "spencer1997", "constant:voltage=2.0", "sine:amplitude=0.12,frequency=3"),
    ("paper-sim-physical", "paper", "passive", "bump:height=0.1,length=1,speed=10"),
    ("paper-sim", "paper", "constant:voltage=0.0", "random:amplitude=0.09"),
]  # fmt: skip


def survey(duration: float = 4.0, settle: float = 1.0, dt: float | None = None) -> list[dict]:
    """Run every case at ``dt`` (None: the default step) and at 1/40 of the control period."""
    rows = []
    for vehicle, damper, controller, road in CASES:
        kw = dict(vehicle=vehicle, damper=damper, controller=controller, road=road,
                  duration=duration, settle=settle)  # fmt: skip
        ref = simulate(**kw, dt=1e-3 / 40)
        row = dict(vehicle=vehicle, damper=damper, controller=controller, road=road)
        try:
            r = simulate(**kw, dt=dt)
        except SimulationDiverged as exc:
            row.update(dt=None, rms_body_acc_error=None, force_nrmse=None, error=str(exc))
            rows.append(row)
            continue
        a0 = ref.metrics["rms_body_acc"]
        f0 = ref["damper_force"]
        scale = float(np.std(f0)) or 1.0
        row.update(
            dt=r.config["integration"]["dt"],
            rms_body_acc_error=abs(r.metrics["rms_body_acc"] / a0 - 1.0),
            force_nrmse=float(np.sqrt(np.mean((r["damper_force"] - f0) ** 2)) / scale),
            capped_steps=r.metrics["capped_steps"],
        )
        rows.append(row)
    return rows


def main(argv: list[str]) -> None:
    dt = float(argv[argv.index("--dt") + 1]) if "--dt" in argv else None
    rows = survey(dt=dt)
    if "--json" in argv:
        print(json.dumps(rows, indent=1))
        return
    print(f"{'vehicle':30s} {'damper':12s} {'controller':22s} {'road':32s} {'dt [us]':>8s} "
          f"{'RMS acc err':>11s} {'force NRMSE':>11s}")  # fmt: skip
    for r in rows:
        if r["dt"] is None:
            print(f"{r['vehicle']:30s} {r['damper']:12s} {r['controller']:22s} {r['road']:32s} "
                  f"diverged: {r['error']}")  # fmt: skip
            continue
        print(f"{r['vehicle']:30s} {r['damper']:12s} {r['controller']:22s} {r['road']:32s} "
              f"{r['dt'] * 1e6:8.0f} {r['rms_body_acc_error']:11.2e} {r['force_nrmse']:11.2e}")  # fmt: skip


if __name__ == "__main__":
    main(sys.argv[1:])
