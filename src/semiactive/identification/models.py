"""Identifiable damper models: free parameters, bounds and the mapping to the core model.

``spencer``
    Spencer's modified Bouc-Wen model (:mod:`semiactive.models.damper`), 12 free parameters.
    Two reductions make it identifiable:

    * A is fixed at Spencer's 301.  For n = 2 the model is invariant under
      z -> s*z, alpha -> alpha/s, A -> s*A, gamma -> gamma/s, beta -> beta/s (the force and
      the relaxation rate A*alpha/(c0 + c1) are unchanged), so one of (A, alpha, gamma,
      beta) is redundant; fitting all four lets the optimiser drift along that valley;
    * k1 and x0 enter only as k1*x - k1*x0 and the measured displacement has an arbitrary
      zero, so the preload F0 = -k1*x0 [N] is fitted instead of x0 (x0 = -F0/k1).

    n is fixed at 2 (Spencer 1997).

``spencer-inertia``
    Spencer plus a fluid-inertia (inertance) force m_e*x'' in parallel, the extension of
    Yang, Spencer, Carlson & Sain, "Large-scale MR fluid dampers: modeling and dynamic
    performance considerations", Eng. Struct. 24(3), 2002, doi:10.1016/S0141-0296(01)00092-X.
    The MR fluid pushed through the annular gap is accelerated far faster than the piston,
    so the force leads Spencer's prediction at high frequency.  x'' is the central
    difference of the measured velocity.

``spencer-ext``
    Spencer plus fluid inertia plus shear thinning (the other effect of Yang et al. 2002):
    the post-yield viscous coefficient falls with the piston speed,
    ``c0 = (c0a + c0b*u) * (1 + |x'|/v_c)^(-q)``, v_c [m/s] and q [-] identified.  The fit
    record shows the thinning directly: at 2.25 V the median force rises by 2360 N s/m
    between 0.05 and 0.15 m/s but by only 1040 N s/m between 0.15 and 0.3 m/s.

``spencer-vh``
    spencer-ext plus a voltage-dependent hysteresis shape: gamma, beta and A of the Bouc-Wen
    element linear in the effective voltage u, ``X(u) = X + X_b*u`` (core parameters
    ``gamma_b``, ``beta_b``, ``A_b``; 0 = Spencer's).  The field does not only raise the
    yield force (alpha_b): it changes the pre-yield stiffness (A*alpha) and how sharply the
    fluid yields (gamma, beta), as the voltage-dependent Bouc-Wen models of the literature
    let A, gamma and beta vary with the current.  They are searched as the ratios
    ``X(v_max)/X(0)`` (log-uniform, gamma and beta in [0.01, 100], A in [0.1, 10]), which
    keeps every X positive at every voltage.  A stays fixed at u = 0 only: the scaling
    invariance below multiplies A and A_b alike, so the ratio is identifiable.

The extended models also fit the exponent n in [1, 4] (A stays fixed: for any n the scaling
z -> s*z, alpha -> alpha/s, A -> s*A, gamma and beta -> s^(1-n)*gamma, s^(1-n)*beta leaves
the force unchanged).  Fitted on ransim_u, the free exponent settles near 1.06 with a lower
loss than n = 2; n is a core parameter, so this part needs no extension.

The extensions are parameters of the core damper (:class:`SpencerDamper` ``m_e``, ``v_c``,
``q``; no-op defaults reduce it to Spencer's model), so every model here is simulated by the
one compiled kernel of the simulation, the damper bench and the validation
(:func:`semiactive.models.kernels.simulate_damper_kernel`), and an identified TOML is a
damper every command accepts.

Sensor delay: the measured force of the Dyke records leads every model by about one
sample, the signature of a lag of the motion channel behind the force channel.  The fit
can identify this lag (``sensor_delay`` [s], in [0, 1.5 ms], ``FitSettings.fit_delay``); the
model is then driven by the motion read ``sensor_delay`` later (linear interpolation,
:func:`semiactive.models.kernels.advance_inputs`).  It belongs to the record, not to the
damper: a simulation never applies it; validation against a record applies it.

Bounds are physical: every coefficient positive (log-uniform search), within 1e-3 to 100
times Spencer's 1997 values (SI, REFERENCE section 2) where a term may vanish (c0b, c1b, k0,
gamma, beta) and 0.05 to 20 times otherwise (c0a, c1a, alpha_a, alpha_b); the driver rate
eta within 0.1 to 10 times 190 1/s; k1 in [10, 1e4] N/m; the preload in [-1000, 1000] N;
m_e in [0, 20] kg; v_c in [0.01, 10] m/s; q in [0, 1]; the exponent n in [1, 4].
Candidates whose relaxation rate A*alpha(v_max)/(c0 + c1) exceeds :data:`LAMBDA_MAX` are
refused: they would need a step below 12.5 us and describe no damper of this family.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from semiactive.base.errors import ConfigError
from semiactive.models.damper import PARAM_NAMES, DamperVh, SpencerDamper

__all__ = [
    "FreeParameter",
    "ModelSpec",
    "MODELS",
    "DEFAULT_MODEL",
    "LAMBDA_MAX",
    "DELAY",
    "get_model",
    "acceleration",
    "load_model",
    "relaxation_rates",
]

LAMBDA_MAX = 2.0e4
"""Largest admissible relaxation rate A*alpha(v_max)/(c0 + c1) of a candidate [1/s]."""

_NOMINAL = SpencerDamper.preset("spencer1997")
_IDX = {k: getattr(DamperVh, k) for k in PARAM_NAMES}


@dataclass(frozen=True)
class FreeParameter:
    """One identified parameter.

    Parameters
    ----------
    name : str
        Parameter name (a key of :data:`PARAM_NAMES`, or ``preload`` / ``sensor_delay``).
    lo, hi : float
        Bounds in physical units.
    log : bool
        Search log-uniformly (requires lo > 0).
    unit : str
        Unit, for reports.
    """

    name: str
    lo: float
    hi: float
    log: bool
    unit: str

    def to_search(self, value: float) -> float:
        """Physical value -> DE search coordinate (clipped into the bounds)."""
        v = min(max(value, self.lo), self.hi)
        return math.log(v) if self.log else v

    @property
    def search_bounds(self) -> tuple[float, float]:
        """Bounds of the DE search coordinate."""
        if self.log:
            return math.log(self.lo), math.log(self.hi)
        return self.lo, self.hi


def _rel(name: str, lo: float, hi: float) -> FreeParameter:
    nominal = getattr(_NOMINAL, name)
    return FreeParameter(name, lo * nominal, hi * nominal, True, SpencerDamper.UNITS[name])


_SPENCER_FREE: tuple[FreeParameter, ...] = (
    _rel("c0a", 0.05, 20.0),
    _rel("c0b", 1e-3, 100.0),
    _rel("k0", 1e-3, 100.0),
    _rel("c1a", 0.05, 20.0),
    _rel("c1b", 1e-3, 100.0),
    FreeParameter("k1", 10.0, 1.0e4, True, "N/m"),
    FreeParameter("preload", -1000.0, 1000.0, False, "N"),
    _rel("alpha_a", 0.05, 20.0),
    _rel("alpha_b", 0.05, 20.0),
    _rel("gamma", 1e-3, 100.0),
    _rel("beta", 1e-3, 100.0),
    _rel("eta", 0.1, 10.0),
)

_INERTIA = FreeParameter("m_e", 0.0, 20.0, False, "kg")
_EXPONENT = FreeParameter("n", 1.0, 4.0, False, "-")
_THINNING = (
    FreeParameter("v_c", 0.01, 10.0, True, "m/s"),
    FreeParameter("q", 0.0, 1.0, False, "-"),
)
_DRIVER_DOWN = FreeParameter("eta_down", 19.0, 1900.0, True, "1/s")
# Voltage-dependent hysteresis shape, searched as the ratios X(v_max)/X(0) of X = gamma, beta,
# A (log-uniform; positive at every voltage by construction):
# X_b = X*(ratio - 1)/v_max.
_SHAPE = (
    FreeParameter("gamma_ratio", 1e-2, 1e2, True, "-"),
    FreeParameter("beta_ratio", 1e-2, 1e2, True, "-"),
    FreeParameter("A_ratio", 0.1, 10.0, True, "-"),
)
_RATIO_OF = {"gamma_ratio": ("gamma", "gamma_b"), "beta_ratio": ("beta", "beta_b"),
             "A_ratio": ("A", "A_b")}  # fmt: skip
DELAY = FreeParameter("sensor_delay", 0.0, 1.5e-3, False, "s")
"""The record's motion-behind-force lag, fitted with every model when ``fit_delay``."""


