"""Quarter-car vehicle parameters (2 DOF) with literature presets.

The model (REFERENCE section 1), in deviations from static equilibrium::

    ms*zs'' = -ks*(zs - zu) - Fd
    mu*zu'' =  ks*(zs - zu) + Fd - kt*(zu - zr)

where Fd is the suspension damper force (passive ``cs*(zs' - zu')`` or an MR damper).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, ClassVar

from semiactive.errors import ConfigError, check_positive

G_STANDARD = 9.80665
"""Standard gravity [m/s^2]."""


@dataclass(frozen=True)
class QuarterCar:
    """Linear 2-DOF quarter-car parameters.

    Parameters
    ----------
    ms : float
        Sprung (body) mass [kg].
    mu : float
        Unsprung (wheel) mass [kg].
    ks : float
        Suspension spring stiffness [N/m].
    kt : float
        Tyre vertical stiffness [N/m].
    cs : float
        Passive viscous damping [N s/m]; used by the passive damper.
    name : str
        Preset name or file the parameters came from (informational).
    """

    ms: float
    mu: float
    ks: float
    kt: float
    cs: float
    name: str = "custom"

    UNITS: ClassVar[dict[str, str]] = {
        "ms": "kg",
        "mu": "kg",
        "ks": "N/m",
        "kt": "N/m",
        "cs": "N s/m",
    }

    def __post_init__(self) -> None:
        for f in ("ms", "mu", "ks", "kt"):
            object.__setattr__(
                self, f, check_positive(f"vehicle.{f}", getattr(self, f), self.UNITS[f])
            )
        object.__setattr__(
            self, "cs", check_positive("vehicle.cs", self.cs, self.UNITS["cs"], allow_zero=True)
        )

    # -- derived values (never stored) ---------------------------------------------------
    @property
    def body_frequency(self) -> float:
        """Undamped body natural frequency sqrt(k_eq/ms)/(2 pi), k_eq = ks kt/(ks+kt) [Hz]."""
        keq = self.ks * self.kt / (self.ks + self.kt)
        return math.sqrt(keq / self.ms) / (2 * math.pi)

    @property
    def wheel_frequency(self) -> float:
        """Undamped wheel-hop frequency sqrt((ks+kt)/mu)/(2 pi) [Hz]."""
        return math.sqrt((self.ks + self.kt) / self.mu) / (2 * math.pi)

    @property
    def static_tyre_load(self) -> float:
        """Static tyre load (ms + mu) g [N]."""
        return (self.ms + self.mu) * G_STANDARD

    @property
    def body_damping_ratio(self) -> float:
        """Passive body damping ratio cs / (2 sqrt(ks ms)) [-]."""
        return self.cs / (2 * math.sqrt(self.ks * self.ms))

    # -- construction -------------------------------------------------------------------
    @classmethod
    def preset(cls, name: str) -> QuarterCar:
        """Return a named literature preset (see :data:`VEHICLE_PRESETS`).

        Raises
        ------
        ConfigError
            If ``name`` is not a preset.
        """
        key = name.strip().lower()
        if key not in VEHICLE_PRESETS:
            raise ConfigError(
                "vehicle", name, "one of " + ", ".join(VEHICLE_PRESETS) + " or a .toml file"
            )
        return cls(**VEHICLE_PRESETS[key], name=key)

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "custom") -> QuarterCar:
        """Build from a mapping with exactly the keys ``ms, mu, ks, kt, cs`` (SI)."""
        allowed = tuple(f.name for f in fields(cls) if f.name != "name")
        check_keys("vehicle", data, allowed, required=allowed)
        return cls(**{k: data[k] for k in allowed}, name=str(data.get("name", source)))

    @classmethod
    def from_toml(cls, path: str | Path) -> QuarterCar:
        """Read a TOML file with keys ``ms, mu, ks, kt, cs`` in SI units."""
        data = _read_toml(path, "vehicle")
        return cls.from_dict(data.get("vehicle", data), source=str(path))

    @classmethod
    def resolve(cls, spec: str | QuarterCar) -> QuarterCar:
        """Return a preset by name, a vehicle read from a ``.toml`` path, or ``spec`` itself."""
        if isinstance(spec, QuarterCar):
            return spec
        if str(spec).lower().endswith(".toml"):
            return cls.from_toml(spec)
        return cls.preset(str(spec))

    def to_dict(self) -> dict[str, Any]:
        """Parameters as a JSON-serialisable dict (SI)."""
        return asdict(self)


def check_keys(
    section: str, data: dict[str, Any], allowed: tuple[str, ...], required: tuple[str, ...]
) -> None:
    """Refuse unknown keys (``name`` aside) and missing required ones of a parameter table.

    Raises
    ------
    ConfigError
        Naming ``section.key``, e.g. ``vehicle.foo``.
    """
    unknown = sorted(set(data) - set(allowed) - {"name"})
    if unknown:
        raise ConfigError(
            f"{section}.{unknown[0]}", data[unknown[0]], "known keys: " + ", ".join(allowed)
        )
    missing = [k for k in required if k not in data]
    if missing:
        raise ConfigError(f"{section}.{missing[0]}", None, "required key (SI units)")


def _read_toml(path: str | Path, field: str) -> dict[str, Any]:
    p = Path(path)
    if not p.is_file():
        raise ConfigError(field, str(path), "an existing TOML file or a preset name")
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(field, str(path), f"valid TOML ({exc})") from None


VEHICLE_PRESETS: dict[str, dict[str, float]] = {
    # Paper Table 3 (simulation); already SI in the paper.
    "paper-sim": {"ms": 290.0, "mu": 60.0, "ks": 16_200.0, "kt": 191_000.0, "cs": 2_500.0},
    # Paper Table 5 (quarter-car test rig); SI.
    "paper-rig": {"ms": 150.0, "mu": 73.0, "ks": 20_750.0, "kt": 150_000.0, "cs": 635.0},
}
"""Quarter-car presets (SI): ``paper-sim`` = paper Table 3, ``paper-rig`` = paper Table 5."""
