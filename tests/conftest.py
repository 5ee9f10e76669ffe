"""Test-wide settings.

The FE matrices are small (≤ a few hundred DOF); threaded OpenBLAS on 2 busy cores makes them up to
~200× slower (threads spin against each other), so every test runs with BLAS pinned to one thread, as
the CLI does. JAX does not use this BLAS.
"""

from __future__ import annotations

import pytest
from threadpoolctl import threadpool_limits


@pytest.fixture(autouse=True, scope="session")
def _single_threaded_blas():
    with threadpool_limits(limits=1, user_api="blas"):
        yield
