"""Tests of semiactive.io.results: round trips, validation, atomicity, damaged files."""

from __future__ import annotations

import json
import os
from pathlib import Path

import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest

import semiactive
from semiactive.base.errors import ConfigError, SemiactiveError
from semiactive.io import results
from semiactive.io.atomic import TMP_MARKER
from semiactive.io.results import (
    ResultFileError,
    ResultTable,
    read_table,
    sidecar_path,
    versions,
    write_table,
)

N = 257


@pytest.fixture
def columns() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(42)
    x = rng.standard_normal(N)
    x[:6] = [1.0 / 3.0, 1e-300, -2.5e300, np.pi, 0.1, -0.0]  # digits that need all 17
    return {
        "t": np.arange(N) * 1e-3,
        "body_acc": x,
        "susp_travel": rng.standard_normal(N) * 1e-2,
        "step": np.arange(N, dtype=np.int64),
        "saturated": rng.random(N) > 0.5,
        "f32": rng.standard_normal(N).astype(np.float32),
    }


UNITS = {"t": "s", "body_acc": "m/s^2", "susp_travel": "m"}


@pytest.fixture
def metadata() -> dict:
    return {
        "config": {"vehicle": {"ms": 400.0, "mu": 40.0}, "controller": "skyhook"},
        "metrics": {"rms_acc": np.float64(0.73), "peak": np.array([1.0, 2.0])},
        "seed": np.int64(7),
        "created": "2024-01-01T00:00:00+00:00",
        "versions": versions(),
        "tags": ["a", "b"],
    }


def _expected_meta(metadata: dict) -> dict:
    expected = dict(metadata)
    expected["metrics"] = {"rms_acc": 0.73, "peak": [1.0, 2.0]}
    expected["seed"] = 7
    return expected


def _temps(directory: Path) -> list[str]:
    return [p.name for p in directory.iterdir() if TMP_MARKER in p.name]


# --------------------------------------------------------------------------------------
# round trips
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".h5", ".hdf5", ".parquet"])
def test_binary_round_trip_is_exact(tmp_path, columns, metadata, suffix) -> None:
    path = write_table(tmp_path / f"run{suffix}", columns, UNITS, metadata)
    table = read_table(path)
    assert list(table.columns) == list(columns)  # order kept
    for name, arr in columns.items():
        assert table[name].dtype == arr.dtype, name
        np.testing.assert_array_equal(table[name], arr)
    assert table.units == UNITS
    assert table.metadata == _expected_meta(metadata)
    assert _temps(tmp_path) == []


def test_csv_round_trip(tmp_path, columns, metadata) -> None:
    path = write_table(tmp_path / "run.csv", columns, UNITS, metadata)
    assert sidecar_path(path).name == "run.csv.meta.json"
    assert path.read_text().splitlines()[0] == ",".join(columns)
    table = read_table(path)
    assert list(table.columns) == list(columns)
    for name, arr in columns.items():
        assert table[name].dtype == arr.dtype, name
        np.testing.assert_allclose(table[name], arr, rtol=1e-12, atol=0)
    assert table.units == UNITS
    assert table.metadata == _expected_meta(metadata)
    assert _temps(tmp_path) == []


def test_csv_without_sidecar_has_empty_units_and_metadata(tmp_path, columns) -> None:
    path = write_table(tmp_path / "run.csv", columns, UNITS, {"seed": 1})
    sidecar_path(path).unlink()
    table = read_table(path)
    assert table.units == {} and table.metadata == {}
    np.testing.assert_allclose(table["body_acc"], columns["body_acc"], rtol=1e-12)
    assert table["step"].dtype.kind == "i"


@pytest.mark.parametrize("suffix", [".h5", ".csv", ".parquet"])
def test_empty_table_and_no_units(tmp_path, suffix) -> None:
    path = write_table(tmp_path / f"e{suffix}", {"t": np.zeros(0), "x": np.zeros(0)})
    table = read_table(path)
    assert list(table.columns) == ["t", "x"] and table.n_rows == 0
    assert table.units == {} and table.metadata == {}


def test_large_metadata_in_hdf5(tmp_path) -> None:
    # HDF5 compact attributes are limited to 64 KiB; the metadata string must not be.
    meta = {"trace": list(range(30_000))}
    path = write_table(tmp_path / "big.h5", {"t": np.arange(3.0)}, metadata=meta)
    assert read_table(path).metadata == meta


