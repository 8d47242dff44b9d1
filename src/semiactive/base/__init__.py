"""The base layer: tools every other layer of the package may use, and that use none of them.

Errors and range checks (:mod:`~semiactive.base.errors`), named layouts of packed arrays
(:mod:`~semiactive.base.layout`), the option-spec parser (:mod:`~semiactive.base.spec`), the
seeded random generator (:mod:`~semiactive.base.rng`), the compiled differential-evolution
optimiser (:mod:`~semiactive.base.de`), the compiled tick clock (:mod:`~semiactive.base.clock`),
provenance of results (:mod:`~semiactive.base.provenance`) and numba's start-up helpers
(:mod:`~semiactive.base.numba_cache`, :mod:`~semiactive.base.numba_start`).  Nothing here
imports another layer (``[tool.importlinter]`` in ``pyproject.toml``).

Kept light: ``import semiactive`` imports this package first, before numba.
"""

__version__ = "0.1.0"
