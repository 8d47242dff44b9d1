"""Generic offline tuning (``semiactive tune --controller/--param/--weighting``) and ``tuned=``.

* the cost J is checked against its formula, computed here from the runs' metrics;
* the tuner (tiny budget) finds the optimum of a brute-force grid of the same cost;
* one batch per generation gives the energies of one evaluation per candidate, bit for bit,
  and a tuning is reproducible for its seed;
* the TOML round trip and ``tuned=`` for several controllers, explicit options overriding;
* bad ``--param`` / ``--weighting`` / ``--seeds`` are one-line errors before any run.
"""

import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from typer.testing import CliRunner

from semiactive.base.errors import ConfigError, SpecError
from semiactive.cli.main import app
from semiactive.control import parse_controller
from semiactive.control.registry import CONTROLLERS
from semiactive.io import tuned as tuned_io
from semiactive.simulation.batch import simulate_batch
from semiactive.simulation.config import SimulationConfig
from semiactive.studies import tuning

ROOT = Path(__file__).resolve().parents[2]
ROAD = "iso8608:class=D,speed=15"
SKY = "skyhook:mode=continuous"
SMALL = dict(road=ROAD, seeds=[101], duration=4.0)
runner = CliRunner()


def _metrics(spec, seeds=(101,), duration=4.0):
    cfgs = [SimulationConfig.build(controller=spec, road=ROAD, seed=s, duration=duration,
                                   settle=2.0) for s in seeds]  # fmt: skip
    return [r.metrics for r in simulate_batch(cfgs)]


def _j_by_hand(spec, weights, acc, seeds=(101,)):
    """J from its formula: mean over seeds of w.(m/m_p)/sum(w) + the stroke penalty."""
    keys = (acc, "rms_susp_travel", "rms_tyre_load")
    ctrl, ref = _metrics(spec, seeds), _metrics("passive", seeds)
    w = np.asarray(weights, float)
    per_seed = [sum(wk * c[k] / p[k] for wk, k in zip(w, keys, strict=True)) / w.sum()
                for c, p in zip(ctrl, ref, strict=True)]  # fmt: skip
    peak = max(c["peak_susp_travel"] for c in ctrl)
    return float(np.mean(per_seed)) + 10.0 * max(0.0, peak / 0.1 - 1.0)


@pytest.fixture(scope="module")
def grid():
    """J of a log grid of c_sky (balanced weighting), by hand."""
    cs = np.geomspace(50.0, 20000.0, 25)
    specs = [f"{SKY},c_sky={c:.6g}" for c in cs]
    keys = ("rms_body_acc_wk", "rms_susp_travel", "rms_tyre_load")
    cfgs = [SimulationConfig.build(controller=s, road=ROAD, seed=101, duration=4.0, settle=2.0)
            for s in specs]  # fmt: skip
    ref = _metrics("passive")[0]
    js = []
    for r in simulate_batch(cfgs):
        m = r.metrics
        pen = 10.0 * max(0.0, m["peak_susp_travel"] / 0.1 - 1.0)
        js.append(np.mean([m[k] / ref[k] for k in keys]) + pen)
    return cs, np.array(js)


@pytest.fixture(scope="module")
def sky():
    return tuning.tune(SKY, ["c_sky=50:20000:log"], weighting="balanced", maxiter=4,
                       popsize=6, seed=3, **SMALL)  # fmt: skip


@pytest.mark.parametrize("weighting", ["comfort", "road-holding", "raw-balanced"])
def test_cost_is_the_documented_formula(weighting):
    w = tuning.WEIGHTINGS[weighting]
    name, fixed, ps = tuning.resolve_controller(SKY, ["c_sky=50:20000:log"])
    cases = tuning._cases(ROAD, [101, 102])
    ref = tuning.passive_reference(ROAD, [101, 102], 4.0, weighting=weighting)
    base = dict(vehicle="paper-sim", damper="paper", sensors="ideal", duration=4.0, settle=2.0)
    obj = tuning.Objective(name, {"mode": "continuous"}, ps, cases, ref, w, base)
    got = obj([np.log10(2000.0)])
    want = _j_by_hand(f"{SKY},c_sky=2000", w.weights, w.acc_metric, seeds=(101, 102))
    assert got == pytest.approx(want, rel=1e-12)
    assert w.text().startswith("J =") and (weighting == "raw-balanced") == (
        w.acc_metric == "rms_body_acc"
    )


