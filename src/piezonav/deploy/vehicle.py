"""The simulated vehicle behind ``piezonav sitl``: the nav env's world and dynamics, an autopilot's flight modes,
ground contact, and the harvest chain's supercapacitor — no networking (that is :mod:`piezonav.deploy.sitl`).

Frames and the ground (the contract ``sitl`` and ``fly`` share): the env frame is ENU (x East, y North, z up) with
its origin at the arena's centre; the arena spans ±``arena_half_m`` (5 m) per axis and **the ground is the arena
floor z = −arena_half_m**. The world is evaluation episode ``episode`` of ``seed`` (the one ``piezonav evaluate``
flies as its episode ``episode``: same reset and step keys, so the same obstacles, sensor noise and wind), but the
vehicle starts **landed and disarmed on the floor directly below the episode's start**, (x0, y0, −arena_half):
:attr:`SimVehicle.home`, where it is armed — PX4's home and the origin of its local position.

While on the ground the vehicle rests (no env step: no fall-through, no sliding) until the mode's acceleration
climbs; every step that would take it below the floor ends on the floor (a hard stop, for the point mass and the
quadrotor alike), touching down slower than :data:`CRASH_SPEED_MPS` is a landing, faster a crash. From the ground
the vehicle takes off in ``takeoff`` (or in ``offboard`` on a climbing set-point); each :meth:`SimVehicle.tick` in
the air is one env step (``dt_s``) under the acceleration its mode asks for:

* ``offboard``: the last SET_POSITION_TARGET_LOCAL_NED, flown by PX4's cascade (its ``PositionControl``): the
  position error gives the velocity set-point ``v* = v_ff + k_pos·(p* − p)``, a PI loop on ``v* − v`` gives the
  acceleration, and the acceleration feed-forward adds to it — each term present only where the type mask gives it
  (acceleration alone: no loop). The integral is of the velocity error, so a position set-point is reached exactly
  (drag and attitude lag leave no offset) and a position-only set-point is damped by the velocity loop; as in PX4,
  the velocity set-point is limited (to the env's ``v_max_mps``) and the integral stops on an axis whose
  acceleration is saturated (anti-windup), so a far set-point is not overshot. Entered
  only while a set-point stream runs (:data:`STREAM_MIN_SETPOINTS` within :data:`STREAM_WINDOW_S`); no set-point
  for :data:`OFFBOARD_LOSS_S` → ``hold`` (PX4's offboard-loss failsafe);
* ``takeoff`` (PX4 AUTO.TAKEOFF): straight up at up to :data:`TAKEOFF_SPEED_MPS` (ramped up over
  :data:`TAKEOFF_RAMP_S`) to the take-off altitude above home (within :data:`TAKEOFF_DONE_M`), then ``hold``;
* ``hold`` (AUTO.LOITER): the position where it was entered;
* ``land`` (AUTO.LAND): down at :data:`LAND_SPEED_MPS`, horizontally still, until it touches the floor.

Armed on the ground, the vehicle disarms itself after :data:`DISARM_LAND_S` once it has landed (PX4
``COM_DISARM_LAND``), or after :data:`DISARM_PREFLIGHT_S` when it never took off (``COM_DISARM_PRFLT``); arming is
refused in the air, disarming too (PX4 without the force flag). The acceleration is clipped to the env's action
range, so a set-point means exactly what the policy's action means in the env. A crash (an obstacle, leaving the
arena through a wall or the ceiling, hitting the floor too fast) or an empty battery ends the flight (disarmed, the
reason in :attr:`SimVehicle.event`); reaching the goal does not — the vehicle does not know the goal.

Known limit (assumption): the obstacles are the env's spheres; the vertical line from the floor to the episode's
start is not checked free of them (``nav`` samples the start clear, not the column below it).
"""

from __future__ import annotations

import functools

import jax
import numpy as np

