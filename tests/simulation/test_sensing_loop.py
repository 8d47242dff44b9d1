"""Sensors and the estimator inside the closed loop; equilibrium start."""

from __future__ import annotations

import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.control import PythonController
from semiactive.control.registry import parse_controller
from semiactive.sensing import MEAS_COLUMNS, Channel, SensorSet
from semiactive.sensing.estimator import highpass
from semiactive.simulation import SimulationConfig, simulate
from semiactive.simulation.batch import simulate_batch
from semiactive.simulation.plant import equilibrium_state
from semiactive.simulation.stepper import QuarterCarSim

ISO = "iso8608:class=C,speed=20"
TRUE_OF = {"body_acc": "body_acc", "wheel_acc": "wheel_acc", "susp_travel": "susp_travel",
           "damper_force": "damper_force", "road": "road", "command": "voltage_eff"}  # fmt: skip


def run(sensors="car", controller="skyhook", duration=2.0, seed=1, **kw):
    return simulate(controller=controller, road=ISO, duration=duration, seed=seed,
                    sensors=sensors, **kw)  # fmt: skip


def test_ideal_columns_are_the_true_values():
    r = run("ideal")
    for ch, true in TRUE_OF.items():
        np.testing.assert_array_equal(r[MEAS_COLUMNS[ch]], r[true])
    for est in ("body_disp", "body_vel", "wheel_disp", "wheel_vel", "road"):
        np.testing.assert_array_equal(r[f"est_{est}"], r[est])
    assert r.units["meas_body_acc"] == "m/s^2" and r.units["est_road"] == "m"
    assert r.config["sensing"]["sensors"]["name"] == "ideal"


def test_car_columns_measured_absent_and_estimated():
    r = run("car")
    assert np.isnan(r["meas_damper_force"]).all() and np.isnan(r["meas_road"]).all()
    assert np.isnan(r["meas_command"]).all()
    noise = r["meas_susp_travel"] - r["susp_travel"]
    assert 0 < np.std(noise) < 1e-3
    assert not np.array_equal(r["est_body_vel"], r["body_vel"])
    assert r.config["sensing"]["estimator"]["force_input"] == "damper model"


class Recorder(PythonController):
    """Skyhook on estimates that records what it was shown."""

    name = "recorder"

    def __init__(self):
        self.seen = []

    def step(self, m):
        self.seen.append(m)
        return 2.25 if m.body_vel * m.susp_vel > 0 else 0.0


def test_python_controller_sees_only_measurements_and_estimates():
    ctrl = Recorder()
    r = run("car", controller=ctrl)
    m = ctrl.seen[100]
    assert np.isnan(m.damper_force_meas) and np.isnan(m.road_meas) and np.isnan(m.voltage_eff)
    assert m.body_vel == r["est_body_vel"][100] != r["body_vel"][100]
    assert m.body_acc == r["meas_body_acc"][100] != r["body_acc"][100]
    assert m.body_disp == r["est_body_disp"][100] != r["body_disp"][100]


class Wrapped(PythonController):
    """A compiled controller driven from the Python path."""

    name = "wrapped"

    def __init__(self, spec):
        self.inner = parse_controller(spec)

    def setup(self, ctx):
        self.inner.setup(ctx)

    def reset(self, seed=None):
        self.inner.reset(seed)

    def step(self, m):
        return self.inner.step(m)


@pytest.mark.parametrize("sensors", ["car", "car+force"])
def test_python_path_equals_compiled_path_with_sensors(sensors):
    a = run(sensors, controller="fuzzy-pid")
    b = run(sensors, controller=Wrapped("fuzzy-pid"))
    for col in ("voltage", "body_acc", "meas_body_acc", "est_body_vel", "est_body_disp"):
        np.testing.assert_array_equal(a[col], b[col], err_msg=col)


def test_deterministic_by_seed_and_batch_equals_single():
    a = run("car", seed=3)
    b = run("car", seed=3)
    c = run("car", seed=4)
    np.testing.assert_array_equal(a["voltage"], b["voltage"])
    np.testing.assert_array_equal(a["meas_body_acc"], b["meas_body_acc"])
    assert not np.array_equal(
        a["meas_body_acc"] - a["body_acc"], c["meas_body_acc"] - c["body_acc"]
    )
    cfgs = [SimulationConfig.build(controller=k, road=ISO, duration=2.0, seed=3, sensors=s)
            for k, s in (("skyhook", "car"), ("fuzzy-pid", "car+force"), ("passive", "ideal"))]  # fmt: skip
    for cfg, bt in zip(cfgs, simulate_batch(cfgs, jobs=2), strict=True):
        single = simulate(cfg)
        for col in ("voltage", "meas_body_acc", "est_body_vel", "body_acc"):
            np.testing.assert_array_equal(single[col], bt[col], err_msg=col)


