"""Fixtures only; the shared helpers and constants are in helpers.py."""

import pytest
from helpers import ALUMINA_SPRINGS


@pytest.fixture(scope="session")
def alumina_springs():
    return ALUMINA_SPRINGS
