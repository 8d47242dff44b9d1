"""Passive linear quarter car against closed forms (frequency response, white-noise variances)."""

from dataclasses import dataclass

import numpy as np
import pytest

from semiactive.models import QuarterCar
from semiactive.simulation import simulate


def closed_form_response(car: QuarterCar, f: float) -> tuple[complex, complex]:
    """(zs/zr, zu/zr) of (K - w^2 M + j w C) z = [0, kt] zr."""
    w = 2 * np.pi * f
    m = np.diag([car.ms, car.mu])
    c = car.cs * np.array([[1, -1], [-1, 1]])
    k = np.array([[car.ks, -car.ks], [-car.ks, car.ks + car.kt]])
    h = np.linalg.solve(k - w**2 * m + 1j * w * c, np.array([0.0, car.kt]))
    return complex(h[0]), complex(h[1])


def fit_sine(t, y, f):
    """Complex amplitude of y ~ Re(a exp(j 2 pi f t)) by least squares."""
    w = 2 * np.pi * f
    a = np.column_stack([np.cos(w * t), -np.sin(w * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    return coef[0] + 1j * coef[1]


@pytest.mark.parametrize("preset", ["paper-sim", "paper-rig"])
@pytest.mark.parametrize("f", [0.5, 1.1, 2.0, 5.0, 9.0, 15.0])
def test_steady_state_frequency_response(preset, f):
    car = QuarterCar.preset(preset)
    amp = 0.01
    r = simulate(vehicle=preset, controller="passive", road=f"sine:amplitude={amp},frequency={f}",
                 duration=12.0)  # fmt: skip
    keep = r.t >= 12.0 - np.floor(4 * f) / f - 1e-9  # last whole periods, transients gone
    t = r.t[keep]
    hs, hu = closed_form_response(car, f)
    # zr = amp sin(wt) = Re(-j amp e^{jwt}).
    zr_c = -1j * amp
    for col, expect in (
        ("body_disp", hs * zr_c),
        ("wheel_disp", hu * zr_c),
        ("susp_travel", (hs - hu) * zr_c),
        ("body_acc", -((2 * np.pi * f) ** 2) * hs * zr_c),
    ):
        got = fit_sine(t, r[col][keep], f)
        assert abs(got - expect) <= 2e-3 * abs(expect), col


@pytest.mark.parametrize(
    "preset,expected_mm", [("paper-sim", (33, 66, 100)), ("paper-rig", (78, 157, 235))]
)
def test_reference_rms_suspension_travel_at_2hz(preset, expected_mm):
    # REFERENCE section 1: linear passive steady state at 2 Hz.
    for amp, mm in zip((0.04, 0.08, 0.12), expected_mm, strict=True):
        r = simulate(vehicle=preset, controller="passive", road=f"sine:amplitude={amp},frequency=2",
                     duration=10.0, settle=5.0, stroke=None)  # fmt: skip
        assert r.metrics["rms_susp_travel"] * 1000 == pytest.approx(mm, abs=1.0)


@dataclass(frozen=True)
class WhiteVelocityRoad:
    """Road whose velocity is white noise of intensity q [m^2/s] (random walk)."""

    q: float
    dt: float
    duration: float
    is_random: bool = True

    def elevation(self, t, seed=None):
        rng = np.random.default_rng(seed)
        n = int(np.ceil(self.duration / self.dt)) + 2
        base_t = np.arange(n) * self.dt
        zr = np.concatenate([[0.0], np.cumsum(rng.normal(0, np.sqrt(self.q * self.dt), n - 1))])
        return np.interp(t, base_t, zr)

    def to_config(self):
        return {"type": "white-velocity", "q": self.q}


def test_variances_under_white_road_velocity():
    car = QuarterCar.preset("paper-sim")
    gd0, n0, v = 256e-6, 0.1, 20.0  # ISO class C at 20 m/s
    q = 2 * np.pi**2 * n0**2 * gd0 * v
    duration = 600.0
    r = simulate(vehicle=car, controller="passive", duration=duration, settle=5.0, seed=3,
                 road=WhiteVelocityRoad(q=q, dt=2.5e-4, duration=duration))  # fmt: skip
    var_acc = q * (car.cs**2 * car.kt + car.ks**2 * (car.ms + car.mu)) / (2 * car.cs * car.ms**2)
    var_x = q * (car.ms + car.mu) / (2 * car.cs)
    assert r.metrics["rms_body_acc"] ** 2 == pytest.approx(var_acc, rel=0.06)
    assert r.metrics["rms_susp_travel"] ** 2 == pytest.approx(var_x, rel=0.06)
