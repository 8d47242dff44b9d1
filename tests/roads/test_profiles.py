"""Deterministic roads (sine, bump) against their formulas and the CSV file road."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.roads import BumpRoad, FileRoad, SineRoad


def test_sine_formula():
    road = SineRoad(amplitude=0.04, frequency=2.0, phase=0.3)
    t = np.random.default_rng(0).uniform(-1.0, 10.0, 200)
    expected = [0.04 * math.sin(2 * math.pi * 2.0 * ti + 0.3) for ti in t]
    np.testing.assert_allclose(road.elevation(t), expected, rtol=0, atol=1e-15)
    assert road.elevation(np.array([0.125]))[0] == pytest.approx(0.04 * math.cos(0.3))
    assert road.rms == pytest.approx(0.04 / math.sqrt(2))


@pytest.mark.parametrize(
    ("n", "h"), [(20001, 5e-4), (40001, 2.5e-4), (65, 1e-3), (64, 1e-3), (1, 1e-3)]
)
def test_sine_on_the_integration_grid_matches_the_formula(n, h):
    # The angle-addition form against math.sin of each node (a few ulps of the argument).
    from semiactive.roads.profiles import elevation_on_grid

    road = SineRoad(amplitude=0.04, frequency=2.0, phase=0.3)
    zr = elevation_on_grid(road, n, h)
    assert zr.shape == (n,) and zr.dtype == np.float64 and zr.flags.c_contiguous
    j = np.unique(np.r_[0, n - 1, np.random.default_rng(1).integers(0, n, 300)])
    expected = [0.04 * math.sin(2 * math.pi * 2.0 * (k * h) + 0.3) for k in j]
    np.testing.assert_allclose(zr[j], expected, rtol=0, atol=0.04 * 1e-13)


def test_a_road_without_a_grid_form_is_sampled_by_elevation():
    from semiactive.roads.profiles import elevation_on_grid

    road = BumpRoad(height=0.1, length=1.0, speed=10.0)
    np.testing.assert_array_equal(elevation_on_grid(road, 501, 1e-3),
                                  road.elevation(np.arange(501) * 1e-3))  # fmt: skip


def test_bump_formula():
    h, length, v, start = 0.1, 2.0, 5.0, 0.5
    road = BumpRoad(height=h, length=length, speed=v)
    t = np.linspace(0.0, 2.0, 2001)
    z = road.elevation(t)
    x = v * (t - start)
    on = (x >= 0) & (x <= length)
    np.testing.assert_allclose(z[on], h / 2 * (1 - np.cos(2 * np.pi * x[on] / length)), atol=1e-15)
    assert np.all(z[~on] == 0.0)
    assert z[t < start].size > 0  # at rest before the bump (default start 0.5 s)
    top = road.elevation(np.array([start + length / (2 * v)]))[0]
    assert top == pytest.approx(h)
    assert road.duration == pytest.approx(0.4)
    assert BumpRoad(h, length, v, start=0.0).elevation(np.array([0.2]))[0] == pytest.approx(h)


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_time_file_round_trip(tmp_path):
    # triangle 0 -> 0.02 m at 1 s -> 0 at 3 s
    path = write(tmp_path / "road.csv", "t,road\n0,0\n1,0.02\n3,0\n")
    road = FileRoad(path)
    t = np.array([-1.0, 0.0, 0.5, 1.0, 2.0, 2.5, 3.0, 10.0])
    expected = [0.0, 0.0, 0.01, 0.02, 0.01, 0.005, 0.0, 0.0]
    np.testing.assert_allclose(road.elevation(t), expected, atol=1e-15)
    assert road.abscissa == "t" and not road.is_random


def test_ends_are_held(tmp_path):
    road = FileRoad(write(tmp_path / "r.csv", "t,road\n1,0.5\n2,-0.25\n"))
    np.testing.assert_array_equal(
        road.elevation(np.array([-5.0, 0.0, 3.0, 99.0])), [0.5, 0.5, -0.25, -0.25]
    )


def test_distance_file_with_speed_and_extra_columns(tmp_path):
    path = write(tmp_path / "x.csv", "note, x ,road\na,0,0\nb,10,0.1\n")
    road = FileRoad(path, speed=5.0)  # x = 5 t
    np.testing.assert_allclose(road.elevation(np.array([0.0, 1.0, 2.0, 4.0])), [0, 0.05, 0.1, 0.1])


def test_file_sine_matches_sine_road(tmp_path):
    t = np.linspace(0.0, 2.0, 20_001)
    sine = SineRoad(0.05, 1.5)
    np.savetxt(
        tmp_path / "s.csv",
        np.column_stack([t, sine.elevation(t)]),
        delimiter=",",
        header="t,road",
        comments="",
    )
    road = FileRoad(tmp_path / "s.csv")
    tq = np.random.default_rng(2).uniform(0.0, 2.0, 100)
    # linear interpolation error <= A (2 pi f dt)^2 / 8
    np.testing.assert_allclose(
        road.elevation(tq), sine.elevation(tq), atol=0.05 * (2 * np.pi * 1.5e-4) ** 2 / 8 * 1.01
    )


@pytest.mark.parametrize(
    ("content", "speed", "needle"),
    [
        ("time,z\n0,0\n1,1\n", None, "header"),
        ("x,road\n0,0\n1,1\n", None, "speed"),
        ("t,road\n0,0\n1,1\n", 10.0, "header"),
        ("t,road\n0,0\n1,0.1\n1,0.2\n", None, "column 't' row 4"),
        ("t,road\n0,0\n2,0.1\n1,0.2\n", None, "strictly increasing"),
        ("t,road\n0,0\n1,nan\n", None, "column 'road' row 3"),
        ("t,road\n0,0\n1,abc\n", None, "abc"),
        ("t,road\n0,0\n", None, "rows"),
        ("", None, "header"),
    ],
)
def test_bad_file_content(tmp_path, content, speed, needle):
    path = write(tmp_path / "bad.csv", content)
    with pytest.raises(ConfigError, match=needle) as err:
        FileRoad(path, speed)
    assert "bad.csv" in str(err.value) and "\n" not in str(err.value)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="file.path.*nope.csv"):
        FileRoad(tmp_path / "nope.csv")


def test_invalid_deterministic_parameters():
    with pytest.raises(ConfigError, match="sine.amplitude"):
        SineRoad(-0.01, 2.0)
    with pytest.raises(ConfigError, match="sine.frequency"):
        SineRoad(0.01, 0.0)
    with pytest.raises(ConfigError, match="sine.phase"):
        SineRoad(0.01, 1.0, float("inf"))
    with pytest.raises(ConfigError, match="bump.length"):
        BumpRoad(0.1, float("nan"), 5.0)
    with pytest.raises(ConfigError, match="bump.start"):
        BumpRoad(0.1, 1.0, 5.0, start=-1.0)
