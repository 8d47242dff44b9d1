"""Plain-Python reference right-hand sides, for tests and ``solve_ivp`` comparisons.

Same equations as :mod:`semiactive.models.kernels`, written independently and directly
from REFERENCE section 2 (no shared code with the kernels).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from semiactive.models.damper import SpencerDamper
from semiactive.models.vehicle import QuarterCar


def spencer_rhs_reference(
    d: SpencerDamper, x: float, xd: float, y: float, z: float, u: float, v: float
) -> tuple[float, float, float, float]:
    """Return (y', z', u', F) of Spencer's model; F = c1 y' + k1 (x - x0) [N]."""
    alpha = d.alpha_a + d.alpha_b * u
    c0 = d.c0a + d.c0b * u
    c1 = d.c1a + d.c1b * u
    yd = (alpha * z + c0 * xd + d.k0 * (x - y)) / (c0 + c1)
    w = xd - yd
    zd = -d.gamma * abs(w) * z * abs(z) ** (d.n - 1) - d.beta * w * abs(z) ** d.n + d.A * w
    ud = -d.eta * (u - v)
    return yd, zd, ud, c1 * yd + d.k1 * (x - d.x0)


def damper_ode(
    d: SpencerDamper,
    motion: Callable[[float], tuple[float, float]],
    voltage: Callable[[float], float],
) -> Callable[[float, np.ndarray], np.ndarray]:
    """ODE f(t, [y, z, u]) of the damper alone under prescribed motion ``(x(t), x'(t))``."""

    def f(t: float, s: np.ndarray) -> np.ndarray:
        x, xd = motion(t)
        yd, zd, ud, _ = spencer_rhs_reference(d, x, xd, s[0], s[1], s[2], voltage(t))
        return np.array([yd, zd, ud])

    return f


def vehicle_ode(
    car: QuarterCar,
    damper: SpencerDamper | None,
    road: Callable[[float], float],
    voltage: Callable[[float], float],
    parallel_damping: float = 0.0,
) -> Callable[[float, np.ndarray], np.ndarray]:
    """ODE f(t, [zs, zu, vs, vu, y, z, u]) of the quarter car (deviation coordinates).

    ``damper=None`` gives the passive car with damping ``car.cs``.
    """

    def f(t: float, s: np.ndarray) -> np.ndarray:
        zs, zu, vs, vu, y, z, u = s
        x, xd = zs - zu, vs - vu
        if damper is None:
            fd = car.cs * xd
            yd = zd = ud = 0.0
        else:
            yd, zd, ud, fd = spencer_rhs_reference(damper, x, xd, y, z, u, voltage(t))
            fd += damper.k1 * damper.x0 + parallel_damping * xd  # preload balanced at rest
        fs = car.ks * x
        return np.array(
            [
                vs,
                vu,
                (-fs - fd) / car.ms,
                (fs + fd - car.kt * (zu - road(t))) / car.mu,
                yd,
                zd,
                ud,
            ]
        )

    return f
