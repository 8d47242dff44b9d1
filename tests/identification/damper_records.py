"""Synthetic damper records from known parameters (seeded) for the identification tests,
and the measured records of the shared material (``../shared/data`` relative to the
repository root; ``SEMIACTIVE_SHARED`` overrides the folder).

A helper module the tests import (``from damper_records import ...``), not a conftest: a
module named ``conftest`` beside ``tests/conftest.py`` would depend on pytest's import
order.  The ``synth`` fixture is in ``conftest.py`` here."""

import os
from pathlib import Path

import numpy as np
import pytest

from semiactive.identification.data import make_record
from semiactive.models.damper import SpencerDamper
from semiactive.simulation.damper_bench import simulate_damper

REPO_ROOT = Path(__file__).resolve().parents[2]
SHARED = Path(os.environ.get("SEMIACTIVE_SHARED") or REPO_ROOT.parent / "shared")
DATA = SHARED / "data"
FIT_FILE = str(DATA / "dyke_mr_damper_ransim_u.csv")
HELD_OUT_FILE = str(DATA / "dyke_mr_damper_ranran_50.csv")


def needs_shared_data():
    """Skip the calling test, with the folder named, where the measured records are absent."""
    if not (Path(FIT_FILE).is_file() and Path(HELD_OUT_FILE).is_file()):
        pytest.skip(
            f"measured damper records not found in {DATA} (the shared material ../shared "
            "beside the repository root, or set SEMIACTIVE_SHARED)"
        )


# A "true" damper away from the literature start point of the search (Spencer 1997) but
# inside the bounds; A = 301 and n = 2 as the identified model fixes them.
TRUE_DAMPER = SpencerDamper.preset("spencer1997").replace(
    c0a=1400.0, c0b=800.0, k0=2000.0, c1a=25000.0, c1b=600.0, k1=1500.0, x0=0.05,
    alpha_a=20000.0, alpha_b=40000.0, gamma=1.5e6, beta=0.5e6, eta=130.0, name="truth",
)  # fmt: skip


def synthetic_motion(duration, fs, seed, *, amp=0.006, f_hi=12.0, switch_rate=8.0):
    """Band-limited random displacement [m] and velocity [m/s], random 0 / 2.25 V steps."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration * fs)) + 1) / fs
    freqs = np.linspace(0.5, f_hi, 24)
    phases = rng.uniform(0, 2 * np.pi, freqs.size)
    a = amp / np.sqrt(freqs.size) * (2.0 / (1.0 + freqs / 4.0))
    w = 2 * np.pi * freqs
    x = (a * np.sin(np.outer(t, w) + phases)).sum(axis=1)
    xd = (a * w * np.cos(np.outer(t, w) + phases)).sum(axis=1)
    n_sw = max(2, int(duration * switch_rate))
    edges = np.sort(rng.uniform(0, duration, n_sw))
    level = rng.integers(0, 2, n_sw + 1) * 2.25
    v = level[np.searchsorted(edges, t)]
    return t, x, xd, v


def synthetic_record(damper=TRUE_DAMPER, *, duration=2.0, fs=1000.0, seed=0, noise=0.01):
    """Record of ``damper`` with Gaussian force noise of ``noise`` * std(F) (seeded)."""
    t, x, xd, v = synthetic_motion(duration, fs, seed)
    f = simulate_damper(damper, t, x, xd, v)
    rng = np.random.default_rng(seed + 1000)
    f_noisy = f + noise * np.std(f) * rng.standard_normal(f.size)
    rec = make_record(t, x, v, f_noisy, xd, source=f"synthetic-{seed}")
    return rec, f
