"""Identification of MR damper parameters from a measured record.

The measured displacement, velocity and voltage drive the forward model
(:func:`semiactive.models.kernels.simulate_damper_kernel`, the kernel behind
:func:`semiactive.simulation.damper_bench.simulate_damper`, with the same initial state and
the same step rule), and :func:`scipy.optimize.differential_evolution` minimises the
force error over physically bounded parameters (:mod:`semiactive.identification.models`).
The whole DE population is evaluated in one call of a compiled kernel, in parallel over
candidates (``numba.prange``; ``jobs`` threads).

Loss: a scaled soft-L1 (pseudo-Huber) ``2 c^2 (sqrt(1 + (r/c)^2) - 1)`` of the force residual
r, which equals r^2 for ``|r| << c`` and grows only linearly beyond.  The fit record ransim_u ends
with a 0.4 s fault (the actuator jerks to 0.95 m/s while the force channel saturates) whose
unsaturated samples still carry about 80 % of the squared error of a least-squares fit.
Checked inside ransim_u only: fitted on 10-20 s (with the fault) and scored on 0-10 s, the
Spencer model reached NRMSE 0.136 with this loss (c = 0.13 std(F), about 100 N) against
0.141 with least squares.  ``loss="mse"`` is available.

Stopping: DE ends after ``maxiter`` generations, on its own convergence test (``tol``) or
when 85 % of the wall-clock ``budget`` is spent; an L-BFGS-B polish (forward differences
evaluated as one batch) then refines the optimum within the rest of the budget.  Fits that
stop on maxiter or tol are reproducible for a seed; a budget stop depends on the machine
and is reported as such (``stopped_by``).

Bad candidates: a relaxation rate above :data:`~semiactive.identification.models.LAMBDA_MAX`
or a diverging simulation scores a huge finite loss, so DE ranks it last.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numba
import numpy as np
from scipy.optimize import differential_evolution, minimize

from semiactive.errors import ConfigError, SemiactiveError
from semiactive.identification.data import DamperRecord
from semiactive.identification.models import (
    LAMBDA_MAX,
    ModelSpec,
    acceleration,
    get_model,
    relaxation_rates,
    simulate_extended,
    simulate_extended_kernel,
)
from semiactive.models.damper import PARAM_NAMES, SpencerDamper
from semiactive.models.kernels import simulate_damper_kernel
from semiactive.simulation.integrators import max_default_step

__all__ = [
    "FitSettings",
    "FitProblem",
    "FitResult",
    "FitProgress",
    "identify",
    "batch_loss",
    "batch_loss_plain",
    "n_substeps",
]

LOSSES = ("soft_l1", "mse")
# Loss value of a refused or diverging candidate (finite: DE ranks it last).
_BAD = 1.0e30


@dataclass(frozen=True)
class FitSettings:
    """Settings of :func:`identify`.

    Parameters
    ----------
    model : str
        ``spencer``, ``spencer-inertia`` or ``spencer-ext``
        (see :mod:`semiactive.identification.models`).
    seed : int
        Seed of differential evolution.
    budget : float
        Wall-clock limit of the DE search [s].
    maxiter : int
        Most DE generations [-].
    popsize : int
        Population size per free parameter (scipy's ``popsize``) [-].
    tol : float
        Relative convergence tolerance of DE [-].
    mutation : tuple of float
        Dithered scale factor range F [-].
    recombination : float
        Crossover rate CR [-].
    loss : str
        ``soft_l1`` (robust, default) or ``mse``.
    loss_scale : float
        Soft-L1 scale as a fraction of the standard deviation of the measured force [-].
    jobs : int or None
        Threads of the batch kernel (default: all numba threads).
    t_start, t_end : float or None
        Fit window [s] (default: the whole record).
    polish_iter : int
        Most L-BFGS-B iterations of the local polish after DE (0: no polish) [-].
    """

    model: str = "spencer"
    seed: int = 0
    budget: float = 240.0
    maxiter: int = 250
    popsize: int = 8
    tol: float = 1e-4
    mutation: tuple[float, float] = (0.5, 1.0)
    recombination: float = 0.9
    loss: str = "soft_l1"
    loss_scale: float = 0.13
    jobs: int | None = None
    t_start: float | None = None
    t_end: float | None = None
    polish_iter: int = 60

    def __post_init__(self) -> None:
        get_model(self.model)
        if not (math.isfinite(self.budget) and self.budget > 0):
            raise ConfigError("budget", self.budget, "> 0 [s]")
        if isinstance(self.maxiter, bool) or not (
            isinstance(self.maxiter, int) and self.maxiter >= 1
        ):
            raise ConfigError("maxiter", self.maxiter, "an integer >= 1")
        if isinstance(self.popsize, bool) or not (
            isinstance(self.popsize, int) and self.popsize >= 2
        ):
            raise ConfigError("popsize", self.popsize, "an integer >= 2")
        if not (math.isfinite(self.tol) and self.tol >= 0):
            raise ConfigError("tol", self.tol, ">= 0 [-]")
        lo, hi = self.mutation
        if not (0 <= lo <= hi < 2):
            raise ConfigError("mutation", self.mutation, "0 <= F_lo <= F_hi < 2 [-]")
        if not (0 <= self.recombination <= 1):
            raise ConfigError("recombination", self.recombination, "[0, 1] [-]")
        if self.loss not in LOSSES:
            raise ConfigError("loss", self.loss, " or ".join(LOSSES))
        if not (math.isfinite(self.loss_scale) and self.loss_scale > 0):
            raise ConfigError("loss_scale", self.loss_scale, "> 0 [-] (fraction of std(F))")
        if self.jobs is not None and (
            isinstance(self.jobs, bool) or not isinstance(self.jobs, int) or self.jobs < 1
        ):
            raise ConfigError("jobs", self.jobs, "an integer >= 1")
        if isinstance(self.polish_iter, bool) or not (
            isinstance(self.polish_iter, int) and self.polish_iter >= 0
        ):
            raise ConfigError("polish_iter", self.polish_iter, "an integer >= 0")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError("seed", self.seed, "an integer >= 0")

    def to_dict(self) -> dict[str, Any]:
        """Settings as plain values (for metadata)."""
        d = asdict(self)
        d["mutation"] = list(self.mutation)
        return d


@dataclass(frozen=True)
class FitProgress:
    """One DE generation, passed to the progress callback.

    Parameters
    ----------
    generation : int
        Generations completed [-].
    maxiter : int
        Generation limit [-].
    best_nrmse : float
        Best loss so far as an equivalent NRMSE, sqrt(loss/N)/std(F) [-].
    elapsed : float
        Wall time of the search so far [s].
    budget : float
        Wall-clock limit [s].
    evaluations : int
        Forward simulations so far [-].
    """

    generation: int
    maxiter: int
    best_nrmse: float
    elapsed: float
    budget: float
    evaluations: int


def n_substeps(P: np.ndarray, sample_interval: float) -> np.ndarray:
    """Integration steps per sample of :func:`simulate_damper` at its default step rule.

    Calls :func:`semiactive.simulation.integrators.max_default_step` for each packed row
    and rounds as ``simulate_damper`` does, so a candidate is scored exactly as an
    independent simulation of it will run.

    Parameters
    ----------
    P : ndarray (S, 15)
        Packed parameters.
    sample_interval : float
        Sample interval [s].
    """
    P = np.atleast_2d(P)
    out = np.empty(P.shape[0], dtype=np.int64)
    for s, row in enumerate(P):
        d = SpencerDamper(**dict(zip(PARAM_NAMES, row.tolist(), strict=True)))
        out[s] = max(1, math.ceil(sample_interval / max_default_step(None, d) - 1e-9))
    return out


@numba.njit(cache=True)
def _loss(f, force, weight, scale):
    acc = 0.0
    for i in range(f.shape[0]):
        if weight[i] == 0.0:
            continue
        r = f[i] - force[i]
        if scale > 0.0:
            e = r / scale
            acc += weight[i] * 2.0 * scale * scale * (np.sqrt(1.0 + e * e) - 1.0)
        else:
            acc += weight[i] * r * r
    if not np.isfinite(acc):
        return np.inf
    return acc


@numba.njit(cache=True, parallel=True)
def batch_loss_kernel(x, xd, v, force, weight, scale, n_sub, h, P, out):
    """Loss of many Spencer parameter sets on one record, in parallel over the sets.

    Parameters
    ----------
    x, xd, v : ndarray (m,)
        Displacement [m], velocity [m/s], command voltage [V].
    force : ndarray (m,)
        Measured force [N].
    weight : ndarray (m,)
        Sample weights (0 for excluded samples) [-].
    scale : float
        Soft-L1 scale [N]; <= 0 selects the squared error.
    n_sub : ndarray of int (S,)
        Integration steps per sample for each set.
    h : ndarray (S,)
        Integration step of each set [s].
    P : ndarray (S, 15)
        Packed damper parameters.
    out : ndarray (S,)
        Loss [N^2] (sum over samples); inf where the simulation diverged.
    """
    S = P.shape[0]
    m = x.shape[0]
    for s in numba.prange(S):
        f = np.empty(m)
        st = np.empty(3)
        st[0] = x[0]  # y = x(0), z = 0, u = 0 as in simulate_damper
        st[1] = 0.0
        st[2] = 0.0
        if simulate_damper_kernel(x, xd, v, n_sub[s], h[s], P[s], st, f) >= 0:
            out[s] = np.inf
        else:
            out[s] = _loss(f, force, weight, scale)


@numba.njit(cache=True, parallel=True)
def batch_loss_ext_kernel(x, xd, xdd, v, force, weight, scale, n_sub, h, P, E, out):
    """:func:`batch_loss_kernel` for the extended models (``E``: (S, 3) extensions)."""
    S = P.shape[0]
    m = x.shape[0]
    for s in numba.prange(S):
        f = np.empty(m)
        st = np.empty(3)
        st[0] = x[0]
        st[1] = 0.0
        st[2] = 0.0
        if simulate_extended_kernel(x, xd, xdd, v, n_sub[s], h[s], P[s], E[s], st, f) >= 0:
            out[s] = np.inf
        else:
            out[s] = _loss(f, force, weight, scale)


@dataclass
class FitProblem:
    """A record prepared for the loss: arrays, weights and the loss scale.

    Parameters
    ----------
    record : DamperRecord
        The measured record.
    v_max : float
        Voltage range of the model [V]; the command is clipped to [0, v_max].
    loss : str
        ``soft_l1`` or ``mse``.
    loss_scale : float
        Soft-L1 scale as a fraction of std(F) [-].
    t_start, t_end : float or None
        Window of samples that enter the loss [s]; the model runs from the first sample.
    """

    record: DamperRecord
    v_max: float = 2.25
    loss: str = "soft_l1"
    loss_scale: float = 0.13
    t_start: float | None = None
    t_end: float | None = None
    x: np.ndarray = field(init=False)
    xd: np.ndarray = field(init=False)
    v: np.ndarray = field(init=False)
    xdd: np.ndarray = field(init=False)
    force: np.ndarray = field(init=False)
    weight: np.ndarray = field(init=False)
    n_used: int = field(init=False)
    force_std: float = field(init=False)
    scale_N: float = field(init=False)
    n_clipped: int = field(init=False)
    ts: float = field(init=False)

    def __post_init__(self) -> None:
        r = self.record
        self.ts = float(np.mean(np.diff(r.t)))  # as simulate_damper computes it
        self.x = np.ascontiguousarray(r.displacement, dtype=float)
        self.xd = np.ascontiguousarray(r.velocity, dtype=float)
        v, self.n_clipped = r.voltage_for(self.v_max)
        self.v = np.ascontiguousarray(v)
        self.xdd = np.ascontiguousarray(acceleration(r.velocity, self.ts))
        self.force = np.ascontiguousarray(r.force, dtype=float)
        used = r.valid.copy()
        if self.t_start is not None:
            used &= r.t >= self.t_start
        if self.t_end is not None:
            used &= r.t <= self.t_end
        self.n_used = int(np.count_nonzero(used))
        if self.n_used < 10:
            raise ConfigError(
                "fit window", f"{self.t_start}..{self.t_end}", "at least 10 valid samples [s]"
            )
        self.weight = used.astype(float)
        self.force_std = float(np.std(self.force[used]))
        if self.force_std <= 0.0:
            raise ConfigError("data.force", "constant", "a varying measured force [N]")
        self.scale_N = self.loss_scale * self.force_std if self.loss == "soft_l1" else 0.0

    def nrmse_equivalent(self, loss: np.ndarray | float) -> np.ndarray | float:
        """Loss [N^2] -> sqrt(loss/N)/std(F) [-] (the NRMSE for ``mse``)."""
        return np.sqrt(np.asarray(loss) / self.n_used) / self.force_std


def batch_loss(problem: FitProblem, P: np.ndarray, E: np.ndarray | None = None) -> np.ndarray:
    """Loss of packed parameter rows on a problem (compiled, parallel).

    Parameters
    ----------
    problem : FitProblem
        Prepared record.
    P : ndarray (S, 15)
        Packed damper parameters.
    E : ndarray (S, 3), optional
        Extensions [m_e, v_c, q] of the extended models; None for the core model
        (exactly the kernel of ``simulate_damper``).

    Returns
    -------
    ndarray (S,)
        Loss [N^2]; a huge finite value for refused (too stiff) or diverging candidates.
    """
    P = np.ascontiguousarray(np.atleast_2d(P), dtype=float)
    S = P.shape[0]
    lam = relaxation_rates(P)
    ok = np.isfinite(lam) & (lam > 0) & (lam <= LAMBDA_MAX)
    out = np.full(S, _BAD)
    if not ok.any():
        return out
    Pk = np.ascontiguousarray(P[ok])
    nsub = n_substeps(Pk, problem.ts)
    h = problem.ts / nsub
    res = np.empty(Pk.shape[0])
    pr = problem
    if E is None:
        batch_loss_kernel(pr.x, pr.xd, pr.v, pr.force, pr.weight, pr.scale_N, nsub, h, Pk, res)
    else:
        Ek = np.ascontiguousarray(np.atleast_2d(E)[ok], dtype=float)
        batch_loss_ext_kernel(
            pr.x, pr.xd, pr.xdd, pr.v, pr.force, pr.weight, pr.scale_N, nsub, h, Pk, Ek, res
        )
    out[ok] = np.where(np.isfinite(res), res, _BAD)
    return out


def batch_loss_plain(problem: FitProblem, P: np.ndarray, E: np.ndarray | None = None) -> np.ndarray:
    """Plain twin of :func:`batch_loss`: one public forward-model call per row.

    Uses :func:`simulate_damper` (its own step rule and checks) for the core model and
    :func:`simulate_extended` for extended ones, and a numpy loss, so it is the
    independent reference of the compiled batch kernels.
    """
    from semiactive.simulation.damper_bench import simulate_damper

    P = np.atleast_2d(P)
    out = np.full(P.shape[0], _BAD)
    w = problem.weight > 0
    t = problem.record.t
    for s, row in enumerate(P):
        if not relaxation_rates(row)[0] <= LAMBDA_MAX:
            continue
        d = SpencerDamper(**dict(zip(PARAM_NAMES, row.tolist(), strict=True)))
        try:
            if E is None:
                f = simulate_damper(d, t, problem.x, problem.xd, problem.v)
            else:
                ext = {"m_e": E[s][0], "v_c": E[s][1], "q": E[s][2]}
                f = simulate_extended(d, ext, t, problem.x, problem.xd, problem.v)
        except SemiactiveError:
            continue
        r = (f - problem.force)[w]
        if problem.scale_N > 0:
            c = problem.scale_N
            out[s] = float(np.sum(2 * c * c * (np.sqrt(1 + (r / c) ** 2) - 1)))
        else:
            out[s] = float(np.sum(r * r))
    return out


@dataclass
class FitResult:
    """Outcome of :func:`identify`.

    Parameters
    ----------
    damper : SpencerDamper
        Identified core parameters (SI).
    model : str
        Model name.
    extension : dict
        ``{"model": ..., "m_e": ...}`` for extended models, else ``{}``.
    loss_nrmse : float
        Final loss as an equivalent NRMSE, sqrt(loss/N)/std(F) [-].
    nrmse : float
        NRMSE on the fit record's valid samples by an independent simulation of the
        identified parameters (:mod:`semiactive.identification.validate`) [-].
    generations, evaluations : int
        DE generations and forward simulations [-].
    wall_time : float
        Wall time of the whole identification [s].
    stopped_by : str
        ``maxiter``, ``converged`` or ``budget``.
    settings : FitSettings
        The settings used.
    record : dict
        Summary of the fit record (:meth:`DamperRecord.summary`).
    n_voltage_clipped : int
        Command samples clipped into [0, v_max] [-].
    de_loss_nrmse : float
        Loss-equivalent NRMSE at the end of DE, before the polish [-].
    polish_iterations : int
        L-BFGS-B iterations of the polish [-].
    history : list of tuple
        (generation, best loss NRMSE, elapsed [s]) per generation.
    """

    damper: SpencerDamper
    model: str
    extension: dict[str, Any]
    loss_nrmse: float
    nrmse: float
    generations: int
    evaluations: int
    wall_time: float
    stopped_by: str
    settings: FitSettings
    record: dict[str, Any]
    n_voltage_clipped: int
    de_loss_nrmse: float = math.nan
    polish_iterations: int = 0
    history: list[tuple[int, float, float]] = field(default_factory=list)

    def parameters(self) -> dict[str, float]:
        """Identified core parameters (SI) plus the extension's, by name."""
        d = {k: float(getattr(self.damper, k)) for k in PARAM_NAMES}
        d.update({k: v for k, v in self.extension.items() if k != "model"})
        return d

    def metadata(self) -> dict[str, Any]:
        """The ``[metadata]`` table of the written TOML."""
        from semiactive.io.results import versions

        meta: dict[str, Any] = {
            "tool": "semiactive identify",
            "model": self.model,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "data_file": self.record["source"],
            "data_sha256": self.record["sha256"],
            "n_samples": self.record["n_samples"],
            "n_excluded": self.record["n_excluded"],
            "excluded_by_channel": self.record["excluded_by_channel"],
            "n_voltage_clipped": self.n_voltage_clipped,
            "nrmse_fit_record": self.nrmse,
            "loss_nrmse": self.loss_nrmse,
            "de_loss_nrmse": self.de_loss_nrmse,
            "polish_iterations": self.polish_iterations,
            "generations": self.generations,
            "evaluations": self.evaluations,
            "wall_time_s": self.wall_time,
            "stopped_by": self.stopped_by,
            "settings": {k: v for k, v in self.settings.to_dict().items() if v is not None},
            "fixed": {"A": self.damper.A, "n": self.damper.n},
            "versions": {k: v for k, v in versions().items() if v is not None},
        }
        return meta

    def to_toml(self) -> str:
        """TOML text: core keys at top level (read by ``SpencerDamper.from_toml`` for the
        ``spencer`` model), ``model`` and ``[extension]`` for extended models (see
        :func:`semiactive.identification.models.load_model`), ``[metadata]``."""
        import tomli_w

        head = [
            f"# MR damper identified by semiactive identify ({self.model}), SI units.",
            f"# Data: {self.record['source']} (sha256 {self.record['sha256'][:16]}...), "
            f"{self.record['n_excluded']} saturated samples excluded.",
            f"# NRMSE on the fit record: {self.nrmse:.4f} (independent simulation).",
        ]
        if self.extension:
            head += [
                "# [extension]: fluid inertia m_e [kg], shear thinning v_c [m/s], q [-].  The",
                "# core damper model has no such terms; the 'model' key makes it refuse this",
                "# file (semiactive validate reads it).",
            ]
        body: dict[str, Any] = {"name": f"identified-{self.model}"}
        if self.extension:
            body["model"] = self.model  # makes the core refuse what it cannot simulate
        body.update({k: float(getattr(self.damper, k)) for k in PARAM_NAMES})
        if self.extension:
            body["extension"] = dict(self.extension)
        body["metadata"] = self.metadata()
        return "\n".join(head) + "\n" + tomli_w.dumps(body)

    def write_toml(self, path: str | Path) -> Path:
        """Write :meth:`to_toml` atomically."""
        from semiactive.io.atomic import atomic_write_text

        return atomic_write_text(path, self.to_toml())


POLISH_SHARE = 0.15
"""Share of the wall-clock budget kept for the polish [-]."""


@contextlib.contextmanager
def _threads(jobs: int | None):
    before = numba.get_num_threads()
    if jobs is not None:
        numba.set_num_threads(min(jobs, numba.config.NUMBA_NUM_THREADS))
    try:
        yield
    finally:
        numba.set_num_threads(before)


def _polish(
    objective: Callable[[np.ndarray], np.ndarray],
    x: np.ndarray,
    fx: float,
    bounds: list[tuple[float, float]],
    maxiter: int,
    deadline: float,
) -> tuple[np.ndarray, float, int]:
    """L-BFGS-B from the DE optimum with forward differences evaluated as one batch.

    DE locates the basin; the polish settles the last digits it leaves open.  The loss is
    normalised by its DE value so the tolerances are relative.  Returns (x, f, iterations);
    the DE point is kept unless the polish improves on it.
    """
    lo, hi = np.array(bounds).T
    steps = 1e-6 * (hi - lo)
    dim = x.size
    norm = fx if fx > 0 else 1.0

    def fun_grad(th: np.ndarray) -> tuple[float, np.ndarray]:
        sign = np.where(th + steps > hi, -1.0, 1.0)
        pts = np.tile(th, (dim + 1, 1))
        pts[1:] += np.diag(sign * steps)
        vals = objective(pts.T) / norm
        return float(vals[0]), (vals[1:] - vals[0]) / (sign * steps)

    def stop(_: Any) -> None:
        if time.perf_counter() >= deadline:
            raise StopIteration

    if time.perf_counter() >= deadline:
        return x, fx, 0
    res = minimize(
        fun_grad, x, jac=True, method="L-BFGS-B", bounds=list(zip(lo, hi, strict=True)),
        callback=stop, options={"maxiter": maxiter, "ftol": 1e-12, "gtol": 1e-10},
    )  # fmt: skip
    f_new = float(objective(res.x[:, None])[0])
    if f_new < fx:
        return res.x, f_new, int(res.nit)
    return x, fx, int(res.nit)


def identify(
    record: DamperRecord,
    settings: FitSettings | None = None,
    *,
    base: SpencerDamper | str = "spencer1997",
    progress: Callable[[FitProgress], None] | None = None,
) -> FitResult:
    """Identify a damper model from a measured record with differential evolution.

    Parameters
    ----------
    record : DamperRecord
        Measured displacement [m], velocity [m/s], voltage [V] and force [N].
    settings : FitSettings, optional
        Search settings (defaults: :class:`FitSettings`).
    base : SpencerDamper or str
        Start point placed in the initial population and source of v_max [V].
    progress : callable, optional
        Called with a :class:`FitProgress` after every generation.

    Returns
    -------
    FitResult
        Identified parameters, the independent NRMSE on the fit record and provenance.
    """
    from semiactive.identification.validate import validate

    s = settings or FitSettings()
    spec: ModelSpec = get_model(s.model)
    start = SpencerDamper.resolve(base)
    problem = FitProblem(record, start.v_max, s.loss, s.loss_scale, s.t_start, s.t_end)
    t0 = time.perf_counter()
    de_deadline = s.budget * (1.0 - POLISH_SHARE if s.polish_iter > 0 else 1.0)
    counter = {"evals": 0}
    history: list[tuple[int, float, float]] = []
    stopped = {"by": "maxiter"}

    def objective(theta_t: np.ndarray) -> np.ndarray:
        P, E = spec.unpack(theta_t.T, start.v_max)
        counter["evals"] += P.shape[0]
        return batch_loss(problem, P, E if spec.extended else None)

    def callback(intermediate_result: Any) -> bool:
        elapsed = time.perf_counter() - t0
        best = float(problem.nrmse_equivalent(intermediate_result.fun))
        history.append((len(history) + 1, best, elapsed))
        if progress is not None:
            progress(
                FitProgress(len(history), s.maxiter, best, elapsed, s.budget, counter["evals"])
            )
        if elapsed >= de_deadline:
            stopped["by"] = "budget"
            return True
        return False

    with _threads(s.jobs):
        res = differential_evolution(
            objective,
            spec.bounds(),
            seed=s.seed,
            popsize=s.popsize,
            maxiter=s.maxiter,
            tol=s.tol,
            mutation=s.mutation,
            recombination=s.recombination,
            init="sobol",
            x0=spec.to_search(start),
            polish=False,
            vectorized=True,
            updating="deferred",
            callback=callback,
        )
    if stopped["by"] != "budget" and res.nit < s.maxiter:
        stopped["by"] = "converged"
    if not res.fun < _BAD:
        raise SemiactiveError("identification failed: no candidate simulated without diverging")
    best_x, best_f = res.x, float(res.fun)
    polish_iters = 0
    if s.polish_iter > 0:
        with _threads(s.jobs):
            best_x, best_f, polish_iters = _polish(
                objective, best_x, best_f, spec.bounds(), s.polish_iter, t0 + s.budget
            )
    damper, extension = spec.damper(best_x, start.v_max, f"identified-{spec.name}")
    # Round to what the TOML shows, so the reported NRMSE is that of the written file.
    damper = damper.replace(**{k: float(f"{getattr(damper, k):.10g}") for k in PARAM_NAMES})
    extension = {k: v if k == "model" else float(f"{v:.10g}") for k, v in extension.items()}
    check = validate(damper, record, extension=extension)
    return FitResult(
        damper=damper,
        model=spec.name,
        extension=extension,
        loss_nrmse=float(problem.nrmse_equivalent(best_f)),
        de_loss_nrmse=float(problem.nrmse_equivalent(res.fun)),
        polish_iterations=polish_iters,
        nrmse=check.metrics["nrmse"],
        generations=int(res.nit),
        evaluations=counter["evals"],
        wall_time=time.perf_counter() - t0,
        stopped_by=stopped["by"],
        settings=s,
        record=record.summary(),
        n_voltage_clipped=problem.n_clipped,
        history=history,
    )
