"""Mamdani fuzzy inference for the Fuzzy-PID controllers.

A fuzzy system is JSON data (:mod:`.schema`), evaluated by a numba kernel with a plain numpy
reference (:mod:`.engine`); the paper's gain scheduler is :func:`paper_fuzzy_pid`.

CLI helpers: :func:`export_builtin` (write the built-in system as JSON) and :func:`eval_csv`
(evaluate a JSON system on a CSV of points); the kernel against scikit-fuzzy:
:func:`semiactive.benchmarks.fuzzy.bench_fuzzy`.
"""

from __future__ import annotations

from .engine import FuzzySystem, eval_csv, fis_eval, fis_eval_batch
from .paper import RULE_TABLE, export_builtin, paper_fuzzy_pid
from .schema import FisSpec, validate_fis

__all__ = [
    "RULE_TABLE",
    "FisSpec",
    "FuzzySystem",
    "eval_csv",
    "export_builtin",
    "fis_eval",
    "fis_eval_batch",
    "paper_fuzzy_pid",
    "validate_fis",
]
