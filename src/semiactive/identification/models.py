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

The extended models also fit the exponent n in [1, 4] (A stays fixed: for any n the scaling
z -> s*z, alpha -> alpha/s, A -> s*A, gamma and beta -> s^(1-n)*gamma, s^(1-n)*beta leaves
the force unchanged).  Fitted on ransim_u, the free exponent settles near 1.06 with a lower
loss than n = 2; n is a core parameter, so this part needs no extension.

The core damper model has neither extra term.  The TOML of an extended model keeps them in
an ``[extension]`` table and carries a top-level ``model`` key, which
:meth:`SpencerDamper.from_toml` refuses: a core command fails with a one-line error rather
than silently simulating the Spencer part alone (for ``spencer-ext`` that part means
nothing: its c0 is only physical with the thinning).  :func:`load_model` reads all models,
:func:`simulate_extended` is the forward model of the extended ones.

Bounds are physical: every coefficient positive (log-uniform search), within 1e-3 to 100
times Spencer's 1997 values (SI, REFERENCE section 2) where a term may vanish (c0b, c1b, k0,
gamma, beta) and 0.05 to 20 times otherwise (c0a, c1a, alpha_a, alpha_b); the driver rate
eta within 0.1 to 10 times 190 1/s; k1 in [10, 1e4] N/m; the preload in [-1000, 1000] N;
m_e in [0, 20] kg; v_c in [0.01, 10] m/s; q in [0, 1].
Candidates whose relaxation rate A*alpha(v_max)/(c0 + c1) exceeds :data:`LAMBDA_MAX` are
refused: they would need a step below 12.5 us and describe no damper of this family.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numba
import numpy as np

from semiactive.errors import ConfigError
from semiactive.models.damper import PARAM_NAMES, SpencerDamper
from semiactive.models.kernels import n_split, z_move_limit
from semiactive.models.vehicle import _read_toml

__all__ = [
    "FreeParameter",
    "ModelSpec",
    "MODELS",
    "LAMBDA_MAX",
    "get_model",
    "acceleration",
    "load_model",
    "check_extension",
    "pack_extension",
    "simulate_extended",
    "simulate_extended_kernel",
]

LAMBDA_MAX = 2.0e4
"""Largest admissible relaxation rate A*alpha(v_max)/(c0 + c1) of a candidate [1/s]."""

_NOMINAL = SpencerDamper.preset("spencer1997")
_IDX = {k: i for i, k in enumerate(PARAM_NAMES)}