from piezonav.episodes import eval_episode_keys, eval_step_key
from piezonav.harvest.circuits.supercap import supercap_step
from piezonav.harvest.inputs.circuit_spec import CircuitSpec
from piezonav.nav.env import NUM_SENSORS, DroneNavEnv
from piezonav.nav.params import EnvParams
from piezonav.nav.world import step_noise
from piezonav.validation import require_int_range

#: Offboard is lost after this long without a set-point [s]: the period of PX4's documented minimum set-point rate
#: (> 2 Hz, PX4 user guide "Offboard Mode"); PX4 times the loss with ``COM_OF_LOSS_T``.
OFFBOARD_LOSS_S = 0.5
#: A set-point stream runs when at least this many set-points arrived within the last window [s] (> 2 Hz, as above).
STREAM_MIN_SETPOINTS, STREAM_WINDOW_S = 2, 0.5
#: Descent speed in ``land`` [m/s] (PX4's ``MPC_LAND_SPEED`` default, 0.7 m/s).
LAND_SPEED_MPS = 0.7
#: Climb speed in ``takeoff`` [m/s] (PX4's ``MPC_TKO_SPEED`` default, 1.5 m/s).
TAKEOFF_SPEED_MPS = 1.5
#: The take-off's climb speed ramps up from 0 over this time [s] (PX4's ``MPC_TKO_RAMP_T`` default, 3 s).
TAKEOFF_RAMP_S = 3.0
#: Default take-off altitude above home [m] (PX4's ``MIS_TAKEOFF_ALT`` default, 2.5 m).
TAKEOFF_ALT_M = 2.5
#: The take-off is complete within this height of its altitude [m] (assumption: PX4 switches to loiter when the
#: altitude is reached; 0.1 m is below the position noise that matters in a 10 m arena).
TAKEOFF_DONE_M = 0.1
#: Touching the floor faster than this [m/s] is a crash, slower a landing (assumption: an F450's landing gear takes
#: a 1 m/s touchdown, ≈ a free fall from 5 cm; PX4's land detector has no crash speed).
CRASH_SPEED_MPS = 1.0
#: Auto-disarm on the ground [s]: after a landing (PX4 ``COM_DISARM_LAND`` default 2 s) and when armed but never
#: taken off (PX4 ``COM_DISARM_PRFLT`` default 10 s).
DISARM_LAND_S, DISARM_PREFLIGHT_S = 2.0, 10.0
#: Position loop gain k_pos [1/s]: position error → velocity set-point (PX4's ``MPC_Z_P`` default 1.0;
#: ``MPC_XY_P`` is 0.95). It also closes the take-off's height → climb-speed loop.
K_POS = 1.0
#: Velocity loop gains: k_v [1/s], velocity error → acceleration, and its integral gain k_i [1/s²] (assumption: the
#: closed position loop of a point mass, s³ + k_v·s² + (k_v·k_pos + k_i)·s + k_i·k_pos, has its poles at −0.64 and
#: −0.68 ± 1.63j 1/s — settled in ≈ 6 s, slow against the 20 Hz step, fast against a 25 s episode; a k_i of 0.5 leaves
#: the landing 14 % slow against the point mass's drag). A 2.45 m position step overshoots by 1 % (point mass) and
#: 0.1 % (quadrotor): ``test_an_offboard_position_set_point_is_reached_exactly_and_damped``.
KV, KI = 2.0, 2.0


@functools.cache
def _compiled(env: DroneNavEnv):
    """The env's jitted reset, step and observation (one compile per env configuration)."""
    def observe(state, key, params):
        return env.get_obs(state, params, step_noise(key, NUM_SENSORS, params))
    return jax.jit(env.reset), jax.jit(env.step_env), jax.jit(observe)


def world_goal(env: DroneNavEnv, params: EnvParams, seed: int, episode: int) -> np.ndarray:
    """The goal [m, env frame] of evaluation ``episode`` of ``seed`` (the world ``piezonav sitl --world`` flies)."""
    require_int_range("episode", episode, 0, 9_999)
    reset = _compiled(env)[0]
    return np.asarray(reset(eval_episode_keys(seed, episode + 1)[episode], params)[1].goal, float)


