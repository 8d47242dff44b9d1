"""Result files: atomic writes, the ``.h5`` / ``.csv`` / ``.parquet`` result tables, and rig recordings (``.rec``, read only)."""

from semiactive.io.atomic import atomic_path, atomic_write_bytes, atomic_write_text
from semiactive.io.results import ResultTable, read_metadata, read_table, versions, write_table

__all__ = [
    "ResultTable",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_text",
    "read_metadata",
    "read_table",
    "versions",
    "write_table",
]
