"""Fuzzy-PID: a fuzzy system schedules the PID gains from (e, de) (paper section II.A).

The fuzzy system maps the body displacement error e [m] and its rate de [m/s] to three gain
factors (kp, kd, ki) on [0, 1]; each gain is ``min + factor*(max - min)`` over its range (an
option).  The PID output is the desired damper force, turned into a voltage by the
clipped-optimal law (default) or proportionally (``mode=direct``), see
:mod:`semiactive.control.pid`.  The rate de is the filtered derivative of e that the PID
uses.  Any fuzzy system with inputs ``e``, ``de`` and outputs ``kp``, ``ki``, ``kd`` can be
given (``--fis FILE``); the default is :func:`semiactive.control.fuzzy.paper_fuzzy_pid`.

The fuzzy system's packed arrays are flattened into the controller's float and int parameter
vectors (:func:`flatten_fis`) and viewed back inside compiled code (:func:`fis_eval_flat`).

Packed vectors (named layouts, :mod:`semiactive.base.layout`): ``fp`` starts with
:data:`FuzzyFp` (the PID block :data:`~semiactive.control.pid.PidFp` at offset 0, then the
gain ranges), ``ip`` with :data:`FuzzyIp`, whose ``fis_f`` and ``fis_i`` fields hold the
offsets of the flattened fuzzy system in ``fp`` and ``ip``.  Every field is read from the
front, so a vector padded at its end (a batch) reads the same.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numba
import numpy as np

from semiactive.base.errors import ConfigError, check_positive
from semiactive.base.layout import layout, pack
from semiactive.control import measurements as M
from semiactive.control.base import CompiledController, ControlContext
from semiactive.control.fuzzy import FuzzySystem, fis_eval, paper_fuzzy_pid
from semiactive.control.kinds import Kind
from semiactive.control.pid import (
    PidFp,
    PidState,
    _mode,
    filtered_derivative,
    pid_apply,
    pid_fp,
    pid_voltage,
)

FisHdr = layout("FisHdr", n_in=1, t_in=1, n_rules=1, n_out=1, t_out=1, res=1, and_mode=1, pad=1)
"""Header of a flattened fuzzy system's int vector (sizes of its blocks)."""
FuzzyFp = layout("FuzzyFp", pid=PidFp.size, kp_range=2, ki_range=2, kd_range=2)
"""Float parameters of the fuzzy PIDs: the PID block, then (min, max) of each gain."""
FuzzyIp = layout("FuzzyIp", i_kp=1, i_ki=1, i_kd=1, n_out=1, fis_f=1, fis_i=1)
"""Int parameters: index of each gain among the fuzzy outputs, number of outputs, and the
offsets of the flattened fuzzy system in fp (``fis_f``) and ip (``fis_i``)."""
assert FuzzyFp.pid == 0  # PidFp fields index the fuzzy vectors directly


def flatten_fis(system: FuzzySystem) -> tuple[np.ndarray, np.ndarray]:
    """Flatten :attr:`FuzzySystem.packed` into one float and one int vector.

    int vector: header ``[n_in, T_in, n_rules, n_out, T_out, R, and_mode, 0]`` then
    in_ptr, in_kind, rule_ant, rule_con, out_ptr; float vector: in_range, in_par, out_mf,
    out_wa, out_wm, out_range (all C order).
    """
    (in_range, in_ptr, in_kind, in_par, rule_ant, rule_con, out_ptr, out_mf, out_wa, out_wm,
     out_range, and_mode) = system.packed  # fmt: skip
    n_in, t_in = in_range.shape[0], in_kind.shape[0]
    n_rules, n_out = rule_con.shape
    t_out, res = out_mf.shape
    hdr = pack(FisHdr, np.int64, n_in=n_in, t_in=t_in, n_rules=n_rules, n_out=n_out,
               t_out=t_out, res=res, and_mode=int(and_mode[0]), pad=0)  # fmt: skip
    ivec = np.concatenate([hdr, in_ptr, in_kind, rule_ant.ravel(), rule_con.ravel(), out_ptr])
    fvec = np.concatenate(
        [a.ravel() for a in (in_range, in_par, out_mf, out_wa, out_wm, out_range)]
    )
    return fvec.astype(np.float64), ivec.astype(np.int64)


