"""How far the sitl vehicle goes once ``fly`` holds it: the braking behind the envelope's stopping point.

    python benchmarks/env/hold_stops.py [--json PATH]

``fly``'s envelope predicts where a moving vehicle stops (``safety.stopping_point``: p + v·τ + v·|v|/(2·a_max) per
axis, ``a_max`` the env's ``max_accel_mps2``) and starts the hold while that point is still inside the fence. The
hold is what ``fly`` sends: position set-points where the vehicle was, velocity zero, which the vehicle flies with its
position controller (``deploy.vehicle``: PX4's cascade, the acceleration clipped to ``a_max`` per axis).

For each vehicle, each direction (East, North, the diagonal, down, up) and each speed, the vehicle is accelerated at
``a_max`` along the direction from a point with room, in offboard, until it has the speed; from that step on it is
held there. Per axis that moves, the farthest it goes past the hold point is set beside v·|v|/(2·a_max), and the
**lag** τ = (distance − v²/(2·a_max))/v is the reaction time the stopping point needs to bound it. ``fly``'s own
delay (telemetry to set-point, ≤ two 20 Hz periods) comes on top.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from piezonav.deploy.vehicle import TAKEOFF_ALT_M, SimVehicle
from piezonav.nav.env import make_env

DT_WALL = 0.05                         # s: one tick per env step (the vehicle's clock only)
DIRECTIONS = {"east": (1.0, 0.0, 0.0), "north": (0.0, 1.0, 0.0), "diagonal": (0.7071, 0.7071, 0.0),
              "down": (0.0, 0.0, -1.0), "up": (0.0, 0.0, 1.0)}
SPEEDS = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0)


def _ticks(v: SimVehicle, t: float, n: int, setpoint: dict) -> float:
    for _ in range(n):
        t += DT_WALL
        v.set_target(setpoint, t)
        v.tick(t)
    return t


def _airborne_at(env, params, start: np.ndarray) -> tuple[SimVehicle, float]:
    """Armed, taken off, in offboard and settled at ``start`` [m, env frame]: (vehicle, time)."""
    v = SimVehicle(env, params, 0, 0)
    assert v.arm(True, 0.0) and v.takeoff(TAKEOFF_ALT_M)
    t = 0.0
    while v.mode == "takeoff":
        t += DT_WALL
        v.tick(t)
    t = _ticks(v, t, 2, {"acc": np.zeros(3)})
    assert v.set_mode("offboard", t)
    t = _ticks(v, t, 300, {"pos": start})
    assert v.mode == "offboard", v.event
    return v, t


def hold_stop(dynamics: str, direction: str, speed: float) -> dict | None:
    """One run: accelerate along ``direction`` to ``speed`` [m/s], then hold; None when the speed is not reached."""
    env, params = make_env(dynamics, num_obstacles=0)
    a_max, half = float(params.common.max_accel_mps2), float(params.world.arena_half_m)
    d = np.asarray(DIRECTIONS[direction])
    start = np.clip(-0.8 * half * d, -half + 0.5, half - 0.5)
    start[2] = {"down": 0.7 * half, "up": -0.2 * half}.get(direction, 0.0)
    v, t = _airborne_at(env, params, start)
    for _ in range(200):
        if np.dot(v.vel, d) >= speed:
            break
        t = _ticks(v, t, 1, {"acc": d * a_max})
    else:
        return None
    p0, v0 = v.pos.copy(), v.vel.copy()
    far = np.zeros(3)
    for _ in range(300):                                             # 15 s of hold
        t = _ticks(v, t, 1, {"pos": p0, "vel": np.zeros(3)})
        far = np.maximum(far, (v.pos - p0) * np.sign(v0))
    assert v.mode == "offboard", v.event
    moving = np.abs(v0) > 0.1
    braking = v0 * v0 / (2.0 * a_max)
    lag = np.where(moving, (far - braking) / np.maximum(np.abs(v0), 1e-9), np.nan)
    return {"dynamics": dynamics, "direction": direction, "speed_mps": float(np.linalg.norm(v0)),
            "axis_speed_mps": np.abs(v0).round(3).tolist(), "distance_m": far.round(3).tolist(),
            "braking_m": braking.round(3).tolist(), "lag_s": float(np.nanmax(lag)),
            "settled_m": float(np.linalg.norm(v.pos - p0))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args()
    rows = [r for dyn in ("point-mass", "quadrotor") for name in DIRECTIONS for s in SPEEDS
            if (r := hold_stop(dyn, name, s)) is not None]
    print("| vehicle | direction | speed m/s | farthest past the hold point m (moving axis) | v²/(2·a_max) m "
          "| lag τ s | settled within m |\n|---|---|---:|---:|---:|---:|---:|")
    for r in rows:
        axis = int(np.argmax(r["axis_speed_mps"]))
        print(f"| {r['dynamics']} | {r['direction']} | {r['speed_mps']:.2f} | {r['distance_m'][axis]:.2f} | "
              f"{r['braking_m'][axis]:.2f} | {r['lag_s']:.2f} | {r['settled_m']:.3f} |")
    for dyn in ("point-mass", "quadrotor"):
        lags = [r["lag_s"] for r in rows if r["dynamics"] == dyn]
        print(f"{dyn}: largest lag {max(lags):.2f} s over {len(lags)} runs")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