@dataclass(frozen=True)
class FreeParameter:
    """One identified parameter.

    Parameters
    ----------
    name : str
        Parameter name (a key of :data:`PARAM_NAMES`, or ``preload`` / ``m_e``).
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

_EXT_NAMES = ("m_e", "v_c", "q")
"""Extension parameters, in the order of the packed extension vector ``ep``."""
_EXT_DEFAULT = {"m_e": 0.0, "v_c": 1.0, "q": 0.0}
_EXT_UNITS = {"m_e": "kg", "v_c": "m/s", "q": "-"}
_INERTIA = FreeParameter("m_e", 0.0, 20.0, False, "kg")
_EXPONENT = FreeParameter("n", 1.0, 4.0, False, "-")
_THINNING = (
    FreeParameter("v_c", 0.01, 10.0, True, "m/s"),
    FreeParameter("q", 0.0, 1.0, False, "-"),
)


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
        """Whether the model has terms beyond the core Spencer model."""
        return any(p.name in _EXT_NAMES for p in self.free)

    def bounds(self) -> list[tuple[float, float]]:
        """DE search bounds."""
        return [p.search_bounds for p in self.free]

    def to_search(self, damper: SpencerDamper, ext: dict[str, float] | None = None) -> np.ndarray:
        """Search vector of a damper (and extension values), clipped into the bounds."""
        e = dict(_EXT_DEFAULT, **(ext or {}))
        vals = []
        for p in self.free:
            if p.name == "preload":
                vals.append(p.to_search(damper.preload))
            elif p.name in _EXT_NAMES:
                vals.append(p.to_search(e[p.name]))
            else:
                vals.append(p.to_search(getattr(damper, p.name)))
        return np.array(vals)

    def unpack(self, theta: np.ndarray, v_max: float) -> tuple[np.ndarray, np.ndarray]:
        """Search vectors -> packed core and extension parameters.

        Parameters
        ----------
        theta : ndarray (S, dim)
            Search vectors (one candidate per row).
        v_max : float
            Voltage range of the damper [V].

        Returns
        -------
        P : ndarray (S, 15)
            Packed parameters in :data:`PARAM_NAMES` order (SI).
        E : ndarray (S, 3)
            Extension [m_e kg, v_c m/s, q -] (no-op values 0, 1, 0 where not fitted).
        """
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        S = theta.shape[0]
        vals: dict[str, np.ndarray] = {}
        for j, p in enumerate(self.free):
            col = theta[:, j]
            vals[p.name] = np.exp(col) if p.log else col.copy()
        P = np.empty((S, len(PARAM_NAMES)))
        for k, v in self.fixed.items():
            P[:, _IDX[k]] = v
        P[:, _IDX["v_max"]] = v_max
        for k, v in vals.items():
            if k in _IDX:
                P[:, _IDX[k]] = v
        P[:, _IDX["x0"]] = -vals["preload"] / vals["k1"]
        E = np.empty((S, len(_EXT_NAMES)))
        for j, k in enumerate(_EXT_NAMES):
            E[:, j] = vals.get(k, np.full(S, _EXT_DEFAULT[k]))
        return P, E

    def damper(
        self, theta: np.ndarray, v_max: float, name: str
    ) -> tuple[SpencerDamper, dict[str, Any]]:
        """One search vector -> (core damper, extension dict; ``{}`` for ``spencer``)."""
        P, E = self.unpack(theta, v_max)
        d = SpencerDamper(**dict(zip(PARAM_NAMES, P[0].tolist(), strict=True)), name=name)
        ext: dict[str, Any] = {}
        if self.extended:
            ext = {"model": self.name}
            fitted = {p.name for p in self.free}
            ext.update({k: float(E[0, j]) for j, k in enumerate(_EXT_NAMES) if k in fitted})
        return d, ext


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
}
"""Models offered by ``semiactive identify --model``."""


def pack_extension(ext: dict[str, Any] | None) -> np.ndarray:
    """Extension dict -> packed vector [m_e, v_c, q] (no-op values where absent)."""
    e = dict(_EXT_DEFAULT)
    e.update({k: float(v) for k, v in (ext or {}).items() if k in _EXT_NAMES})
    return np.array([e[k] for k in _EXT_NAMES])


def get_model(name: str) -> ModelSpec:
    """Look a model up by name (case-insensitive)."""
    key = str(name).strip().lower()
    if key not in MODELS:
        raise ConfigError("model", name, "one of " + ", ".join(MODELS))
    return MODELS[key]


def relaxation_rates(P: np.ndarray) -> np.ndarray:
    """A*alpha(v_max)/(c0(v_max) + c1(v_max)) of packed parameter rows [1/s]."""
    P = np.atleast_2d(P)
    vm = P[:, _IDX["v_max"]]
    alpha = P[:, _IDX["alpha_a"]] + P[:, _IDX["alpha_b"]] * vm
    c = P[:, _IDX["c0a"]] + P[:, _IDX["c0b"]] * vm + P[:, _IDX["c1a"]] + P[:, _IDX["c1b"]] * vm
    return P[:, _IDX["A"]] * alpha / c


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


def load_model(spec: str | SpencerDamper) -> tuple[SpencerDamper, dict[str, Any]]:
    """A damper for validation: preset, core TOML, or identified TOML of any model.

    Extended models are written with a top-level ``model`` key and an ``[extension]``
    table: the ``model`` key makes :meth:`SpencerDamper.from_toml` (and so every core
    command) refuse the file instead of silently dropping the extra terms.

    Parameters
    ----------
    spec : str or SpencerDamper
        Preset name, path of a ``.toml`` file, or a damper.

    Returns
    -------
    damper : SpencerDamper
        Core parameters.
    extension : dict
        ``{"model": ..., "m_e": ..., "v_c": ..., "q": ...}`` from an ``[extension]`` table,
        or ``{}``.
    """
    if isinstance(spec, SpencerDamper) or not str(spec).lower().endswith(".toml"):
        return SpencerDamper.resolve(spec), {}
    data = _read_toml(Path(spec), "damper")
    ext = data.get("extension", {})
    if "model" not in data and not ext:
        return SpencerDamper.from_toml(spec), {}
    model = data.get("model", ext.get("model") if isinstance(ext, dict) else None)
    if not isinstance(ext, dict) or not ext:
        raise ConfigError("extension", str(spec), f"an [extension] table for model {model}")
    table = {k: v for k, v in data.items() if not isinstance(v, dict) and k != "model"}
    ext = check_extension({**ext, "model": model})
    return SpencerDamper.from_dict(table, source=str(spec)), ext


def check_extension(ext: dict[str, Any]) -> dict[str, Any]:
    """Validate an ``[extension]`` table; returns a clean copy (``{}`` if empty)."""
    if not ext:
        return {}
    model = str(ext.get("model", ""))
    if model not in MODELS or model == "spencer":
        names = ", ".join(k for k in MODELS if k != "spencer")
        raise ConfigError("extension.model", model, names)
    out: dict[str, Any] = {"model": model}
    limits = {"m_e": (0.0, math.inf), "v_c": (1e-12, math.inf), "q": (0.0, 1.0)}
    for k in _EXT_NAMES:
        v = ext.get(k, _EXT_DEFAULT[k])
        lo, hi = limits[k]
        ok = isinstance(v, int | float) and not isinstance(v, bool) and lo <= v <= hi
        if not ok or not math.isfinite(v):
            raise ConfigError(f"extension.{k}", v, f"[{lo:g}, {hi:g}] [{_EXT_UNITS[k]}]")
        out[k] = float(v)
    unknown = sorted(set(ext) - {"model", *_EXT_NAMES})
    if unknown:
        raise ConfigError(f"extension.{unknown[0]}", ext[unknown[0]], "model, m_e, v_c, q")
    return out


# -- forward model of the extended models --------------------------------------------------
_G_ROS2 = 1.0 + 1.0 / math.sqrt(2.0)


@numba.njit(cache=True, inline="always")
def ext_rates(x, xd, y, z, u, v, dp, ep):
    """Spencer rates with the shear-thinned c0 of ``spencer-ext``.

    Parameters
    ----------
    x, xd : float
        Piston displacement [m] and velocity [m/s].
    y, z, u : float
        Internal displacement [m], hysteretic variable [m], effective voltage [V].
    v : float
        Commanded voltage [V].
    dp, ep : ndarray
        Packed core parameters and extension [m_e, v_c, q].

    Returns
    -------
    yd, zd, ud : float
        Rates [m/s], [m/s], [V/s].
    c1yd : float
        c1*y' [N].
    jzz : float
        d z'/d z including the coupling through y' [1/s].
    """
    th = 1.0 if ep[2] == 0.0 else (1.0 + abs(xd) / ep[1]) ** (-ep[2])
    alpha = dp[7] + dp[8] * u
    c0 = (dp[0] + dp[1] * u) * th
    c1 = dp[3] + dp[4] * u
    inv = 1.0 / (c0 + c1)
    yd = (alpha * z + c0 * xd + dp[2] * (x - y)) * inv
    w = xd - yd
    gamma, beta, amp, n = dp[9], dp[10], dp[11], dp[12]
    az = abs(z)
    if n == 2.0:
        zn1 = az
    else:
        zn1 = az ** (n - 1.0)
    zn = zn1 * az
    zd = -gamma * abs(w) * z * zn1 - beta * w * zn + amp * w
    ud = -dp[13] * (u - v)
    sz = 1.0 if z >= 0.0 else -1.0
    sw = 1.0 if w >= 0.0 else -1.0
    direct = -n * zn1 * (gamma * abs(w) + beta * w * sz)
    dzd_dw = -gamma * sw * z * zn1 - beta * zn + amp
    return yd, zd, ud, c1 * yd, direct - dzd_dw * alpha * inv


@numba.njit(cache=True)
def _ext_ros2(st, x1, xd1, v, h, dp, ep, yd, zd, ud, jzz):
    # ROS2 with the diagonal W of semiactive.models.kernels (z and u implicit).
    y, z, u = st[0], st[1], st[2]
    if jzz > 0.0:
        jzz = 0.0
    wz = 1.0 / (1.0 - _G_ROS2 * h * jzz)
    wu = 1.0 / (1.0 + _G_ROS2 * h * dp[13])
    a1 = yd
    b1 = zd * wz
    c1_ = ud * wu
    yd2, zd2, ud2, _, _ = ext_rates(x1, xd1, y + h * a1, z + h * b1, u + h * c1_, v, dp, ep)
    st[0] = y + h * (1.5 * a1 + 0.5 * (yd2 - 2.0 * a1))
    st[1] = z + h * (1.5 * b1 + 0.5 * (zd2 - 2.0 * b1) * wz)
    st[2] = u + h * (1.5 * c1_ + 0.5 * (ud2 - 2.0 * c1_) * wu)


@numba.njit(cache=True)
def ext_step(st, x0_, xd0, x1, xd1, v, h, dp, ep, dz_lim):
    """One ROS2 step of the extended damper, split like the core's damper step."""
    yd, zd, ud, _, jzz = ext_rates(x0_, xd0, st[0], st[1], st[2], v, dp, ep)
    m = n_split(h, jzz, zd, dz_lim)
    if m == 1:
        _ext_ros2(st, x1, xd1, v, h, dp, ep, yd, zd, ud, jzz)
        return 1
    hs = h / m
    for q in range(m):
        a = q / m
        b = (q + 1) / m
        xa = x0_ + a * (x1 - x0_)
        va = xd0 + a * (xd1 - xd0)
        yd, zd, ud, _, jq = ext_rates(xa, va, st[0], st[1], st[2], v, dp, ep)
        _ext_ros2(st, x0_ + b * (x1 - x0_), xd0 + b * (xd1 - xd0), v, hs, dp, ep, yd, zd, ud, jq)
    return m


