"""Performance measures and compute_metrics on synthetic signals with closed-form answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.metrics import (
    METRIC_UNITS,
    compute_metrics,
    dynamic_tyre_load,
    improvement,
    static_tyre_load,
)

FS = 1000.0
KT, MS, MU = 191_000.0, 290.0, 60.0  # paper simulation preset (REFERENCE section 1)
F_STATIC = 350.0 * 9.80665  # (ms + mu) g [N]
WK_1HZ = 0.4825  # |Wk(1 Hz)|, ISO 8041-1 Annex B

KEYS = {
    "rms_body_acc",
    "rms_body_acc_wk",
    "vdv_wk",
    "mtvv_wk",
    "crest_factor_wk",
    "comfort",
    "rms_susp_travel",
    "peak_susp_travel",
    "rms_tyre_load",
    "tyre_load_ratio",
    "max_tyre_load_ratio",
    "lift_off_count",
    "lift_off_time",
}


def _record(duration=30.0, acc_amp=2.0, acc_offset=0.0, travel_amp=0.04, defl_amp=0.02):
    """1 Hz sines sampled at 1 kHz; every 1 s window holds whole periods."""
    t = np.arange(round(duration * FS)) / FS
    s = np.sin(2 * np.pi * 1.0 * t)
    return t, acc_offset + acc_amp * s, travel_amp * s, defl_amp * s


def test_dynamic_and_static_tyre_load():
    np.testing.assert_allclose(dynamic_tyre_load([0.01, -0.002], 2.0e5), [2000.0, -400.0])
    assert static_tyre_load(MS, MU) == pytest.approx(3432.3275, rel=1e-12)
    assert static_tyre_load(1.0, 1.0, g=10.0) == 20.0
    with pytest.raises(ConfigError, match="^kt: "):
        dynamic_tyre_load([0.0], -1.0)
    with pytest.raises(ConfigError, match="^mu: "):
        static_tyre_load(MS, 0.0)


def test_improvement():
    assert improvement(2.0, 1.5) == pytest.approx(25.0)
    assert improvement(2.0, 3.0) == pytest.approx(-50.0)
    with pytest.raises(ConfigError, match="^baseline: "):
        improvement(0.0, 1.0)
    with pytest.raises(ConfigError, match="^controlled: "):
        improvement(1.0, float("nan"))


def test_metrics_of_sines_match_closed_forms():
    t, acc, travel, defl = _record()
    m = compute_metrics(t, acc, travel, defl, kt=KT, ms=MS, mu=MU, settle=10.0)
    assert set(m) == KEYS
    aw_amp = WK_1HZ * 2.0
    assert m["rms_body_acc"] == pytest.approx(2.0 / math.sqrt(2.0), rel=1e-9)
    assert m["rms_body_acc_wk"] == pytest.approx(aw_amp / math.sqrt(2.0), rel=5e-3)
    assert m["vdv_wk"] == pytest.approx((aw_amp**4 * 3.0 * 20.0 / 8.0) ** 0.25, rel=5e-3)
    assert m["mtvv_wk"] == pytest.approx(aw_amp / math.sqrt(2.0), rel=5e-3)
    assert m["crest_factor_wk"] == pytest.approx(math.sqrt(2.0), rel=5e-3)
    assert m["comfort"] == "fairly uncomfortable"  # 0.68 m/s^2
    assert m["rms_susp_travel"] == pytest.approx(0.04 / math.sqrt(2.0), rel=1e-9)
    assert m["peak_susp_travel"] == pytest.approx(0.04, rel=1e-9)
    assert m["rms_tyre_load"] == pytest.approx(KT * 0.02 / math.sqrt(2.0), rel=1e-9)
    assert m["tyre_load_ratio"] == pytest.approx(KT * 0.02 / math.sqrt(2.0) / F_STATIC, rel=1e-9)
    assert m["max_tyre_load_ratio"] == pytest.approx(KT * 0.02 / F_STATIC, rel=1e-9)
    assert m["max_tyre_load_ratio"] > 1.0  # 3.8 kN unloading > 3.4 kN static: lift-off
    # Lift-off where 0.02 sin > static deflection: once per period, for
    # (pi - 2 asin(a))/(2 pi) s with a = F_STATIC/(KT*0.02); 20 periods after settle.
    a = F_STATIC / (KT * 0.02)
    assert m["lift_off_count"] == 20
    per = (math.pi - 2 * math.asin(a)) / (2 * math.pi)
    assert m["lift_off_time"] == pytest.approx(20 * per, abs=20 * 2 / FS)


def test_max_tyre_load_ratio_counts_unloading_only():
    # Lift-off needs kt*(zu - zr) >= (ms + mu) g; a harder compression is no lift-off.
    t, acc, travel, defl = _record(defl_amp=0.01)
    defl[15_000] = -0.05
    m = compute_metrics(t, acc, travel, defl, kt=KT, ms=MS, mu=MU, settle=10.0)
    assert m["max_tyre_load_ratio"] == pytest.approx(KT * 0.01 / F_STATIC, rel=1e-9)
    assert m["max_tyre_load_ratio"] < 1.0


def test_wk_filter_runs_through_the_settling_time():
    # A 5 m/s^2 offset is removed by the Wk high-pass only after its transient; had the
    # filter started at `settle`, the step response would dominate the weighted RMS.
    t, acc, travel, defl = _record(acc_offset=5.0)
    m = compute_metrics(t, acc, travel, defl, kt=KT, ms=MS, mu=MU, settle=10.0)
    assert m["rms_body_acc_wk"] == pytest.approx(WK_1HZ * 2.0 / math.sqrt(2.0), rel=5e-3)
    assert m["rms_body_acc"] == pytest.approx(math.sqrt(25.0 + 2.0), rel=1e-9)


def test_statistics_ignore_the_settling_part():
    t, acc, travel, defl = _record()
    acc[2000:2100] += 80.0  # a start-up shock at 2 s
    travel[2000] = 0.5
    defl[2000] = 1.0
    m = compute_metrics(t, acc, travel, defl, kt=KT, ms=MS, mu=MU, settle=10.0)
    assert m["rms_body_acc"] == pytest.approx(2.0 / math.sqrt(2.0), rel=1e-9)
    assert m["peak_susp_travel"] == pytest.approx(0.04, rel=1e-9)
    assert m["max_tyre_load_ratio"] == pytest.approx(KT * 0.02 / F_STATIC, rel=1e-9)
    assert m["mtvv_wk"] == pytest.approx(WK_1HZ * 2.0 / math.sqrt(2.0), rel=5e-3)
    # Without settling the shock shows up.
    m0 = compute_metrics(t, acc, travel, defl, kt=KT, ms=MS, mu=MU)
    assert m0["peak_susp_travel"] == 0.5 and m0["mtvv_wk"] > 5.0


def test_stroke_check_and_units():
    t, acc, travel, defl = _record(duration=5.0)
    common = {"kt": KT, "ms": MS, "mu": MU}
    assert compute_metrics(t, acc, travel, defl, stroke=0.05, **common)["stroke_exceeded"] is False
    m = compute_metrics(t, acc, travel, defl, stroke=0.03, **common)
    assert m["stroke_exceeded"] is True
    assert set(METRIC_UNITS) == set(m) == KEYS | {"stroke_exceeded"}
    assert METRIC_UNITS["vdv_wk"] == "m/s^1.75" and METRIC_UNITS["rms_tyre_load"] == "N"


def test_zero_body_acceleration_gives_nan_crest_factor_only():
    t, _, travel, defl = _record(duration=3.0)
    m = compute_metrics(t, np.zeros_like(t), travel, defl, kt=KT, ms=MS, mu=MU)
    assert math.isnan(m["crest_factor_wk"])
    assert m["rms_body_acc_wk"] == 0.0 and m["comfort"] == "not uncomfortable"


def _field_of(excinfo):
    assert str(excinfo.value).startswith(excinfo.value.field + ": ")
    return excinfo.value.field


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (lambda a: a.update(t=np.concatenate([a["t"][:100], a["t"][100:] + 1e-5])), "t"),
        (lambda a: a.update(t=a["t"][::-1].copy()), "t"),
        (lambda a: a.update(settle=30.0), "settle"),
        (lambda a: a.update(settle=29.5), "settle"),  # only 0.5 s left for the 1 s window
        (lambda a: a.update(settle=-1.0), "settle"),
        (lambda a: a.update(kt=-1.0), "kt"),
        (lambda a: a.update(ms=0.0), "ms"),
        (lambda a: a.update(stroke=0.0), "stroke"),
        (lambda a: a["body_acc"].__setitem__(5, np.nan), "body_acc"),
        (lambda a: a.update(tyre_defl=a["tyre_defl"][:-1]), "tyre_defl"),
        (lambda a: a.update(susp_travel=np.full_like(a["susp_travel"], np.inf)), "susp_travel"),
    ],
)
def test_bad_input_raises_config_error_naming_the_field(change, field):
    t, acc, travel, defl = _record()
    args = {"t": t, "body_acc": acc, "susp_travel": travel, "tyre_defl": defl}
    args.update(kt=KT, ms=MS, mu=MU)
    change(args)
    with pytest.raises(ConfigError) as excinfo:
        compute_metrics(**args)
    assert _field_of(excinfo) == field


def test_low_rate_or_short_record_rejected():
    t = np.arange(500) * 0.02  # 50 Hz
    with pytest.raises(ConfigError) as excinfo:
        compute_metrics(t, 0 * t, 0 * t, 0 * t, kt=KT, ms=MS, mu=MU)
    assert _field_of(excinfo) == "t"
    t = np.arange(500) / FS  # 0.5 s
    with pytest.raises(ConfigError) as excinfo:
        compute_metrics(t, 0 * t, 0 * t, 0 * t, kt=KT, ms=MS, mu=MU)
    assert _field_of(excinfo) == "t"


def test_time_grid_rounding_is_tolerated():
    # A grid accumulated in float32 (e.g. read back from a file) is still uniform enough.
    t, acc, travel, defl = _record(duration=5.0)
    m = compute_metrics(t.astype(np.float32), acc, travel, defl, kt=KT, ms=MS, mu=MU)
    assert m["rms_body_acc"] == pytest.approx(2.0 / math.sqrt(2.0), rel=1e-9)


def test_tyre_load_is_never_negative_with_lift_off():
    from semiactive.metrics import lift_offs, tyre_load

    defl = np.array([0.0, 0.01, 0.02, 0.03, 0.0, 0.025, -0.01])
    lin = tyre_load(defl, KT, MS, MU, unilateral=False)
    np.testing.assert_allclose(lin, F_STATIC - KT * defl)
    uni = tyre_load(defl, KT, MS, MU)
    assert uni.min() == 0.0 and np.all(uni == np.maximum(lin, 0.0))
    assert lift_offs(uni, 1000.0) == (2, 0.003)


@pytest.mark.parametrize("settle", [0.0, 1.3])
@pytest.mark.parametrize("seed", [0, 1])
def test_compiled_single_pass_matches_plain_twin(settle, seed):
    # compute_metrics (one compiled pass) against compute_metrics_plain (numpy, one measure
    # at a time) on a record with lift-offs, rounding-level agreement on every key.
    from semiactive.metrics.performance import compute_metrics_plain

    rng = np.random.default_rng(seed)
    n = 4000
    t = np.arange(n) / 1000.0
    acc = rng.normal(0.0, 3.0, n) + 5.0 * np.sin(2 * np.pi * 1.5 * t)
    travel = 0.03 * np.sin(2 * np.pi * 2.0 * t) + rng.normal(0.0, 0.002, n)
    # Unloading beyond the static load in places: the wheel lifts off several times.
    defl = 0.025 * np.sin(2 * np.pi * 3.0 * t) + rng.normal(0.0, 0.001, n)
    kw = dict(kt=191000.0, ms=290.0, mu=60.0, settle=settle, stroke=0.03)
    a = compute_metrics(t, acc, travel, defl, **kw)
    b = compute_metrics_plain(t, acc, travel, defl, **kw)
    assert a.keys() == b.keys()
    assert b["lift_off_count"] > 2
    for k, v in b.items():
        assert type(a[k]) is type(v), k  # Python scalars, as the plain twin returns
        if isinstance(v, float):
            assert a[k] == pytest.approx(v, rel=1e-12, abs=1e-15), k
        else:
            assert a[k] == v, k


def test_compiled_metrics_name_bad_input_like_the_plain_validators():
    t = np.arange(2000) / 1000.0
    x = np.zeros(2000)
    bad = x.copy()
    bad[7] = np.nan
    with pytest.raises(ConfigError, match="susp_travel: value 'nan at index 7' is invalid"):
        compute_metrics(t, x, bad, x, kt=1.0, ms=1.0, mu=1.0)
    t2 = t.copy()
    t2[5] += 1e-4
    with pytest.raises(ConfigError, match="t: .*uniform increasing grid"):
        compute_metrics(t2, x, x, x, kt=1.0, ms=1.0, mu=1.0)
    with pytest.raises(ConfigError, match="tyre_defl: value '10 samples'"):
        compute_metrics(t, x, x, x[:10], kt=1.0, ms=1.0, mu=1.0)
