"""Fuzzy-PID: the flattened fuzzy system inside the controller equals the engine."""

import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.control import measurements as M
from semiactive.control.base import ControlContext
from semiactive.control.fuzzy import paper_fuzzy_pid
from semiactive.control.fuzzy_pid import FuzzyPID, fis_eval_flat, flatten_fis, fuzzy_pid_step
from semiactive.models import QuarterCar, SpencerDamper

CTX = ControlContext(QuarterCar.preset("paper-sim"), SpencerDamper.preset("paper"), 1e-3, 2.25)


def test_flattened_system_equals_engine():
    fis = paper_fuzzy_pid()
    f, i = flatten_fis(fis)
    rng = np.random.default_rng(3)
    pts = rng.uniform([-0.08, -0.8], [0.08, 0.8], size=(300, 2))
    ref = fis.evaluate(pts)
    out = np.zeros(3)
    for k, p in enumerate(pts):
        fis_eval_flat(
            np.concatenate([np.zeros(5), f]),
            5,
            np.concatenate([np.zeros(2, np.int64), i]),
            2,
            p,
            out,
        )
        np.testing.assert_allclose(out, ref[k], atol=1e-13)


def test_gains_follow_the_schedule_and_ranges():
    ctrl = FuzzyPID(kp_range=(1000, 5000), ki_range=(0, 100), kd_range=(200, 800))
    ctrl.setup(CTX)
    fp, ip, st = ctrl.packed_arrays()
    log = np.zeros(3)
    m = np.zeros(M.N_MEAS)
    m[M.ZS] = -0.03  # e = 0.03 m
    fuzzy_pid_step(fp, ip, st, m, log)
    fac = paper_fuzzy_pid().evaluate(np.array([[0.03, 0.0]]))[0]  # kp, kd, ki order
    names = paper_fuzzy_pid().output_names
    f = dict(zip(names, fac, strict=True))
    np.testing.assert_allclose(log, [1000 + 4000 * f["kp"], 100 * f["ki"], 200 + 600 * f["kd"]])


def test_custom_fis_file(tmp_path):
    p = tmp_path / "fis.json"
    paper_fuzzy_pid(e_range=0.02).to_json(p)
    ctrl = FuzzyPID(fis=p)
    assert ctrl.config()["fis"] == str(p)
    bad = paper_fuzzy_pid().to_dict()
    bad["inputs"][0]["name"] = "x"
    bad["rules"] = [{"if": {"x" if k == "e" else k: v for k, v in r["if"].items()}, "then": r["then"]}
                    for r in bad["rules"]]  # fmt: skip
    from semiactive.control.fuzzy import FuzzySystem

    with pytest.raises(ConfigError, match="fis.inputs"):
        FuzzyPID(fis=FuzzySystem.from_dict(bad))
