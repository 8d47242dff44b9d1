"""Error types shared by every front end.

Every error a user can cause derives from :class:`SemiactiveError`; the CLI prints its
message on one line and exits with status 2, without a traceback.  Messages name the
field, the offending value and the valid range, e.g.::

    vehicle.ms: value -1.0 is invalid; valid range: > 0 [kg]
"""

from __future__ import annotations

import errno
import math
from typing import Any


class SemiactiveError(Exception):
    """Base class of all user-facing errors of semiactive."""


class ConfigError(SemiactiveError, ValueError):
    """Invalid configuration value.

    Parameters
    ----------
    field : str
        Dotted name of the offending field, e.g. ``"damper.c0a"``.
    value : Any
        The value that was given.
    valid : str
        Human-readable valid range or set of choices, with units.
    """

    def __init__(self, field: str, value: Any, valid: str) -> None:
        self.field = field
        self.value = value
        self.valid = valid
        super().__init__(f"{field}: value {value!r} is invalid; valid: {valid}")


class OutputError(SemiactiveError, OSError):
    """A result cannot be written: the message names the path the user gave.

    Parameters
    ----------
    path : str
        The target path as given (never a temporary file).
    reason : str
        What went wrong, e.g. ``permission denied``, ``is a directory``, ``disk full``.
    """

    def __init__(self, path: str, reason: str) -> None:
        self.path = path
        self.reason = reason
        super().__init__(f"cannot write {path}: {reason}")


def os_reason(exc: OSError) -> str:
    """Short lower-case reason of an OS error (``permission denied``, ``disk full``, ...)."""
    names = {
        errno.EACCES: "permission denied", errno.EPERM: "permission denied",
        errno.EISDIR: "is a directory", errno.ENOSPC: "disk full (no space left on device)",
        errno.EROFS: "read-only file system", errno.ENOTDIR: "a parent is not a directory",
        errno.ENAMETOOLONG: "file name too long", errno.EDQUOT: "disk quota exceeded",
    }  # fmt: skip
    if exc.errno in names:
        return names[exc.errno]
    return (exc.strerror or type(exc).__name__).lower()


class SpecError(SemiactiveError, ValueError):
    """A ``name:key=value,...`` specification string that does not parse."""


class SimulationDiverged(SemiactiveError, RuntimeError):
    """The integration produced non-finite or absurd states.

    Parameters
    ----------
    time : float
        Simulation time at which divergence was detected [s].
    state : dict
        Last state (name -> value, SI units).
    """

    def __init__(self, time: float, state: dict[str, float], hint: str = "") -> None:
        self.time = time
        self.state = state
        parts = ", ".join(f"{k}={v:.4g}" for k, v in state.items())
        msg = f"simulation diverged at t = {time:.6g} s (state: {parts})"
        if hint:
            msg += f"; {hint}"
        super().__init__(msg)


class RunStopped(SemiactiveError, RuntimeError):
    """A run stopped on request (its progress callback or a Stop button) before the end.

    Parameters
    ----------
    time : float
        Simulated time reached when the run stopped [s].
    """

    def __init__(self, time: float) -> None:
        self.time = time
        super().__init__(f"run stopped on request at t = {time:.6g} s")


def check_positive(field: str, value: float, unit: str = "", *, allow_zero: bool = False) -> float:
    """Validate a finite positive (or non-negative) number and return it as float.

    Parameters
    ----------
    field : str
        Dotted field name used in the error message.
    value : float
        Value to check.
    unit : str
        Unit printed in the error message, e.g. ``"kg"``.
    allow_zero : bool
        Accept 0 as valid.

    Raises
    ------
    ConfigError
        If the value is not a finite number in range.
    """
    valid = (">= 0" if allow_zero else "> 0") + (f" [{unit}]" if unit else "")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(field, value, f"a finite number {valid}") from None
    if isinstance(value, bool) or not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise ConfigError(field, value, f"a finite number {valid}")
    return v


def check_range(field: str, value: float, lo: float, hi: float, unit: str = "") -> float:
    """Validate a finite number within the closed interval [lo, hi] and return it as float."""
    valid = f"[{lo:g}, {hi:g}]" + (f" [{unit}]" if unit else "")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(field, value, valid) from None
    if isinstance(value, bool) or not math.isfinite(v) or v < lo or v > hi:
        raise ConfigError(field, value, valid)
    return v