@dataclass(frozen=True)
class ModelSpec:
    """An identifiable model: its free parameters and fixed core values.

    Parameters
    ----------
    name : str
        Model name used by ``--model``.
    free : tuple of FreeParameter
        Identified parameters, in search-vector order.
    fixed : dict
        Core parameters held fixed (SI).
    description : str
        One line for help texts.
    """

    name: str
    free: tuple[FreeParameter, ...]
    fixed: dict[str, float]
    description: str

    @property
    def dim(self) -> int:
        """Number of free parameters [-]."""
        return len(self.free)

    @property
    def extended(self) -> bool:
        """Whether the model has terms beyond Spencer's 1997 model."""
        return any(p.name in ("m_e", "v_c", "q", "eta_down", *_RATIO_OF) for p in self.free)

    def with_delay(self) -> ModelSpec:
        """The same model with the record's :data:`DELAY` as one more free parameter."""
        if any(p.name == DELAY.name for p in self.free):
            return self
        return ModelSpec(self.name, (*self.free, DELAY), self.fixed, self.description)

    def bounds(self) -> list[tuple[float, float]]:
        """DE search bounds."""
        return [p.search_bounds for p in self.free]

    def to_search(self, damper: SpencerDamper) -> np.ndarray:
        """Search vector of a damper, clipped into the bounds."""
        vals = []
        for p in self.free:
            if p.name == "preload":
                vals.append(p.to_search(damper.preload))
            elif p.name in _RATIO_OF:
                base, slope = _RATIO_OF[p.name]
                b0 = getattr(damper, base)
                vals.append(p.to_search(1.0 + getattr(damper, slope) * damper.v_max / b0))
            else:
                vals.append(p.to_search(getattr(damper, p.name)))
        return np.array(vals)

    def unpack(self, theta: np.ndarray, v_max: float) -> tuple[np.ndarray, np.ndarray]:
        """Search vectors -> packed damper parameters and sensor delays.

        Parameters
        ----------
        theta : ndarray (S, dim)
            Search vectors (one candidate per row).
        v_max : float
            Voltage range of the damper [V].

        Returns
        -------
        P : ndarray (S, DamperVh.size)
            Packed parameters in the :data:`~semiactive.models.damper.DamperVh` layout
            (SI; the slopes gamma_b, beta_b, A_b zero unless the model fits them).
        delay : ndarray (S,)
            Sensor delay [s] (0 where not fitted).
        """
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        S = theta.shape[0]
        vals: dict[str, np.ndarray] = {}
        for j, p in enumerate(self.free):
            col = theta[:, j]
            vals[p.name] = np.exp(col) if p.log else col.copy()
        P = np.empty((S, DamperVh.size))
        base = np.pad(_NOMINAL.packed(), (0, DamperVh.size - _NOMINAL.packed().size))
        P[:] = base
        for k, v in {"m_e": 0.0, "v_c": 1.0, "q": 0.0, "eta_down": 0.0, "gamma_b": 0.0,
                     "beta_b": 0.0, "A_b": 0.0}.items():  # fmt: skip
            P[:, _IDX[k]] = v
        for k, v in self.fixed.items():
            P[:, _IDX[k]] = v
        P[:, _IDX["v_max"]] = v_max
        for k, v in vals.items():
            if k in _IDX:
                P[:, _IDX[k]] = v
        P[:, _IDX["x0"]] = -vals["preload"] / vals["k1"]
        for k, (base_name, slope) in _RATIO_OF.items():
            if k in vals:
                P[:, _IDX[slope]] = P[:, _IDX[base_name]] * (vals[k] - 1.0) / v_max
        delay = vals.get(DELAY.name, np.zeros(S))
        return P, delay

    def damper(self, theta: np.ndarray, v_max: float, name: str) -> SpencerDamper:
        """One search vector -> the damper (with its ``sensor_delay``)."""
        P, delay = self.unpack(theta, v_max)
        return SpencerDamper(
            **dict(zip(PARAM_NAMES, P[0].tolist(), strict=True)),
            sensor_delay=float(delay[0]),
            name=name,
        )


