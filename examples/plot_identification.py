"""
Identifying the MR damper from measured data, with held-out validation
======================================================================

Spencer's model is fitted to a measured record of the damper family it was built for (Dyke,
NEES-2012-1158, DOI 10.4231/D3V11VM6X; shipped in ``../shared/data`` beside the repository)
and judged on a second record that the fit never sees:

* fit on ``dyke_mr_damper_ransim_u.csv`` (random displacement, voltage switched between about
  0 and 2.25 V), here a 6 s window of it to keep the docs build short;
* validate on ``dyke_mr_damper_ranran_50.csv`` (0-50 Hz displacement, random voltage).

The error measure is the NRMSE, RMS force error / standard deviation of the measured force,
over the samples that are not saturated (the force channel of ``ransim_u`` clips at
4545 N; those samples are detected and excluded). ``semiactive identify`` runs the same fit
on the whole record with a 4 minute budget.
"""

# %%
# Find the shared data from the repository root (``../shared``; a git worktree may sit one
# level deeper). The root is the first folder above the working directory that holds
# ``pyproject.toml`` (sphinx-gallery runs examples from ``examples/``). Without the data the
# example says so and skips the fit: the rest of the gallery does not need it.
from pathlib import Path

import semiactive


def repo_root() -> Path | None:
    starts = [Path.cwd().resolve(), Path(semiactive.__file__).resolve().parent]
    for start in starts:
        for d in (start, *start.parents):
            if (d / "pyproject.toml").is_file() and (d / "examples").is_dir():
                return d
    return None


def shared_data() -> Path | None:
    root = repo_root()
    if root is None:
        return None
    for base in (root.parent, root.parent.parent):
        d = base / "shared" / "data"
        if (d / "dyke_mr_damper_ransim_u.csv").is_file():
            return d
    return None


DATA = shared_data()
print(
    f"measured data: {DATA}"
    if DATA
    else "The measured records (../shared/data relative to the repository root) are not here; "
    "the fit below is skipped."
)

# %%
# Load both records (SI inside; the Dyke files give cm and cm/s). Where the shared data is
# absent, two synthetic records of a known damper stand in, so the code below still runs;
# the printed source names say which is which.
import numpy as np

from semiactive.identification import FitSettings, identify, load_record, make_record, validate


def synthetic(seed: int, duration: float = 10.0, fs: float = 3004.8):
    """Random motion and 0 / 2.25 V steps through a perturbed Spencer damper, 1 % noise."""
    from semiactive import SpencerDamper
    from semiactive.simulation.damper_bench import simulate_damper

    rng = np.random.default_rng(seed)
    t = np.arange(int(duration * fs)) / fs
    f = np.linspace(0.5, 12.0, 24)
    ph = rng.uniform(0, 2 * np.pi, f.size)
    a = 0.004 / (1.0 + f / 4.0)
    x = (a * np.sin(np.outer(t, 2 * np.pi * f) + ph)).sum(axis=1)
    xd = (a * 2 * np.pi * f * np.cos(np.outer(t, 2 * np.pi * f) + ph)).sum(axis=1)
    v = (
        2.25
        * rng.integers(0, 2, int(duration * 4))[
            np.minimum((t * 4).astype(int), int(duration * 4) - 1)
        ]
    )
    truth = SpencerDamper.preset("spencer1997").replace(c0a=1500.0, alpha_b=50000.0, eta=120.0)
    force = simulate_damper(truth, t, x, xd, v)
    force += 0.01 * force.std() * rng.standard_normal(t.size)
    return make_record(t, x, v, force, xd, source=f"synthetic record (seed {seed})")


if DATA is not None:
    fit_rec = load_record(DATA / "dyke_mr_damper_ransim_u.csv")
    held_rec = load_record(DATA / "dyke_mr_damper_ranran_50.csv")
else:
    fit_rec, held_rec = synthetic(1), synthetic(2)
for rec in (fit_rec, held_rec):
    print(
        f"{rec.source}: {rec.n_samples} samples over {rec.duration:.1f} s, "
        f"{rec.n_excluded} excluded as saturated {dict(rec.excluded)}"
    )

# %%
# A short, reproducible fit: DE for 10 generations (population 5 per free parameter,
# seeded), started from Spencer's 1997 parameters, then an L-BFGS-B polish. It stops on
# iteration counts, not on the wall clock, so it gives the same parameters on any machine.
settings = FitSettings(
    seed=1, maxiter=10, popsize=5, polish_iter=40, budget=600.0, t_start=2.0, t_end=8.0
)
fit = identify(fit_rec, settings, base="spencer1997")
print(
    f"stopped by {fit.stopped_by} after {fit.generations} generations, "
    f"{fit.evaluations} model evaluations"
)

# %%
# Held-out validation: the nominal literature parameters against the fitted ones.
nominal = validate("spencer1997", held_rec)
fitted = validate(fit.damper, held_rec)
print(
    f"held-out NRMSE: Spencer 1997 nominal {nominal.metrics['nrmse']:.3f}, "
    f"fitted {fitted.metrics['nrmse']:.3f}"
)
print("fitted parameters (SI):")
for k, v in fit.damper.to_dict().items():
    if k != "name":
        print(f"  {k:>8} = {v:.5g}")

# %%
# Measured and modelled force over one second of the held-out record.
import matplotlib.pyplot as plt

t = held_rec.t
sel = (t >= 5.0) & (t <= 6.0)
fig, (ax, ax_l) = plt.subplots(
    1, 2, figsize=(10, 4), layout="constrained", gridspec_kw={"width_ratios": [2, 1]}
)
ax.plot(t[sel], held_rec.force[sel], lw=0.8, color="k", label="measured")
ax.plot(
    t[sel], nominal.model_force[sel], lw=0.8, label=f"Spencer 1997 ({nominal.metrics['nrmse']:.3f})"
)
ax.plot(t[sel], fitted.model_force[sel], lw=0.8, label=f"fitted ({fitted.metrics['nrmse']:.3f})")
ax.set(xlabel="time [s]", ylabel="force [N]", title="held-out record (NRMSE in brackets)")
ax.legend(loc="upper right", fontsize="small")
ax_l.plot(100 * held_rec.velocity[sel], held_rec.force[sel], ".", ms=1.5, color="k")
ax_l.plot(100 * held_rec.velocity[sel], fitted.model_force[sel], ".", ms=1.5)
ax_l.set(xlabel="velocity [cm/s]", ylabel="force [N]", title="force-velocity")
plt.show()
print(
    "largest |error| in the window [N]:",
    float(np.max(np.abs(fitted.model_force[sel] - held_rec.force[sel]))),
)
