"""The controller registry's example specs (used by ``semiactive warmup``)."""

from semiactive.control.base import CompiledController
from semiactive.control.registry import CONTROLLERS, EXAMPLE_SPECS, parse_controller


def test_every_controller_has_a_valid_example_spec():
    assert set(EXAMPLE_SPECS) == set(CONTROLLERS)
    for name, spec in EXAMPLE_SPECS.items():
        ctrl = parse_controller(spec)  # required options given: no SpecError
        assert spec.split(":")[0] == name
        assert isinstance(ctrl, CompiledController), name  # warmup compiles its loop