MODELS: dict[str, ModelSpec] = {
    "spencer": ModelSpec(
        "spencer",
        _SPENCER_FREE,
        {"A": _NOMINAL.A, "n": 2.0},
        "Spencer's modified Bouc-Wen model (A fixed at 301, n = 2, preload fitted)",
    ),
    "spencer-inertia": ModelSpec(
        "spencer-inertia",
        (*_SPENCER_FREE, _INERTIA, _EXPONENT),
        {"A": _NOMINAL.A},
        "Spencer plus fluid inertia m_e*x'' (Yang et al. 2002), exponent n fitted",
    ),
    "spencer-ext": ModelSpec(
        "spencer-ext",
        (*_SPENCER_FREE, _INERTIA, *_THINNING, _EXPONENT),
        {"A": _NOMINAL.A},
        "Spencer plus fluid inertia, shear thinning c0*(1 + |x'|/v_c)^-q and fitted n",
    ),
    "spencer-vh": ModelSpec(
        "spencer-vh",
        (*_SPENCER_FREE, _INERTIA, *_THINNING, _EXPONENT, *_SHAPE),
        {"A": _NOMINAL.A},
        "spencer-ext plus a voltage-dependent hysteresis shape gamma(u), beta(u), A(u)",
    ),
    "spencer-ext2": ModelSpec(
        "spencer-ext2",
        (*_SPENCER_FREE, _INERTIA, *_THINNING, _EXPONENT, _DRIVER_DOWN),
        {"A": _NOMINAL.A},
        "spencer-ext plus a driver that falls at its own rate eta_down",
    ),
}
"""Models offered by ``semiactive identify --model``; all run in every command."""

