"""Integration-step rule for the quarter car and the damper.

The hysteretic variable z of Spencer's model is stiff (REFERENCE section 2: explicit RK4
must stay below ~1.3e-4 s).  The kernels use the Rosenbrock-W method ROS2 with z treated
linearly implicitly (:func:`semiactive.models.kernels.ros2_step`), so stability no longer
limits the step through z; accuracy does.  The documented default rule is

    h_max = min(K_Z / lambda_z, K_PRE / omega_pre, K_WHEEL / omega_wheel)

with, at the damper's highest voltage v_max,

* lambda_z = A*alpha/(c0 + c1), the small-amplitude relaxation rate of z [1/s]: it sets
  how fast the hysteresis loop turns round at a velocity reversal;
* omega_pre = sqrt(k_pre/mu), k_pre = alpha*A*c1/(c0 + c1) + k1 the pre-yield stiffness of
  the damper acting on the wheel mass [rad/s] (vehicle only; fastest oscillatory mode,
  integrated explicitly);
* omega_wheel = sqrt((ks + kt)/mu) the wheel-hop frequency [rad/s] (vehicle only);

and K_Z = 0.85, K_PRE = 0.45, K_WHEEL = 0.03 for a smooth car (linear tyre contact, no
stops).  A car with a non-smooth element (unilateral contact: lift-off and landing;
progressive stops) keeps the finer K_Z = 0.5, K_PRE = 0.3, K_WHEEL = 0.02: a fixed step
across a kink of the force loses an order of accuracy, and at 500 us the RMS body
acceleration of the 12 cm, 3 Hz runs with lift-off and stop impacts was 0.2-0.4 % off
(``benchmarks/step_rule.py``).  The damper alone under prescribed motion (no inertia
filters the velocity it sees) uses K_Z = 0.25 and no vehicle terms.  The step is then
shortened so an integer number of steps fills one control period.  For the ``paper-sim``
car with the ``spencer1997`` or ``paper`` damper at 1 kHz this gives 2 steps of 500 us
(4 of 250 us and 3 of 333 us on ``paper-sim-physical``); the tests check the damper force
against ``solve_ivp`` (Radau, rtol 1e-9) to <= 0.2 % for all presets and that halving the
step changes the RMS body acceleration by less than 0.1 %.  Inside a step, the kernel
subdivides wherever z would move too far (:func:`semiactive.models.kernels.n_split`) and
projects z back onto |z| <= z_max (:func:`semiactive.models.kernels.clip_z`).

A user-given step is accepted only while the explicitly integrated mode (the wheel hop;
z, the driver lag and the damper's pre-yield mode are in the integrator's W matrix) stays
well inside the stability region (h*omega_wheel <= 0.5); a larger one is refused with the
largest stable step named in the error.
"""

from __future__ import annotations

import math

from semiactive.base.errors import ConfigError
from semiactive.models.damper import SpencerDamper
from semiactive.models.vehicle import QuarterCar

K_Z = 0.85
K_PRE = 0.45
K_WHEEL = 0.03
# A car with lift-off or stops (kinks in its forces): the finer constants.
K_Z_NONSMOOTH = 0.5
K_PRE_NONSMOOTH = 0.3
K_WHEEL_NONSMOOTH = 0.02
K_Z_BENCH = 0.25  # damper alone, prescribed motion
STABILITY_LIMIT = 0.5  # h*omega above which the explicit part is refused


def fastest_modes(vehicle: QuarterCar | None, damper: SpencerDamper | None) -> dict[str, float]:
    """Rates that bound the step: lambda_z [1/s], omega_pre and omega_wheel [rad/s]."""
    modes: dict[str, float] = {}
    if damper is not None:
        modes["lambda_z"] = damper.relaxation_rate(damper.v_max)
    if vehicle is not None:
        modes["omega_wheel"] = math.sqrt((vehicle.ks + vehicle.kt) / vehicle.mu)
        if damper is not None:
            modes["omega_pre"] = math.sqrt(damper.preyield_stiffness(damper.v_max) / vehicle.mu)
    return modes


def max_default_step(vehicle: QuarterCar | None, damper: SpencerDamper | None) -> float:
    """The accuracy rule h_max of the module docstring [s]."""
    m = fastest_modes(vehicle, damper)
    k_z, k_pre, k_wheel = step_constants(vehicle)
    limits = []
    if "lambda_z" in m:
        limits.append(k_z / m["lambda_z"])
    if "omega_pre" in m:
        limits.append(k_pre / m["omega_pre"])
    if "omega_wheel" in m:
        limits.append(k_wheel / m["omega_wheel"])
    return min(limits) if limits else math.inf


def is_smooth(vehicle: QuarterCar) -> bool:
    """True for a car whose forces have no kinks: linear tyre contact and no stops."""
    return vehicle.contact == "linear" and vehicle.stops == "none"


def step_constants(vehicle: QuarterCar | None) -> tuple[float, float, float]:
    """(K_Z, K_PRE, K_WHEEL) of the rule for ``vehicle`` (None: the damper alone)."""
    if vehicle is None:
        return K_Z_BENCH, K_PRE, K_WHEEL
    if is_smooth(vehicle):
        return K_Z, K_PRE, K_WHEEL
    return K_Z_NONSMOOTH, K_PRE_NONSMOOTH, K_WHEEL_NONSMOOTH


def choose_step(
    period: float,
    vehicle: QuarterCar | None,
    damper: SpencerDamper | None,
    dt: float | None = None,
) -> tuple[float, int]:
    """Integration step and steps per period.

    Parameters
    ----------
    period : float
        Control (or sample) period the step must divide [s].
    vehicle, damper : optional
        Models being integrated (``damper=None`` for the passive car, ``vehicle=None`` for
        the damper alone).
    dt : float, optional
        Requested step [s]; rounded down so that an integer number fills the period.

    Returns
    -------
    h : float
        Integration step [s].
    n_sub : int
        Steps per period.

    Raises
    ------
    ConfigError
        If ``dt`` is not positive, exceeds the period, or would be unstable.
    """
    if dt is None:
        h_max = max_default_step(vehicle, damper)
    else:
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
            raise ConfigError("dt", dt, "> 0 [s]")
        if dt > period * (1 + 1e-9):
            raise ConfigError("dt", dt, f"<= control period {period:g} [s]")
        h_max = dt
        modes = fastest_modes(vehicle, damper)
        # The pre-yield mode is in the integrator's W matrix (L-stable); only the wheel
        # mode is integrated explicitly.
        omegas = [modes[k] for k in ("omega_wheel",) if k in modes]
        if omegas:
            h_stable = STABILITY_LIMIT / max(omegas)
            if dt > h_stable:
                raise ConfigError(
                    "dt", dt, f"<= {h_stable:.3g} [s] (stability of the explicit modes)"
                )
    n_sub = max(1, math.ceil(period / h_max - 1e-9))
    return period / n_sub, n_sub
