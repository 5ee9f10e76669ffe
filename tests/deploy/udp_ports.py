"""UDP ports for the deploy tests' vehicles, a block of 1,000 per pytest-xdist worker.

Each test process counts its ports from the same base. Without a block per worker, two flights in two workers would
share a port: each ``fly`` would hear the other's vehicle (both autopilots are system 1, component 1, so trusting
only the autopilot cannot tell them apart) and one would arm the other's vehicle after it had disarmed. This was
seen in CI as a vehicle still armed after a confirmed disarm.
"""

from __future__ import annotations

import itertools
import os
import re

#: Ports a worker's block spans; every module's base is below 15,000 and uses fewer than 30 of them.
BLOCK = 1_000


def port_counter(base: int) -> itertools.count:
    """Ports from ``base`` in this worker's block (``PYTEST_XDIST_WORKER`` ``gwN``: base + N · :data:`BLOCK`; without
    xdist, the first block)."""
    worker = re.search(r"\d+", os.environ.get("PYTEST_XDIST_WORKER", ""))
    return itertools.count(base + BLOCK * (int(worker.group()) if worker else 0))
