"""Test-wide settings.

The FE matrices are small (≤ a few hundred DOF); threaded OpenBLAS on 2 busy cores makes them up to
~200× slower (threads spin against each other), so every test runs with BLAS pinned to one thread, as
the CLI does. JAX does not use this BLAS.

XLA gets the flags the ``piezonav`` command gives it (:func:`piezonav.xla.configure_xla_cpu`), before any
test imports JAX.

Under mutmut's stats run (``benchmarks/quality/mutation.py``) every test traces its jitted functions afresh: mutmut
picks the tests for a mutant from the tests that called the mutated function, and a jitted function's
Python body runs only when it is traced, so without this only the first test through a jit cache would count.

``PIEZONAV_TEST_ROUND_OFF=1e-12``: every named harvest preset comes out with its inputs perturbed by that relative
amount (``tests/_machines.py``), to play a machine whose BLAS rounds differently; ``.ci/run`` runs the harvest
tests and the goldens so.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from threadpoolctl import threadpool_limits

from piezonav.xla import configure_xla_cpu

configure_xla_cpu()     # what the ``piezonav`` command does before JAX starts


@pytest.fixture(autouse=True, scope="session")
def _single_threaded_blas():
    with threadpool_limits(limits=1, user_api="blas"):
        yield


@pytest.fixture(autouse=True, scope="session")
def _inputs_at_round_off():
    rel = os.environ.get("PIEZONAV_TEST_ROUND_OFF")
    if not rel:
        yield
        return
    sys.path.insert(0, str(Path(__file__).parent))
    import _machines

    with _machines.harvest_inputs(_machines.round_off(float(rel))):
        yield


@pytest.fixture(autouse=True)
def _fresh_jax_traces_under_mutation_stats():
    if os.environ.get("MUTANT_UNDER_TEST") == "stats":
        import jax

        jax.clear_caches()
    yield
