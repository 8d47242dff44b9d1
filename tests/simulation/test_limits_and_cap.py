"""Divergence bounds scaled to the car, the sub-step cap counted, the vehicle's stroke checked.

Issue 12 sections 2 and 4: the loops stop a blow-up at :meth:`Plant.disp_limit` (a multiple
of the car's lengths) instead of a fixed 10 m, never on a physical run; the integration
steps that hit ``MAX_SPLIT`` are counted in every path (compiled, spans, Python, batch) and
reported as ``capped_steps``; ``stroke_exceeded`` uses the vehicle's stroke unless the
configuration overrides it.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from semiactive.base.errors import SimulationDiverged
from semiactive.base.layout import unpack
from semiactive.control.base import Controller
from semiactive.models.damper import SpencerDamper
from semiactive.simulation import SimulationConfig, run, simulate
from semiactive.simulation.batch import simulate_batch
from semiactive.simulation.kernels import Limits
from semiactive.simulation.plant import DISP_LIMIT, DIVERGENCE_FACTOR, resolve
from semiactive.simulation.stepper import QuarterCarSim

SRC = Path(__file__).resolve().parents[2] / "src"
SINE = "sine:amplitude=0.04,frequency=2"


def unstable(duration: float = 5.0) -> SimulationConfig:
    """paper-sim with the paper damper at 0 V and -4000 N s/m of parallel damping: more than
    the damper's own damping, so the car pumps energy in and its wheel mode grows
    exponentially.  Set past the validation (``model_copy`` does not validate), which rightly
    refuses negative damping."""
    cfg = SimulationConfig.build(controller="constant:voltage=0", road=SINE, duration=duration)
    return cfg.model_copy(update={"parallel_damping": -4000.0})


def capping_damper() -> SpencerDamper:
    """The paper damper with A x1000 and beta, gamma x1e6 (z_max 1000 times smaller): at a 1 ms
    step z would move by thousands of z_max, beyond MAX_SPLIT = 256 sub-steps."""
    d = SpencerDamper.preset("paper")
    return d.replace(A=d.A * 1e3, gamma=d.gamma * 1e6, beta=d.beta * 1e6)


class Zero(Controller):
    """A Python (not compiled) controller: 0 V (the Python path of run)."""

    name = "zero"

    def step(self, m):
        return 0.0


# -- divergence ----------------------------------------------------------------------------


def test_disp_limit_rule():
    plant, _, _ = resolve(SimulationConfig.build(vehicle="paper-rig"))
    v = plant.vehicle
    assert plant.disp_limit() == pytest.approx(
        DIVERGENCE_FACTOR * max(v.stroke, v.static_tyre_deflection)
    )
    assert plant.disp_limit() == pytest.approx(20 * 0.037)  # the rig: 0.74 m, not 10 m
    road = np.array([0.0, 0.3, -0.2])  # a road range larger than the stroke sets the scale
    assert plant.disp_limit(road) == pytest.approx(DIVERGENCE_FACTOR * 0.5)
    lim = unpack(Limits, plant.limits(road))
    assert lim == {"travel": 10.0, "tyre_compression": 10.0, "tyre_extension": 10.0,
                   "z": plant.z_limit}  # fmt: skip
    phys, _, _ = resolve(SimulationConfig.build(vehicle="paper-sim-physical"))
    lim = unpack(Limits, phys.limits())
    assert np.isinf(lim["tyre_extension"])  # a flying wheel: ballistic, bounded by gravity
    assert lim["tyre_compression"] == lim["travel"] == pytest.approx(2.0)


def _time_to_10m() -> float:
    """When the former fixed bound (|zs| or |zu| > 10 m) would have stopped the run [s]."""
    sim = QuarterCarSim(unstable(duration=60.0))
    sim.reset()
    sim.limits = np.full(Limits.size, np.inf)  # no bound: let it grow
    while True:
        sim.step(0.0)
        if not np.max(np.abs(sim.state[:2])) <= DISP_LIMIT:
            return sim.k * sim.period


@pytest.mark.parametrize("path", ["compiled", "spans", "python", "batch", "stepper"])
def test_unstable_car_stops_well_before_10_m(path):
    cfg = unstable()
    limit = resolve(cfg)[0].disp_limit(np.array([-0.04, 0.04]))
    assert limit == pytest.approx(2.0)  # 20 x max(stroke 0.1, tyre 0.018, road range 0.08)
    with pytest.raises(
        SimulationDiverged, match=r"diverged at t = [0-9.]+ s \(state: body_disp="
    ) as e:
        if path == "compiled":
            run(cfg)
        elif path == "spans":
            run(cfg, progress=lambda span: None, chunk=50)
        elif path == "python":
            run(cfg.model_copy(update={"controller": Zero()}))
        elif path == "batch":
            simulate_batch([cfg])
        else:
            # The stepper reports divergence as Gymnasium's ``terminated``, with the error's
            # time and state in ``info``; re-raised here to check the same message.
            sim = QuarterCarSim(cfg)
            sim.reset()
            terminated = truncated = False
            while not (terminated or truncated):
                _, _, terminated, truncated, info = sim.step(0.0)
            assert terminated and sim.done
            d = info["diverged"]
            assert d["reason"].startswith(f"simulation diverged at t = {d['t']:.6g} s")
            raise SimulationDiverged(d["t"], d["state"])
    st = e.value.state
    assert set(st) >= {"body_disp", "wheel_disp", "body_vel", "wheel_vel", "damper_z"}
    # Stopped on the scaled bound (travel or tyre deflection just past 2 m), far below 10 m.
    rel = max(abs(st["body_disp"] - st["wheel_disp"]), abs(st["wheel_disp"]))
    assert limit < rel < 2 * limit
    assert max(abs(st["body_disp"]), abs(st["wheel_disp"])) < DISP_LIMIT / 2
    assert 0 < e.value.time < _time_to_10m()  # earlier than the former fixed bound


@pytest.mark.parametrize("vehicle", ["paper-sim-physical", "paper-rig:contact=unilateral,stops=progressive",
                                     "paper-sim", "paper-rig"])  # fmt: skip
@pytest.mark.parametrize("road", ["bump:height=0.1,length=2,speed=10,start=1", "random:amplitude=0.09",
                                  "iso8608:class=D,speed=20", "sine:amplitude=0.12,frequency=2"])  # fmt: skip
def test_harsh_roads_stay_far_inside_the_bound(vehicle, road):
    # The harshest built-in roads, with and without lift-off and stops: no divergence, and
    # travel and tyre compression stay below a quarter of the bound (measured worst: 1.46
    # of the length scale, i.e. 7 % of the bound, paper-rig passive on the 12 cm sine).
    plant, _, _ = resolve(SimulationConfig.build(vehicle=vehicle))
    for ctrl in ("passive", "constant:voltage=0"):
        r = simulate(vehicle=vehicle, road=road, controller=ctrl, duration=6.0, seed=1)
        bound = plant.disp_limit(r["road"])
        assert np.max(np.abs(r["susp_travel"])) < bound / 4
        assert np.max(-r["tyre_defl"]) < bound / 4
        if plant.vehicle.contact == "linear":
            assert np.max(r["tyre_defl"]) < bound / 4


# -- the sub-step cap ------------------------------------------------------------------------


def test_capped_steps_counted_in_every_path():
    cfg = SimulationConfig.build(damper=capping_damper(), controller="constant:voltage=1",
                                 road=SINE, duration=2.0, dt=1e-3)  # fmt: skip
    n = run(cfg).metrics["capped_steps"]
    assert isinstance(n, int) and n > 0
    # The same count in spans, in a batch and in the stepper (the same kernel, the same bits).
    assert run(cfg, progress=lambda span: None, chunk=37).metrics["capped_steps"] == n
    assert simulate_batch([cfg, cfg.model_copy(update={"damper": "paper"})])[0].metrics[
        "capped_steps"] == n  # fmt: skip
    sim = QuarterCarSim(cfg)
    sim.reset()
    while not sim.done:
        sim.step(1.0)
    assert sim.capped_steps == n
    # A normal run: none.
    normal = cfg.model_copy(update={"damper": "paper", "dt": None})
    assert run(normal).metrics["capped_steps"] == 0
    assert simulate_batch([normal])[0].metrics["capped_steps"] == 0
    assert run(normal.model_copy(update={"controller": Zero()})).metrics["capped_steps"] == 0


def test_capped_steps_python_path():
    class One(Controller):
        name = "one"

        def step(self, m):
            return 1.0

    cfg = SimulationConfig.build(damper=capping_damper(), controller=One(), road=SINE,
                                 duration=2.0, dt=1e-3)  # fmt: skip
    ref = run(cfg.model_copy(update={"controller": "constant:voltage=1"}))
    assert run(cfg).metrics["capped_steps"] == ref.metrics["capped_steps"] > 0


def _cli(*args, cwd):
    env = {**os.environ, "PYTHONPATH": str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-m", "semiactive", *args], capture_output=True,
                          text=True, cwd=cwd, env=env, timeout=300)  # fmt: skip


def test_cli_warns_on_capped_steps(tmp_path):
    d = capping_damper().to_dict()
    d.pop("name", None)
    (tmp_path / "d.toml").write_text("".join(f"{k} = {float(v)!r}\n" for k, v in d.items()))
    common = ("simulate", "--controller", "constant:voltage=1", "--road", SINE,
              "--duration", "2", "--dt", "0.001", "--json")  # fmt: skip
    p = _cli(*common, "--damper", "d.toml", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "hit the sub-step cap MAX_SPLIT" in p.stderr and "--dt" in p.stderr
    assert '"capped_steps": ' in p.stdout and '"capped_steps": 0' not in p.stdout
    q = _cli(*common, "--damper", "paper", cwd=tmp_path)
    assert q.returncode == 0, q.stderr
    assert "MAX_SPLIT" not in q.stderr and '"capped_steps": 0' in q.stdout


# -- the stroke check ------------------------------------------------------------------------

# 2 Hz, 4 cm: peak travel of paper-sim with the paper damper at 0 V is about 45 mm (between
# the rig's 37 mm and paper-sim's 100 mm); the assertions below read it from the run.
CHECK = dict(damper="paper", controller="constant:voltage=0", road=SINE, duration=4.0)


def test_stroke_check_uses_the_vehicles_stroke():
    r = simulate(vehicle="paper-sim:stroke=0.08", **CHECK)
    peak = r.metrics["peak_susp_travel"]
    assert r.config["stroke"] == 0.08
    assert r.metrics["stroke_exceeded"] is (peak > 0.08)
    # A vehicle stroke below the peak: exceeded, with no stroke in the configuration.
    low = round(peak * 0.8, 4)
    r2 = simulate(vehicle=f"paper-sim:stroke={low}", **CHECK)
    assert r2.config["stroke"] == low and r2.metrics["stroke_exceeded"] is True
    # paper-rig: its damper's 74 mm stroke at mid-stroke, 37 mm.
    assert simulate(vehicle="paper-rig", **CHECK).config["stroke"] == pytest.approx(0.037)


def test_config_stroke_overrides_the_vehicle():
    peak = simulate(vehicle="paper-sim", **CHECK).metrics["peak_susp_travel"]
    low, high = round(peak * 0.8, 4), round(peak * 1.2, 4)
    # The vehicle's stroke says exceeded; the explicit override says not (and vice versa).
    r = simulate(vehicle=f"paper-sim:stroke={low}", stroke=high, **CHECK)
    assert r.config["stroke"] == high and r.metrics["stroke_exceeded"] is False
    r = simulate(vehicle=f"paper-sim:stroke={high}", stroke=low, **CHECK)
    assert r.config["stroke"] == low and r.metrics["stroke_exceeded"] is True
    assert SimulationConfig.build().stroke is None  # default: the vehicle decides


def test_every_result_metric_has_a_unit():
    from semiactive.simulation.result import metric_units

    r = simulate(controller="constant:voltage=1", road=SINE, duration=2.0)
    units = metric_units()
    assert set(r.metrics) <= set(units)
    assert units["capped_steps"] == "-" and units["rms_body_acc"] == "m/s^2"
