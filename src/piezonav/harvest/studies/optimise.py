"""§2.10: patch length × load resistance optimisation at one operating condition.

The grid gives the contour; a bounded quasi-Newton search (scipy.optimize.minimize, L-BFGS-B on
(length, log₁₀ R)) starting from the best grid point gives the continuous optimum. The patch keeps
its centre while its length changes (a patch that would cross the clamp or the tip is skipped: NaN).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.optimize import minimize

from piezonav.harvest.coupled.optimal_load import _power_for_loads
from piezonav.harvest.inputs.presets import Study
from piezonav.harvest.inputs.spec import HarvesterSpec, PatchSpec


def _resized(patch: PatchSpec, length_m: float) -> PatchSpec:
    return replace(patch, start_m=patch.center_m - 0.5 * length_m, length_m=length_m)


def _fits(spec: HarvesterSpec, patch: PatchSpec) -> bool:
    return patch.start_m >= 0.0 and patch.end_m <= spec.arm.length_m


def optimise_patch(
    study: Study,
    condition: str = "max_throttle",
    lengths_m: np.ndarray | None = None,
    loads_ohm: np.ndarray | None = None,
) -> dict:
    """Power over a length × load grid at ``condition`` for the study's patch, and the continuous optimum."""
    if condition not in study.conditions:
        raise ValueError(f"condition must be one of {', '.join(study.conditions)}; got {condition!r}")
    base = study.base
    if base.patch is None:
        raise ValueError("optimise needs a patch")
    rpm = study.conditions[condition]
    lengths = np.linspace(0.010, 0.060, 26) if lengths_m is None else np.asarray(lengths_m, float)
    loads = np.logspace(3, 6, 61) if loads_ohm is None else np.asarray(loads_ohm, float)
    if np.any(lengths <= 0) or np.any(loads <= 0):
        raise ValueError("lengths_m and loads_ohm must be > 0")
    grid = np.full((len(lengths), len(loads)), np.nan)
    for i, length in enumerate(lengths):
        patch = _resized(base.patch, float(length))
        if _fits(base, patch):
            grid[i] = _power_for_loads(base.with_patch(patch), rpm, loads)
    if np.all(np.isnan(grid)):
        raise ValueError("no patch length in the grid fits on the arm")
    i, j = np.unravel_index(np.nanargmax(grid), grid.shape)

    def negative_power(x: np.ndarray) -> float:
        patch = _resized(base.patch, float(x[0]))
        if not _fits(base, patch):
            return 0.0
        return -1e3 * float(_power_for_loads(base.with_patch(patch), rpm, np.array([10 ** x[1]]))[0])

    max_len = 2 * min(base.patch.center_m, base.arm.length_m - base.patch.center_m)
    res = minimize(
        negative_power,
        x0=[lengths[i], np.log10(loads[j])],
        method="L-BFGS-B",
        bounds=[(lengths.min(), min(lengths.max(), max_len)), (np.log10(loads.min()), np.log10(loads.max()))],
    )
    baseline = float(_power_for_loads(base, rpm, np.array([base.load_ohm]))[0])
    return {
        "condition": condition,
        "rpm": rpm,
        "patch": base.patch.name,
        "lengths_m": lengths,
        "loads_ohm": loads,
        "power_w": grid,
        "grid_optimum": {"length_m": float(lengths[i]), "load_ohm": float(loads[j]), "power_w": float(grid[i, j])},
        "optimum": {"length_m": float(res.x[0]), "load_ohm": float(10 ** res.x[1]), "power_w": float(-res.fun / 1e3)},
        "baseline": {"length_m": base.patch.length_m, "load_ohm": base.load_ohm, "power_w": baseline},
    }


