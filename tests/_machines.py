"""Playing the machines we don't have: the harvest model's inputs perturbed at round-off, or changed by a real amount.

Another BLAS kernel (OpenBLAS picks SkylakeX on an AVX-512 CPU, Haswell/Zen on an AVX2 one), another thread count
or instruction set rounds every product differently, by a relative ~1e-16 per operation; what that does to a
result is what a relative ~1e-12 change of its inputs does (the factorisations here amplify round-off by their
condition number, ≲ 1e4). So a golden or numerical test holds on other machines when it holds with every
harvest input perturbed by 1e-12 (:func:`round_off`), and it still guards the physics when it fails on a 1 %
change of one input (:func:`scaled`).

``PIEZONAV_TEST_ROUND_OFF=1e-12 python -m pytest tests/harvest tests/test_golden.py`` runs the tests with every
named preset perturbed (the root ``conftest.py`` applies :func:`harvest_inputs` when that variable is set).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math

import numpy as np


def _map_floats(obj, fn, path: str = ""):
    """``obj`` (a frozen dataclass, tuple, list or dict, nested) with each float ``x`` at ``path`` replaced
    by ``fn(path, x)``; ints, bools and strings are kept."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        changes = {f.name: _map_floats(getattr(obj, f.name), fn, f"{path}.{f.name}".lstrip("."))
                   for f in dataclasses.fields(obj) if f.init}
        return dataclasses.replace(obj, **changes)
    if isinstance(obj, dict):
        return {k: _map_floats(v, fn, f"{path}.{k}") for k, v in obj.items()}
    if isinstance(obj, (tuple, list)):
        return type(obj)(_map_floats(v, fn, f"{path}[{i}]") for i, v in enumerate(obj))
    if isinstance(obj, float) and math.isfinite(obj):
        return fn(path, obj)
    return obj


@contextlib.contextmanager
def harvest_inputs(fn):
    """Within the block every named harvest preset (``preset(...)``, ``frame_preset(...)``: arm, patches, materials,
    damping, operating conditions, grids, frame geometry) comes out with its floats mapped by ``fn(path, x)``."""
    from piezonav.harvest.inputs import frame_spec, presets

    saved = [(table, dict(table)) for table in (presets.PRESETS, frame_spec.FRAME_PRESETS)]
    for table, original in saved:
        for name, make in original.items():
            table[name] = lambda make=make: _map_floats(make(), fn)
    try:
        yield
    finally:
        for table, original in saved:
            table.clear()
            table.update(original)


def round_off(rel: float = 1e-12, seed: int = 0):
    """``fn`` for :func:`harvest_inputs`: each float times (1 + rel·u), u uniform in [−1, 1], drawn per path
    (what another BLAS kernel, thread count or instruction set does to the inputs of a solve)."""
    def fn(path: str, x: float) -> float:
        u = np.random.default_rng([seed, *path.encode()]).uniform(-1.0, 1.0)
        return x * (1.0 + rel * u)
    return fn


def scaled(suffix: str, factor: float):
    """``fn`` for :func:`harvest_inputs`: the floats whose path ends with ``suffix`` times ``factor`` (a physics change)."""
    return lambda path, x: x * factor if path.endswith(suffix) else x