def test_hdf5_layout(tmp_path, columns) -> None:
    path = write_table(tmp_path / "run.h5", columns, UNITS, {"seed": 3})
    with h5py.File(path) as f:
        assert json.loads(f.attrs["column_order"]) == list(columns)
        assert json.loads(f.attrs["metadata"]) == {"seed": 3}
        assert f["columns/body_acc"].attrs["unit"] == "m/s^2"
        assert f["columns/body_acc"].compression == "gzip"


def test_parquet_schema_metadata(tmp_path, columns) -> None:
    path = write_table(tmp_path / "run.parquet", columns, UNITS, {"seed": 3})
    meta = pq.read_schema(path).metadata
    assert json.loads(meta[b"semiactive.units"]) == UNITS
    assert json.loads(meta[b"semiactive.metadata"]) == {"seed": 3}


def test_result_table_to_pandas_and_save(tmp_path, columns) -> None:
    table = ResultTable(columns, UNITS, {"seed": 1})
    df = table.to_pandas()
    assert list(df.columns) == list(columns) and len(df) == N == len(table)
    assert df.attrs["units"] == UNITS and df.attrs["metadata"] == {"seed": 1}
    again = read_table(table.save(tmp_path / "t.parquet"))
    np.testing.assert_array_equal(again["t"], columns["t"])
    assert table.unit("step") == ""


def test_versions() -> None:
    v = versions()
    assert set(v) == {"python", "numpy", "scipy", "numba", "semiactive", "platform",
                      "source_hash", "source_version"}  # fmt: skip
    assert v["semiactive"] == semiactive.__version__
    from semiactive.base.provenance import source_hash

    assert v["source_hash"] == source_hash()
    assert v["numpy"] == np.__version__
    json.dumps(v)


# --------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["run.txt", "run", "run.h5.bak", "run.json"])
def test_unsupported_suffix(tmp_path, name) -> None:
    with pytest.raises(ConfigError) as err:
        write_table(tmp_path / name, {"t": np.zeros(2)})
    assert err.value.field == "out"
    assert err.value.valid == "one of .h5, .hdf5, .csv, .parquet, .mat"
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ConfigError) as err:
        read_table(tmp_path / name)
    assert err.value.field == "path"


def test_missing_file(tmp_path) -> None:
    with pytest.raises(ConfigError, match="an existing result file") as err:
        read_table(tmp_path / "nope.h5")
    assert err.value.field == "path"


@pytest.mark.parametrize(
    ("columns", "units", "metadata", "field"),
    [
        ({}, None, None, "columns"),
        ({"a": np.zeros(3), "b": np.zeros(4)}, None, None, "columns.b"),
        ({"a": np.zeros((3, 2))}, None, None, "columns.a"),
        ({"a": np.array(["x", "y"])}, None, None, "columns.a"),
        ({"a/b": np.zeros(3)}, None, None, "columns"),
        ({"a\nb": np.zeros(3)}, None, None, "columns"),
        ({"a": np.zeros(3)}, {"b": "m"}, None, "units"),
        ({"a": np.zeros(3)}, {"a": 1}, None, "units.a"),
        ({"a": np.zeros(3)}, None, {"f": object()}, "metadata"),
        ({"a": np.zeros(3)}, None, [1, 2], "metadata"),
    ],
)
def test_bad_input(tmp_path, columns, units, metadata, field) -> None:
    with pytest.raises(ConfigError) as err:
        write_table(tmp_path / "x.h5", columns, units, metadata)
    assert err.value.field == field
    assert not (tmp_path / "x.h5").exists()


# --------------------------------------------------------------------------------------
# atomicity: a crash never leaves a file that reads as complete, nor temporary files
# --------------------------------------------------------------------------------------

CRASHES = [RuntimeError("disk full"), KeyboardInterrupt()]


def _crash_h5(monkeypatch, exc) -> None:
    original = h5py.Group.create_dataset
    calls = []

    def create_dataset(self, name, *args, **kwargs):
        calls.append(name)
        if len(calls) > 2:  # two columns are on disk when the crash happens
            raise exc
        return original(self, name, *args, **kwargs)

    monkeypatch.setattr(h5py.Group, "create_dataset", create_dataset)


