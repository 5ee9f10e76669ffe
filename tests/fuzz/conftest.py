"""Hypothesis settings of the fuzz tests, and ``_fuzz`` (their shared helpers) on the import path.

The default suite runs each property on a few dozen examples (``tests/fuzz`` in ≈ 20 s on 2 busy cores);
``PIEZONAV_FUZZ_SCALE=40 pytest tests/fuzz`` multiplies every example count, for a long hunt. The default suite is
derandomised (the same examples on every run and machine: a CI run cannot fail on an example no earlier run drew);
a hunt with ``PIEZONAV_FUZZ_SCALE`` set draws new ones each time. What a hunt finds goes into the tests as an
``@example``.
"""

from __future__ import annotations

import os
import sys

from hypothesis import HealthCheck, settings

sys.path.insert(0, os.path.dirname(__file__))

settings.register_profile("piezonav-fuzz", deadline=None, print_blob=True,
                          derandomize="PIEZONAV_FUZZ_SCALE" not in os.environ,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.load_profile("piezonav-fuzz")