def test_controller_requirements_refused_at_configuration():
    no_travel = SensorSet({"body_acc": Channel(noise_rms=0.02)})
    with pytest.raises(ConfigError) as err:
        run(no_travel, controller="skyhook")
    msg = str(err.value)
    assert err.value.field == "sensors" and "susp_travel" in msg and "\n" not in msg
    run(no_travel, controller="constant:voltage=1.0")  # needs nothing


def test_bad_sensor_spec_names_the_field(tmp_path):
    with pytest.raises(ConfigError, match="^sensors: value 'carr'"):
        SimulationConfig.build(sensors="carr")
    p = tmp_path / "s.toml"
    p.write_text('[sensors]\npreset = "car"\n[sensors.body_acc]\nnoise_rms = -1\n')
    with pytest.raises(ConfigError, match="sensors.body_acc.noise_rms"):
        SimulationConfig.build(sensors=str(p))


def test_sensor_toml_file_runs(tmp_path):
    p = tmp_path / "rig.toml"
    p.write_text('[sensors]\npreset = "paper-rig"\n[sensors.road]\nnoise_rms = 1e-4\n')
    r = run(str(p), controller="constant:voltage=1.0")
    assert np.isfinite(r["meas_road"]).all()
    assert r.config["sensing"]["estimator"]["rows"] == ["body_acc", "wheel_acc", "susp_travel",
                                                       "road"]  # fmt: skip


def test_runs_start_at_static_equilibrium_over_the_road():
    r = run("ideal", controller="passive", duration=2.0, seed=2)
    zr0 = r["road"][0]
    assert abs(zr0) > 1e-3  # the ISO road starts off zero
    assert r["body_disp"][0] == zr0 and r["wheel_disp"][0] == zr0
    assert r["tyre_defl"][0] == 0.0 and r["susp_travel"][0] == 0.0
    # No start transient: a zero start under zr(0) pushes the wheel with the tyre force
    # kt*zr(0) (tens of m/s^2, checked below on the stepper); from equilibrium the first steps
    # accelerate the wheel by the road's motion only.
    from semiactive.models import QuarterCar

    car = QuarterCar.preset("paper-sim")
    kick = car.kt * abs(zr0) / car.mu
    assert r["wheel_acc"][0] == 0.0 and r["body_acc"][0] == 0.0
    assert np.abs(r["wheel_acc"][:3]).max() < 0.05 * kick
    zero = QuarterCarSim(road=ISO, duration=2.0, seed=2, controller="passive")
    zero.reset()
    zero.state[:] = 0.0
    assert abs(zero._observe().wheel_acc) == pytest.approx(kick, rel=1e-6)
    sim = QuarterCarSim(road=ISO, duration=2.0, seed=2)
    sim.reset()
    np.testing.assert_array_equal(sim.state, equilibrium_state(zr0))


def test_estimation_accuracy_with_car_sensors():
    # The bench figure in short: ISO C at 20 m/s, car sensors, NRMSE after 2 s.
    r = run("car", controller="skyhook", duration=12.0, seed=1)
    sl = slice(2000, None)

    def nrmse(est, true):
        return np.sqrt(np.mean((est[sl] - true[sl]) ** 2)) / np.sqrt(np.mean(true[sl] ** 2))

    fc = r.config["sensing"]["estimator"]["disp_cutoff_hz"]
    assert nrmse(r["est_body_vel"], r["body_vel"]) <= 0.10
    assert nrmse(r["est_wheel_vel"], r["wheel_vel"]) <= 0.15
    assert nrmse(r["est_body_disp"], highpass(r["body_disp"], fc, 1e-3)) <= 0.15


def test_sensors_in_every_front_end():
    car = SensorSet.preset("car")
    assert SensorSet.parse(car.to_dict()) == car  # the stored form reads back
    sim = QuarterCarSim(road=ISO, duration=1.0, seed=1, sensors="car")
    m, _ = sim.reset()
    assert np.isnan(m.damper_force_meas) and np.isfinite(m.body_acc)
    cfgs = [SimulationConfig.build(controller="skyhook", road=ISO, duration=1.0, seed=1)]
    (b,) = simulate_batch(cfgs, sensors=car)
    assert b.config["sensing"]["sensors"]["name"] == "car"
    r = simulate(cfgs[0], sensors=car)  # through model_dump and build again
    np.testing.assert_array_equal(r["voltage"], b["voltage"])