def _crash_parquet(monkeypatch, exc) -> None:
    def write_table(table, where, **kwargs):
        Path(where).write_bytes(b"PAR1" + b"\x00" * 100)  # half-written file
        raise exc

    monkeypatch.setattr(pq, "write_table", write_table)


def _crash_csv(monkeypatch, exc) -> None:
    original = results._write_csv

    def write_csv(tmp, columns):
        original(tmp, columns)
        data = tmp.read_bytes()
        tmp.write_bytes(data[: len(data) // 2])
        raise exc

    monkeypatch.setattr(results, "_write_csv", write_csv)


CRASHERS = {".h5": _crash_h5, ".parquet": _crash_parquet, ".csv": _crash_csv}


@pytest.mark.parametrize("exc", CRASHES, ids=["error", "interrupt"])
@pytest.mark.parametrize("suffix", list(CRASHERS))
@pytest.mark.parametrize("previous", [False, True], ids=["fresh", "overwrite"])
def test_crash_while_writing(tmp_path, monkeypatch, columns, suffix, exc, previous) -> None:
    target = tmp_path / f"run{suffix}"
    before = {}
    if previous:
        write_table(target, {"t": np.arange(5.0)}, {"t": "s"}, {"run": "old"})
        before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    CRASHERS[suffix](monkeypatch, exc)
    with pytest.raises(type(exc)):
        write_table(target, columns, UNITS, {"run": "new"})
    monkeypatch.undo()

    assert _temps(tmp_path) == []
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    if previous:
        assert read_table(target).metadata == {"run": "old"}
    else:
        assert not target.exists() and not sidecar_path(target).exists()


@pytest.mark.parametrize("previous", [False, True], ids=["fresh", "overwrite"])
def test_csv_crash_between_sidecar_and_csv_rename(tmp_path, monkeypatch, columns, previous):
    """The csv rename is the commit point: the new sidecar alone never reads as complete."""
    target = tmp_path / "run.csv"
    if previous:
        write_table(target, {"t": np.arange(5.0)}, {"t": "s"}, {"run": "old"})
    real_replace = os.replace

    def replace(src, dst):
        if str(dst).endswith(".csv"):
            raise KeyboardInterrupt
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(KeyboardInterrupt):
        write_table(target, columns, UNITS, {"run": "new"})
    monkeypatch.undo()

    assert _temps(tmp_path) == []
    if previous:
        with pytest.raises(ResultFileError, match="does not match its sidecar"):
            read_table(target)
    else:
        with pytest.raises(ConfigError, match="an existing result file"):
            read_table(target)


# --------------------------------------------------------------------------------------
# damaged files
# --------------------------------------------------------------------------------------


def _truncate(path: Path, fraction: float) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])


@pytest.mark.parametrize("suffix", [".h5", ".parquet", ".csv"])
@pytest.mark.parametrize("fraction", [0.0, 0.05, 0.5, 0.95])
def test_truncated_file_gives_clear_error(tmp_path, columns, suffix, fraction) -> None:
    path = write_table(tmp_path / f"run{suffix}", columns, UNITS, {"seed": 1})
    _truncate(path, fraction)
    with pytest.raises(ResultFileError) as err:
        read_table(path)
    assert isinstance(err.value, SemiactiveError)
    assert str(path) in str(err.value)


def test_truncated_csv_without_sidecar(tmp_path, columns) -> None:
    path = write_table(tmp_path / "run.csv", columns)
    sidecar_path(path).unlink()
    text = path.read_text()
    path.write_text(text[: len(text) // 2 + 3])  # cut inside a line
    with pytest.raises(ResultFileError, match="truncated"):
        read_table(path)


def test_corrupt_sidecar(tmp_path, columns) -> None:
    path = write_table(tmp_path / "run.csv", columns)
    sidecar_path(path).write_text("{not json")
    with pytest.raises(ResultFileError, match="not valid JSON"):
        read_table(path)


def test_foreign_hdf5(tmp_path) -> None:
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["x"] = np.zeros(3)
    with pytest.raises(ResultFileError, match="not a semiactive result file"):
        read_table(path)
