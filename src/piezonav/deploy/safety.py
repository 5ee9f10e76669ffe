"""The offboard runtime's failsafes: what it checks before every set-point, and the limits.

Each check returns None (fly on) or one line saying why not; the runtime then holds position and lands
(:mod:`piezonav.deploy.fly`). Nothing from the network is trusted: a value that never arrived, arrived too long ago,
or is not finite counts as a failure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from piezonav.deploy.telemetry import Telemetry
from piezonav.validation import require_range


@dataclass(frozen=True)
class Limits:
    """Failsafe thresholds (simulated seconds, metres, %).

    * ``stale_s`` 0.5: position and range telemetry older than this stops the flight — ten periods of the 20 Hz
      loop, and PX4's own offboard-loss timeout (``COM_OF_LOSS_T``, 1 s by default) halved so that the runtime
      acts before the autopilot does.
    * ``battery_stale_s`` 3: BATTERY_STATUS comes at 0.5–2 Hz from real autopilots.
    * ``heartbeat_s`` 3: three missed 1 Hz heartbeats (QGroundControl's "communication lost" is 3.5 s).
    * ``min_battery_pct`` 10: assumption, the reserve a LiPo pack keeps for landing (PX4's ``BAT_CRIT_THR`` is
      7 %, ``BAT_LOW_THR`` 15 %).
    * ``fence_m``: the largest |x|, |y|, |z| of the local position (None: the env's arena half-size).
    """

    stale_s: float = 0.5
    battery_stale_s: float = 3.0
    heartbeat_s: float = 3.0
    min_battery_pct: float = 10.0
    fence_m: float | None = None

    def __post_init__(self):
        for name, hi in (("stale_s", 60.0), ("battery_stale_s", 600.0), ("heartbeat_s", 600.0)):
            require_range(f"limits.{name}", getattr(self, name), 1e-3, hi)
        require_range("limits.min_battery_pct", self.min_battery_pct, 0.0, 100.0)
        if self.fence_m is not None:
            require_range("limits.fence_m", self.fence_m, 0.1, 1e4)


def _age(now: float, t) -> float:
    return math.inf if t is None or not math.isfinite(t) else now - t


def telemetry_failure(tm: Telemetry, now: float, limits: Limits, fence_m: float) -> str | None:
    """Why the telemetry says stop (lost heartbeat, stale or non-finite data, geofence, battery), or None."""
    checks = (("heartbeat", tm.heartbeat_t, limits.heartbeat_s), ("LOCAL_POSITION_NED", tm.position_t, limits.stale_s),
              ("BATTERY_STATUS", tm.battery_t, limits.battery_stale_s))
    for name, t, most in checks:
        if _age(now, t) > most:
            return f"{name} lost ({_age(now, t):.2f} s without it > {most:.2f} s)"
    worst = int(np.argmax(np.where(np.isfinite(tm.range_t), now - tm.range_t, np.inf)))
    if _age(now, tm.range_t[worst]) > limits.stale_s:
        return f"DISTANCE_SENSOR {worst} lost ({_age(now, tm.range_t[worst]):.2f} s without it > {limits.stale_s:.2f} s)"
    parts = np.concatenate([tm.pos_enu, tm.vel_enu, tm.ranges, [tm.battery_pct, tm.harvest_w]])
    if not np.all(np.isfinite(parts)):
        return "telemetry not finite (NaN or inf in position, velocity, ranges, battery or harvest)"
    far = float(np.max(np.abs(tm.pos_enu)))
    if far > fence_m:
        return f"geofence breached (|position| {far:.2f} m > {fence_m:.2f} m)"
    if tm.battery_pct < limits.min_battery_pct:
        return f"battery low ({tm.battery_pct:.0f} % < {limits.min_battery_pct:.0f} %)"
    return None


def action_failure(action, discrete: bool, num_actions: int, action_size: int) -> str | None:
    """Why the policy's action must not be sent (not finite, wrong shape, out of range), or None."""
    a = np.asarray(action)
    if discrete:
        if a.size != 1 or not np.isfinite(a).all() or a.reshape(()) != np.round(a.reshape(())):
            return f"policy action {a.tolist()} is not an action index"
        if not 0 <= int(a.reshape(())) < num_actions:
            return f"policy action {int(a.reshape(()))} out of range 0 … {num_actions - 1}"
        return None
    if a.shape != (action_size,):
        return f"policy action has shape {a.shape}, expected ({action_size},)"
    if not np.isfinite(a).all():
        return f"policy action not finite: {a.tolist()}"
    if np.any(np.abs(a) > 1.0 + 1e-6):
        return f"policy action {np.round(a, 3).tolist()} outside [−1, 1]"
    return None
