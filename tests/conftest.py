"""Shared fixtures of the test suite."""

import pytest
from auvdepth.model import load_vehicle


@pytest.fixture(scope="session")
def vehicle():
    """The packaged default vehicle (AUV2000), loaded once."""
    return load_vehicle()
