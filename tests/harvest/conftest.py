"""Shared fixtures for the harvest validation tests.

The models are small (≤ 200 DOF). Multi-threaded OpenBLAS on this 2-core machine makes a 160 × 160
``eigh`` ~200× slower once the cores are busy (threads spin against each other), so the tests pin BLAS
to one thread: through the environment when numpy is not yet loaded, else through OpenBLAS itself.
"""

from __future__ import annotations

import os
import sys

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402,F401  (loads numpy's OpenBLAS under the settings above)
import pytest  # noqa: E402
import scipy.linalg  # noqa: E402,F401  (and scipy's)

from piezonav.harvest import presets  # noqa: E402


def _pin_loaded_openblas(n_threads: int) -> None:
    if not sys.platform.startswith("linux") or os.environ.get("OPENBLAS_NUM_THREADS") != "1":
        return
    import ctypes

    try:
        with open("/proc/self/maps") as maps:
            libs = {line.split()[-1] for line in maps if "openblas" in line and line.rstrip().endswith(".so")}
    except OSError:
        return
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in (
            "scipy_openblas_set_num_threads64_",
            "scipy_openblas_set_num_threads",
            "openblas_set_num_threads64_",
            "openblas_set_num_threads",
        ):
            fn = getattr(lib, name, None)
            if fn is not None:
                fn(ctypes.c_int(n_threads))
                break


_pin_loaded_openblas(1)


@pytest.fixture(scope="session")
def paper_study():
    return presets.preset("paper")