@numba.njit(cache=True)
def simulate_extended_kernel(x, xd, xdd, v, n_sub, h, dp, ep, st, force):
    """Drive the extended damper with sampled motion (as ``simulate_damper_kernel``).

    Parameters
    ----------
    x, xd, xdd, v : ndarray (m,)
        Displacement [m], velocity [m/s], acceleration [m/s^2], command voltage [V].
    n_sub : int
        Integration steps per sample interval.
    h : float
        Integration step [s].
    dp, ep : ndarray
        Packed core parameters and extension [m_e, v_c, q].
    st : ndarray (3,)
        Initial [y, z, u], advanced in place.
    force : ndarray (m,)
        Output force c1*y' + k1*(x - x0) + m_e*x'' [N].

    Returns
    -------
    int
        Index of the first sample with a non-finite state, or -1.
    """
    m = x.shape[0]
    dz_lim = z_move_limit(dp)
    for i in range(m):
        _, _, _, c1yd, _ = ext_rates(x[i], xd[i], st[0], st[1], st[2], st[2], dp, ep)
        force[i] = c1yd + dp[5] * (x[i] - dp[6]) + ep[0] * xdd[i]
        if not (np.isfinite(force[i]) and np.isfinite(st[1])):
            return i
        if i == m - 1:
            break
        for k in range(n_sub):
            a = k / n_sub
            b = (k + 1) / n_sub
            xa = x[i] + a * (x[i + 1] - x[i])
            xb = x[i] + b * (x[i + 1] - x[i])
            va = xd[i] + a * (xd[i + 1] - xd[i])
            vb = xd[i] + b * (xd[i + 1] - xd[i])
            ext_step(st, xa, va, xb, vb, v[i], h, dp, ep, dz_lim)
    return -1


