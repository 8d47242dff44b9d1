"""
A controller of your own, compared against skyhook
==================================================

A controller is any :class:`semiactive.control.PythonController` with a ``step`` method that
takes the measurements of one control step (a :class:`semiactive.control.Measurement`, SI)
and returns a damper voltage [V]. The loop saturates the output to [0, v_max] and holds it
for one control period (1 ms by default).

This one is a *continuous* skyhook: it asks for the force ``c_sky |v_body|`` whenever a passive
damper could produce it (v_body·v_susp > 0) and turns that force into a voltage with a
rough, constant force-per-volt gain. It is compared with the built-in on-off skyhook and the
passive car on ISO 8608 class C at 20 m/s. The Getting-started page walks through this file.
"""

# %%
# The controller. ``m`` holds ``body_vel``, ``wheel_vel``, ``susp_vel``, ``body_acc``,
# ``damper_force``, ... (see :data:`semiactive.control.MEAS_NAMES`); it sees only these
# measurements, never the plant's internal state.
from semiactive.control import PythonController


class ContinuousSkyhook(PythonController):
    """Continuous skyhook: F = c_sky |v_body| where dissipative, v = F / gain [V]."""

    name = "my-continuous-skyhook"

    def __init__(self, c_sky=3000.0, newton_per_volt=700.0, v_max=2.25):
        self.c_sky = c_sky  # [N s/m]
        self.newton_per_volt = newton_per_volt  # [N/V]
        self.v_max = v_max  # [V]

    def step(self, m):
        if m.body_vel * m.susp_vel <= 0.0:  # the damper cannot push the body: least damping
            return 0.0
        force = self.c_sky * abs(m.body_vel)  # [N]
        return min(force / self.newton_per_volt, self.v_max)


# %%
# Simulate it beside the built-in controllers; the same configuration fields for all three.
from semiactive import simulate

common = dict(
    vehicle="paper-sim",
    damper="paper",
    road="iso8608:class=C,speed=20",
    duration=12.0,
    settle=2.0,
    seed=1,
)
results = {
    "passive": simulate(controller="passive", **common),
    "skyhook (built in)": simulate(controller="skyhook", **common),
    "my controller": simulate(controller=ContinuousSkyhook(), **common),
}
for name, r in results.items():
    m = r.metrics
    print(
        f"{name:>19}: RMS body acc {m['rms_body_acc']:.3f} m/s², Wk-weighted "
        f"{m['rms_body_acc_wk']:.3f} m/s² ({m['comfort']}), RMS travel "
        f"{1e3 * m['rms_susp_travel']:.1f} mm, RMS dyn. tyre load {m['rms_tyre_load']:.0f} N"
    )

# %%
# The figure: a bar chart of the three comfort and handling measures relative to passive,
# and a stretch of the body acceleration.
import matplotlib.pyplot as plt
import numpy as np

keys = ("rms_body_acc_wk", "rms_susp_travel", "rms_tyre_load")
labels = ("Wk-weighted RMS\nbody acc.", "RMS suspension\ntravel", "RMS dynamic\ntyre load")
base = results["passive"].metrics
fig, (ax_b, ax_t) = plt.subplots(2, 1, figsize=(7.5, 7), layout="constrained")
w = 0.27
for i, (name, r) in enumerate(results.items()):
    rel = [r.metrics[k] / base[k] for k in keys]
    ax_b.bar(np.arange(3) + (i - 1) * w, rel, w, label=name)
ax_b.axhline(1.0, color="0.3", lw=0.7)
ax_b.set(xticks=range(3), xticklabels=labels, ylabel="relative to passive [-]")
ax_b.legend()
for name, r in results.items():
    sel = (r.t >= 4.0) & (r.t <= 7.0)
    ax_t.plot(r.t[sel], r["body_acc"][sel], lw=0.7, label=name)
ax_t.set(xlabel="time [s]", ylabel="body acceleration [m/s²]")
plt.show()

# %%
# The voltage your controller commanded, as recorded by the loop (after saturation):
r = results["my controller"]
print(
    f"mean voltage {r['voltage'].mean():.2f} V, at v_max {np.mean(r['voltage'] >= 2.25):.1%} "
    f"of the steps; controller step median {r.metrics['controller_step_us']['p50']:.1f} us"
)
