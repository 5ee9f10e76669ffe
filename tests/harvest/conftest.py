"""Shared fixtures for the harvest validation tests."""

from __future__ import annotations

import pytest

from piezonav.harvest.inputs import presets


@pytest.fixture(scope="session")
def paper_study():
    return presets.preset("paper")
