"""Validation metrics, figures, the measured-data reference figure and the CLI functions."""

import json

import numpy as np
import pytest
import typer
from damper_records import HELD_OUT_FILE, TRUE_DAMPER, needs_shared_data, synthetic_record
from typer.testing import CliRunner

from semiactive.cli.identify_cmd import identify_command, validate_command
from semiactive.cli.main import handle_errors
from semiactive.identification.data import load_record, make_record
from semiactive.identification.validate import error_metrics, validate


def test_error_metrics_definitions():
    rng = np.random.default_rng(0)
    meas = rng.normal(0, 300, 1000)
    model = meas + rng.normal(10, 30, 1000)
    m = error_metrics(model, meas)
    e = model - meas
    assert m["rmse_N"] == pytest.approx(np.sqrt(np.mean(e**2)))
    assert m["nrmse"] == pytest.approx(m["rmse_N"] / np.std(meas))
    assert m["bias_N"] == pytest.approx(e.mean())
    assert m["peak_force_error_N"] == pytest.approx(np.abs(model).max() - np.abs(meas).max())
    assert m["peak_pos_error_N"] == pytest.approx(model.max() - meas.max())
    assert m["peak_neg_error_N"] == pytest.approx(model.min() - meas.min())


def test_true_model_scores_zero_and_saturated_samples_are_excluded(synth):
    rec, f_true = synth
    clean = make_record(rec.t, rec.displacement, rec.voltage, f_true, rec.velocity)
    assert validate(TRUE_DAMPER, clean).metrics["nrmse"] < 1e-12
    # Clamp the force at a channel limit: the clamped samples are flagged and excluded.
    limit = np.quantile(f_true, 0.97)
    sat = make_record(rec.t, rec.displacement, rec.voltage, np.minimum(f_true, limit),
                      rec.velocity)  # fmt: skip
    res = validate(TRUE_DAMPER, sat)
    assert res.metrics["n_excluded"] == np.count_nonzero(f_true >= limit)
    assert res.metrics["nrmse"] < 1e-12


def test_nominal_spencer_on_the_held_out_record():
    needs_shared_data()
    # Data README: nominal Spencer 1997 parameters give an NRMSE of about 0.22-0.25.
    m = validate("spencer1997", load_record(HELD_OUT_FILE)).metrics
    assert 0.21 <= m["nrmse"] <= 0.25
    assert m["n_samples"] == 74068 and m["n_excluded"] == 0


def test_figures_are_written(tmp_path, synth):
    rec, _ = synth
    files = validate(TRUE_DAMPER, rec).figures(tmp_path / "figs", window=0.5)
    assert sorted(f.name for f in files) == [
        "force_displacement.png", "force_time.png", "force_velocity.png",
    ]  # fmt: skip
    for f in files:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _app():
    app = typer.Typer()
    app.command("identify")(handle_errors(identify_command))
    app.command("validate")(handle_errors(validate_command))
    return app


def _write_plain(path, rec):
    import pandas as pd

    cols = {"t": rec.t, "displacement": rec.displacement, "velocity": rec.velocity}
    cols.update(voltage=rec.voltage, force=rec.force)
    pd.DataFrame(cols).to_csv(path, index=False)
    return path


def test_cli_identify_then_validate(tmp_path):
    rec, _ = synthetic_record(duration=1.0, seed=3)
    data = _write_plain(tmp_path / "rec.csv", rec)
    out = tmp_path / "fit.toml"
    runner = CliRunner()
    r = runner.invoke(_app(), ["identify", "--data", str(data), "--out", str(out), "--maxiter",
                               "2", "--popsize", "3", "--polish-iter", "2", "--json"])  # fmt: skip
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    assert summary["n_samples"] == rec.n_samples and out.is_file()
    r = runner.invoke(_app(), ["validate", "--damper", str(out), "--data", str(data), "--json",
                               "--out", str(tmp_path / "figs")])  # fmt: skip
    assert r.exit_code == 0, r.output
    m = json.loads(r.stdout)
    assert set(m) >= {"nrmse", "rmse_N", "peak_force_error_N", "n_samples", "n_excluded"}
    assert m["nrmse"] == pytest.approx(summary["nrmse_fit_record"], rel=1e-12)
    assert (tmp_path / "figs" / "force_velocity.png").is_file()


@pytest.mark.parametrize(
    "args, needle",
    [
        (["identify", "--data", "missing.csv", "--out", "f.toml"], "data"),
        (["identify", "--data", "rec.csv", "--out", "f.txt"], "out"),
        (["identify", "--data", "rec.csv", "--out", "f.toml", "--model", "x"], "model"),
        (["validate", "--damper", "nope", "--data", "rec.csv"], "damper"),
        (["validate", "--damper", "spencer1997", "--data", "bad.csv"], "data.t"),
    ],
)
def test_cli_user_errors_exit_2_with_one_line(tmp_path, monkeypatch, args, needle):
    rec, _ = synthetic_record(duration=0.3, seed=4)
    _write_plain(tmp_path / "rec.csv", rec)
    (tmp_path / "bad.csv").write_text("t,displacement,voltage,force\n0,0,0,1\n0,0.001,0,2\n"
                                      "0.002,0.002,0,3\n")  # fmt: skip
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(_app(), args)
    assert r.exit_code == 2
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and needle in lines[0]
