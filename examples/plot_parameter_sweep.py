"""
A parameter sweep: the comfort-handling trade-off of a constant voltage
=======================================================================

Nineteen runs of the ``paper-sim`` car on ISO 8608 class C at 20 m/s, each with the MR
damper held at one voltage between 0 and 2.25 V, plus two skyhook variants, all in **one**
compiled, multi-threaded call of ``semiactive.simulation.batch.simulate_batch``. Each
run is a :class:`semiactive.SimulationConfig`, the same object the CLI and the study build,
so any point of the sweep can be rerun alone with ``semiactive simulate``. (A sweep over many
more points, spread over processes, is what ``semiactive sweep`` is for.)
"""

# %%
import numpy as np

from semiactive import SimulationConfig
from semiactive.simulation.batch import simulate_batch

voltages = np.linspace(0.0, 2.25, 19)
base = dict(
    vehicle="paper-sim",
    damper="paper",
    road="iso8608:class=C,speed=20",
    duration=10.0,
    settle=2.0,
    seed=3,
)
configs = [SimulationConfig.build(controller=f"constant:voltage={v:.4g}", **base) for v in voltages]
configs += [
    SimulationConfig.build(controller=c, **base) for c in ("skyhook", "skyhook:mode=continuous")
]
results = simulate_batch(configs)
print(
    f"{len(results)} runs; integration step {results[0].config['integration']['dt'] * 1e6:.0f} us"
)

# %%
# Comfort (Wk-weighted RMS body acceleration) against handling (RMS dynamic tyre load) and
# suspension working space. Low voltages are the soft end of the curve.
import matplotlib.pyplot as plt

acc = np.array([r.metrics["rms_body_acc_wk"] for r in results])
tyre = np.array([r.metrics["rms_tyre_load"] for r in results])
travel = np.array([r.metrics["rms_susp_travel"] for r in results]) * 1e3
n = len(voltages)
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.2), layout="constrained")
sc = ax1.scatter(tyre[:n], acc[:n], c=voltages, cmap="viridis")
ax2.scatter(travel[:n], acc[:n], c=voltages, cmap="viridis")
for i, label in zip(range(n, len(results)), ("skyhook on-off", "skyhook continuous"), strict=True):
    ax1.plot(tyre[i], acc[i], "s", ms=8, label=label)
    ax2.plot(travel[i], acc[i], "s", ms=8, label=label)
ax1.set(xlabel="RMS dynamic tyre load [N]", ylabel="Wk-weighted RMS body acc. [m/s²]")
ax2.set(xlabel="RMS suspension travel [mm]")
ax1.legend()
fig.colorbar(sc, ax=ax2, label="constant voltage [V]")
plt.show()

# %%
best = int(np.argmin(acc[:n]))
print(
    f"most comfortable constant voltage: {voltages[best]:.3g} V "
    f"({acc[best]:.3f} m/s² weighted, {travel[best]:.1f} mm RMS travel)"
)
