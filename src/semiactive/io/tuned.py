"""Saved controller tunings: read a tuned TOML by name or path (``tuned=NAME|PATH``).

A tuning file (written by :func:`semiactive.studies.tuning.save_tuned`, ``semiactive tune
--out``) names its controller and holds its options::

    name = "sky-comfort"
    controller = "skyhook"
    spec = "skyhook:mode=continuous,c_sky=1234"

    [options]          # every option of the tuned spec, tuned and fixed, SI units
    mode = "continuous"
    c_sky = 1234.0

    [tuning]           # what was tuned: parameters and bounds, weighting and its weights
    [provenance]       # roads, seeds, duration, objective values, optimiser, source hash

The first shipped tuning (``iso-d15``, Fuzzy-PID gain ranges) keeps its ``[fuzzy_pid]``
table (``kp_min`` ... ``kd_max``), read as its options.  Any controller spec loads a tuning
with ``tuned=NAME|PATH`` (:func:`semiactive.control.parse_controller`): the saved options
become the defaults and explicit options override them.  Names are files of
:data:`TUNED_DIR`.

This module sits in the ``io`` layer so that the control layer may read tunings without
importing the studies that make them.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any

from semiactive.base.errors import ConfigError

#: Folder of the shipped tuning results (``tuned=NAME``).
TUNED_DIR = Path(__file__).resolve().parents[1] / "studies" / "tuned"

#: Controllers that may load another controller's tuning: target -> tuned controllers.
#: Fuzzy-DE-PID searches inside the Fuzzy-PID gain ranges, so it loads Fuzzy-PID tunings.
COMPATIBLE: dict[str, tuple[str, ...]] = {"fuzzy-de-pid": ("fuzzy-pid",)}

FUZZY_GAINS = ("kp", "ki", "kd")


def tuned_names() -> list[str]:
    """Names of the shipped tunings (files of :data:`TUNED_DIR`), sorted."""
    return sorted(q.stem for q in TUNED_DIR.glob("*.toml"))


def tuned_path(name_or_path: str | os.PathLike[str]) -> Path:
    """Path of a tuning given by path (``*.toml``) or by shipped name.

    Raises
    ------
    ConfigError
        No such file or shipped name (the message lists the shipped names).
    """
    text = str(name_or_path)
    p = Path(text) if text.lower().endswith(".toml") else TUNED_DIR / f"{text}.toml"
    if not p.is_file():
        raise ConfigError(
            "controller.tuned", text, "a tuning TOML file or one of " + ", ".join(tuned_names())
        )
    return p


def load_tuned(name_or_path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a tuning result by path (``*.toml``) or by name (a file of :data:`TUNED_DIR`).

    Returns
    -------
    dict
        ``controller`` (name), ``options`` ({key: value}, SI units, the spec's options),
        ``spec`` (the tuned spec string), ``tuning`` (parameters, bounds, weighting),
        ``provenance``, ``path``; for Fuzzy-PID tunings also ``ranges``
        ({gain: (lo, hi)} [N/m, N/(m s), N s/m]).

    Raises
    ------
    ConfigError
        Unknown name, missing file, or a TOML without a controller and its options.
    """
    text = str(name_or_path)
    p = tuned_path(text)
    try:
        with open(p, "rb") as f:
            doc = tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("controller.tuned", text, f"a valid TOML file ({exc})") from None
    controller = doc.get("controller")
    options = doc.get("options", doc.get("fuzzy_pid"))
    if not isinstance(controller, str) or not isinstance(options, dict):
        raise ConfigError(
            "controller.tuned", text, "a TOML with controller = NAME and an [options] table"
        )
    if any(isinstance(v, (dict, list)) for v in options.values()):
        raise ConfigError("controller.tuned", text, "[options] of numbers, strings or booleans")
    out: dict[str, Any] = {
        "controller": controller,
        "options": dict(options),
        "spec": doc.get("spec", ""),
        "tuning": doc.get("tuning", {}),
        "provenance": doc.get("provenance", {}),
        "path": str(p),
    }
    if controller == "fuzzy-pid":
        try:
            out["ranges"] = {
                g: (float(options[f"{g}_min"]), float(options[f"{g}_max"])) for g in FUZZY_GAINS
            }
        except (KeyError, TypeError, ValueError):
            raise ConfigError(
                "controller.tuned", text, "a fuzzy-pid TOML with kp_min ... kd_max"
            ) from None
    return out


def option_text(value: Any) -> str:
    """A saved option value as the string a controller spec holds (``true``, ``1234.5``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def tuned_spec_options(controller: str, name_or_path: str) -> dict[str, str]:
    """Options of a tuning as spec strings, for controller ``controller``.

    Raises
    ------
    ConfigError
        The tuning is of another controller (and not one of :data:`COMPATIBLE`).
    """
    t = load_tuned(name_or_path)
    ok = (controller, *COMPATIBLE.get(controller, ()))
    if t["controller"] not in ok:
        raise ConfigError(
            "controller.tuned", str(name_or_path),
            f"a tuning of {' or '.join(ok)} (this file tunes {t['controller']})",
        )  # fmt: skip
    return {str(k).lower(): option_text(v) for k, v in t["options"].items()}
