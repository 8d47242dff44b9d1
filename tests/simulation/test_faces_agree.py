"""Every face of a run gives the same bits: run, the batch, the panel's spans and the stepper.

One assembly (:mod:`semiactive.simulation.assembly`) sets every run up; this test holds the
faces to it over every distinct configuration of the paper study (vehicle, road,
controller, sensor set; seed 1, shortened to 1 s): the compiled single run, the same run in
spans (the panel's progress path), the batch (the sweeps' path), and the stepper (the
Gymnasium and hardware-in-the-loop path) driven with the voltages the single run applied,
which must reproduce its states and measurements bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from semiactive.control import measurements as M
from semiactive.simulation import run
from semiactive.simulation.batch import simulate_batch
from semiactive.simulation.stepper import QuarterCarSim
from semiactive.studies.paper import StudySettings, distinct_runs

COLUMNS = ("body_disp", "wheel_disp", "body_vel", "wheel_vel", "body_acc", "damper_force",
           "damper_z", "voltage", "meas_body_acc", "est_body_vel", "est_wheel_disp")  # fmt: skip


SPECS = distinct_runs(StudySettings.quick(), duration=1.0)


def _same(a, b, what):
    for c in COLUMNS:
        np.testing.assert_array_equal(a[c], b[c], err_msg=f"{what}: {c}")


@pytest.mark.slow
def test_single_spans_batch_and_stepper_agree_over_the_study():
    assert len(SPECS) >= 60  # every vehicle x road x controller (x sensing) of the study
    cfgs = [s.config() for s in SPECS]
    singles = [run(c) for c in cfgs]
    by_vehicle: dict[str, list[int]] = {}
    for i, s in enumerate(SPECS):
        by_vehicle.setdefault(s.vehicle, []).append(i)
    for idx in by_vehicle.values():  # one batch per car (a batch shares the step)
        for i, b in zip(idx, simulate_batch([cfgs[i] for i in idx], jobs=2), strict=True):
            _same(singles[i], b, f"batch {SPECS[i].run_id}")
    for i in range(0, len(SPECS), 7):  # spans: a sample of the runs (each is a full run)
        _same(singles[i], run(cfgs[i], progress=lambda span: None, chunk=97),
              f"spans {SPECS[i].run_id}")  # fmt: skip
    for s, c, ref in zip(SPECS, cfgs, singles, strict=True):
        if s.controller_key.startswith("passive"):
            continue  # the passive car has no MR damper; the stepper always drives one
        sim = QuarterCarSim(c)
        m, _ = sim.reset()
        rows = []
        for v in ref["voltage"]:
            rows.append((sim.state.copy(), sim.measurement_array.copy()))
            m, _, terminated, truncated, _ = sim.step(v)
            assert not terminated, s.run_id
        assert truncated
        states = np.array([r[0] for r in rows])
        np.testing.assert_array_equal(states[:, 0], ref["body_disp"], err_msg=s.run_id)
        np.testing.assert_array_equal(states[:, 3], ref["wheel_vel"], err_msg=s.run_id)
        meas = np.array([r[1] for r in rows])
        np.testing.assert_array_equal(meas[:, M.AS], ref["meas_body_acc"], err_msg=s.run_id)
        np.testing.assert_array_equal(meas[:, M.VS], ref["est_body_vel"], err_msg=s.run_id)
