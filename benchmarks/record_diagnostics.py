"""What the Dyke records say about the error a damper model leaves (model-free figures).

For each record of ``../shared/data`` (relative to the repository root) and a damper
(default the shipped ``dyke-fit``), prints:

* the accelerometer channel ``A`` of the Dyke CSV (uncalibrated, never used by the fit)
  against the second derivative of the displacement ``D``: its gain and coherence at low
  frequency, and the lag of ``D`` behind ``A`` from the phase slope over 10-150 Hz.  That lag
  is a measurement of the record's motion-behind-force delay that uses no model and no force
  (the fit identifies the same delay as ``sensor_delay``);
* the measured force's content above 150 Hz (std / std(F)) and the model's;
* per band, the error's share and its coherence with ``A``, with the displacement and with
  the model force: what a model driven by the record's motion could still explain;
* the NRMSE once model and measured force are both low-passed at 150 Hz (diagnostic only:
  the target is the NRMSE of the unfiltered force).

Runs in a few seconds::

    python benchmarks/record_diagnostics.py
    python benchmarks/record_diagnostics.py --damper fit.toml --json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import butter, coherence, csd, sosfiltfilt, welch

from semiactive.identification import load_record, validate

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
RECORDS = {
    "ransim_u": ("dyke_mr_damper_ransim_u.csv", 19.5),  # the 0.4 s actuator fault cut off
    "ranran_50": ("dyke_mr_damper_ranran_50.csv", None),
}
BANDS = [(0, 15), (15, 40), (40, 80), (80, 150), (150, 250), (250, 400), (400, 700), (700, 1500)]
NPERSEG = 2048


def accelerometer_calibration(x: np.ndarray, a: np.ndarray, fs: float) -> dict[str, float]:
    """Gain of ``A`` against d2x/dt2 over 2-40 Hz and lag of ``x`` behind ``A`` [s].

    Parameters
    ----------
    x : ndarray
        Displacement [m].
    a : ndarray
        Accelerometer channel [uncalibrated].
    fs : float
        Sampling rate [Hz].
    """
    xdd = np.gradient(np.gradient(x, 1 / fs), 1 / fs)
    f, pxy = csd(xdd, a, fs=fs, nperseg=4096)
    _, pxx = welch(xdd, fs=fs, nperseg=4096)
    _, coh = coherence(xdd, a, fs=fs, nperseg=4096)
    h = pxy / pxx
    low = (f >= 2) & (f < 40)
    gain = float(np.abs(np.sum(h[low] * pxx[low]) / np.sum(pxx[low])))
    # phase slope through the origin, weighted by the motion's power: a pure delay tau gives
    # phase(f) = 2 pi f tau (A leads x)
    band = (f >= 10) & (f < 150)
    w = 2 * np.pi * f[band]
    phase = np.unwrap(np.angle(h[band]))
    tau = float(np.sum(pxx[band] * phase * w) / np.sum(pxx[band] * w * w))
    return {
        "gain_per_m_s2": gain,
        "coherence_2_80Hz": float(np.mean(coh[(f >= 2) & (f < 80)])),
        "lag_s": tau,
    }


def diagnose(name: str, damper: str) -> dict:
    """Figures of one record (module docstring)."""
    file, t_end = RECORDS[name]
    path = DATA / file
    rec = load_record(path)
    raw = pd.read_csv(path)
    fs = 1.0 / rec.sample_interval
    n = rec.n_samples if t_end is None else int(np.searchsorted(rec.t, t_end))
    model = validate(damper, rec).model_force[:n]
    force = rec.force[:n]
    a = raw["A"].to_numpy(float)[:n]
    x = rec.displacement[:n]
    err = model - force
    s = float(np.std(force))
    out: dict = {"record": file, "samples": n, "nrmse": float(np.sqrt(np.mean(err**2)) / s)}
    out["accelerometer"] = accelerometer_calibration(x, a, fs)
    high = butter(4, 150, "high", fs=fs, output="sos")
    low = butter(4, 150, "low", fs=fs, output="sos")
    out["force_above_150Hz"] = float(np.std(sosfiltfilt(high, force)) / s)
    out["model_above_150Hz"] = float(np.std(sosfiltfilt(high, model)) / s)
    out["nrmse_both_lowpassed_150Hz"] = float(
        np.sqrt(np.mean((sosfiltfilt(low, model) - sosfiltfilt(low, force)) ** 2)) / s
    )
    f, pe = welch(err, fs=fs, nperseg=NPERSEG)
    coh = {k: coherence(err, v, fs=fs, nperseg=NPERSEG)[1] for k, v in
           (("A", a), ("displacement", x), ("model", model))}  # fmt: skip
    rows = []
    for lo, hi in BANDS:
        m = (f >= lo) & (f < hi)
        row = {"band_Hz": [lo, hi], "error_nrmse": float(np.sqrt(pe[m].sum() / pe.sum()))}
        row["error_nrmse"] *= out["nrmse"]
        row.update({f"coherence_{k}": float(np.mean(c[m])) for k, c in coh.items()})
        rows.append(row)
    out["bands"] = rows
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--damper", default="dyke-fit")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if not DATA.is_dir():
        raise SystemExit(f"shared data not found at {DATA}")
    res = {name: diagnose(name, args.damper) for name in RECORDS}
    if args.json:
        print(json.dumps(res, indent=2))
        return
    for name, r in res.items():
        acc = r["accelerometer"]
        print(f"{name}: NRMSE {r['nrmse']:.4f} ({r['samples']} samples)")
        print(f"  A = {acc['gain_per_m_s2']:.3f} x d2D/dt2 (coherence {acc['coherence_2_80Hz']:.3f}"
              f" at 2-80 Hz); D lags A by {acc['lag_s'] * 1e3:.3f} ms")  # fmt: skip
        print(f"  force above 150 Hz {r['force_above_150Hz']:.4f} std(F), model"
              f" {r['model_above_150Hz']:.4f}; NRMSE of both low-passed at 150 Hz"
              f" {r['nrmse_both_lowpassed_150Hz']:.4f}")  # fmt: skip
        print("  band [Hz]   error  coh(e,A) coh(e,D) coh(e,model)")
        for b in r["bands"]:
            lo, hi = b["band_Hz"]
            print(f"  {lo:4d}-{hi:<5d} {b['error_nrmse']:6.3f}   {b['coherence_A']:.2f}     "
                  f"{b['coherence_displacement']:.2f}     {b['coherence_model']:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
