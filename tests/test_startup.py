"""Start-up: what the first simulation of a process imports (semiactive.base.numba_start)."""

import subprocess
import sys

SCRIPT = r"""
import sys
from semiactive.simulation import simulate
simulate(controller="constant:voltage=1", duration=1.0)
print("linalg after simulate:", "scipy.linalg" in sys.modules)
import numba
import numpy as np

@numba.njit
def dot(a, b):
    return np.dot(a, b)

@numba.njit
def corr(a, b):
    return np.correlate(a, b)

print("dot:", dot(np.arange(3.0), np.ones(3)))
print("correlate:", corr(np.arange(4.0), np.ones(2)).tolist())
print("linalg after dot:", "scipy.linalg" in sys.modules)
"""


def test_first_kernel_does_not_import_scipy_linalg_and_blas_still_works():
    p = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    out = p.stdout
    assert "linalg after simulate: False" in out
    assert "dot: 3.0" in out
    assert "correlate: [1.0, 3.0, 5.0]" in out
    assert "linalg after dot: True" in out  # np.dot imported BLAS when it was compiled


def test_import_semiactive_loads_neither_numba_nor_scipy():
    code = "import sys, semiactive; print('numba' in sys.modules, 'scipy' in sys.modules)"
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["False", "False"]
