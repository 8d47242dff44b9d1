"""The rig's one point of contact with :mod:`semiactive.sensing` (sensor models, estimator).

Every use of the sensing package by the rig goes through this module, so a change of that
API is one edit here.  The virtual rig takes its sensor noise, quantisation and delay from
the sensing package's sensor model, and the runtime takes its state estimator from it;
neither is implemented a second time in :mod:`semiactive.rig`.
"""

from __future__ import annotations

from typing import Any

from semiactive.errors import ConfigError


def sensing_available() -> bool:
    """True when :mod:`semiactive.sensing` is installed (branch h8-sensing)."""
    try:
        import semiactive.sensing  # noqa: F401
    except ImportError:
        return False
    return True


def virtual_sensor_model(cfg: Any, seed: int) -> Any | None:
    """Sensor model of the virtual rig (None: ideal sensors, no noise/quantisation/delay).

    Raises
    ------
    ConfigError
        ``virtual.noise = true`` while the sensing package is not available.
    """
    if not cfg.virtual.noise:
        return None
    if not sensing_available():
        raise ConfigError("virtual.noise", True, "false (semiactive.sensing is not installed)")
    raise ConfigError("virtual.noise", True, "false (sensor noise model not wired yet)")


def make_estimator(cfg: Any) -> Any | None:
    """State estimator of the runtime for ``estimator.kind`` (None for ``ideal``).

    Raises
    ------
    ConfigError
        ``kalman`` while the sensing package is not available.
    """
    if cfg.estimator == "ideal":
        return None
    if not sensing_available():
        raise ConfigError("estimator.kind", cfg.estimator, "ideal (semiactive.sensing is not installed)")
    raise ConfigError("estimator.kind", cfg.estimator, "ideal (Kalman estimator not wired yet)")
