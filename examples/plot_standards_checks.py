"""
Checking the standards: the ISO 2631-1 weighting and an ISO 8608 road
=====================================================================

Two quick checks a reader can redo. Left, the magnitude of the ISO 2631-1 vertical weighting
Wk, analog (exact) and as the digital filter that the metrics apply at the simulation's
1 kHz, against the ISO 8041-1 Annex B values at four band centres. Right, the displacement PSD
of a synthesised class C road (harmonic synthesis and filtered white noise), against the
class line Gd(n) = Gd(n0) (n/n0)^-2, and the RMS of each against its closed form.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np
from scipy import signal

from semiactive.metrics import weighting_response, weighting_sos
from semiactive.roads import ISO8608_N0, Iso8608Road, iso8608_gd0, iso8608_rms

f = np.logspace(-1, 2, 400)  # [Hz]
wk = np.abs(weighting_response(f, "wk"))
fs = 1000.0
_, h_dig = signal.sosfreqz(weighting_sos(fs, "wk"), worN=f, fs=fs)
iso8041 = {1.0: 0.4825, 3.981: 0.9648, 7.943: 1.037, 15.85: 0.7743}  # Annex B, |Wk| [-]
for fc, ref in iso8041.items():
    ana = abs(weighting_response(np.array([fc]), "wk")[0])
    print(f"{fc:6.3f} Hz: ISO 8041 {ref:.4f}, analog {ana:.4f} ({100 * (ana / ref - 1):+.2f} %)")

# %%
gd0 = iso8608_gd0("C")
band = (0.011, 2.83)  # [cycles/m]
roads = {m: Iso8608Road(gd0, speed=20.0, road_class="C", method=m) for m in ("harmonics", "filter")}
x = np.arange(0.0, 4000.0, 0.05)  # 4 km sampled every 5 cm [m]
print(f"closed-form RMS over {band[0]}-{band[1]} cycles/m: {1e3 * iso8608_rms(gd0, *band):.2f} mm")
psds = {}
for m, road in roads.items():
    h = road.profile(x, seed=1)
    n, p = signal.welch(h, fs=1 / 0.05, nperseg=2**14)
    psds[m] = (n, p)
    print(f"{m:>9}: RMS of 4 km {1e3 * h.std():.2f} mm")
# The filter road follows the class line only for n >> n_min and flattens below: its PSD
# Gd(n0) n0^2 / (n^2 + n_min^2) integrates to Gd(n0) n0^2 pi / (2 n_min) over all n.
print(
    f"filter, closed form over all n: {1e3 * np.sqrt(gd0 * ISO8608_N0**2 * np.pi / (2 * band[0])):.2f} mm"
)

fig, (ax_w, ax_r) = plt.subplots(1, 2, figsize=(10, 4.2), layout="constrained")
ax_w.loglog(f, wk, label="Wk analog")
ax_w.loglog(f, np.abs(h_dig), "--", label=f"Wk digital, fs = {fs:g} Hz")
ax_w.plot(list(iso8041), list(iso8041.values()), "ko", label="ISO 8041-1 Annex B")
ax_w.set(xlabel="frequency [Hz]", ylabel="|Wk| [-]", ylim=(1e-2, 2))
ax_w.legend(fontsize="small")
for m, (n, p) in psds.items():
    ax_r.loglog(n[1:], p[1:], lw=0.8, label=m)
nn = np.logspace(np.log10(band[0]), np.log10(band[1]), 50)
ax_r.loglog(nn, gd0 * (nn / ISO8608_N0) ** -2, "k", label="class C line")
ax_r.set(xlabel="spatial frequency [cycles/m]", ylabel="Gd(n) [m³]", xlim=(0.005, 5))
ax_r.legend(fontsize="small")
plt.show()
