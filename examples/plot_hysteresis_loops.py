"""
Hysteresis loops of the MR damper at several voltages
=====================================================

Spencer's modified Bouc-Wen model (``spencer1997`` preset, Spencer et al. 1997, converted to
SI) driven by a prescribed sine, x = 1.5 cm sin(2π 2.5 t), at constant command voltages.
This is the damper test bench behind ``semiactive damper`` (and the forward model of
identification); the force includes the accumulator term k1 (x - x0).

The cross-check in the project's reference notes gives peak forces of about +478/-622 N
at 0 V and +1547/-1691 N at 2.25 V for this test; the printed values below are computed.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np

from semiactive.simulation.damper_bench import run_damper_test

voltages = (0.0, 0.5, 1.0, 1.5, 2.25)
motion = "sine:amplitude=0.015,frequency=2.5"
loops = {v: run_damper_test("spencer1997", motion, voltage=v, duration=1.2) for v in voltages}

# %%
# Keep the last full cycle (0.4 s at 2.5 Hz), after the start-up transient of z and of
# the current driver.
fig, (ax_x, ax_v) = plt.subplots(1, 2, figsize=(9, 4), layout="constrained", sharey=True)
for v, res in loops.items():
    c = res.columns
    sel = c["t"] >= c["t"][-1] - 0.4
    ax_x.plot(100 * c["displacement"][sel], c["force"][sel], lw=1, label=f"{v:g} V")
    ax_v.plot(100 * c["velocity"][sel], c["force"][sel], lw=1)
    print(
        f"{v:4.2f} V: peak force {c['force'][sel].max():+7.0f} N / {c['force'][sel].min():+7.0f} N"
    )
ax_x.set(xlabel="displacement [cm]", ylabel="force [N]", title="force-displacement")
ax_v.set(xlabel="velocity [cm/s]", title="force-velocity")
ax_x.legend(title="command")
for ax in (ax_x, ax_v):
    ax.axhline(0, color="0.7", lw=0.5)
plt.show()

# %%
# The yield-like force grows with the voltage through alpha = alpha_a + alpha_b u, the
# post-yield slope through c0 and c1; at low velocity the force rolls off (the loop in the
# force-velocity plane), which a Bingham model cannot show.
print(
    "force range at the last cycle [N]:",
    {v: round(float(np.ptp(r.columns["force"][-400:]))) for v, r in loops.items()},
)