DEFAULT_MODEL = "spencer-vh"
"""Default of ``identify --model``: the best held-out model (see the damper-models guide)."""


def get_model(name: str) -> ModelSpec:
    """Look a model up by name (case-insensitive)."""
    key = str(name).strip().lower()
    if key not in MODELS:
        raise ConfigError("model", name, "one of " + ", ".join(MODELS))
    return MODELS[key]


def relaxation_rates(P: np.ndarray) -> np.ndarray:
    """Largest of A(u)*alpha(u)/(c0(u) + c1(u)) at u = 0 and v_max of packed rows [1/s].

    Without voltage-dependent A (A_b = 0) the rate at v_max.
    """
    P = np.atleast_2d(P)
    out = None
    for vm in (P[:, _IDX["v_max"]], 0.0):
        alpha = P[:, _IDX["alpha_a"]] + P[:, _IDX["alpha_b"]] * vm
        c = P[:, _IDX["c0a"]] + P[:, _IDX["c0b"]] * vm + P[:, _IDX["c1a"]] + P[:, _IDX["c1b"]] * vm
        rate = (P[:, _IDX["A"]] + P[:, _IDX["A_b"]] * vm) * alpha / c
        out = rate if out is None else np.where(P[:, _IDX["A_b"]] != 0.0, np.fmax(out, rate), out)
    return out


def acceleration(velocity: np.ndarray, dt: float) -> np.ndarray:
    """Piston acceleration by central differences of the velocity [m/s^2].

    Parameters
    ----------
    velocity : ndarray (m,)
        Velocity [m/s].
    dt : float
        Sample interval [s].
    """
    return np.gradient(np.asarray(velocity, dtype=float), dt)


def load_model(spec: str | SpencerDamper) -> SpencerDamper:
    """A damper for validation: preset, damper object or TOML of any identified model.

    Kept for callers of the former two-part (core + extension) representation; every model
    is now a :class:`SpencerDamper` (:meth:`SpencerDamper.from_toml` reads the older
    ``[extension]`` tables too).
    """
    return SpencerDamper.resolve(spec)