@numba.njit(cache=True, error_model="numpy")
def fis_eval_flat(f, f0, iv, i0, x_in, out):
    """Evaluate a flattened fuzzy system stored at ``f[f0:]`` and ``iv[i0:]``."""
    n_in = iv[i0 + FisHdr.n_in]
    t_in = iv[i0 + FisHdr.t_in]
    n_rules = iv[i0 + FisHdr.n_rules]
    n_out = iv[i0 + FisHdr.n_out]
    t_out = iv[i0 + FisHdr.t_out]
    res = iv[i0 + FisHdr.res]
    p = i0 + FisHdr.size
    in_ptr = iv[p : p + n_in + 1]
    p += n_in + 1
    in_kind = iv[p : p + t_in]
    p += t_in
    rule_ant = iv[p : p + n_rules * n_in].reshape((n_rules, n_in))
    p += n_rules * n_in
    rule_con = iv[p : p + n_rules * n_out].reshape((n_rules, n_out))
    p += n_rules * n_out
    out_ptr = iv[p : p + n_out + 1]
    and_mode = iv[i0 + FisHdr.and_mode : i0 + FisHdr.and_mode + 1]
    q = f0
    in_range = f[q : q + 2 * n_in].reshape((n_in, 2))
    q += 2 * n_in
    in_par = f[q : q + 4 * t_in].reshape((t_in, 4))
    q += 4 * t_in
    out_mf = f[q : q + t_out * res].reshape((t_out, res))
    q += t_out * res
    out_wa = f[q : q + n_out * res].reshape((n_out, res))
    q += n_out * res
    out_wm = f[q : q + n_out * res].reshape((n_out, res))
    q += n_out * res
    out_range = f[q : q + 2 * n_out].reshape((n_out, 2))
    fis_eval(in_range, in_ptr, in_kind, in_par, rule_ant, rule_con, out_ptr, out_mf, out_wa,
             out_wm, out_range, and_mode, x_in, out)  # fmt: skip


@numba.njit(cache=True, error_model="numpy", inline="always")
def fuzzy_gains(fp, ip, e, de, fis_out, gains):
    """Scheduled gains (kp, ki, kd) from the fuzzy factors; writes ``gains``."""
    x_in = np.empty(2)
    x_in[0] = e
    x_in[1] = de
    fis_eval_flat(fp, ip[FuzzyIp.fis_f], ip, ip[FuzzyIp.fis_i], x_in, fis_out)
    for g in range(3):
        lo = fp[FuzzyFp.kp_range + 2 * g]
        hi = fp[FuzzyFp.kp_range + 2 * g + 1]
        gains[g] = lo + fis_out[ip[FuzzyIp.i_kp + g]] * (hi - lo)


@numba.njit(cache=True, error_model="numpy")
def fuzzy_pid_step(fp, ip, state, meas, log):
    """Fuzzy-PID step; state = PID state; logs kp, ki, kd; returns voltage [V]."""
    dt = fp[PidFp.dt]
    e = -meas[M.ZS]
    de = filtered_derivative(e, state, fp[PidFp.tf], dt)
    fis_out = np.empty(ip[FuzzyIp.n_out])
    gains = np.empty(3)
    fuzzy_gains(fp, ip, e, de, fis_out, gains)
    fd = pid_apply(gains[0], gains[1], gains[2], e, de, state, meas[M.TRAVEL_VEL],
                   fp[PidFp.i_limit], dt)  # fmt: skip
    log[0] = gains[0]
    log[1] = gains[1]
    log[2] = gains[2]
    return pid_voltage(fp, fd, meas)


DEFAULT_RANGES = {"kp": (0.0, 40_000.0), "ki": (0.0, 4_000.0), "kd": (0.0, 6_000.0)}
"""Default gain ranges [N/m], [N/(m s)], [N s/m]: factor 0.5 gives the PID defaults."""


def load_fis(fis: FuzzySystem | str | Path | None) -> FuzzySystem:
    """The given fuzzy system, one read from a JSON file, or the paper's built-in system."""
    if fis is None:
        return paper_fuzzy_pid()
    if isinstance(fis, FuzzySystem):
        system = fis
    else:
        system = FuzzySystem.from_json(fis)
    if tuple(system.input_names) != ("e", "de"):
        raise ConfigError(
            "fis.inputs", list(system.input_names), "exactly ['e', 'de'] (in that order)"
        )
    if set(system.output_names) != {"kp", "ki", "kd"}:
        raise ConfigError("fis.outputs", list(system.output_names), "outputs kp, ki and kd")
    return system


