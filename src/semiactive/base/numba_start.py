"""Keep ``scipy.linalg`` out of numba's start-up (0.3 s of every command's first kernel).

On the first compiled call of a process numba imports ``numba.np.arraymath``, which probes
for a BLAS by importing ``scipy.linalg.cython_blas``; that loads all of ``scipy.linalg``
(about 0.3 s here, most of it scipy's array-API layer), only to decide whether the inner
products of ``np.correlate``/``np.convolve`` may call BLAS (``_HAVE_BLAS``).  No kernel of
this package calls those, so the finder below makes that one probe fail fast: numba then
uses its own loop for them.  Linear algebra in compiled code (``np.dot``, ``np.linalg``)
is unaffected: it imports ``scipy.linalg`` when it is compiled, after the probe.  Nothing
is changed when ``scipy.linalg`` is already imported.  Installed by ``import semiactive``
(``semiactive/__init__.py``) before numba is imported; ``tests/test_startup.py`` checks both
halves (no scipy.linalg after a simulation, BLAS still usable).
"""

from __future__ import annotations

import sys
from importlib.abc import MetaPathFinder
from importlib.machinery import ModuleSpec, PathFinder
from types import ModuleType
from typing import Any

_PROBE = "scipy.linalg.cython_blas"
_TARGET = "numba.np.arraymath"


class _SkipBlasProbe(MetaPathFinder):
    """Finds ``numba.np.arraymath`` normally and runs it with the BLAS probe failing."""

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> ModuleSpec | None:
        if name != _TARGET:
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)  # once per process
        spec = PathFinder.find_spec(name, path)
        if spec is None or spec.loader is None or "scipy.linalg" in sys.modules:
            return spec
        loader = spec.loader
        exec_module = loader.exec_module

        def exec_with_failing_probe(module: ModuleType) -> None:
            sys.modules.setdefault(_PROBE, None)  # type: ignore[arg-type]  # "import halted"
            try:
                exec_module(module)
            finally:
                if sys.modules.get(_PROBE, 0) is None:
                    del sys.modules[_PROBE]

        loader.exec_module = exec_with_failing_probe  # type: ignore[method-assign]
        return spec


def install() -> None:
    """Put the finder first on ``sys.meta_path`` unless numba's arraymath is loaded."""
    if _TARGET not in sys.modules and not any(isinstance(f, _SkipBlasProbe) for f in sys.meta_path):
        sys.meta_path.insert(0, _SkipBlasProbe())
