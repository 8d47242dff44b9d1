"""The measurement-vector layout and the output-row layout follow the channel table."""

import numpy as np

from semiactive.base.layout import names
from semiactive.control import measurements as M
from semiactive.sensing import CHANNELS, MEAS_COLUMNS
from semiactive.simulation import kernels as K


def test_measurement_layout_keeps_the_old_slots_and_names_every_quantity():
    old = ("t", "body_disp", "wheel_disp", "body_vel", "wheel_vel", "body_acc", "wheel_acc",
           "susp_travel", "susp_vel", "damper_force", "road", "voltage_eff", "dt")  # fmt: skip
    assert M.MEAS_NAMES[: len(old)] == old
    assert (M.T, M.ZS, M.ZU, M.VS, M.VU, M.AS, M.AU, M.TRAVEL, M.TRAVEL_VEL, M.FORCE, M.ROAD,
            M.U_EFF, M.DT) == tuple(range(13))  # fmt: skip
    assert set(M.MEAS_UNITS) == set(M.MEAS_NAMES) and M.N_MEAS == len(M.MEAS_NAMES)
    for c, (_unit, slot, _) in CHANNELS.items():
        assert M.MEAS_KIND[slot] == "measured", c
    assert M.CHANNEL_SLOTS == tuple(getattr(M.Meas, s) for _, s, _ in CHANNELS.values())
    assert M.MEAS_KIND["body_vel"] == "estimate" and M.MEAS_KIND["t"] == "time"
    m = M.Measurement.from_array(np.arange(M.N_MEAS, dtype=float))
    np.testing.assert_array_equal(m.to_array(), np.arange(M.N_MEAS))


def test_output_layout():
    assert names(K.Out) == K.OUT_COLUMNS and K.N_OUT == len(K.OUT_COLUMNS)
    assert set(K.OUT_UNITS) == set(K.OUT_COLUMNS)
    for c, col in MEAS_COLUMNS.items():
        assert getattr(K.Out, col) == K.MEAS0 + list(CHANNELS).index(c)
        assert K.OUT_UNITS[col] == CHANNELS[c][0]
