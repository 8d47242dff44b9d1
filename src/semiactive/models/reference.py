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
    """Return (y', z', u', F) of Spencer's model; F = c1 y' + k1 (x - x0) [N].

    The shear thinning of c0 (q > 0) and the voltage-dependent hysteresis shape
    (gamma_b, beta_b, A_b) are included; the fluid inertia m_e*x'' is not (it
    needs the acceleration: :func:`vehicle_ode` adds it through the mass matrix).
    """
    alpha = d.alpha_a + d.alpha_b * u
    c0 = (d.c0a + d.c0b * u) * (1.0 + abs(xd) / d.v_c) ** (-d.q)
    c1 = d.c1a + d.c1b * u
    yd = (alpha * z + c0 * xd + d.k0 * (x - y)) / (c0 + c1)
    w = xd - yd
    gamma, beta, amp = d.gamma + d.gamma_b * u, d.beta + d.beta_b * u, d.A + d.A_b * u
    zd = -gamma * abs(w) * z * abs(z) ** (d.n - 1) - beta * w * abs(z) ** d.n + amp * w
    rate = d.eta_down if (v < u and d.eta_down > 0) else d.eta
    ud = -rate * (u - v)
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


def stop_force_reference(car: QuarterCar, x: float) -> float:
    """Force of the progressive stops at travel ``x`` [m], acting like the spring [N]."""
    if car.stops != "progressive" or abs(x) <= car.stroke:
        return 0.0
    k, k3 = car.stop_stiffness
    e = abs(x) - car.stroke
    return float(np.sign(x)) * (k * e + k3 * e**3)


def tyre_force_reference(car: QuarterCar, zu: float, zr: float) -> float:
    """Dynamic tyre force on the wheel (deviation from the static load) [N]."""
    total = car.static_tyre_load - car.kt * (zu - zr)
    if car.contact == "unilateral" and total < 0.0:
        total = 0.0
    return total - car.static_tyre_load


def vehicle_ode(
    car: QuarterCar,
    damper: SpencerDamper | None,
    road: Callable[[float], float],
    voltage: Callable[[float], float],
    parallel_damping: float = 0.0,
) -> Callable[[float, np.ndarray], np.ndarray]:
    """ODE f(t, [zs, zu, vs, vu, y, z, u]) of the quarter car (deviation coordinates).

    ``damper=None`` gives the passive car with damping ``car.cs``.  The car's contact and
    stop options are applied; the fluid inertia m_e of the damper enters through the 2x2
    mass matrix, solved here with ``numpy.linalg.solve``.
    """

    def f(t: float, s: np.ndarray) -> np.ndarray:
        zs, zu, vs, vu, y, z, u = s
        x, xd = zs - zu, vs - vu
        me = 0.0
        if damper is None:
            fd = car.cs * xd
            yd = zd = ud = 0.0
        else:
            yd, zd, ud, fd = spencer_rhs_reference(damper, x, xd, y, z, u, voltage(t))
            fd += damper.k1 * damper.x0 + parallel_damping * xd  # preload balanced at rest
            me = damper.m_e
        fs = car.ks * x + stop_force_reference(car, x)
        ft = tyre_force_reference(car, zu, road(t))
        # [ms + me, -me; -me, mu + me] [as, au] = [-fs - fd, fs + fd + ft]
        mass = np.array([[car.ms + me, -me], [-me, car.mu + me]])
        acc = np.linalg.solve(mass, np.array([-fs - fd, fs + fd + ft]))
        return np.array([vs, vu, acc[0], acc[1], yd, zd, ud])

    return f


def vehicle_events(car: QuarterCar, road: Callable[[float], float]) -> list[Callable]:
    """Event functions of the switching surfaces (contact, stops) for ``solve_ivp``.

    Each is zero where a piecewise definition switches: the tyre load reaching zero, the
    travel reaching +-stroke.  Integrating from event to event keeps the right-hand side
    smooth on every piece, as the tight-tolerance references need.
    """
    events: list[Callable] = []
    if car.contact == "unilateral":

        def lift(t: float, s: np.ndarray) -> float:
            return car.static_tyre_load - car.kt * (s[1] - road(t))

        events.append(lift)
    if car.stops == "progressive":

        def bump(t: float, s: np.ndarray) -> float:
            return (s[0] - s[1]) - car.stroke

        def rebound(t: float, s: np.ndarray) -> float:
            return (s[0] - s[1]) + car.stroke

        events += [bump, rebound]
    return events
