"""The simulated vehicle behind ``piezonav sitl``: the nav env's world and dynamics, an autopilot's flight modes,
and the harvest chain's supercapacitor — no networking (that is :mod:`piezonav.deploy.sitl`).

The world is evaluation episode ``episode`` of ``seed`` (the one ``piezonav evaluate`` flies as its episode
``episode``: same reset and step keys, so the same obstacles, sensor noise and wind). The vehicle waits parked at
the episode's start until it is armed and first put in an active mode; from then each :meth:`SimVehicle.tick` is
one env step (``dt_s``) under the acceleration its mode asks for:

* ``offboard``: the last SET_POSITION_TARGET_LOCAL_NED — ``a = a_ff + k_v·(v* − v) + k_p·(p* − p)`` with each term
  present only where the type mask gives it (PX4's position controller has the same feed-forward structure);
  no set-point for :data:`OFFBOARD_LOSS_S` → ``hold``;
  (the velocity term is a PI loop, as PX4's velocity controller, so that drag does not slow a commanded speed);
* ``hold``: the position where it was entered;
* ``land``: down at :data:`LAND_SPEED_MPS`, horizontally still, until :data:`LAND_CLEARANCE_M` above the arena's
  floor, then landed and disarmed.

The acceleration is clipped to the env's action range, so a set-point means exactly what the policy's action means
in the env. A crash, leaving the arena or an empty battery ends the flight (disarmed, the reason in
:attr:`SimVehicle.event`); reaching the goal does not — the vehicle does not know the goal.
"""

from __future__ import annotations

import functools

import jax
import numpy as np

from piezonav.episodes import eval_episode_keys, eval_step_key
from piezonav.harvest.circuits.supercap import supercap_step
from piezonav.harvest.inputs.circuit_spec import CircuitSpec
from piezonav.nav.env import DroneNavEnv
from piezonav.nav.params import EnvParams
from piezonav.validation import require_int_range

#: Without a set-point for this long, offboard falls back to hold [s] (PX4's ``COM_OF_LOSS_T`` default).
OFFBOARD_LOSS_S = 1.0
#: Descent speed in ``land`` [m/s] (PX4's ``MPC_LAND_SPEED`` default, 0.7 m/s).
LAND_SPEED_MPS = 0.7
#: Height above the arena's floor (z = −arena half-size) at which a landing is complete [m] (assumption: the F450's
#: landing gear, ≈ 0.1 m below its centre).
LAND_CLEARANCE_M = 0.1
#: Gains of the set-point controller: k_p [1/s²], k_v [1/s] — critically damped at ω = 1 rad/s — and the velocity
#: loop's integral gain k_i [1/s²] (assumption: slow against the 20 Hz step, fast against a 25 s episode).
KP, KV, KI = 1.0, 2.0, 2.0


@functools.cache
def _compiled(env: DroneNavEnv):
    """The env's jitted reset and step (one compile per env configuration)."""
    return jax.jit(env.reset), jax.jit(env.step_env)


def world_goal(env: DroneNavEnv, params: EnvParams, seed: int, episode: int) -> np.ndarray:
    """The goal [m, env frame] of evaluation ``episode`` of ``seed`` (the world ``piezonav sitl --world`` flies)."""
    require_int_range("episode", episode, 0, 9_999)
    reset, _ = _compiled(env)
    return np.asarray(reset(eval_episode_keys(seed, episode + 1)[episode], params)[1].goal, float)