def test_weightings_are_the_documented_ones():
    got = {k: (w.w_acc, w.w_travel, w.w_tyre, w.acc_metric) for k, w in tuning.WEIGHTINGS.items()}
    assert got == {
        "comfort": (1.0, 0.25, 0.25, "rms_body_acc_wk"),
        "balanced": (1.0, 1.0, 1.0, "rms_body_acc_wk"),
        "road-holding": (0.25, 0.25, 1.0, "rms_body_acc_wk"),
        "raw-balanced": (1.0, 1.0, 1.0, "rms_body_acc"),
    }
    for name in tuning.WEIGHTINGS:
        assert f"``{name}``" in tuning.__doc__


def test_tuner_finds_the_grid_optimum(grid, sky):
    cs, js = grid
    k = int(np.argmin(js))
    assert 0 < k < len(cs) - 1, "the grid's optimum must be interior for this test to mean much"
    assert sky["objective_best"] <= js[k] + 2e-3
    # The tuned value lies next to the grid's optimum (one grid step is a factor 1.28).
    assert abs(np.log10(sky["tuned"]["c_sky"] / cs[k])) <= 2.5 * np.log10(cs[1] / cs[0])
    # The saved (rounded) value's J is evaluated, and is the optimiser's to rounding.
    assert sky["objective_tuned"] == pytest.approx(sky["objective_best"], abs=2e-3)
    by_hand = _j_by_hand(sky["spec"], (1, 1, 1), "rms_body_acc_wk")
    assert sky["objective_tuned"] == pytest.approx(by_hand, rel=1e-12)
    assert sky["objective_default"] == pytest.approx(
        _j_by_hand(SKY, (1, 1, 1), "rms_body_acc_wk"), rel=1e-12
    )
    assert sky["spec"] == f"{SKY},c_sky={sky['tuned']['c_sky']:g}"
    assert sky["evaluations"] <= 6 * 5


def test_batch_of_a_generation_equals_one_evaluation_per_candidate():
    name, fixed, ps = tuning.resolve_controller("constant", ["voltage=0:2.25"])
    cases = tuning._cases(ROAD, [101, 102])
    w = tuning.WEIGHTINGS["comfort"]
    ref = tuning.passive_reference(ROAD, [101, 102], 4.0, weighting="comfort")
    base = dict(vehicle="paper-sim", damper="paper", sensors="ideal", duration=4.0, settle=2.0)
    obj = tuning.Objective(name, fixed, ps, cases, ref, w, base)
    xs = [[0.0], [0.37], [1.9]]
    assert obj.many(xs) == [obj(x) for x in xs]
    assert tuning.BatchMap(obj)(None, xs) == obj.many(xs)


def test_tuning_is_reproducible_for_its_seed(sky):
    again = tuning.tune(SKY, ["c_sky=50:20000:log"], weighting="balanced", maxiter=4,
                        popsize=6, seed=3, **SMALL)  # fmt: skip
    drop = ("wall_s",)
    assert {k: v for k, v in again.items() if k not in drop} == {
        k: v for k, v in sky.items() if k not in drop
    }


def test_toml_round_trip_and_tuned_option(sky, tmp_path):
    p = tuning.save_tuned(sky, tmp_path / "sky.toml", name="mine")
    doc = tomllib.loads(p.read_text())
    assert doc["name"] == "mine" and doc["controller"] == "skyhook"
    assert doc["options"] == {"mode": "continuous", "c_sky": sky["tuned"]["c_sky"]}
    assert doc["tuning"]["weighting"] == "balanced"
    assert doc["tuning"]["params"] == [{"key": "c_sky", "lo": 50.0, "hi": 20000.0,
                                         "scale": "log"}]  # fmt: skip
    prov = doc["provenance"]
    assert prov["roads"] == [ROAD] and prov["seeds"] == [101] and prov["duration"] == 4.0
    assert prov["cases"] == [{"road": ROAD, "seeds": [101]}]
    assert prov["objective_tuned"] == sky["objective_tuned"]
    assert prov["objective_default"] == sky["objective_default"]
    assert prov["default_spec"] == SKY and prov["evaluations"] == sky["evaluations"]
    assert prov["optimizer"]["seed"] == 3 and prov["optimizer"]["updating"] == "deferred"
    assert prov["source_hash"] == sky["source_hash"] and "J =" in prov["objective"]
    got = tuned_io.load_tuned(p)
    assert got["controller"] == "skyhook" and got["spec"] == sky["spec"]
    c = parse_controller(f"skyhook:tuned={p}").config()
    assert c["c_sky"] == sky["tuned"]["c_sky"] and c["mode"] == "continuous"
    c = parse_controller(f"skyhook:tuned={p},c_sky=3000").config()
    assert c["c_sky"] == 3000.0 and c["mode"] == "continuous"
    assert parse_controller(f"skyhook:tuned={p},mode=onoff").config()["mode"] == "onoff"
    # The studies module re-exports the loader of the io layer.
    assert tuning.load_tuned is tuned_io.load_tuned and tuning.TUNED_DIR == tuned_io.TUNED_DIR


