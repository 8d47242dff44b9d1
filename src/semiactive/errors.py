"""Errors of the package (re-exported from :mod:`semiactive.base.errors`).

``semiactive.errors`` is the documented import path for users (``except
semiactive.errors.ConfigError``); the package itself imports :mod:`semiactive.base.errors`
(a contract in ``pyproject.toml`` forbids this module inside the package).
"""

from semiactive.base.errors import (  # noqa: F401
    ConfigError,
    OutputError,
    RunStopped,
    SemiactiveError,
    SimulationDiverged,
    SpecError,
    check_positive,
    check_range,
    os_reason,
)