class SimVehicle:
    """One episode's vehicle: its env state, mode, set-point and supercapacitor (voltage in V)."""

    def __init__(self, env: DroneNavEnv, params: EnvParams, seed: int = 0, episode: int = 0,
                 circuit: CircuitSpec | None = None):
        if env.discrete:
            raise ValueError("the simulated vehicle takes accelerations: build it on a continuous env")
        require_int_range("episode", episode, 0, 9_999)
        self.env, self.params = env, params
        self.circuit = CircuitSpec(kind="ltc3588") if circuit is None else circuit
        self._reset, self._step = _compiled(env)
        self.key = eval_episode_keys(seed, episode + 1)[episode]
        self.obs, self.state = self._reset(self.key, params)
        self.obs = np.asarray(self.obs)
        self.t = 0                              # env steps flown
        self.mode = "parked"
        self.armed = False
        self.setpoint: dict = {}
        self.setpoint_t = -np.inf
        self.vel_integral = np.zeros(3)
        self.hold_pos = np.asarray(self.state.pos, float)
        self.supercap_v = 0.0
        self.event = ""                         # the last thing that happened, for STATUSTEXT
        self.max_accel = float(params.common.max_accel_mps2)
        self.floor_z = -float(params.world.arena_half_m) + LAND_CLEARANCE_M
        self.rotation = self._rotation()
        self.rates = np.zeros(3)
        self._step(eval_step_key(self.key, 0), self.state, np.zeros(3, np.float32), params)   # compile now, not in flight

    def _rotation(self) -> np.ndarray:
        r = self.env.vehicle.rotation(self.state.vehicle)
        return np.eye(3) if r is None else np.asarray(r, float)

    @property
    def pos(self) -> np.ndarray:
        return np.asarray(self.state.pos, float)

    @property
    def vel(self) -> np.ndarray:
        return np.asarray(self.state.vel, float)

    @property
    def goal(self) -> np.ndarray:
        return np.asarray(self.state.goal, float)

    @property
    def active(self) -> bool:
        return self.armed and self.mode in ("offboard", "hold", "land")

    # ── commands ──
    def arm(self, on: bool) -> bool:
        """Arm, or disarm (only on the ground or parked); False when refused."""
        if self.mode == "crashed" or (not on and self.mode in ("offboard", "hold", "land")):
            return False
        self.armed = on
        return True

    def set_mode(self, mode: str, now: float) -> bool:
        """Enter ``offboard`` (only with a fresh set-point, as PX4), ``hold`` or ``land``; False when refused."""
        if self.mode in ("crashed", "landed") or (mode == "offboard" and now - self.setpoint_t > OFFBOARD_LOSS_S):
            return False
        if mode == "hold":
            self.hold_pos = self.pos
        self.mode, self.vel_integral = mode, np.zeros(3)
        return True

    def set_target(self, setpoint: dict, now: float) -> None:
        """A set-point in the env frame: any of ``pos`` [m], ``vel`` [m/s], ``acc`` [m/s²]."""
        self.setpoint, self.setpoint_t = setpoint, now

    # ── one step ──
    def command_accel(self, now: float) -> np.ndarray:
        """The acceleration [m/s², env frame] the mode asks for now."""
        if self.mode == "offboard" and now - self.setpoint_t > OFFBOARD_LOSS_S:
            self.set_mode("hold", now)
            self.event = "offboard set-points lost: holding position"
        if self.mode == "hold":
            target = {"pos": self.hold_pos, "vel": np.zeros(3)}
        elif self.mode == "land":
            target = {"vel": np.array([0.0, 0.0, -LAND_SPEED_MPS])}
        else:
            target = self.setpoint
        a = np.zeros(3)
        if "acc" in target:
            a += target["acc"]
        if "vel" in target:
            err = np.asarray(target["vel"]) - self.vel
            self.vel_integral += err * float(self.params.world.dt_s)
            a += KV * err + KI * self.vel_integral
        if "pos" in target:
            a += KP * (np.asarray(target["pos"]) - self.pos)
        return a

    def tick(self, now: float) -> None:
        """One env step when active (nothing while parked, landed or crashed)."""
        if not self.active:
            return
        action = np.clip(self.command_accel(now) / self.max_accel, -1.0, 1.0).astype(np.float32)
        prev_rot = self.rotation
        obs, state, _, _, _, info = self._step(eval_step_key(self.key, self.t), self.state, action, self.params)
        self.obs, self.state, self.t = np.asarray(obs), state, self.t + 1
        self.rotation = self._rotation()
        skew = prev_rot.T @ self.rotation
        dt = float(self.params.world.dt_s)
        self.rates = np.array([skew[2, 1] - skew[1, 2], skew[0, 2] - skew[2, 0], skew[1, 0] - skew[0, 1]]) / (2 * dt)
        self.supercap_v = supercap_step(self.supercap_v, float(state.power_w), dt, self.circuit)
        for flag, why in (("crash", "crashed into an obstacle"), ("out_of_bounds", "left the arena"),
                          ("depleted", "battery empty")):
            if bool(info[flag]):
                self.mode, self.armed, self.event = "crashed", False, why
                return
        if self.mode == "land" and self.pos[2] <= self.floor_z:
            self.mode, self.armed, self.event = "landed", False, "landed"

    # ── what the sensors say ──
    def ranges_m(self) -> np.ndarray:
        """The eight proximity readings [m] as the env's observation has them (noise included)."""
        return self.obs[8:16].astype(float) * float(self.params.world.sensor_range_m)

    @property
    def battery_pct(self) -> float:
        return float(self.state.battery)

    @property
    def harvest_w(self) -> float:
        """Harvested power of the last step [W] (at the episode's start: the hover power, as the env's)."""
        return float(self.state.power_w)
