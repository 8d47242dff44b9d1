"""Channels, sensor sets, presets and the compiled sensor kernel against its numpy twin."""

from __future__ import annotations

import numpy as np
import pytest
from sensing_naive import sensor_sequence

from semiactive.base.errors import ConfigError
from semiactive.base.layout import names, unpack, widths
from semiactive.base.rng import rng_new
from semiactive.sensing import (
    CHANNEL_NAMES,
    CHANNELS,
    N_CHANNELS,
    Ch,
    Channel,
    ChannelFp,
    ChannelState,
    SensorFp,
    SensorSet,
    SensorState,
    new_sensor_state,
    sensor_step,
)

DT = 1e-3


def run_kernel(sensors: SensorSet, truth: np.ndarray, dt: float, seed: int) -> np.ndarray:
    fp = sensors.packed(dt)
    st = new_sensor_state()
    rng = rng_new(seed)
    out = np.empty_like(truth)
    row = np.empty(N_CHANNELS)
    for i in range(truth.shape[0]):
        sensor_step(fp, st, rng, np.ascontiguousarray(truth[i]), row)
        out[i] = row
    return out


def truth_record(n: int = 400) -> np.ndarray:
    t = np.arange(n) * DT
    scale = np.array([5.0, 60.0, 0.03, 900.0, 0.02, 1.5])
    return np.sin(2 * np.pi * np.outer(t, [2.0, 9.0, 3.0, 5.0, 1.0, 0.5]) + 0.3) * scale


def test_layouts_follow_the_channel_table():
    assert names(Ch) == CHANNEL_NAMES == tuple(CHANNELS)
    assert [getattr(Ch, n) for n in CHANNEL_NAMES] == list(range(N_CHANNELS))
    # The kernel addresses channel c at body_acc + c*block; the layouts must agree.
    for c, n in enumerate(CHANNEL_NAMES):
        assert getattr(SensorFp, n) == SensorFp.body_acc + c * ChannelFp.size
        assert getattr(SensorState, n) == SensorState.body_acc + c * ChannelState.size
        assert widths(SensorFp)[n] == ChannelFp.size


@pytest.mark.parametrize("preset", ["ideal", "car", "car+force", "paper-rig"])
def test_presets(preset):
    s = SensorSet.preset(preset)
    assert s.name == preset and s.source
    assert s.is_ideal == (preset == "ideal")
    assert s.has("body_acc")
    assert s.has("damper_force") == (preset in ("ideal", "car+force"))
    assert s.has("road") == (preset == "ideal")
    fp = s.packed(DT)
    assert fp.size == SensorFp.size
    for n in CHANNEL_NAMES:
        blk = unpack(ChannelFp, fp[getattr(SensorFp, n) :])
        assert blk["present"] == (1.0 if s.has(n) else 0.0)


def test_preset_figures_and_units():
    car = SensorSet.preset("car")
    acc = car.channels["body_acc"]
    assert acc.noise_rms == 0.02 and acc.full_scale == 50.0 and acc.bits == 16
    assert acc.lsb == pytest.approx(100.0 / 65536)
    assert car.channels["susp_travel"].noise_rms == 5e-5  # 0.05 mm, RIG.md section 3
    assert SensorSet.preset("paper-rig").channels["susp_travel"].full_scale == 0.037  # 74 mm stroke


def test_from_mapping_and_parse(tmp_path):
    s = SensorSet.from_mapping(
        {
            "preset": "car",
            "damper_force": {"noise_rms": 2.0, "full_scale": 5000.0, "bits": 16},
            "wheel_acc": False,
        }  # fmt: skip
    )
    assert s.has("damper_force") and not s.has("wheel_acc") and s.has("body_acc")
    p = tmp_path / "rig.toml"
    p.write_text('[sensors]\npreset = "car"\n[sensors.road]\nnoise_rms = 1e-4\ndelay = 2\n')
    r = SensorSet.parse(str(p))
    assert r.has("road") and r.channels["road"].delay == 2 and r.name == "rig"
    assert SensorSet.parse("car") == SensorSet.preset("car")
    assert SensorSet.parse(None).is_ideal
    assert SensorSet.parse(s) is s
    # Mapping order does not matter.
    a = SensorSet({"susp_travel": Channel(), "body_acc": Channel(noise_rms=1.0)})
    b = SensorSet({"body_acc": Channel(noise_rms=1.0), "susp_travel": Channel()})
    assert a == b and list(a.channels) == ["body_acc", "susp_travel"]


