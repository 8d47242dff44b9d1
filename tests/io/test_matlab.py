"""MATLAB files: results and study tables, read back with scipy's ``loadmat`` (independent of
our reader) and with :func:`read_table`; exact columns, units, metrics, configuration."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pandas as pd
import pytest
from scipy.io import loadmat, savemat

from semiactive.base.errors import ConfigError
from semiactive.io import matlab
from semiactive.io.atomic import TMP_MARKER
from semiactive.io.matlab import field_name, read_mat_tables, write_mat_tables
from semiactive.io.results import FORMAT, ResultFileError, read_table, versions, write_table

N = 257
UNITS = {"t": "s", "body_acc": "m/s^2", "susp_travel": "m"}
MATLAB_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,62}$")


@pytest.fixture
def columns() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(42)
    x = rng.standard_normal(N)
    x[:7] = [1.0 / 3.0, 1e-300, -2.5e300, np.pi, 0.1, -0.0, np.nan]
    return {
        "t": np.arange(N) * 1e-3,
        "body_acc": x,
        "susp_travel": rng.standard_normal(N) * 1e-2,
        "step": np.arange(N, dtype=np.int64) - 5,
        "saturated": rng.random(N) > 0.5,
        "f32": rng.standard_normal(N).astype(np.float32),
        "u8": np.arange(N, dtype=np.uint8),
    }


@pytest.fixture
def metadata() -> dict:
    return {
        "kind": "simulation",
        "config": {"vehicle": {"ms": 400.0, "mu": 40.0, "name": "x"}, "damper": None,
                   "seed": 7, "integration": {"dt": 1e-4, "steps_per_control": 10}},
        "metrics": {"rms_body_acc": 0.73, "comfort": "fairly uncomfortable",
                    "controller_step_us": {"p50": 1.5, "p99": 3.0, "max": 9.0},
                    "deadline_misses": 0, "realtime_factor": None, "stroke_exceeded": False},
        "versions": versions(),
        "tags": ["a", "b"],
        "peaks": [1.0, 2.0, 3],
        "columns": "a metadata key named like a field of the struct",
    }  # fmt: skip


def _struct(path):
    return loadmat(path, simplify_cells=True)["result"]


def test_round_trip_through_read_table_is_exact(tmp_path, columns, metadata):
    path = write_table(tmp_path / "run.mat", columns, UNITS, metadata)
    table = read_table(path)
    assert list(table.columns) == list(columns)
    for name, arr in columns.items():
        assert table[name].dtype == arr.dtype, name
        np.testing.assert_array_equal(table[name], arr)
        assert table[name].tobytes() == arr.tobytes(), name  # -0.0 and NaN bits too
    assert table.units == UNITS
    assert table.metadata == metadata
    assert [p.name for p in tmp_path.iterdir()] == ["run.mat"]


def test_loadmat_sees_one_struct_with_columns_units_metrics_config_versions(
    tmp_path, columns, metadata
):
    path = write_table(tmp_path / "run.mat", columns, UNITS, metadata)
    raw = loadmat(path)  # not simplified: what MATLAB's load gives, shapes included
    assert [k for k in raw if not k.startswith("__")] == ["result"]
    t = raw["result"]["columns"][0, 0]["t"][0, 0]
    assert t.shape == (N, 1) and t.dtype == np.float64  # column vectors
    s = _struct(path)
    assert s["format"] == FORMAT
    np.testing.assert_array_equal(s["columns"]["body_acc"], columns["body_acc"])
    np.testing.assert_array_equal(s["columns"]["step"], columns["step"])
    assert s["columns"]["step"].dtype == np.int64
    assert s["units"] == UNITS
    assert list(s["column_names"]) == list(columns)
    m = s["metrics"]
    assert m["rms_body_acc"] == 0.73 and m["comfort"] == "fairly uncomfortable"
    assert m["controller_step_us"] == {"p50": 1.5, "p99": 3.0, "max": 9.0}
    assert m["deadline_misses"] == 0.0 and isinstance(m["deadline_misses"], float)
    assert m["realtime_factor"].size == 0  # null -> []
    assert s["config"]["vehicle"] == {"ms": 400.0, "mu": 40.0, "name": "x"}
    assert s["config"]["integration"]["steps_per_control"] == 10.0
    assert s["versions"]["semiactive"] == metadata["versions"]["semiactive"]
    assert list(s["tags"]) == ["a", "b"]
    np.testing.assert_array_equal(s["peaks"], [1.0, 2.0, 3.0])
    # A metadata key that names a field of the struct itself is renamed, not clobbering it.
    assert s["columns_2"] == metadata["columns"] and isinstance(s["columns"], dict)
    assert json.loads(s["metadata_json"]) == metadata


def test_column_names_that_matlab_cannot_take_are_sanitised_and_read_back(tmp_path):
    long = "a" * 80
    cols = {"t": np.arange(3.0), "2x": np.ones(3), "a-b": np.zeros(3), "a_b": np.full(3, 2.0),
            long: np.arange(3.0), long + "b": np.arange(3.0) + 1, "_p": np.ones(3)}  # fmt: skip
    path = write_table(tmp_path / "odd.mat", cols, {"a-b": "m"})
    fields = list(_struct(path)["columns"])
    assert all(MATLAB_NAME.match(f) for f in fields), fields
    assert len(set(fields)) == len(cols)
    table = read_table(path)
    assert list(table.columns) == list(cols) and table.units == {"a-b": "m"}
    for name, arr in cols.items():
        np.testing.assert_array_equal(table[name], arr)


def test_field_name_rules():
    taken: set[str] = set()
    assert field_name("body_acc", taken) == "body_acc"
    assert field_name("body_acc", taken) == "body_acc_2"
    assert field_name("9 lives", taken) == "x9_lives"
    assert field_name("", taken) == "x"
    assert len(field_name("z" * 100, taken)) == 63


@pytest.mark.parametrize("n", [0, 1])
def test_empty_and_one_row_tables(tmp_path, n):
    cols = {"t": np.arange(n, dtype=float), "k": np.arange(n, dtype=np.int64),
            "b": np.ones(n, dtype=bool)}  # fmt: skip
    table = read_table(write_table(tmp_path / "e.mat", cols))
    assert table.n_rows == n and table.units == {} and table.metadata == {}
    for name, arr in cols.items():
        assert table[name].dtype == arr.dtype and table[name].shape == (n,)
        np.testing.assert_array_equal(table[name], arr)


@pytest.mark.parametrize("fraction", [0.0, 0.05, 0.5, 0.95])
def test_truncated_file_gives_clear_error(tmp_path, columns, fraction):
    path = write_table(tmp_path / "run.mat", columns, UNITS, {"seed": 1})
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])
    with pytest.raises(ResultFileError) as err:
        read_table(path)
    assert str(path) in str(err.value)


def test_foreign_mat_file(tmp_path):
    path = tmp_path / "other.mat"
    savemat(path, {"x": np.arange(3.0)})
    with pytest.raises(ResultFileError, match="not a semiactive result file"):
        read_table(path)


@pytest.mark.parametrize(
    "exc", [OSError("disk full"), KeyboardInterrupt()], ids=["error", "interrupt"]
)
def test_crash_while_writing_keeps_the_previous_file(tmp_path, monkeypatch, columns, exc):
    target = tmp_path / "run.mat"
    write_table(target, {"t": np.arange(5.0)}, {"t": "s"}, {"run": "old"})
    before = target.read_bytes()
    original = matlab._savemat

    def half(tmp, variables):
        original(tmp, variables)
        tmp.write_bytes(tmp.read_bytes()[:100])
        raise exc

    monkeypatch.setattr(matlab, "_savemat", half)
    with pytest.raises(type(exc)):
        write_table(target, columns, UNITS, {"run": "new"})
    monkeypatch.undo()
    assert [p.name for p in tmp_path.iterdir() if TMP_MARKER in p.name] == []
    assert target.read_bytes() == before and read_table(target).metadata == {"run": "old"}


# --------------------------------------------------------------------------------------
# a simulation result and the command line
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def result():
    from semiactive import simulate

    return simulate(controller="skyhook", road="sine:amplitude=0.02,frequency=2", duration=1.5,
                    settle=0.2, seed=1)  # fmt: skip


def test_simulation_result_to_mat(tmp_path, result):
    path = result.to_mat(tmp_path / "run.mat")
    s = _struct(path)
    cols = result.output_columns()
    assert list(s["column_names"]) == list(cols)
    for name, arr in cols.items():
        np.testing.assert_array_equal(s["columns"][name], arr)
        assert s["units"][name] == result.units[name]
    for key, value in result.metrics.items():
        if isinstance(value, float):
            assert s["metrics"][key] == value or (
                math.isnan(value) and math.isnan(s["metrics"][key])
            )
    assert s["config"]["controller"]["type"] == result.config["controller"]["type"]
    assert s["config"]["duration"] == 1.5 and s["kind"] == "simulation"
    assert s["versions"]["numpy"] == np.__version__
    back = read_table(path)
    assert back.metadata["config"] == json.loads(json.dumps(result.config))
    with pytest.raises(ConfigError) as err:
        result.to_mat(tmp_path / "run.h5")
    assert err.value.field == "path"


def test_simulate_out_mat_from_the_command_line(tmp_path):
    import os
    import subprocess
    import sys
    from pathlib import Path

    src = Path(__file__).resolve().parents[2] / "src"
    env = {**os.environ, "PYTHONPATH": str(src) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    p = subprocess.run(
        [sys.executable, "-m", "semiactive", "simulate", "--controller", "constant:voltage=1.0",
         "--road", "sine:amplitude=0.04,frequency=2", "--duration", "2", "--settle", "1",
         "--seed", "1", "--out", "run.mat", "--json"],
        capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    metrics = json.loads(p.stdout)
    s = _struct(tmp_path / "run.mat")
    assert list(s["column_names"])[:3] == ["t", "road", "body_disp"]
    assert s["columns"]["t"].shape == (2000,)
    np.testing.assert_array_equal(s["columns"]["voltage"], np.full(2000, 1.0))
    assert s["metrics"]["rms_body_acc"] == metrics["rms_body_acc"]


# --------------------------------------------------------------------------------------
# tables
# --------------------------------------------------------------------------------------


def test_tables_round_trip(tmp_path):
    t7 = pd.DataFrame({
        "road": ["sine-4cm", "random-9cm", "sine 12 cm"],
        "ours_rms_body_acc": [0.25, np.nan, 1e-300],
        "n": np.array([1, 10, 3], dtype=np.int64),
        "stroke_exceeded": [False, True, False],
        "marks": ["", None, "T"],
        "ci 95 % [m/s^2]": [0.1, 0.2, 0.3],
    })  # fmt: skip
    tables = {"table7": t7, "empty": pd.DataFrame(), "one": t7.iloc[:1], "2nd": t7.iloc[:0]}
    path = write_mat_tables(tmp_path / "tables.mat", tables, {"study": "x"})
    back = read_mat_tables(path)
    assert list(back) == list(tables)
    for name, df in tables.items():
        got = back[name]
        assert list(got.columns) == list(df.columns) and len(got) == len(df), name
        for c in df.columns:
            if df[c].dtype.kind in "fiub":
                assert got[c].dtype == df[c].dtype, (name, c)
                np.testing.assert_array_equal(got[c].to_numpy(), df[c].to_numpy())
    m = back["table7"]["marks"].tolist()
    assert m[0] == "" and math.isnan(m[1]) and m[2] == "T"
    assert back["table7"]["road"].tolist() == ["sine-4cm", "random-9cm", "sine 12 cm"]
    s = loadmat(path, simplify_cells=True)["tables"]
    assert list(s["table_names"]) == list(tables)
    assert s["table7"]["road"].tolist() == ["sine-4cm", "random-9cm", "sine 12 cm"]
    np.testing.assert_array_equal(s["table7"]["n"], [1, 10, 3])
    assert json.loads(s["metadata_json"]) == {"study": "x"}
    with pytest.raises(ConfigError):
        write_mat_tables(tmp_path / "tables.h5", tables)
