"""
Passive versus skyhook on an ISO 8608 road
==========================================

The paper's simulation car (``paper-sim``, paper Table 3) drives at 20 m/s over an ISO 8608
class C road, once with its passive damper (``cs`` = 2500 N s/m) and once with the MR damper
(``paper`` preset, paper Table 4) under on-off skyhook control. Same road realisation (same
seed) for both, 12 s simulated, the first 2 s excluded from the metrics.
"""

# %%
# Run both simulations through the one run path, :func:`semiactive.simulate`.
from semiactive import simulate
from semiactive.metrics import psd

common = dict(
    vehicle="paper-sim",
    damper="paper",
    road="iso8608:class=C,speed=20",
    duration=12.0,
    settle=2.0,
    seed=1,
)
runs = {
    "passive": simulate(controller="passive", **common),
    "skyhook": simulate(controller="skyhook", **common),
}

# %%
# The metrics are computed over t >= settle; units are in
# :data:`semiactive.metrics.METRIC_UNITS`.
keys = ("rms_body_acc", "rms_body_acc_wk", "rms_susp_travel", "rms_tyre_load", "comfort")
print(f"{'metric':<18}" + "".join(f"{k:>26}" for k in runs))
for k in keys:
    vals = [r.metrics[k] for r in runs.values()]
    cells = "".join(f"{v:>26.4g}" if isinstance(v, float) else f"{v:>26}" for v in vals)
    print(f"{k:<18}{cells}")

# %%
# Time histories and power spectral densities of the body acceleration: compare the
# body-mode peak near 1.1 Hz with the content above it, where on-off switching adds
# harmonics and where the ISO 2631 Wk weighting is largest (4-8 Hz). The passive car's
# damper is already heavy for this body:
from semiactive import QuarterCar

car = QuarterCar.preset("paper-sim")
print(
    f"passive body damping ratio {car.body_damping_ratio:.2f}, body mode "
    f"{car.body_frequency:.2f} Hz, wheel hop {car.wheel_frequency:.1f} Hz"
)

import matplotlib.pyplot as plt

fig, (ax_t, ax_f) = plt.subplots(2, 1, figsize=(7.5, 6), layout="constrained")
for name, r in runs.items():
    sel = r.t >= 2.0
    ax_t.plot(r.t[sel], r["body_acc"][sel], lw=0.7, label=name)
    f, p = psd(r["body_acc"][sel], fs=1.0 / (r.t[1] - r.t[0]))
    ax_f.semilogy(f, p, lw=0.9, label=name)
ax_t.set(xlabel="time [s]", ylabel="body acceleration [m/s²]", xlim=(2, 6))
ax_f.set(xlabel="frequency [Hz]", ylabel="PSD [(m/s²)²/Hz]", xlim=(0, 25))
ax_t.legend()
ax_f.legend()
plt.show()
