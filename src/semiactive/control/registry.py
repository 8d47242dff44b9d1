"""Controller names of the ``--controller NAME[:key=value,...]`` option."""

from __future__ import annotations

from collections.abc import Callable

from semiactive._spec import Spec, parse_spec
from semiactive.control.base import Controller
from semiactive.control.classical import Constant, Passive
from semiactive.errors import SpecError


def _passive(spec: Spec) -> Controller:
    spec.check_keys(set())
    return Passive()


def _constant(spec: Spec) -> Controller:
    spec.check_keys({"voltage"})
    return Constant(voltage=spec.float("voltage"))


CONTROLLERS: dict[str, Callable[[Spec], Controller]] = {
    "passive": _passive,
    "constant": _constant,
}
"""Factories by controller name; each validates its options."""


def parse_controller(text: str | Controller) -> Controller:
    """Build a controller from a spec string such as ``constant:voltage=1.0``.

    Raises
    ------
    SpecError
        Unknown controller name, unknown or malformed option.
    """
    if isinstance(text, Controller):
        return text
    spec = parse_spec(text)
    if spec.name not in CONTROLLERS:
        raise SpecError(
            f"{spec.text!r}: unknown controller '{spec.name}'; valid: {', '.join(CONTROLLERS)}"
        )
    return CONTROLLERS[spec.name](spec)
