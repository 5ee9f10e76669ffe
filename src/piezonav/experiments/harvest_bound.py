"""An upper bound on what any point-mass flight can harvest in one episode (issue 35), whatever its policy.

On the paper's point mass the harvest of a step depends on the commanded acceleration's norm ‖a‖ only (the RPM proxy
``rpm_hover + min(‖a‖/a_full, 1)·(rpm_max − rpm_hover)`` through the one-arm table, :mod:`piezonav.nav.power`), and
so does the battery drain ``b_hover + k_thrust·‖a‖ − k_harvest·P[mW]`` (%). An episode is at most ``max_steps``
steps, ‖a‖ ≤ √3·``max_accel_mps2`` (each axis clipped to ±max_accel), and it ends when the battery reaches 0, so
every episode's (harvest, drain) is a sum of at most ``max_steps`` per-step pairs (P(‖a‖)·Δt, d(‖a‖)) whose drain
before the last step is < ``battery_init_pct`` (the step that empties the battery still harvests; the battery's clip
at 100 % only removes credit). Dropping the rest — reaching the goal, the
obstacles, the arena, the speed limit and drag — leaves a relaxation, so its maximum bounds every flight from any
start to any goal:

- ``loose_j``: ``max_steps·Δt·max P`` (the battery ignored too);
- ``lp_j``: one step at max P, plus the linear programme (≤ max_steps − 1 steps, drain ≤ the battery) over the
  fraction of steps at each breakpoint of the piecewise-linear P(‖a‖) and d(‖a‖) (the table's speeds mapped to ‖a‖,
  and 0 and the largest ‖a‖): between two breakpoints both are linear in ‖a‖, so any step's pair is a convex
  combination of two breakpoints' and the LP is exact for the relaxation.

Both are true bounds on the harvest of one episode, not flights: an achieved flight near them (dither in place at the
LP's accelerations, then fly to the goal) is a lower bound on the best flight, which lies between the two.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog


def _scalars(params) -> dict:
    """The point-mass scalars of ``params`` (:class:`piezonav.nav.params.EnvParams`) the bound reads, as floats."""
    pm, c, w = params.point_mass, params.common, params.world
    names = {"rpm_hover": pm, "rpm_max": pm, "full_throttle_accel_mps2": pm, "b_hover_pct": pm, "k_thrust_pct_per_mps2": pm,
             "k_harvest_pct_per_mw": pm, "max_accel_mps2": c, "battery_init_pct": c, "dt_s": w, "max_steps": w}
    out = {k: float(np.asarray(getattr(g, k))) for k, g in names.items()}
    if out["rpm_max"] <= out["rpm_hover"]:
        raise ValueError(f"rpm_max = {out['rpm_max']} is invalid for the bound; allowed: > rpm_hover = {out['rpm_hover']}")
    return out


def breakpoints(params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(‖a‖ [m/s²], P [W], drain [% per step]) at the breakpoints of the point mass's per-step harvest and drain."""
    from piezonav.nav.power import accel_to_rpm, harvested_power_w

    s = _scalars(params)
    a_top = np.sqrt(3.0) * s["max_accel_mps2"]
    rpm = np.asarray(params.common.harvest_rpm, float)
    a_grid = (rpm - s["rpm_hover"]) / (s["rpm_max"] - s["rpm_hover"]) * s["full_throttle_accel_mps2"]
    a = np.unique(np.clip(np.concatenate([[0.0, a_top, min(a_top, s["full_throttle_accel_mps2"])], a_grid]), 0.0, a_top))
    p = np.array([float(harvested_power_w(accel_to_rpm(np.float32(x), params), params)) for x in a])
    drain = s["b_hover_pct"] + s["k_thrust_pct_per_mps2"] * a - s["k_harvest_pct_per_mw"] * p * 1e3
    return a, p, drain


def harvest_bound(params) -> dict:
    """Upper bounds (J) on one point-mass episode's harvest under ``params`` (see the module docstring): ``loose_j``
    and ``lp_j``, with the LP's steps at each ‖a‖ (``steps_at``: ‖a‖ m/s² → steps) and whether the battery binds."""
    s = _scalars(params)
    a, p, drain = breakpoints(params)
    loose = s["max_steps"] * s["dt_s"] * float(p.max())
    # the step that empties the battery still harvests: the battery limits the steps before the last one
    res = linprog(-p * s["dt_s"], A_ub=np.vstack([np.ones_like(p), drain]),
                  b_ub=[s["max_steps"] - 1, s["battery_init_pct"]], bounds=[(0, None)] * len(p), method="highs")
    if res.status != 0:
        raise ValueError(f"the harvest bound's linear programme failed: {res.message}")
    steps = {float(x): float(n) for x, n in zip(a, res.x, strict=True) if n > 1e-9}
    return {"loose_j": loose, "lp_j": float(-res.fun) + s["dt_s"] * float(p.max()), "steps_at": steps,
            "max_power_w": float(p.max()),
            "battery_binds": bool(drain @ res.x > s["battery_init_pct"] - 1e-6), "max_steps": int(s["max_steps"]),
            "dt_s": s["dt_s"]}