def _write(tmp_path, controller, options):
    p = tmp_path / f"{controller}.toml"
    p.write_text(tomli_w.dumps({"name": "t", "controller": controller, "options": options}))
    return p


@pytest.mark.parametrize(
    ("controller", "options", "explicit", "want"),
    [
        ("constant", {"voltage": 1.25}, {}, {"voltage": 1.25}),
        ("clipped-lq", {"q_travel": 123.0, "q_tyre": 1e-7}, {"q_tyre": "2e-7"},
         {"q_travel": 123.0, "q_tyre": 2e-7}),
        ("mpc", {"q_travel": 456.0, "horizon": 0.03}, {"iters": "5"},
         {"q_travel": 456.0, "horizon": 0.03, "iters": 5}),
        ("sh-add", {"alpha": 7.5, "mode": "force", "c_max": 2500.0}, {"c_max": "3000"},
         {"alpha": 7.5, "mode": "force", "c_max": 3000.0}),
        ("add", {"mode": "force", "c_max": 1800.0}, {}, {"mode": "force", "c_max": 1800.0}),
        ("pid", {"kp": 1000.0, "ki": 50.0}, {"kp": "2000"}, {"kp": 2000.0, "ki": 50.0}),
        ("hybrid", {"alpha": 0.3, "mode": "continuous", "c_gnd": 900.0}, {"c_sky": "700"},
         {"alpha": 0.3, "c_gnd": 900.0, "c_sky": 700.0}),
    ],
)  # fmt: skip
def test_tuned_option_for_every_kind_of_controller(tmp_path, controller, options, explicit, want):
    p = _write(tmp_path, controller, options)
    extra = "".join(f",{k}={v}" for k, v in explicit.items())
    c = parse_controller(f"{controller}:tuned={p}{extra}").config()
    assert {k: c[k] for k in want} == want


def test_tuned_option_errors(tmp_path):
    p = _write(tmp_path, "constant", {"voltage": 1.0})
    with pytest.raises(ConfigError, match="controller.tuned.*tuning of skyhook"):
        parse_controller(f"skyhook:tuned={p}")
    with pytest.raises(ConfigError, match="controller.tuned.*iso-d15"):
        parse_controller("mpc:tuned=no-such-tuning")
    q = _write(tmp_path, "constant", {"volts": 1.0})
    with pytest.raises(SpecError, match="volts"):
        parse_controller(f"constant:tuned={q}")
    bad = tmp_path / "bad.toml"
    bad.write_text("controller = 'constant'\n")
    with pytest.raises(ConfigError, match=r"\[options\]"):
        tuned_io.load_tuned(bad)
    # A Fuzzy-PID tuning also serves Fuzzy-DE-PID (same gain ranges); not the other way round.
    assert parse_controller("fuzzy-de-pid:tuned=iso-d15,budget=1").config()["ranges"]["kp"] == (
        0.0, 17900.0)  # fmt: skip
    r = _write(tmp_path, "fuzzy-de-pid", {"kp_max": 1.0})
    with pytest.raises(ConfigError, match="tuning of fuzzy-pid"):
        parse_controller(f"fuzzy-pid:tuned={r}")


def test_default_parameter_table_is_valid():
    for name, (fixed, params) in tuning.DEFAULT_PARAMS.items():
        assert name in CONTROLLERS
        got_name, got_fixed, ps = tuning.resolve_controller(name)  # builds both bounds
        assert got_name == name and [p.key for p in ps] == [p.split("=")[0] for p in params]
        assert all(got_fixed[k] == v for k, v in fixed.items())
    # Fuzzy-PID keeps the ranges of the documented tuning (iso-d15).
    _, fixed, ps = tuning.resolve_controller("fuzzy-pid")
    assert [(p.key, p.lo, p.hi, p.scale) for p in ps] == [
        ("kp_max", 1e3, 3e5, "log"), ("ki_max", 1e2, 1e5, "log"), ("kd_max", 1e2, 3e4, "log")
    ]  # fmt: skip
    np.testing.assert_allclose(np.array([p.bounds for p in ps]), np.array(tuning.BOUNDS_LOG10))


