"""Fit variants tried against the held-out target (exploration, not shipped).

Each variant fits ``spencer-vh`` on ``dyke_mr_damper_ransim_u.csv`` with the default budget
(16 000 evaluations, seed 0) and one change, then scores the parts of ``ransim_u`` and the
held-out ``dyke_mr_damper_ranran_50.csv``.  The figures are in the damper-models guide,
"What limits the held-out score".  A fit takes 2-9 minutes on two cores.

``velocity-balanced``
    sample weights that make every 1/20 of the |velocity| range (to its 99.5 % quantile)
    count alike, capped at 10 times the mean (the fit record has 2 % of its samples above
    0.2 m/s, the held-out record 14 %);
``n2``
    the Bouc-Wen exponent fixed at Spencer's n = 2;
``measured-lag``
    no fitted ``sensor_delay``: each record's motion is advanced by the lag of its
    displacement channel behind its accelerometer channel, measured without a model
    (``record_diagnostics.accelerometer_calibration``);
``fused``
    as ``measured-lag``, and the motion above 80 Hz taken from the accelerometer
    (calibrated against the displacement at 2-40 Hz), velocity low-passed at 400 Hz;
``mse``
    least squares on 0-19.5 s (the actuator fault cut off) instead of soft-L1 on the whole
    record.

    python benchmarks/fit_variants.py measured-lag --out /tmp/lag.toml
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from record_diagnostics import DATA, accelerometer_calibration  # noqa: E402

import semiactive.identification.fit as fit_module  # noqa: E402
from semiactive.identification import FitSettings, identify, load_record, validate  # noqa: E402
from semiactive.identification.models import MODELS, ModelSpec  # noqa: E402

FIT = "dyke_mr_damper_ransim_u.csv"
HELD = "dyke_mr_damper_ranran_50.csv"
FAULT_START = 19.5  # [s] the fit record's actuator fault


def _measured_lag(rec, a: np.ndarray, t_end: float | None) -> float:
    n = rec.n_samples if t_end is None else int(np.searchsorted(rec.t, t_end))
    fs = 1.0 / rec.sample_interval
    return accelerometer_calibration(rec.displacement[:n], a[:n], fs)["lag_s"]


def _advanced(file: str, t_end: float | None, fused_above: float | None):
    """A record with its motion advanced by its measured lag (and fused with A above a corner)."""
    path = DATA / file
    rec = load_record(path)
    a = pd.read_csv(path)["A"].to_numpy(float)
    tau = _measured_lag(rec, a, t_end)
    if fused_above is None:
        t = rec.t
        return replace(rec, displacement=np.interp(t + tau, t, rec.displacement),
                       velocity=np.interp(t + tau, t, rec.velocity)), tau  # fmt: skip
    fs = 1.0 / rec.sample_interval
    n = rec.n_samples
    gain = accelerometer_calibration(rec.displacement, a, fs)["gain_per_m_s2"]
    pad = 4096  # reflected ends against wrap-around
    xp = np.r_[rec.displacement[pad:0:-1], rec.displacement, rec.displacement[-2 : -pad - 2 : -1]]
    ap = np.r_[a[pad:0:-1], a, a[-2 : -pad - 2 : -1]]
    f = np.fft.rfftfreq(len(xp), 1 / fs)
    w = 2 * np.pi * f
    x_d = np.fft.rfft(xp) * np.exp(1j * w * tau)
    x_a = np.zeros_like(x_d)
    x_a[1:] = -np.fft.rfft(ap)[1:] / gain / w[1:] ** 2
    keep = np.ones_like(f)  # complementary crossover, smooth in log-frequency
    keep[1:] = 0.5 * (1 - np.tanh(np.log(f[1:] / fused_above) / 0.5))
    x = keep * x_d + (1 - keep) * x_a
    v = 1j * w * x / (1 + (f / 400.0) ** 8)
    disp = np.fft.irfft(x, len(xp))[pad : pad + n]
    vel = np.fft.irfft(v, len(xp))[pad : pad + n]
    return replace(rec, displacement=disp, velocity=vel), tau


def _velocity_balanced(problem) -> None:
    used = problem.weight > 0
    speed = np.abs(problem.xd)
    edges = np.linspace(0.0, np.quantile(speed[used], 0.995), 21)
    idx = np.clip(np.digitize(speed, edges) - 1, 0, 19)
    density = np.bincount(idx[used], minlength=20)[idx] / used.sum()
    w = np.where(used, 1.0 / np.maximum(density, 1e-12), 0.0)
    w = np.minimum(w / w[used].mean(), 10.0)
    w[used] /= w[used].mean()
    problem.weight = np.ascontiguousarray(w)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("variant", choices=["velocity-balanced", "n2", "measured-lag", "fused", "mse"])
    ap.add_argument("--out", default=None)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    settings = {"seed": args.seed}
    fit_rec, held_rec = load_record(DATA / FIT), load_record(DATA / HELD)
    if args.variant == "velocity-balanced":
        post = fit_module.FitProblem.__post_init__

        def weighted(self) -> None:
            post(self)
            _velocity_balanced(self)

        fit_module.FitProblem.__post_init__ = weighted
    elif args.variant == "n2":
        vh = MODELS["spencer-vh"]
        spec = ModelSpec(vh.name, tuple(p for p in vh.free if p.name != "n"),
                         {**vh.fixed, "n": 2.0}, vh.description + ", n = 2")  # fmt: skip
        fit_module.get_model = lambda name: spec
    elif args.variant in ("measured-lag", "fused"):
        corner = 80.0 if args.variant == "fused" else None
        fit_rec, _ = _advanced(FIT, FAULT_START, corner)
        held_rec, _ = _advanced(HELD, None, corner)
        settings["fit_delay"] = False
    elif args.variant == "mse":
        settings.update(loss="mse", t_end=FAULT_START)
    t0 = time.perf_counter()
    res = identify(fit_rec, FitSettings(**settings))
    if args.out:
        res.write_toml(args.out)
    score = {
        "variant": args.variant,
        "evaluations": res.evaluations,
        "wall_s": time.perf_counter() - t0,
        "ransim_u 0-10 s": validate(res.damper, fit_rec.segment(0, 10)).metrics["nrmse"],
        "ransim_u 10-19.5 s": validate(res.damper, fit_rec.segment(10, 19.5)).metrics["nrmse"],
        "ranran_50": validate(res.damper, held_rec).metrics["nrmse"],
        "ranran_50 free offset": validate(res.damper, held_rec).metrics["nrmse_free_offset"],
        "sensor_delay_s": res.damper.sensor_delay,
    }
    print(json.dumps(score, indent=2))


if __name__ == "__main__":
    main()
