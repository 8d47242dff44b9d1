"""SensingMode members are compile-time constants; both compiled branches agree with the generic one."""

import numba
import numpy as np
from numba import types

from semiactive.sensing.mode import SensingMode
from semiactive.simulation import SimulationConfig, simulate
from semiactive.simulation.batch import simulate_batch


def test_members_are_typed_as_literals():
    assert numba.typeof(SensingMode.IDEAL) == types.IntegerLiteral(1)
    assert numba.typeof(SensingMode.MEASURED) == types.IntegerLiteral(0)
    assert numba.typeof(1) == types.int64  # a plain int stays generic


def test_literal_loops_equal_the_generic_batch_loop():
    # single runs compile the literal branch only; the batch passes the mode as an int array
    # (generic branch): the same bits either way, for both modes in one batch.
    kw = dict(controller="skyhook", road="iso8608:class=C,speed=20", duration=1.0, seed=5)
    cfgs = [SimulationConfig.build(**kw, sensors=s) for s in ("ideal", "car")]
    batch = simulate_batch(cfgs)
    for cfg, b in zip(cfgs, batch, strict=True):
        a = simulate(cfg)
        np.testing.assert_array_equal(a["voltage"], b["voltage"])
        np.testing.assert_array_equal(a["est_body_vel"], b["est_body_vel"])
