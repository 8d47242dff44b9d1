"""Valve patterns of the disturbance generator."""

import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.rig.config import Shaker
from semiactive.rig.disturbance import valve_pattern

SH = Shaker()


def test_sine_is_a_square_valve_pattern():
    v = valve_pattern("sine:frequency=2", 2000, 1e-3, SH)
    assert v.dtype == np.uint8 and v.sum() == 1000
    assert v[0] == 1 and v[249] == 1 and v[250] == 0 and v[500] == 1
    d = valve_pattern("sine:frequency=2,duty=0.25", 1000, 1e-3, SH)
    assert d.sum() == 250


@pytest.mark.parametrize("spec, field", [
    ("sine:frequency=50", "disturbance.frequency"),
    ("sine:frequency=2,duty=0.01", "disturbance"),
    ("square:frequency=2", "disturbance"),
    ("random:mean_dwell=-1", "disturbance.mean_dwell"),
])  # fmt: skip
def test_limits(spec, field):
    with pytest.raises(ConfigError) as exc:
        valve_pattern(spec, 100, 1e-3, SH)
    assert exc.value.field == field


def test_random_is_seeded_and_respects_min_dwell():
    a = valve_pattern("random:mean_dwell=0.1", 20000, 1e-3, SH, seed=3)
    b = valve_pattern("random:mean_dwell=0.1", 20000, 1e-3, SH, seed=3)
    c = valve_pattern("random:mean_dwell=0.1", 20000, 1e-3, SH, seed=4)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    edges = np.flatnonzero(np.diff(a.astype(int)))
    assert np.diff(edges).min() >= round(SH.min_dwell / 1e-3)


def test_file_pattern(tmp_path):
    p = tmp_path / "v.csv"
    p.write_text("t,valve\n0,0\n0.1,1\n0.3,0\n")
    v = valve_pattern(f"file:{p}", 500, 1e-3, SH)
    assert v[:100].sum() == 0 and v[100:300].all() and v[300:].sum() == 0
    assert valve_pattern("off", 10, 1e-3, SH).sum() == 0
