import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))  # for the shared _navtest helpers

from _navtest import mk  # noqa: E402

from piezonav.nav.env import DroneNavEnv  # noqa: E402


@pytest.fixture(scope="session")
def params():
    return mk()


@pytest.fixture(scope="session")
def env():
    return DroneNavEnv()
