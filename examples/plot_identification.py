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
# Find the shared data from the repository root (``../shared``; a worktree may sit one
# level deeper). Without it, say so and stop: the rest of the gallery does not need it.
import sys
from pathlib import Path


def shared_data() -> Path | None:
    here = Path(__file__).resolve() if "__file__" in globals() else Path.cwd() / "examples" / "x"
    root = here.parents[1]  # examples/ is at the repository root
    for base in (root.parent, root.parent.parent):
        d = base / "shared" / "data"
        if (d / "dyke_mr_damper_ransim_u.csv").is_file():
            return d
    return None


DATA = shared_data()
if DATA is None:
    print("The measured records (../shared/data relative to the repository root) are not "
          "here; this example needs them and stops.")
    sys.exit(0)

# %%
from semiactive.identification import FitSettings, identify, load_record, validate

fit_rec = load_record(DATA / "dyke_mr_damper_ransim_u.csv")
held_rec = load_record(DATA / "dyke_mr_damper_ranran_50.csv")
for rec in (fit_rec, held_rec):
    print(f"{rec.source}: {rec.n_samples} samples over {rec.duration:.1f} s, "
          f"{rec.n_excluded} excluded as saturated {dict(rec.excluded)}")

# %%
# A short, reproducible fit: DE for 10 generations (population 5 per free parameter,
# seeded), started from Spencer's 1997 parameters, then an L-BFGS-B polish. It stops on
# iteration counts, not on the wall clock, so it gives the same parameters on any machine.
settings = FitSettings(seed=1, maxiter=10, popsize=5, polish_iter=40, budget=600.0,
                       t_start=2.0, t_end=8.0)  # fmt: skip
fit = identify(fit_rec, settings, base="spencer1997")
print(f"stopped by {fit.stopped_by} after {fit.generations} generations, "
      f"{fit.evaluations} model evaluations")

# %%
# Held-out validation: the nominal literature parameters against the fitted ones.
nominal = validate("spencer1997", held_rec)
fitted = validate(fit.damper, held_rec)
print(f"held-out NRMSE: Spencer 1997 nominal {nominal.metrics['nrmse']:.3f}, "
      f"fitted {fitted.metrics['nrmse']:.3f}")
print("fitted parameters (SI):")
for k, v in fit.damper.to_dict().items():
    if k != "name":
        print(f"  {k:>8} = {v:.5g}")

# %%
# Measured and modelled force over one second of the held-out record.
import matplotlib.pyplot as plt
import numpy as np

t = held_rec.t
sel = (t >= 10.0) & (t <= 11.0)
fig, (ax, ax_l) = plt.subplots(1, 2, figsize=(10, 4), layout="constrained",
                               gridspec_kw={"width_ratios": [2, 1]})  # fmt: skip
ax.plot(t[sel], held_rec.force[sel], lw=0.8, color="k", label="measured")
ax.plot(t[sel], nominal.model_force[sel], lw=0.8, label=f"Spencer 1997 ({nominal.metrics['nrmse']:.3f})")
ax.plot(t[sel], fitted.model_force[sel], lw=0.8, label=f"fitted ({fitted.metrics['nrmse']:.3f})")
ax.set(xlabel="time [s]", ylabel="force [N]", title="held-out record (NRMSE in brackets)")
ax.legend(loc="upper right", fontsize="small")
ax_l.plot(100 * held_rec.velocity[sel], held_rec.force[sel], ".", ms=1.5, color="k")
ax_l.plot(100 * held_rec.velocity[sel], fitted.model_force[sel], ".", ms=1.5)
ax_l.set(xlabel="velocity [cm/s]", ylabel="force [N]", title="force-velocity")
plt.show()
print("largest |error| in the window [N]:", float(np.max(np.abs(fitted.model_force[sel] - held_rec.force[sel]))))
