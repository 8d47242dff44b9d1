"""Road spec strings and config dicts: parsing, round trips, and one error per bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from semiactive.base.errors import ConfigError, SemiactiveError, SpecError
from semiactive.roads import (
    BumpRoad,
    FileRoad,
    Iso8608Road,
    RandomRoad,
    Road,
    SineRoad,
    parse_road,
    road_from_config,
)


@pytest.fixture
def csv_dir(tmp_path):
    (tmp_path / "t.csv").write_text("t,road\n0,0\n1,0.01\n")
    (tmp_path / "x.csv").write_text("x,road\n0,0\n10,0.01\n")
    return tmp_path


def all_roads(base):
    return [
        SineRoad(0.04, 2.0),
        SineRoad(0.08, 2.0, phase=1.25),
        BumpRoad(0.05, 2.0, 10.0),
        BumpRoad(0.05, 2.0, 10.0, start=1.0),
        Iso8608Road.from_class("C", speed=20.0),
        Iso8608Road(gd0=3e-4, speed=12.5, n_min=0.02, n_max=3.0, length=5000.0),
        Iso8608Road.from_class("b", speed=20.0, method="filter"),
        RandomRoad(0.09),
        RandomRoad(0.09, f_min=1.0, f_max=8.0, crest_factor=2.0, period=300.0),
        FileRoad(base / "t.csv"),
        FileRoad(base / "x.csv", speed=5.0),
    ]


def test_parse_examples(csv_dir):
    assert parse_road("sine:amplitude=0.04,frequency=2") == SineRoad(0.04, 2.0)
    assert parse_road("SINE: amplitude = 0.04 , frequency=2,phase=0") == SineRoad(0.04, 2.0)
    assert parse_road("bump:height=0.05,length=2,speed=10") == BumpRoad(0.05, 2.0, 10.0)
    iso = parse_road("iso8608:class=c,speed=20")
    assert iso == Iso8608Road.from_class("C", speed=20.0) and iso.gd0 == 256e-6
    assert parse_road("iso8608:gd0=256e-6,speed=20").gd0 == 256e-6
    assert parse_road("iso8608:class=C,speed=20,method=FILTER").method == "filter"
    assert parse_road("random:amplitude=0.09") == RandomRoad(0.09)
    assert parse_road("file:t.csv", base_dir=csv_dir) == FileRoad(csv_dir / "t.csv")
    assert parse_road("file:x.csv,speed=5", base_dir=csv_dir).speed == 5.0


def test_relative_path_defaults_to_cwd(csv_dir, monkeypatch):
    monkeypatch.chdir(csv_dir)
    assert parse_road("file:t.csv").path == (csv_dir / "t.csv").resolve()


def test_contract_and_round_trips(csv_dir):
    t = np.linspace(0.0, 3.0, 301)
    for road in all_roads(csv_dir):
        assert isinstance(road, Road)
        assert parse_road(road.spec) == road, road.spec
        cfg = json.loads(json.dumps(road.to_config()))
        assert road_from_config(cfg) == road
        z = road.elevation(t)
        assert z.shape == t.shape and z.dtype == float and np.all(np.isfinite(z))
        assert road.is_random == isinstance(road, Iso8608Road | RandomRoad)
        if road.is_random:
            assert np.array_equal(road.elevation(t, None), road.elevation(t, 0))
            assert not np.array_equal(road.elevation(t, 1), z)
        assert road.elevation(np.array([])).shape == (0,)
        with pytest.raises(ConfigError, match="'t'|^t:"):
            road.elevation(np.array([0.0, np.nan]))
        if road.is_random:
            for bad in (-1, 1.5, True, "3"):
                with pytest.raises(ConfigError, match="seed"):
                    road.elevation(t, bad)


@pytest.mark.parametrize(
    ("text", "needles"),
    [
        ("", ["empty"]),
        ("wave:amplitude=1", ["wave", "sine"]),
        ("sine:amplitude=0.04", ["frequency"]),
        ("sine:amplitude=0.04,frequency=2,foo=3", ["foo"]),
        ("sine:amplitude=abc,frequency=2", ["amplitude", "abc"]),
        ("sine:amplitude=-0.04,frequency=2", ["amplitude", "-0.04", ">= 0"]),
        ("sine:amplitude=0.04,frequency=nan", ["frequency", "nan"]),
        ("sine:amplitude=0.04,frequency=inf", ["frequency", "inf"]),
        ("sine:amplitude=0.04,frequency", ["frequency", "key=value"]),
        ("bump:height=0.05,length=0,speed=10", ["length", "0.0", "> 0"]),
        ("bump:height=0.05,length=2", ["speed"]),
        ("bump:height=0.05,length=2,speed=10,start=-1", ["start", "-1"]),
        ("iso8608:class=Z,speed=20", ["class", "'Z'", "A, B"]),
        ("iso8608:speed=20", ["class", "gd0"]),
        ("iso8608:class=C,gd0=1e-4,speed=20", ["class", "gd0", "both"]),
        ("iso8608:class=C", ["speed"]),
        ("iso8608:gd0=-1e-4,speed=20", ["gd0", "-0.0001"]),
        ("iso8608:class=C,speed=-20", ["speed", "-20"]),
        ("iso8608:class=C,speed=20,n_min=1,n_max=0.5", ["n_max", "0.5", "n_min"]),
        ("iso8608:class=C,speed=20,n_min=0", ["n_min", "0.0"]),
        ("iso8608:class=C,speed=20,method=fft", ["method", "fft", "harmonics"]),
        ("iso8608:class=C,speed=20,method=filter,length=100", ["length", "harmonics"]),
        ("iso8608:class=C,speed=20,length=100", ["length", "100"]),
        ("iso8608:class=C,speed=20,v=3", ["v"]),
        ("random:f_max=10", ["amplitude"]),
        ("random:amplitude=0.09,f_min=5,f_max=2", ["f_max", "2.0", "f_min"]),
        ("random:amplitude=0.09,crest_factor=0", ["crest_factor"]),
        ("random:amplitude=0.09,band=3", ["band"]),
        ("file:", ["path"]),
        ("file:missing.csv", ["file.path", "missing.csv"]),
        ("file:t.csv,speed=0", ["speed", "0.0"]),
        ("file:t.csv,rate=3", ["rate"]),
    ],
)
def test_parse_errors_name_the_option(text, needles, csv_dir):
    with pytest.raises((SpecError, ConfigError)) as err:
        parse_road(text, base_dir=csv_dir)
    msg = str(err.value)
    assert isinstance(err.value, SemiactiveError) and "\n" not in msg
    for needle in needles:
        assert needle in msg, (needle, msg)


def test_config_errors():
    with pytest.raises(ConfigError, match="road.type"):
        road_from_config({"type": "wave"})
    with pytest.raises(ConfigError, match="sine.foo"):
        road_from_config({"type": "sine", "amplitude": 0.1, "frequency": 1.0, "foo": 1})
    with pytest.raises(ConfigError, match="sine"):
        road_from_config({"type": "sine", "amplitude": 0.1})
    with pytest.raises(ConfigError, match="sine.amplitude"):
        road_from_config({"type": "sine", "amplitude": "x", "frequency": 1.0})