def world_home(env: DroneNavEnv, params: EnvParams, seed: int, episode: int) -> np.ndarray:
    """Home [m, env frame] of evaluation ``episode`` of ``seed``: the floor point below its start, where the sitl
    vehicle stands and the origin of its LOCAL_POSITION_NED (env position = home + ENU of the local position)."""
    require_int_range("episode", episode, 0, 9_999)
    start = np.asarray(_compiled(env)[0](eval_episode_keys(seed, episode + 1)[episode], params)[1].pos, float)
    return np.array([start[0], start[1], -float(params.world.arena_half_m)])


def on_floor(state, floor_z: float):
    """``state`` resting on the floor: at height ``floor_z`` [m], still, and — for a vehicle whose own state carries
    a rigid body (the quadrotor's ``body``) — that body there too, level and without rates."""
    pos = state.pos.at[2].set(floor_z)
    vel = state.vel * 0.0
    vehicle = state.vehicle
    body = getattr(vehicle, "body", None)
    if body is not None:
        body = body.replace(pos=pos, vel=vel, quat=body.quat * 0.0 + np.array([1.0, 0, 0, 0], np.float32),
                            rates=body.rates * 0.0)
        vehicle = vehicle.replace(body=body)
    return state.replace(pos=pos, vel=vel, vehicle=vehicle)