@pytest.mark.parametrize(
    "spec, field",
    [
        ({"body_acc": {"noise_rms": -1.0}}, "sensors.body_acc.noise_rms"),
        ({"body_acc": {"delay": 17}}, "sensors.body_acc.delay"),
        ({"body_acc": {"delay": 1.5}}, "sensors.body_acc.delay"),
        ({"body_acc": {"bits": 12}}, "sensors.body_acc.bits"),
        ({"body_acc": {"cutoff_hz": 0.0}}, "sensors.body_acc.cutoff_hz"),
        ({"body_acc": {"full_scale": float("nan")}}, "sensors.body_acc.full_scale"),
        ({"body_acc": {"gain": 2.0}}, "sensors.body_acc"),
        ({"gyro": {}}, "sensors"),
        ({"preset": "car2"}, "sensors"),
    ],
)
def test_bad_input_names_the_field(spec, field):
    with pytest.raises(ConfigError) as err:
        SensorSet.from_mapping(spec)
    assert err.value.field == field
    assert "\n" not in str(err.value)


def test_parse_errors(tmp_path):
    with pytest.raises(ConfigError, match="sensors"):
        SensorSet.parse("nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[sensors\n")
    with pytest.raises(ConfigError, match="valid TOML"):
        SensorSet.parse(bad)


@pytest.mark.parametrize("preset", ["car", "car+force", "paper-rig"])
def test_kernel_matches_numpy_twin(preset):
    s = SensorSet.preset(preset)
    truth = truth_record()
    got = run_kernel(s, truth, DT, seed=3)
    want = sensor_sequence(s, truth, DT, seed=3)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, equal_nan=True)


def test_kernel_every_stage_against_twin():
    # Strong settings so clipping, quantisation, filter and delay all act.
    ch = dict(noise_rms=0.5, bias=0.2, full_scale=3.0, bits=6, cutoff_hz=30.0, delay=5)
    s = SensorSet({n: Channel(**ch) for n in ("body_acc", "command")})
    truth = truth_record()
    got = run_kernel(s, truth, DT, seed=11)
    want = sensor_sequence(s, truth, DT, seed=11)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, equal_nan=True)
    col = got[:, Ch.body_acc]
    assert col.max() <= 3.0 and col.min() >= -3.0  # clipped
    lsb = 6.0 / 64
    np.testing.assert_allclose(col / lsb, np.round(col / lsb), atol=1e-9)  # quantised
    assert np.isnan(got[:, Ch.wheel_acc]).all()


def test_perfect_channel_is_the_truth_and_delay_shifts():
    truth = truth_record()
    s = SensorSet({"susp_travel": Channel()})
    got = run_kernel(s, truth, DT, seed=0)[:, Ch.susp_travel]
    np.testing.assert_array_equal(got, truth[:, Ch.susp_travel])
    d = SensorSet({"susp_travel": Channel(delay=3)})
    got = run_kernel(d, truth, DT, seed=0)[:, Ch.susp_travel]
    np.testing.assert_array_equal(got[3:], truth[:-3, Ch.susp_travel])
    np.testing.assert_array_equal(got[:3], truth[0, Ch.susp_travel])


def test_noise_statistics_and_bias():
    n = 20000
    truth = np.zeros((n, N_CHANNELS))
    s = SensorSet({"body_acc": Channel(noise_rms=0.02, bias=0.01)})
    col = run_kernel(s, truth, DT, seed=5)[:, Ch.body_acc]
    assert abs(col.mean() - 0.01) < 4 * 0.02 / np.sqrt(n)
    assert col.std() == pytest.approx(0.02, rel=0.03)


def test_lowpass_cutoff_attenuates_3db():
    n, fc = 4000, 20.0
    t = np.arange(n) * DT
    truth = np.zeros((n, N_CHANNELS))
    truth[:, Ch.body_acc] = np.sin(2 * np.pi * fc * t)
    s = SensorSet({"body_acc": Channel(cutoff_hz=fc)})
    col = run_kernel(s, truth, DT, seed=0)[n // 2 :, Ch.body_acc]
    # ZOH discretisation of 1/(1 + s/wc) at f = fc, 1 kHz sampling: |H| close to 1/sqrt(2).
    assert col.std() * np.sqrt(2) == pytest.approx(1 / np.sqrt(2), rel=0.05)


def test_reproducible_by_seed_and_independent_of_other_channels():
    truth = truth_record()
    car = SensorSet.preset("car")
    a = run_kernel(car, truth, DT, seed=7)
    b = run_kernel(car, truth, DT, seed=7)
    c = run_kernel(car, truth, DT, seed=8)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a[:, Ch.body_acc], c[:, Ch.body_acc])
    more = run_kernel(SensorSet.preset("car+force"), truth, DT, seed=7)
    np.testing.assert_array_equal(a[:, Ch.body_acc], more[:, Ch.body_acc])
