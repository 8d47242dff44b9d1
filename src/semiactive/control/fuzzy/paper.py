"""The paper's fuzzy gain scheduler of the Fuzzy-PID controller (section II.B, Table 2).

Inputs ``e`` (body displacement error, reference 0) and ``de`` (its rate), three triangular
terms each; outputs ``kp``, ``kd``, ``ki`` gain factors on [0, 1], three Gaussian terms each;
the nine rules of Table 2.  The membership settings are only drawn in the paper's figures 9
and 10, so the choice below is ours (see :func:`paper_fuzzy_pid`).
"""

from __future__ import annotations

import math
from os import PathLike
from pathlib import Path
from typing import Any

from semiactive.base.errors import check_positive

from .engine import FuzzySystem

__all__ = ["RULE_TABLE", "export_builtin", "paper_fuzzy_pid"]

#: Table 2 of the paper: (e term, de term) -> (kp, kd, ki) terms.
RULE_TABLE: dict[tuple[str, str], tuple[str, str, str]] = {
    ("High", "High"): ("B", "B", "B"),
    ("High", "Good"): ("B", "M", "B"),
    ("High", "Low"): ("B", "L", "B"),
    ("Good", "High"): ("M", "B", "B"),
    ("Good", "Good"): ("M", "M", "M"),
    ("Good", "Low"): ("M", "M", "L"),
    ("Low", "High"): ("L", "B", "B"),
    ("Low", "Good"): ("L", "M", "L"),
    ("Low", "Low"): ("L", "L", "L"),
}

#: Width of the output Gaussians: neighbours 0.5 apart cross at membership 0.5
#: (MATLAB's default for three gaussmf terms on [0, 1], 0.2123).
GAUSS_SIGMA = 0.25 / math.sqrt(2.0 * math.log(2.0))


def _input(name: str, half: float) -> dict[str, Any]:
    # Shoulder triangles at the bounds and a central triangle: a partition of unity.
    return {
        "name": name,
        "range": [-half, half],
        "terms": {
            "Low": ["tri", [-half, -half, 0.0]],
            "Good": ["tri", [-half, 0.0, half]],
            "High": ["tri", [0.0, half, half]],
        },
    }


def _output(name: str) -> dict[str, Any]:
    return {
        "name": name,
        "range": [0.0, 1.0],
        "terms": {
            "L": ["gauss", [0.0, GAUSS_SIGMA]],
            "M": ["gauss", [0.5, GAUSS_SIGMA]],
            "B": ["gauss", [1.0, GAUSS_SIGMA]],
        },
    }


def paper_fuzzy_pid(
    e_range: float = 0.05, de_range: float = 0.5, resolution: int = 201
) -> FuzzySystem:
    """The Fuzzy-PID gain scheduler of the paper as a :class:`FuzzySystem`.

    Inputs (clipped to their ranges):

    - ``e`` on ``[-e_range, e_range]`` [m], terms Low (negative: shoulder triangle
      [-e_range, -e_range, 0]), Good (near zero: [-e_range, 0, e_range]) and High (positive:
      [0, e_range, e_range]);
    - ``de`` on ``[-de_range, de_range]`` [m/s], terms Low, Good, High likewise.

    Outputs ``kp``, ``kd``, ``ki``: dimensionless factors on [0, 1] [-], Gaussian terms L, M, B
    centred at 0, 0.5, 1 with sigma 0.2123 (neighbours cross at 0.5).  Because the centroid of
    clipped Gaussians that are cut by the range bounds never reaches the bounds, the outputs
    actually span [0.169, 0.831]; the PID maps them to gains.

    Rules: Table 2 of the paper (:data:`RULE_TABLE`), min AND, min implication, max
    aggregation, centroid on ``resolution`` points.

    Why these ranges: the reference of ``e`` is 0, so the universes are symmetric.  The paper's
    roads are 4-12 cm sines and the body displacement of a quarter car is of the same order
    (the paper keeps suspension travel within +-0.1 m), so +-0.05 m makes "High"/"Low" mean a
    displacement of several centimetres while small errors stay in "Good".  Near the body
    resonance (about 1.5 Hz) a 5 cm motion has a velocity amplitude 2 pi 1.5 0.05 = 0.47 m/s,
    hence +-0.5 m/s for ``de``.

    Parameters
    ----------
    e_range : float
        Half width of the ``e`` universe [m].
    de_range : float
        Half width of the ``de`` universe [m/s].
    resolution : int
        Points on each output universe for the centroid.

    Returns
    -------
    FuzzySystem
        The built-in system.

    Raises
    ------
    ConfigError
        If a range is not a finite positive number or the resolution is invalid.
    """
    e = check_positive("e_range", e_range, "m")
    de = check_positive("de_range", de_range, "m/s")
    rules = [
        {"if": {"e": te, "de": tde}, "then": {"kp": kp, "kd": kd, "ki": ki}}
        for (te, tde), (kp, kd, ki) in RULE_TABLE.items()
    ]
    return FuzzySystem.from_dict(
        {
            "inputs": [_input("e", e), _input("de", de)],
            "outputs": [_output("kp"), _output("kd"), _output("ki")],
            "rules": rules,
            "and": "min",
            "implication": "min",
            "aggregation": "max",
            "defuzzification": "centroid",
            "resolution": resolution,
        }
    )


def export_builtin(path: str | PathLike[str], e_range: float = 0.05, de_range: float = 0.5) -> Path:
    """Write the built-in system (:func:`paper_fuzzy_pid`) as JSON and return the path.

    Parameters
    ----------
    path : path
        Output JSON file.
    e_range : float
        Half width of the ``e`` universe [m].
    de_range : float
        Half width of the ``de`` universe [m/s].
    """
    return paper_fuzzy_pid(e_range, de_range).to_json(path)
