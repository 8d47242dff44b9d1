"""Loaders of measured records: formats, unit conversion, saturation, and their errors."""

import numpy as np
import pytest
from damper_records import FIT_FILE, HELD_OUT_FILE, needs_shared_data

from semiactive.base.errors import ConfigError, SemiactiveError
from semiactive.identification.data import (
    detect_saturation,
    file_sha256,
    load_dyke_csv,
    load_plain_csv,
    load_record,
    make_record,
)


def _dyke_text(t, d_cm, y, v_cm, f, fs="3004.8"):
    lines = ['"t","A","D","Y","fs","V","F",']
    for i in range(t.size):
        lines.append(f"{t[i]:.6g},1.0,{d_cm[i]:.6g},{y[i]:.5g},{fs if i == 0 else ''},"
                     f"{v_cm[i]:.6g},{f[i]:.6g},")  # fmt: skip
    return "\n".join(lines) + "\n"


def _motion(n=400, fs=3004.8):
    t = np.arange(n) / fs
    d = 0.5 * np.sin(2 * np.pi * 5 * t)  # [cm]
    v = 0.5 * 2 * np.pi * 5 * np.cos(2 * np.pi * 5 * t)  # [cm/s]
    y = np.where(t < t[n // 2], 0.0, 2.25)
    f = 300 * np.cos(2 * np.pi * 5 * t) + 10 * t
    return t, d, y, v, f


def test_dyke_format_converts_cm_and_handles_trailing_column(tmp_path):
    t, d, y, v, f = _motion()
    p = tmp_path / "rec.csv"
    p.write_text(_dyke_text(np.round(t, 4), d, y, v, f))  # stamps rounded as in the files
    rec = load_record(p)
    assert rec.fmt == "dyke"
    np.testing.assert_allclose(rec.displacement, d * 0.01, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(rec.velocity, v * 0.01, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(rec.t, np.arange(t.size) / 3004.8, rtol=0, atol=1e-12)
    assert rec.sha256 == file_sha256(p) and len(rec.sha256) == 64
    assert rec.n_excluded == 0
    assert any("regularised" in n for n in rec.notes)


def test_measured_files_and_saturation_count():
    needs_shared_data()
    fit = load_dyke_csv(FIT_FILE)
    held = load_record(HELD_OUT_FILE)
    # Data README: 60,096 / 74,068 samples; ransim_u saturates at 4545.45 N for 217 samples
    # between 19.59 s and 19.89 s.
    assert fit.n_samples == 60096 and held.n_samples == 74068
    assert fit.n_excluded == 217 and fit.excluded == {"force": 217}
    bad = ~fit.valid
    assert np.all(np.abs(fit.force[bad] - 4545.45) < 0.01)
    assert 19.58 <= fit.t[bad].min() and fit.t[bad].max() <= 19.90
    assert held.n_excluded == 0
    assert 1.0 / fit.sample_interval == pytest.approx(3004.8, rel=1e-9)
    # cm -> m: the displacement stays within about +-1.1 cm, the velocity within 1 m/s
    assert 0.005 < np.abs(fit.displacement).max() < 0.012
    assert 0.5 < np.abs(fit.velocity).max() < 1.0


def test_detect_saturation():
    rng = np.random.default_rng(3)
    s = rng.standard_normal(1000)
    assert not detect_saturation(s).any()  # a single peak is not saturation
    s[100:110] = s.max() + 1.0
    s[500:502] = s[100]
    flags = detect_saturation(s)
    assert flags.sum() == 12 and flags[100:110].all() and flags[500:502].all()
    s2 = -np.abs(rng.standard_normal(1000))
    s2[10:16] = s2.min() - 1.0
    assert detect_saturation(s2).sum() == 6
    assert detect_saturation(s2, min_run=7).sum() == 0


def _plain(tmp_path, name="p.csv", **cols):
    import pandas as pd

    p = tmp_path / name
    pd.DataFrame(cols).to_csv(p, index=False)
    return p


def test_plain_csv_with_and_without_velocity(tmp_path):
    t = np.arange(500) / 1000.0
    x = 0.01 * np.sin(2 * np.pi * 3 * t)
    xd = 0.01 * 2 * np.pi * 3 * np.cos(2 * np.pi * 3 * t)
    f = 500 * np.sin(2 * np.pi * 3 * t + 1)
    v = np.full(t.size, 1.0)
    rec = load_plain_csv(_plain(tmp_path, t=t, displacement=x, voltage=v, force=f, velocity=xd))
    assert rec.fmt == "plain"
    np.testing.assert_allclose(rec.velocity, xd)
    rec2 = load_record(_plain(tmp_path, "q.csv", t=t, displacement=x, voltage=v, force=f))
    assert np.max(np.abs(rec2.velocity[1:-1] - xd[1:-1])) < 2e-3 * np.max(np.abs(xd))


@pytest.mark.parametrize(
    "change, field",
    [
        ({"drop": "force"}, "data"),
        ({"t_swap": True}, "data.t"),
        ({"nan": "voltage"}, "data.voltage"),
        ({"scale": ("displacement", 100.0), "vscale": 100.0}, "data.displacement"),  # cm
        ({"scale": ("velocity", 100.0)}, "data.velocity"),  # cm/s against m
        ({"scale": ("voltage", 1000.0)}, "data.voltage"),  # mV
        ({"jitter": True}, "data.t"),
    ],
)
def test_plain_csv_errors(tmp_path, change, field):
    t = np.arange(300) / 1000.0
    cols = {
        "t": t,
        "displacement": 0.01 * np.sin(2 * np.pi * 3 * t),
        "voltage": np.full(t.size, 1.0),
        "force": 500 * np.sin(2 * np.pi * 3 * t + 1),
        "velocity": 0.01 * 2 * np.pi * 3 * np.cos(2 * np.pi * 3 * t),
    }
    if "drop" in change:
        del cols[change["drop"]]
    if "t_swap" in change:
        cols["t"] = t.copy()
        cols["t"][[50, 51]] = cols["t"][[51, 50]]
    if "nan" in change:
        cols[change["nan"]] = cols[change["nan"]].copy()
        cols[change["nan"]][7] = np.nan
    if "scale" in change:
        k, s = change["scale"]
        cols[k] = cols[k] * s
    if "vscale" in change:
        cols["velocity"] = cols["velocity"] * change["vscale"]
    if "jitter" in change:
        cols["t"] = t + np.random.default_rng(0).uniform(-0.4e-3, 0.4e-3, t.size) * (t > 0)
        cols["t"] = np.sort(cols["t"])
    with pytest.raises(ConfigError) as exc:
        load_record(_plain(tmp_path, **cols))
    assert exc.value.field == field
    msg = str(exc.value)
    assert "\n" not in msg and "valid" in msg


def test_missing_file_and_dyke_missing_column(tmp_path):
    with pytest.raises(SemiactiveError, match="data"):
        load_record(tmp_path / "nope.csv")
    p = tmp_path / "d.csv"
    p.write_text('"t","A","D","Y","fs","F",\n0,1,0.1,0,3000,5,\n')
    with pytest.raises(ConfigError, match="lacks V"):
        load_dyke_csv(p)
    p.write_text("not,a\n1,x\n")
    with pytest.raises(ConfigError, match="lacks"):
        load_record(p)


def test_segment_and_voltage_clipping():
    t = np.arange(100) / 100.0
    rec = make_record(t, 0.001 * np.sin(t), np.linspace(-0.3, 2.6, 100), np.cos(5 * t) + 2)
    v, n = rec.voltage_for(2.25)
    assert v.min() == 0.0 and v.max() == 2.25
    assert n == int(np.sum((rec.voltage < -0.0225) | (rec.voltage > 2.2725)))
    seg = rec.segment(0.2, 0.5)
    assert seg.t[0] == pytest.approx(0.2) and seg.n_samples == 31
    with pytest.raises(ConfigError):
        rec.segment(5.0, 6.0)
