"""Closed loop: controller paths, saturation, divergence, result object, determinism."""

import math

import numpy as np
import pytest

from semiactive.base.errors import ConfigError, SimulationDiverged, SpecError
from semiactive.control import PythonController
from semiactive.simulation import SimulationConfig, run, simulate

ROAD = "sine:amplitude=0.04,frequency=2"


class ConstantPy(PythonController):
    name = "constant-py"

    def __init__(self, v):
        self.v = v
        self.seen = []

    def step(self, m):
        self.seen.append(m)
        return self.v


def test_python_path_equals_compiled_path():
    a = simulate(controller="constant:voltage=1.0", road=ROAD, duration=2.0)
    c = ConstantPy(1.0)
    b = simulate(controller=c, road=ROAD, duration=2.0)
    for col in ("body_acc", "damper_force", "susp_travel", "voltage"):
        np.testing.assert_array_equal(a[col], b[col])
    # The controller saw the measurements of each control step.
    assert len(c.seen) == a.t.size
    m = c.seen[500]
    assert m.t == pytest.approx(0.5)
    assert m.body_acc == a["body_acc"][500]
    assert m.susp_travel == pytest.approx(m.body_disp - m.wheel_disp)
    assert m.road == pytest.approx(0.04 * math.sin(2 * math.pi * 2 * 0.5), abs=1e-12)
    assert m.dt == pytest.approx(1e-3)


@pytest.mark.parametrize("v,expect", [(5.0, 2.25), (-1.0, 0.0), (float("nan"), 0.0)])
def test_voltage_is_saturated_and_nan_is_safe(v, expect):
    r = simulate(controller=ConstantPy(v), damper="paper", road=ROAD, duration=1.5)
    assert np.all(r["voltage"] == expect)


def test_constant_voltage_outside_range_is_refused():
    with pytest.raises(ConfigError, match=r"controller\.voltage: value 3\.0 .*\[0, 2\.25\]"):
        simulate(controller="constant:voltage=3.0", road=ROAD, duration=1.0)


def test_bad_specs():
    with pytest.raises(SpecError, match="unknown controller 'nope'"):
        simulate(controller="nope", duration=1.0)
    with pytest.raises(SpecError, match="voltage"):
        simulate(controller="constant:volts=1", duration=1.0)


@pytest.mark.parametrize(
    "field,value",
    [
        ("duration", -1.0),
        ("duration", 0.5),
        ("duration", float("nan")),
        ("control_rate", 0.0),
        ("settle", -2.0),
    ],
)
def test_config_errors_name_the_field(field, value):
    with pytest.raises(ConfigError, match=rf"^{field}: value"):
        SimulationConfig.build(**{field: value})


def test_settle_must_be_shorter_than_duration():
    with pytest.raises(ConfigError, match="settle"):
        SimulationConfig.build(duration=5.0, settle=4.5)


def test_divergence_stops_with_time():
    # Negative parallel damping (past the validation) pumps energy in: the state grows
    # exponentially and the run stops at the car's divergence bound, naming time and state.
    # (A 50 m road sine, the former example, is no divergence: the bound scales with the road.)
    cfg = SimulationConfig.build(controller="constant:voltage=0", duration=2.0)
    with pytest.raises(SimulationDiverged, match=r"diverged at t = [0-9.]+ s \(state: body_disp="):
        run(cfg.model_copy(update={"parallel_damping": -4000.0}))


def test_deterministic_for_a_seed():
    kw = dict(controller="constant:voltage=0.5", road="iso8608:class=C,speed=20", duration=2.0)
    a, b = simulate(**kw, seed=4), simulate(**kw, seed=4)
    np.testing.assert_array_equal(a["body_acc"], b["body_acc"])
    c = simulate(**kw, seed=5)
    assert not np.array_equal(a["body_acc"], c["body_acc"])


def test_result_object(tmp_path):
    r = simulate(
        controller="constant:voltage=1.0", road=ROAD, duration=2.0, settle=1.0, sample_rate=500
    )
    df = r.to_pandas()
    assert list(df.columns[:11]) == [
        "t", "road", "body_disp", "wheel_disp", "body_vel", "wheel_vel", "body_acc",
        "susp_travel", "tyre_defl", "damper_force", "voltage",
    ]  # fmt: skip
    assert len(df) == 1000  # 2 s at 500 Hz
    for key in ("rms_body_acc", "rms_body_acc_wk", "controller_step_us", "deadline_misses"):
        assert key in r.metrics
    assert set(r.metrics["controller_step_us"]) == {"p50", "p99", "max"}
    from semiactive.io.results import read_table

    p = r.save(tmp_path / "run.h5")
    t = read_table(p)
    assert t.metadata["config"]["controller"] == {"type": "constant", "voltage": 1.0}
    assert t.units["body_acc"] == "m/s^2"
    np.testing.assert_array_equal(t.columns["body_acc"], df["body_acc"].to_numpy())


def test_parallel_damping_adds_damping():
    base = simulate(controller="constant:voltage=0.0", road=ROAD, duration=4.0, settle=2.0)
    par = simulate(controller="constant:voltage=0.0", road=ROAD, duration=4.0, settle=2.0,
                   parallel_damping=2000.0)  # fmt: skip
    assert par.metrics["rms_susp_travel"] < base.metrics["rms_susp_travel"]


@pytest.mark.parametrize("n", [1, 2, 3, 10, 1001])
def test_latency_stats_match_numpy_percentiles(n):
    from semiactive.simulation.result import latency_stats

    lat = np.random.default_rng(n).exponential(2e-5, size=n)
    stats, misses = latency_stats(lat, 2e-5)
    p50, p99 = np.percentile(lat * 1e6, [50, 99])
    assert stats["p50"] == pytest.approx(p50, rel=1e-12)
    assert stats["p99"] == pytest.approx(p99, rel=1e-12)
    assert stats["max"] == pytest.approx(lat.max() * 1e6, rel=1e-15)
    assert misses == np.count_nonzero(lat > 2e-5)
