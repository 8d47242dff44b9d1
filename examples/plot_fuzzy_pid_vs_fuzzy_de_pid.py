"""
Fuzzy-PID versus Fuzzy-DE-PID, with the DE statistics
======================================================

The paper's two controllers on its 4 cm, 2 Hz sine (``paper-sim`` car, ``paper`` damper),
with the study's tuned gain ranges (``semiactive.studies.paper.TUNED_RANGES``). Fuzzy-PID
schedules (kp, ki, kd) from the body displacement error and its rate; Fuzzy-DE-PID starts an
online differential evolution (population 30, F = 0.1, CR = 0.9, the paper's Table 1) from
those gains at every 1 ms control step and applies the first candidate whose predicted IAE of
the body displacement over 50 ms beats the fuzzy gains.

The run is short (6 s, metrics over the last 3 s) to keep the docs build quick; the study
uses the same settings with ``--quick``.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np

from semiactive import simulate
from semiactive.studies.paper import controllers

specs = controllers()  # the study's controller specs (tuned ranges inside)
common = dict(
    vehicle="paper-sim",
    damper="paper",
    road="sine:amplitude=0.04,frequency=2",
    duration=6.0,
    settle=3.0,
    seed=1,
)
res = {k: simulate(controller=specs[k], **common) for k in ("passive", "fuzzy-pid", "fuzzy-de-pid")}
for k, r in res.items():
    print(
        f"{k:>13}: RMS body acc {r.metrics['rms_body_acc']:.4f} m/s², "
        f"RMS travel {1e3 * r.metrics['rms_susp_travel']:.1f} mm"
    )

# %%
# What the online DE did (``metrics["de"]``, from the per-step log columns
# ``de_improved``, ``de_generations``, ``de_evaluations`` and ``de_fallback``):
de = res["fuzzy-de-pid"].metrics["de"]
for k, v in de.items():
    print(f"{k:>20}: {v:.3g}")
r = res["fuzzy-de-pid"]
step_us = r.metrics["controller_step_us"]
print(
    f"controller step: median {step_us['p50']:.0f} us, p99 {step_us['p99']:.0f} us "
    "(wall clock of the machine that built these docs)"
)

# %%
# Gains over two road periods: DE moves them away from the fuzzy schedule in most steps,
# but the applied voltage (clipped-optimal, on-off) often stays the same, which is why the
# RMS difference between the two controllers is small.
fig, axes = plt.subplots(4, 1, figsize=(7.5, 8), sharex=True, layout="constrained")
win = (res["fuzzy-pid"].t >= 4.0) & (res["fuzzy-pid"].t <= 5.0)
for k in ("fuzzy-pid", "fuzzy-de-pid"):
    rr = res[k]
    for ax, g, unit in zip(axes[:3], ("kp", "ki", "kd"), ("N/m", "N/(m s)", "N s/m"), strict=True):
        ax.plot(rr.t[win], rr[g][win], lw=0.8, label=k)
        ax.set_ylabel(f"{g} [{unit}]")
    axes[3].plot(rr.t[win], rr["body_acc"][win], lw=0.8, label=k)
axes[3].plot(
    res["passive"].t[win], res["passive"]["body_acc"][win], lw=0.8, color="0.5", label="passive"
)
axes[3].set(ylabel="body acc. [m/s²]", xlabel="time [s]")
axes[0].legend(ncol=2)
axes[3].legend(ncol=3)
plt.show()

# %%
# Fraction of control steps in which DE found a better candidate, per generation count.
gens = r["de_generations"][r["de_evaluations"] > 0]
counts = np.bincount(gens.astype(int))
print({int(g): int(c) for g, c in enumerate(counts) if c})
