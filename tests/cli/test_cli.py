"""The command-line contract of the simulation core (issue 2), run as a user would."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

SRC = Path(__file__).resolve().parents[2] / "src"


def run(*args, cwd=None):
    env = {**os.environ, "PYTHONPATH": str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run(
        [sys.executable, "-m", "semiactive", *args], capture_output=True, text=True, cwd=cwd, env=env,
        timeout=300,
    )  # fmt: skip


SIM_COLUMNS = [
    "t", "road", "body_disp", "wheel_disp", "body_vel", "wheel_vel", "body_acc", "susp_travel",
    "tyre_defl", "damper_force", "voltage",
]  # fmt: skip


def test_simulate_contract(tmp_path):
    p = run("simulate", "--vehicle", "paper-sim", "--damper", "paper", "--controller",
            "constant:voltage=1.0", "--road", "sine:amplitude=0.04,frequency=2", "--duration", "10",
            "--settle", "5", "--seed", "1", "--out", "run.csv", "--json", cwd=tmp_path)  # fmt: skip
    assert p.returncode == 0, p.stderr
    metrics = json.loads(p.stdout)
    for key in ("rms_body_acc", "rms_body_acc_wk", "vdv_wk", "mtvv_wk", "crest_factor_wk", "comfort",
                "rms_susp_travel", "peak_susp_travel", "rms_tyre_load", "tyre_load_ratio",
                "controller_step_us", "deadline_misses"):  # fmt: skip
        assert key in metrics
    assert metrics["rms_body_acc"] > 0
    df = pd.read_csv(tmp_path / "run.csv")
    assert list(df.columns[: len(SIM_COLUMNS)]) == SIM_COLUMNS
    assert len(df) == 10_000
    assert np.allclose(df["voltage"], 1.0)


def test_damper_and_road_and_plot(tmp_path):
    p = run("damper", "--damper", "spencer1997", "--motion", "sine:amplitude=0.015,frequency=2.5",
            "--voltage", "2.25", "--duration", "2", "--out", "loop.csv", cwd=tmp_path)  # fmt: skip
    assert p.returncode == 0, p.stderr
    df = pd.read_csv(tmp_path / "loop.csv")
    assert list(df.columns) == ["t", "displacement", "velocity", "voltage", "force"]
    assert df["force"].max() == pytest.approx(1547, rel=0.01)

    p = run("road", "--road", "iso8608:class=C,speed=20", "--duration", "60", "--seed", "1",
            "--out", "road.csv", cwd=tmp_path)  # fmt: skip
    assert p.returncode == 0, p.stderr
    road = pd.read_csv(tmp_path / "road.csv")
    assert list(road.columns) == ["t", "road"]
    assert 0.005 < road["road"].std() < 0.03

    p = run(
        "simulate", "--controller", "passive", "--duration", "3", "--out", "run.h5", cwd=tmp_path
    )
    assert p.returncode == 0, p.stderr
    p = run("plot", "run.h5", "--out", "figures", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    pngs = sorted((tmp_path / "figures").glob("*.png"))
    assert len(pngs) >= 2 and all(x.stat().st_size > 1000 for x in pngs)


@pytest.mark.parametrize(
    "args,needle",
    [
        (["simulate", "--vehicle", "nope"], "vehicle: value 'nope'"),
        (["simulate", "--damper", "nope"], "damper: value 'nope'"),
        (["simulate", "--controller", "constant:voltage=9"], "controller.voltage: value 9.0"),
        (["simulate", "--controller", "constant:volt"], "key=value"),
        (["simulate", "--road", "sine:amplitude=abc,frequency=2"], "amplitude"),
        (["simulate", "--road", "moon:x=1"], "moon"),
        (["simulate", "--duration", "-1"], "duration: value -1.0"),
        (["simulate", "--road", "file:does_not_exist.csv"], "does_not_exist.csv"),
        (["simulate", "--out", "x.xlsx"], "out: value 'x.xlsx'"),
        (["simulate", "--vehicle", "bad.toml"], "vehicle"),
        (["damper", "--voltage", "3"], "voltage: value 3.0"),
        (["panel", "--rig", "no-such-rig.toml", "--port", "1"], "rig: value 'no-such-rig.toml'"),
    ],
)
def test_errors_are_one_line_with_exit_2(tmp_path, args, needle):
    p = run(*args, cwd=tmp_path)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), p.stderr
    assert needle in lines[0]


def test_toml_vehicle_and_nan_parameter(tmp_path):
    (tmp_path / "car.toml").write_text("ms = 290\nmu = 60\nks = 16200\nkt = 191000\ncs = nan\n")
    p = run("simulate", "--vehicle", "car.toml", "--duration", "2", cwd=tmp_path)
    assert p.returncode == 2 and "vehicle.cs: value nan" in p.stderr
    (tmp_path / "car.toml").write_text("ms = 290\nmu = 60\nks = 16200\nkt = 191000\ncs = 2500\n")
    p = run("simulate", "--vehicle", "car.toml", "--duration", "2", "--json", cwd=tmp_path)
    assert p.returncode == 0, p.stderr


def test_help_documents_units():
    p = run("simulate", "--help")
    assert p.returncode == 0
    text = " ".join(p.stdout.split())  # help is wrapped to the terminal width
    for needle in ("[s]", "[Hz]", "[N s/m]", "--control-rate", "--parallel-damping"):
        assert needle in text
