"""Hypothesis settings of the fuzz tests, and ``_fuzz`` (their shared helpers) on the import path.

The default suite runs each property on a few dozen examples (``tests/fuzz`` in ≈ 20 s on 2 busy cores);
``PIEZONAV_FUZZ_SCALE=40 pytest tests/fuzz`` multiplies every example count, for a long hunt.
"""

from __future__ import annotations

import os
import sys

from hypothesis import HealthCheck, settings

sys.path.insert(0, os.path.dirname(__file__))

settings.register_profile("piezonav-fuzz", deadline=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.load_profile("piezonav-fuzz")