class SimVehicle:
    """One episode's vehicle: its env state, mode, set-point, ground contact and supercapacitor (voltage in V)."""

    def __init__(self, env: DroneNavEnv, params: EnvParams, seed: int = 0, episode: int = 0,
                 circuit: CircuitSpec | None = None):
        if env.discrete:
            raise ValueError("the simulated vehicle takes accelerations: build it on a continuous env")
        require_int_range("episode", episode, 0, 9_999)
        self.env, self.params = env, params
        self.circuit = CircuitSpec(kind="ltc3588") if circuit is None else circuit
        self._reset, self._step, self._observe = _compiled(env)
        self.key = eval_episode_keys(seed, episode + 1)[episode]
        self.floor_z = -float(params.world.arena_half_m)
        _, start = self._reset(self.key, params)
        self.start = np.asarray(start.pos, float)           # the episode's (mid-air) start
        self.state = on_floor(start, self.floor_z)
        self.obs = np.asarray(self._observe(self.state, jax.random.split(self.key)[1], params))
        self.home = self.pos                                 # on the floor below the start
        self.t = 0                                           # env steps flown
        self.mode = "parked"
        self.armed = False
        self.on_ground = True
        self.flew = False                                    # left the ground since it was armed
        self.ground_t = 0.0                                  # since when it is armed on the ground [s]
        self.setpoint: dict = {}
        self.setpoint_times: list[float] = []
        self.vel_integral = np.zeros(3)
        self.hold_pos = self.pos
        self.takeoff_z, self.climb_sp = self.floor_z, 0.0          # take-off: altitude [m], climb set-point [m/s]
        self.supercap_v = 0.0
        self.event = ""                                      # the last thing that happened, for STATUSTEXT
        self.max_accel = float(params.common.max_accel_mps2)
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
    def height_m(self) -> float:
        """Height above home [m]."""
        return float(self.pos[2] - self.home[2])

    # ── commands ──
    def arm(self, on: bool, now: float = 0.0) -> bool:
        """Arm or disarm, only on the ground (as PX4 without the force flag; asking for the state it is in is
        accepted, as PX4 does); False when refused."""
        if on == self.armed and self.mode != "crashed":
            return True
        if self.mode == "crashed" or not self.on_ground:
            return False
        if on and not self.armed:
            self.flew, self.ground_t = False, now
        self.armed = on
        return True

    def streaming(self, now: float) -> bool:
        """Whether a set-point stream runs: :data:`STREAM_MIN_SETPOINTS` within the last :data:`STREAM_WINDOW_S`."""
        return sum(now - STREAM_WINDOW_S < t <= now + 1e-9 for t in self.setpoint_times) >= STREAM_MIN_SETPOINTS

    def set_mode(self, mode: str, now: float) -> bool:
        """Enter ``offboard`` (only while a set-point stream runs, as PX4), ``hold``, ``land`` or ``takeoff`` (to
        :data:`TAKEOFF_ALT_M`); False when refused."""
        if self.mode == "crashed" or (mode == "offboard" and not self.streaming(now)):
            return False
        if mode == "takeoff":
            return self.takeoff(TAKEOFF_ALT_M)
        if mode == "hold":
            self.hold_pos = self.pos
        self.mode, self.vel_integral = mode, np.zeros(3)
        return True

    def takeoff(self, altitude_m: float) -> bool:
        """Climb straight up to ``altitude_m`` [m above home] (armed only, below the arena's ceiling); False when
        refused."""
        ceiling = 2.0 * float(self.params.world.arena_half_m) - TAKEOFF_DONE_M
        if self.mode == "crashed" or not self.armed or not 0.0 < altitude_m < ceiling:
            return False
        self.mode, self.vel_integral = "takeoff", np.zeros(3)
        self.takeoff_z, self.hold_pos, self.climb_sp = self.home[2] + altitude_m, self.pos, 0.0
        return True

    def set_target(self, setpoint: dict, now: float) -> None:
        """A set-point in the env frame: any of ``pos`` [m], ``vel`` [m/s], ``acc`` [m/s²]."""
        self.setpoint, self.setpoint_times = setpoint, [*self.setpoint_times[-7:], now]

    @property
    def setpoint_t(self) -> float:
        """When the last set-point arrived [s] (−∞: never)."""
        return self.setpoint_times[-1] if self.setpoint_times else -np.inf

    # ── one step ──
    def _target(self, now: float) -> dict:
        """The set-point the mode flies now (offboard's own, or the autopilot's)."""
        if self.mode == "offboard" and now - self.setpoint_t > OFFBOARD_LOSS_S:
            self.set_mode("hold", now)
            self.event = "offboard set-points lost: holding position"
        if self.mode == "hold":
            return {"pos": self.hold_pos}
        if self.mode == "land":
            return {"vel": np.array([0.0, 0.0, -LAND_SPEED_MPS])}
        if self.mode == "takeoff":
            ramp = self.climb_sp + TAKEOFF_SPEED_MPS / TAKEOFF_RAMP_S * float(self.params.world.dt_s)
            climb = min(np.clip(K_POS * (self.takeoff_z - self.pos[2]), -TAKEOFF_SPEED_MPS, TAKEOFF_SPEED_MPS), ramp)
            self.climb_sp = climb
            return {"vel": np.array([*(K_POS * (self.hold_pos[:2] - self.pos[:2])), climb])}
        return self.setpoint if self.mode == "offboard" else {}

    def command_accel(self, now: float) -> np.ndarray:
        """The acceleration [m/s², env frame] the mode asks for now: the feed-forward plus, where the target has a
        position or a velocity, the PI velocity loop on ``v* = v_ff + k_pos·(p* − p)``."""
        target = self._target(now)
        a = np.zeros(3)
        if "acc" in target:
            a += target["acc"]
        if "pos" in target or "vel" in target:
            v_sp = np.asarray(target.get("vel", np.zeros(3)), float)
            if "pos" in target:
                v_sp = v_sp + K_POS * (np.asarray(target["pos"]) - self.pos)
            v_max = float(self.params.common.v_max_mps)              # PX4 limits it too (MPC_XY_VEL_MAX)
            v_sp = v_sp * min(1.0, v_max / max(float(np.linalg.norm(v_sp)), 1e-12))
            err = v_sp - self.vel
            a += KV * err
            # anti-windup (PX4's velocity controller): no integration on an axis whose command is saturated
            # and whose error would push it further out
            ahead = a + KI * self.vel_integral
            winds_up = (np.abs(ahead) >= self.max_accel) & (err * ahead > 0.0)
            self.vel_integral += np.where(winds_up, 0.0, err * float(self.params.world.dt_s))
            a += KI * self.vel_integral
        return a

    def tick(self, now: float) -> None:
        """One env step of an armed vehicle in the air, or one that lifts off; on the ground, the auto-disarm."""
        if not self.armed or self.mode == "crashed":
            return
        accel = self.command_accel(now)
        if self.on_ground and (accel[2] <= 0.0 or self.mode in ("hold", "land")):
            self.vel_integral = np.zeros(3)                # resting: the loops do not wind up on the ground
            self._auto_disarm(now)
            return
        action = np.clip(accel / self.max_accel, -1.0, 1.0).astype(np.float32)
        prev_rot, v_before = self.rotation, self.vel
        obs, state, _, _, _, info = self._step(eval_step_key(self.key, self.t), self.state, action, self.params)
        self.obs, self.state, self.t = np.asarray(obs), state, self.t + 1
        touched = float(state.pos[2]) <= self.floor_z
        if touched:
            self._touch_down(eval_step_key(self.key, self.t - 1), max(-v_before[2], -float(state.vel[2])), now)
        else:
            self.on_ground, self.flew = False, True
        self._after_step(prev_rot, bool(info["crash"]))
        if self.mode == "takeoff" and abs(self.pos[2] - self.takeoff_z) < TAKEOFF_DONE_M:
            self.set_mode("hold", now)                   # loiter where the altitude was reached

    def _touch_down(self, key, speed: float, now: float) -> None:
        """The floor stops the step: rest on it; faster than :data:`CRASH_SPEED_MPS` [m/s] is a crash."""
        self.state = on_floor(self.state, self.floor_z)
        _, k_n = jax.random.split(key)
        self.obs = np.asarray(self._observe(self.state, k_n, self.params))  # the sensors where it stopped
        if speed > CRASH_SPEED_MPS:
            self.mode, self.armed, self.event = "crashed", False, f"hit the ground at {speed:.1f} m/s"
        elif not self.on_ground:
            self.on_ground, self.ground_t, self.event = True, now, "landed"

    def _after_step(self, prev_rot: np.ndarray, crash: bool) -> None:
        """Attitude rates, the supercapacitor, and the ends of a flight: an obstacle, a wall, the ceiling, the battery."""
        self.rotation = self._rotation()
        skew = prev_rot.T @ self.rotation
        dt = float(self.params.world.dt_s)
        self.rates = np.array([skew[2, 1] - skew[1, 2], skew[0, 2] - skew[2, 0], skew[1, 0] - skew[0, 1]]) / (2 * dt)
        self.supercap_v = supercap_step(self.supercap_v, float(self.state.power_w), dt, self.circuit)
        half = float(self.params.world.arena_half_m)
        outside = bool(np.any(np.abs(self.pos[:2]) > half) or self.pos[2] > half)
        for flag, why in ((crash, "crashed into an obstacle"), (outside, "left the arena"),
                          (self.battery_pct <= 0.0, "battery empty")):
            if flag:
                self.mode, self.armed, self.event = "crashed", False, why
                return

    def _auto_disarm(self, now: float) -> None:
        """PX4's auto-disarm on the ground: :data:`DISARM_LAND_S` after a landing, :data:`DISARM_PREFLIGHT_S` when it
        never took off."""
        wait = DISARM_LAND_S if self.flew else DISARM_PREFLIGHT_S
        if now - self.ground_t >= wait:
            self.armed = False
            self.event = "landed: disarmed" if self.flew else "disarmed: no take-off"

    # ── what the sensors say ──
    def ranges_m(self) -> np.ndarray:
        """The eight proximity readings [m] as the env's observation has them (noise included)."""
        return self.obs[8:16].astype(float) * float(self.params.world.sensor_range_m)

    @property
    def battery_pct(self) -> float:
        return float(self.state.battery)

    @property
    def harvest_w(self) -> float:
        """Harvested power of the last step [W]; 0 on the ground (assumption: motors stopped or idling, below the
        flight speeds the harvest tables start at)."""
        return 0.0 if self.on_ground else float(self.state.power_w)