class FuzzyPID(CompiledController):
    """The paper's Fuzzy-PID controller (see module docstring).

    Parameters
    ----------
    fis : FuzzySystem, path or None
        Gain scheduler (default: the paper's built-in system).
    kp_range, ki_range, kd_range : (float, float)
        Gain ranges [N/m], [N/(m s)], [N s/m].
    tf : float
        Derivative filter time constant [s].
    i_limit : float
        Clamp of the integral force [N].
    mode : {"clipped", "direct"}
        Force-to-voltage law.
    f_gain : float, optional
        Force per volt of the direct mode [N/V].
    """

    name = "fuzzy-pid"
    kind = Kind.FUZZY_PID
    requires = ("body_acc", "susp_travel")  # body displacement and travel rate estimates
    log_names = ("kp", "ki", "kd")
    log_units = {"kp": "N/m", "ki": "N/(m s)", "kd": "N s/m"}

    def __init__(self, fis: FuzzySystem | str | Path | None = None,
                 kp_range: tuple[float, float] = DEFAULT_RANGES["kp"],
                 ki_range: tuple[float, float] = DEFAULT_RANGES["ki"],
                 kd_range: tuple[float, float] = DEFAULT_RANGES["kd"], tf: float = 0.01,
                 i_limit: float = 1_000.0, mode: str = "clipped",
                 f_gain: float | None = None) -> None:  # fmt: skip
        super().__init__()
        self.fis = load_fis(fis)
        self.fis_source = None if fis is None or isinstance(fis, FuzzySystem) else str(fis)
        self.ranges = {}
        for name, rng in (("kp", kp_range), ("ki", ki_range), ("kd", kd_range)):
            lo, hi = (float(v) for v in rng)
            if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo <= hi):
                raise ConfigError(f"controller.{name}_range", (lo, hi), "0 <= min <= max")
            self.ranges[name] = (lo, hi)
        self.tf = check_positive("controller.tf", tf, "s")
        self.i_limit = check_positive("controller.i_limit", i_limit, "N", allow_zero=True)
        self.mode = _mode(mode)
        self.f_gain = None if f_gain is None else check_positive("controller.f_gain", f_gain, "N/V")

    def _fp_ip(
        self, ctx: ControlContext, fp_extra: np.ndarray | None = None,
        ip_extra: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """Packed fp and ip: the fuzzy layouts, a subclass's own blocks, the fuzzy system.

        ``fp_extra``/``ip_extra`` (a subclass's layouts) follow :data:`FuzzyFp` and
        :data:`FuzzyIp`; the flattened fuzzy system comes last and its offsets are stored.
        """
        fp_extra = np.zeros(0) if fp_extra is None else fp_extra
        ip_extra = np.zeros(0, np.int64) if ip_extra is None else ip_extra
        pid = pid_fp(ctx, 0.0, 0.0, 0.0, self.tf, self.i_limit, self.mode, self.f_gain)
        head_f = pack(FuzzyFp, pid=pid, **{f"{k}_range": self.ranges[k] for k in self.ranges})
        ffis, ifis = flatten_fis(self.fis)
        names = list(self.fis.output_names)
        head_i = pack(FuzzyIp, np.int64, i_kp=names.index("kp"), i_ki=names.index("ki"),
                      i_kd=names.index("kd"), n_out=len(names),
                      fis_f=FuzzyFp.size + fp_extra.size,
                      fis_i=FuzzyIp.size + ip_extra.size)  # fmt: skip
        fp = np.concatenate([head_f, fp_extra, ffis])
        ip = np.concatenate([head_i, ip_extra, ifis]).astype(np.int64)
        return fp, ip

    def pack(self, ctx: ControlContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        fp, ip = self._fp_ip(ctx)
        return fp, ip, np.zeros(PidState.size)

    def config(self) -> dict[str, Any]:
        return {"type": self.name, "fis": self.fis_source or "builtin:paper", "ranges": self.ranges,
                "tf": self.tf, "i_limit": self.i_limit, "mode": self.mode, "f_gain": self.f_gain}  # fmt: skip
