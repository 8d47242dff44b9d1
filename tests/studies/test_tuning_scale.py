"""Offline tuning on Dask equals the serial tuning; tuned TOML with provenance loads by spec."""

import tomllib

import pytest

from semiactive.base.errors import ConfigError
from semiactive.base.provenance import source_hash
from semiactive.control import parse_controller
from semiactive.studies import tuning

SMALL = dict(road="iso8608:class=D,speed=15", seeds=(101,), duration=3.5, maxiter=1, popsize=2)


@pytest.fixture(scope="module")
def serial():
    return tuning.tune_fuzzy_pid(**SMALL, updating="deferred")


def test_dask_population_evaluation_equals_serial(serial):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as client:  # fmt: skip
        par = tuning.tune_fuzzy_pid(**SMALL, client=client)
    assert par["ranges"] == serial["ranges"]
    assert par["objective_tuned"] == serial["objective_tuned"]
    assert par["evaluations"] == serial["evaluations"]
    with pytest.raises(ConfigError, match="updating"):
        tuning.tune_fuzzy_pid(**SMALL, client=object(), updating="immediate")


def test_saved_tuning_has_provenance_and_loads_by_path(serial, tmp_path):
    p = tuning.save_tuned(serial, tmp_path / "mine.toml")
    doc = tomllib.loads(p.read_text())
    prov = doc["provenance"]
    assert prov["roads"] == [SMALL["road"]] and prov["seeds"] == [101]
    assert prov["duration"] == 3.5 and prov["source_hash"] == source_hash()
    assert prov["objective_tuned"] == serial["objective_tuned"] and "J =" in prov["objective"]
    ctrl = parse_controller(f"fuzzy-pid:tuned={p}")
    kp = serial["ranges"]["kp"]
    assert ctrl.ranges["kp"] == pytest.approx(kp)
    # Explicit options override the tuned ranges.
    ctrl2 = parse_controller(f"fuzzy-pid:tuned={p},kp_max=123")
    assert ctrl2.ranges["kp"][1] == 123.0


def test_shipped_tuning_loads_by_name_and_unknown_names_fail():
    names = sorted(q.stem for q in tuning.TUNED_DIR.glob("*.toml"))
    assert "iso-d15" in names, "no shipped Fuzzy-PID tuning"
    got = tuning.load_tuned("iso-d15")
    assert set(got["ranges"]) == {"kp", "ki", "kd"} and got["provenance"]["source_hash"]
    parse_controller("fuzzy-de-pid:tuned=iso-d15,budget=1")
    with pytest.raises(ConfigError, match="tuned"):
        tuning.load_tuned("no-such-tuning")
