"""Integer options of controller specs: non-finite or fractional values are one-line errors."""

import pytest

from semiactive.base.errors import SpecError
from semiactive.control.registry import parse_controller


@pytest.mark.parametrize("value", ["nan", "inf", "2.5"])
def test_integer_option_rejects_non_integers(value):
    with pytest.raises(SpecError, match="'every' must be an integer"):
        parse_controller(f"fuzzy-de-pid:every={value}")
