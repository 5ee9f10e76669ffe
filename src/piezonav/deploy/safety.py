"""The offboard runtime's failsafes: what it checks before every set-point, the limits and the safe envelope.

Each check returns None (fly on) or one line saying why not; the runtime then holds position and lands
(:mod:`piezonav.deploy.fly`). Nothing from the network is trusted: a value that never arrived, arrived too long ago,
or is not finite counts as a failure.

**The envelope is checked one stopping distance ahead.** A vehicle at speed v that starts braking at a_max stops
v²/(2·a_max) further on (per axis); at the env's limits, ``v_max_mps`` = 3 m/s and ``max_accel_mps2`` = 2 m/s², that
is 2.25 m. A fence checked at the position itself would start the hold 2.25 m too late, outside the arena. So the
fence is checked at the *stopping point* s = p + v·τ + v·|v|/(2·a_max) (each axis, a_max the policy's
``max_accel_mps2``: the acceleration an action of ±1 commands, and what the hold can brake with; τ the reaction time
of :class:`Envelope`).

The default fence is the env's boundary (``arena_half_m``, 5 m), not the boundary less the stopping distance
(5 − 2.25 = 2.75 m): the env's own episodes start up to ``arena_half_m − spawn_margin_m`` = 4 m from the centre, and
a 2.75 m fence would refuse them at rest. With the stopping-point check a vehicle at rest may be anywhere inside the
boundary, and a moving one is held while it can still stop inside it.

The fence bounds |x|, |y| and the ceiling z; below, the floor (the ground, z of the EKF's local origin, home) is the
fence: the stopping point must stay
``floor_clearance_m`` above it, except while taking off and landing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from piezonav.deploy.telemetry import Telemetry
from piezonav.validation import require_range

#: The sitl vehicle's lag before its hold brakes at the full acceleration [s], by dynamics: the largest lag
#: τ = (distance − v²/(2·a_max))/v it needs past the hold point, over five directions and speeds 0.5–3 m/s
#: (``benchmarks/env/hold_stops.py``, ``benchmarks/env/README.md``), rounded up to 0.05 s. The point mass 0.10 s
#: (its drag brakes too); the quadrotor 0.40 s (0.37 measured): it tilts before it brakes, and below ≈ 1 m/s its
#: position loop asks for less than a_max.
BRAKE_LAG_S = {"point-mass": 0.10, "quadrotor": 0.40}


@dataclass(frozen=True)
class Limits:
    """Failsafe thresholds (simulated seconds, metres, %).

    * ``stale_s`` 0.5: position and range telemetry older than this stops the flight — ten periods of the 20 Hz
      loop, and PX4's own offboard-loss timeout (``COM_OF_LOSS_T``, 1 s by default) halved so that the runtime
      acts before the autopilot does.
    * ``battery_stale_s`` 3: BATTERY_STATUS comes at 0.5–2 Hz from real autopilots.
    * ``harvest_stale_s`` 3: the harvested power (HARV_PWR or GENERATOR_STATUS) — assumption: a harvest monitor
      reports at ≥ 1 Hz, as the battery; it is the observation's power, so a silent one stops the flight too.
    * ``heartbeat_s`` 3: three missed 1 Hz heartbeats (QGroundControl's "communication lost" is 3.5 s).
    * ``min_battery_pct`` 10: assumption, the reserve a LiPo pack keeps for landing (PX4's ``BAT_CRIT_THR`` is
      7 %, ``BAT_LOW_THR`` 15 %).
    * ``fence_m``: the largest |x|, |y| and z [m, env frame] of the stopping point (None: the env's
      ``arena_half_m``; see the module docstring); below, the floor fence.
    * ``floor_clearance_m`` 0.3: assumption, the least height of the stopping point above the ground outside
      take-off and landing; below the env's ``spawn_margin_m`` (1 m), so that no episode start is refused.
    * ``brake_lag_s``: the vehicle's own lag before its hold brakes at the full acceleration [s] (None: the sitl
      model's of the policy's vehicle, :data:`BRAKE_LAG_S`); a real airframe's is measured on it the same way.
    """

    stale_s: float = 0.5
    battery_stale_s: float = 3.0
    harvest_stale_s: float = 3.0
    heartbeat_s: float = 3.0
    min_battery_pct: float = 10.0
    fence_m: float | None = None
    floor_clearance_m: float = 0.3
    brake_lag_s: float | None = None

    def __post_init__(self):
        for name, hi in (("stale_s", 60.0), ("battery_stale_s", 600.0), ("harvest_stale_s", 600.0),
                         ("heartbeat_s", 600.0)):
            require_range(f"limits.{name}", getattr(self, name), 1e-3, hi)
        require_range("limits.min_battery_pct", self.min_battery_pct, 0.0, 100.0)
        require_range("limits.floor_clearance_m", self.floor_clearance_m, 0.0, 100.0)
        if self.fence_m is not None:
            require_range("limits.fence_m", self.fence_m, 0.1, 1e4)
        if self.brake_lag_s is not None:
            require_range("limits.brake_lag_s", self.brake_lag_s, 0.0, 10.0)

    def reaction_s(self, dynamics: str, rate_hz: float) -> float:
        """The envelope's reaction time [s]: two loop periods of ``fly`` (one to see the breach, one for the hold
        to reach the vehicle) and the vehicle's brake lag (``brake_lag_s``, else :data:`BRAKE_LAG_S` of
        ``dynamics``)."""
        lag = BRAKE_LAG_S.get(dynamics) if self.brake_lag_s is None else self.brake_lag_s
        if lag is None:
            raise ValueError(f"dynamics = {dynamics!r} is invalid; allowed: {', '.join(BRAKE_LAG_S)} "
                             f"(or give limits.brake_lag_s)")
        return 2.0 / rate_hz + lag


@dataclass(frozen=True)
class Envelope:
    """Where the vehicle may be: ``fence_m`` [m] the largest |x|, |y| and z of the stopping point (env frame, origin
    the arena's centre), ``max_accel_mps2`` [m/s²] the braking it is predicted with, ``floor_z`` [m] the ground
    (env frame z of home) and ``clearance_m`` [m] the least height above it (None: no floor); ``reaction_s`` [s] the
    time before the braking starts (``fly``: :meth:`Limits.reaction_s`, two loop periods and the vehicle's brake lag:
    0.2 s for the point mass, 0.5 s for the quadrotor at 20 Hz; 1.5 m at 3 m/s)."""

    fence_m: float
    max_accel_mps2: float
    floor_z: float | None = None
    clearance_m: float = 0.3
    reaction_s: float = 0.0

    def __post_init__(self):
        require_range("envelope.fence_m", self.fence_m, 0.1, 1e4)
        require_range("envelope.max_accel_mps2", self.max_accel_mps2, 1e-3, 1e3)

    def stopping_distance(self, speed_mps: float) -> float:
        """v²/(2·a_max) [m]: how far a vehicle at ``speed_mps`` goes while braking at ``max_accel_mps2``."""
        return speed_mps * speed_mps / (2.0 * self.max_accel_mps2)


def stopping_point(pos, vel, max_accel_mps2: float, reaction_s: float = 0.0) -> np.ndarray:
    """Where the vehicle stops when it brakes at ``max_accel_mps2`` on each axis after ``reaction_s``:
    p + v·τ + v·|v|/(2·a_max) [m]."""
    v = np.asarray(vel, float)
    return np.asarray(pos, float) + v * reaction_s + v * np.abs(v) / (2.0 * max_accel_mps2)


def envelope_failure(pos, vel, envelope: Envelope, floor: bool = True) -> str | None:
    """Why the stopping point leaves the envelope (the fence: |x|, |y| and z above; the floor below, when
    ``floor``), or None."""
    stop = stopping_point(pos, vel, envelope.max_accel_mps2, envelope.reaction_s)
    far = float(max(abs(stop[0]), abs(stop[1]), stop[2]))
    if far > envelope.fence_m:
        return (f"geofence breach predicted (stopping point {np.round(stop, 2).tolist()} m: {far:.2f} m > "
                f"{envelope.fence_m:.2f} m; braking at {envelope.max_accel_mps2:g} m/s²)")
    if floor and envelope.floor_z is not None and stop[2] < envelope.floor_z + envelope.clearance_m:
        return (f"floor breach predicted (stopping point z {stop[2]:.2f} m < ground {envelope.floor_z:.2f} m + "
                f"{envelope.clearance_m:g} m)")
    return None


def _age(now: float, t) -> float:
    return math.inf if t is None or not math.isfinite(t) else now - t


def _stale(tm: Telemetry, now: float, limits: Limits) -> str | None:
    checks = (("heartbeat", tm.heartbeat_t, limits.heartbeat_s), ("LOCAL_POSITION_NED", tm.position_t, limits.stale_s),
              ("BATTERY_STATUS", tm.battery_t, limits.battery_stale_s),
              ("harvest power (HARV_PWR / GENERATOR_STATUS)", tm.harvest_t, limits.harvest_stale_s))
    for name, t, most in checks:
        if _age(now, t) > most:
            return f"{name} lost ({_age(now, t):.2f} s without it > {most:.2f} s)"
    worst = int(np.argmax(np.where(np.isfinite(tm.range_t), now - tm.range_t, np.inf)))
    if _age(now, tm.range_t[worst]) > limits.stale_s:
        return f"DISTANCE_SENSOR {worst} lost ({_age(now, tm.range_t[worst]):.2f} s without it > {limits.stale_s:.2f} s)"
    return None


def telemetry_failure(tm: Telemetry, now: float, limits: Limits, envelope: Envelope | float,
                      floor: bool = True) -> str | None:
    """Why the telemetry says stop (lost heartbeat, stale or non-finite data, the envelope, battery), or None.
    ``envelope``: an :class:`Envelope` (a bare number: a fence [m] at the position itself, no floor)."""
    why = _stale(tm, now, limits)
    if why:
        return why
    parts = np.concatenate([tm.pos_enu, tm.vel_enu, tm.ranges, [tm.battery_pct, tm.harvest_w]])
    if not np.all(np.isfinite(parts)):
        return "telemetry not finite (NaN or inf in position, velocity, ranges, battery or harvest)"
    if not isinstance(envelope, Envelope):
        envelope = Envelope(float(envelope), 1e3)      # the most braking allowed: the position itself
    why = envelope_failure(tm.pos_enu, tm.vel_enu, envelope, floor)
    if why:
        return why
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