def test_param_parsing():
    assert tuning.parse_param("c_sky=500:20000:log") == tuning.TuneParam("c_sky", 500, 2e4, "log")
    assert tuning.parse_param("Alpha=0:1") == tuning.TuneParam("alpha", 0.0, 1.0, "lin")
    assert tuning.parse_param("iters=2:40:int").value(7.6) == 8.0
    for bad in ("c_sky", "c_sky=1", "c_sky=a:b", "c_sky=5:1", "c_sky=0:10:log",
                "c_sky=1:2:cubic", "=1:2", "iters=1.5:4:int", "c_sky=1:inf"):  # fmt: skip
        with pytest.raises(ConfigError, match="^param: "):
            tuning.parse_param(bad)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--controller", "skyhook", "--param", "c_sky=5:1"], "param"),
        (["--controller", "skyhook", "--param", "c_sky"], "KEY=LO:HI"),
        (["--controller", "skyhook", "--param", "c_skyy=1:2"], "c_skyy"),
        (["--controller", "skyhook:mode=continuous", "--param", "mode=0:1"], "controller.mode"),
        (["--controller", "constant", "--param", "voltage=0:9"], "voltage"),
        (["--controller", "skyhook", "--param", "c_sky=1:2", "--param", "c_sky=3:4"], "once"),
        (["--controller", "skyhook", "--weighting", "fast"], "weighting"),
        (["--controller", "skyhook", "--seeds", "1,x"], "seeds"),
        (["--road", "a", "--road", "b", "--seeds", "1", "--seeds", "2", "--seeds", "3"], "seeds"),
        (["--controller", "nosuch"], "unknown controller"),
        (["--controller", "passive"], "at least one"),
        (["--controller", "skyhook", "--tol", "-1"], "tol"),
        (["--controller", "skyhook", "--digits", "0"], "digits"),
        (
            ["--controller", "mpc", "--param", "q_travel=1:10:log", "--start-default"],
            "start_default",
        ),
        (["--controller", "skyhook", "--road", "sine:amplitude=-1"], "amplitude"),
    ],
)
def test_bad_cli_options_are_one_line_errors(args, needle):
    r = runner.invoke(app, ["tune", *args, "--duration", "3", "--maxiter", "1", "--popsize", "1"])
    assert r.exit_code == 2, r.output
    lines = [x for x in r.output.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], r.output


def test_shipped_tunings_load_and_were_tuned_on_no_study_road():
    names = tuned_io.tuned_names()
    assert {"iso-d15", "sky-comfort", "sky-balanced", "sky-road"} <= set(names)
    used = set()
    for study in (ROOT / "studies").glob("*.toml"):
        for g in tomllib.loads(study.read_text()).get("grid", []):
            used |= {(r, int(s)) for r in g.get("road", []) for s in g.get("seed", [])}
    for name in names:
        t = tuned_io.load_tuned(name)
        prov = t["provenance"]
        assert prov["source_hash"] and prov["objective_tuned"] <= prov.get(
            "objective_default", prov.get("objective_default_ranges")
        )
        cases = [(c["road"], s) for c in prov.get("cases", []) for s in c["seeds"]] or [
            (r, s) for r in prov["roads"] for s in prov["seeds"]
        ]
        assert cases and not (set(cases) & used), name
        parse_controller(f"{t['controller']}:tuned={name}")


def test_start_default_puts_the_default_into_the_population():
    got = tuning.tune(SKY, ["c_sky=50:20000:log"], weighting="road-holding", maxiter=1,
                      popsize=2, seed=0, start_default=True, **SMALL)  # fmt: skip
    assert got["objective_best"] <= got["objective_default"]
    assert got["optimizer"]["x0"] == SKY
    # The controller's own default (c_sky 4000 N s/m) must lie inside the bounds.
    with pytest.raises(ConfigError, match="start_default.*c_sky"):
        tuning.tune(SKY, ["c_sky=50:100:log"], start_default=True, **SMALL)
