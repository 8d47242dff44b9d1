"""Fixtures of the identification tests (helpers: ``damper_records.py``)."""

import pytest
from damper_records import synthetic_record


@pytest.fixture(scope="session")
def synth():
    return synthetic_record(duration=1.0)