def simulate_extended(
    damper: SpencerDamper,
    extension: dict[str, Any],
    t: np.ndarray,
    x: np.ndarray,
    xd: np.ndarray,
    voltage: np.ndarray,
) -> np.ndarray:
    """Force of an extended damper model driven by sampled motion.

    Same conventions as :func:`semiactive.simulation.damper_bench.simulate_damper`
    (initial state y = x(0), z = 0, u = 0; default step rule of the core damper;
    voltage held over each sample), plus m_e*x'' with x'' the central difference of ``xd``.

    Parameters
    ----------
    damper : SpencerDamper
        Core parameters.
    extension : dict
        ``m_e`` [kg], ``v_c`` [m/s], ``q`` [-] (see :func:`check_extension`).
    t : ndarray (m,)
        Uniform sample times [s].
    x, xd : ndarray (m,)
        Displacement [m] and velocity [m/s].
    voltage : ndarray (m,)
        Command voltage within [0, v_max] [V].

    Returns
    -------
    ndarray (m,)
        Force [N].
    """
    from semiactive.errors import SimulationDiverged
    from semiactive.simulation.integrators import max_default_step

    t = np.asarray(t, dtype=float)
    ts = float(np.mean(np.diff(t)))
    ext = check_extension({**extension, "model": "spencer-ext"})
    ep = pack_extension(ext)
    n_sub = max(1, math.ceil(ts / max_default_step(None, damper) - 1e-9))
    xd = np.ascontiguousarray(xd, dtype=float)
    st = np.array([float(x[0]), 0.0, 0.0])
    force = np.empty(t.size)
    bad = simulate_extended_kernel(
        np.ascontiguousarray(x, dtype=float), xd, acceleration(xd, ts),
        np.ascontiguousarray(voltage, dtype=float), n_sub, ts / n_sub, damper.packed(), ep,
        st, force,
    )  # fmt: skip
    if bad >= 0:
        raise SimulationDiverged(float(t[bad]), {"y": st[0], "z": st[1], "u": st[2]})
    return force
