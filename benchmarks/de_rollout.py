"""Time one rollout of Fuzzy-DE-PID's internal model (the DE objective) [us per call].

The online DE evaluates this objective about 30-40 times per control step, so its cost sets
the controller's step latency.  Usage: ``python benchmarks/de_rollout.py [--calls N] [--damper NAME]``.
Compare two source versions by running it in each checkout in the same invocation window.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from semiactive.control.base import ControlContext
from semiactive.control.fuzzy_de_pid import RolloutData, rollout_iae
from semiactive.control.registry import parse_controller
from semiactive.models import QuarterCar, SpencerDamper


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--damper", default="paper", help="damper preset of the internal model")
    args = ap.parse_args()
    ctrl = parse_controller("fuzzy-de-pid")
    ctx = ControlContext(
        QuarterCar.preset("paper-sim"), SpencerDamper.preset(args.damper), 1e-3, 2.25
    )
    ctrl.setup(ctx)
    _, _, st = ctrl.packed_arrays()
    data = ctrl.rollout_data(st)
    # A moving start state: body and wheel in motion, z and the driver part-way.
    s0 = np.array([0.01, 0.0, 0.1, -0.2, 0.0, 0.001, 0.5])
    ctrl.set_rollout_start(data, s0=s0, road=0.0, t0=0.0, de0=0.0,
                           pid_state=[0.0, 0.0, 0.0, 1.0])  # fmt: skip
    gains = np.array([15000.0, 1500.0, 2500.0])
    rollout_iae(gains, data)  # compile
    t0 = time.perf_counter()
    for _ in range(args.calls):
        rollout_iae(gains, data)
    us = (time.perf_counter() - t0) / args.calls * 1e6
    print(json.dumps({"us_per_rollout": us, "horizon_steps": int(data[RolloutData.nh]),
                      "model_steps_per_control_step": int(data[RolloutData.msub])}))  # fmt: skip


if __name__ == "__main__":
    main()
