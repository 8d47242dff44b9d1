"""Benchmarks: what ``semiactive bench`` and ``semiactive rig bench`` measure (never asserted).

One module per family: :mod:`~semiactive.benchmarks.suite` (the suite of ``semiactive
bench``: names, targets, table), :mod:`~semiactive.benchmarks.simulation`,
:mod:`~semiactive.benchmarks.startup`, :mod:`~semiactive.benchmarks.fuzzy`,
:mod:`~semiactive.benchmarks.online_de`, :mod:`~semiactive.benchmarks.sensing`,
:mod:`~semiactive.benchmarks.rig` and :mod:`~semiactive.benchmarks.floor` (``semiactive rig
bench``), :mod:`~semiactive.benchmarks.sweep` (the sweep engine's scaling,
``benchmarks/sweep_scaling.py``).  The layer sits above the library (``pyproject.toml``,
``[tool.importlinter]``): nothing of the library imports a benchmark.
"""
