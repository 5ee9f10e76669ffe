"""Energy-aware quadcopter navigation env: functional JAX core with gymnax 1.x signatures.

The paper's §3.1–3.3 and §4.1 world: a quadcopter in a 10 m cubic arena (±5 m per axis) with spherical
obstacles (8 of radius 0.6 m by default), a battery drained by flight and credited by piezoelectric harvesting,
and the Table 8 reward. The vehicle behind the acceleration command is pluggable (:mod:`piezonav.nav.dynamics`:
the paper's point mass or a quadrotor rigid body); parameters are in :mod:`piezonav.nav.params`, the layout and
sensors in :mod:`piezonav.nav.world`, the reward in :mod:`piezonav.nav.reward`.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from piezonav import episodes
from piezonav.nav import quadrotor as quad
from piezonav.nav.dynamics import Dynamics, make_dynamics
from piezonav.nav.params import MAX_OBSTACLES, TABLE_FIELDS, EnvParams, make_params
from piezonav.nav.reward import step_reward
from piezonav.nav.sensors import AXIS_RAYS, NUM_SENSORS, check_layout, ray_directions
from piezonav.nav.world import ray_distances, sample_world, step_noise, stop_outside
from piezonav.pytrees import pytree_dataclass

OBSERVATION_SIZE = 17

#: The 27 discrete actions, paper order (x slowest, z fastest).
DISC_ACTIONS = np.array(list(itertools.product((-1.0, 0.0, 1.0), repeat=3)), dtype=np.float32)

#: The paper layout's world-fixed sensor rays (indices 8–13 of the observation); 14 = goal direction, 15 = velocity
#: (:mod:`piezonav.nav.sensors`).
SENSOR_DIRECTIONS = AXIS_RAYS


@pytree_dataclass
class EnvState:
    pos: jax.Array  # (3,) m
    vel: jax.Array  # (3,) m/s
    goal: jax.Array  # (3,) m
    obstacles: jax.Array  # (3, max_obstacles) m, centres: rows x, y, z (structure of arrays, for speed)
    obstacle_mask: jax.Array  # (max_obstacles,) bool, active slots
    battery: jax.Array  # % in [0, 100]
    power_w: jax.Array  # harvested power of the last action, W
    time: jax.Array  # steps taken in this episode
    harvested_j: jax.Array
    climb_steps: jax.Array
    path_length_m: jax.Array
    episode_return: jax.Array
    vehicle: Any = ()  # the dynamics' own state (:mod:`piezonav.nav.dynamics`; empty for the point mass)


class DroneNavEnv:
    """Functional energy-aware navigation env; static configuration only, every method pure and jit/vmap-able:
    ``reset(key, params) -> (obs, state)`` and
    ``step(key, state, action, params) -> (obs, state, reward, terminated, truncated, info)``.
    ``step`` auto-resets: where ``info["done"]``, ``obs``/``state`` begin the next episode and
    ``info["final_obs"]`` is the last observation of the finished one. ``step_env`` is the same step
    without the reset. Everything an experiment varies is a traced leaf of :class:`EnvParams`.

    Dynamics (Δt = 0.05 s) and battery: :mod:`piezonav.nav.dynamics` (``dynamics="point-mass"``, the paper's, or
    ``"quadrotor"``). A wind disturbance ``w ~ N(0, wind_std²)`` (m/s², per axis, every step) acts on the vehicle.
    The harvested power comes from the params' table (by default the harvest FE model's P3 patch); the battery
    ``b ∈ [0, 100] %`` loses the vehicle's net drain each step.

    Observation (17, float32, all components clipped to the Box bounds)

    =====  =============================================  =============  ===============================
    index  quantity                                       range          normalisation
    =====  =============================================  =============  ===============================
    0–2    goal displacement (goal − position), x y z     [−1, 1]        / arena side (10 m)
    3–5    velocity, x y z                                [−1, 1]        / v_max (3 m/s)
    6      battery                                        [0, 1]         / 100 %
    7      goal distance                                  [0, 1]         / arena diagonal (10√3 m)
    8–15   proximity sensors (ray casts, see below)       [0, 1]         / sensor range (4 m); 1 = nothing
    16     harvested power of the last action             [0, 1]         / the vehicle's largest harvest
    =====  =============================================  =============  ===============================

    Sensors: 8 rays from the drone to the nearest obstacle surface or wall, capped at the VL53L1X-like range of
    4 m, in the static ``sensors`` layout (:mod:`piezonav.nav.sensors`): ``"paper"`` (the default, the
    reproduction's) reads ``+x, −x, +y, −y, +z, −z`` (world frame), then a ray along the unit goal direction and
    one along the velocity (the goal direction while ‖v‖ < 1 mm/s); ``"body"`` reads eight body-fixed sensors (the
    six faces, forward-left and forward-right) that turn with the quadrotor's attitude. Sensor noise: Gaussian with std
    ``noise_std`` (a fraction of the range) on the normalised readings, then clipped to [0, 1]. At reset, index 16
    holds what the vehicle harvests at rest (:meth:`~piezonav.nav.dynamics.Dynamics.initial_power_w`: the point
    mass's table at ``rpm_hover``, the quadrotor's frame table at its rotors' hover speed).

    Actions: continuous ``Box(−1, 1, (3,))``, scaled by ``max_accel_mps2`` (2 m/s²); discrete ``Discrete(27)``,
    index ``i`` → ``DISC_ACTIONS[i]`` ∈ {−1, 0, 1}³ in the paper's order (``i = 9·(ax+1) + 3·(ay+1) + (az+1)``),
    scaled the same way.

    Reward (Table 8; weights carry their sign; :func:`piezonav.nav.reward.step_reward`)

    =================  ==========================================  =========================================
    term               formula                                     active in reward_mode
    =================  ==========================================  =========================================
    step               ``w_step`` (−0.05)                          all
    progress           ``w_progress·(d_prev − d)`` (+2.0 per m)    all
    energy             ``w_energy_per_pct·Δb_net`` (−0.20 per %)   full, no_bat_scale
    harvest bonus      ``w_harvest_per_mw·P[mW]`` (+0.02 per mW)   all but standard, and only if harvest_bonus
    goal               ``goal_bonus·(1 + 0.5·b/100)`` (+200)       battery scaling in full, no_energy; else
                                                                   ``goal_bonus`` alone
    crash / out of     ``crash_penalty`` (−100)                    all
    bounds
    battery depleted   ``depletion_penalty`` (−50)                 all
    =================  ==========================================  =========================================

    ``harvest_bonus`` defaults to on (Table 8 lists it as part of the reward); the paper's headline
    "energy-aware" SAC rows (Tables 10, 11, 13) are the same reward with the bonus off. The energy term uses
    Δb_net before clipping; the goal bonus uses the battery after the step.

    Episode start: :func:`piezonav.nav.world.sample_world`. Terminated (mutually exclusive, in this priority):
    ``crash`` (drone centre within ``obstacle_radius_m + drone_radius_m`` of an active obstacle centre),
    ``out_of_bounds`` (any |p_i| > arena_half_m; with ``stop_in_arena`` also the stopping point outside the arena
    or near its floor, :func:`piezonav.nav.world.stop_outside` — the envelope ``piezonav fly`` holds the vehicle
    in), ``success`` (goal distance ≤ ``goal_radius_m``), ``depleted``
    (battery ≤ 0). Truncated: the step count reaches ``max_steps`` (500 = 25 s) without termination. Episode info:
    :mod:`piezonav.episodes`; ``climb_fraction`` counts the steps at or above ``climb_rpm`` (Table 2's climb).

    Evaluation (paper §3.5, "seed + 9999 offset"): episode ``i`` of seed ``s`` starts from ``reset(keys[i])`` with
    ``keys = piezonav.episodes.eval_episode_keys(s, n)``, and its step ``t`` is
    ``step(piezonav.episodes.eval_step_key(keys[i], t), …)``; the agents' evaluation, the trajectory recorder and the
    A*+PID baseline all use these helpers.
    """

    observation_size = OBSERVATION_SIZE
    action_size = 3
    num_actions = 27

    def __init__(self, discrete: bool = False, max_obstacles: int = MAX_OBSTACLES, dynamics: str = "point-mass",
                 quad_params: quad.QuadParams | None = None, sensors: str = "paper"):
        if not isinstance(max_obstacles, int) or not 0 <= max_obstacles <= MAX_OBSTACLES:
            raise ValueError(f"max_obstacles = {max_obstacles!r} is invalid; allowed: integer in [0, 16]")
        self.vehicle: Dynamics = make_dynamics(dynamics, quad_params)
        self.discrete = bool(discrete)
        self.max_obstacles = max_obstacles
        self.sensors = check_layout(sensors)

    @property
    def dynamics(self) -> str:
        """The vehicle's name (a key of :data:`piezonav.nav.dynamics.DYNAMICS`)."""
        return self.vehicle.name

    @property
    def quad_params(self) -> quad.QuadParams | None:
        """The quadrotor's nominal airframe, None for the point mass."""
        return self.vehicle.airframe

    def __repr__(self) -> str:
        return (f"DroneNavEnv(discrete={self.discrete}, max_obstacles={self.max_obstacles}, dynamics={self.dynamics!r}, "
                f"sensors={self.sensors!r})")

    def _key(self) -> tuple:
        return (self.discrete, self.max_obstacles, self.dynamics, self.vehicle.static_key(), self.sensors)

    # hashable by configuration so that jitted functions closing over / taking it statically are reused
    def __hash__(self) -> int:
        return hash(self._key())

    def __eq__(self, other: object) -> bool:
        return isinstance(other, DroneNavEnv) and self._key() == other._key()

    def default_params(self, **overrides) -> EnvParams:
        """The paper's params with the vehicle's own defaults (:meth:`Dynamics.default_overrides`) and ``overrides``;
        a harvest table in ``overrides`` (any of :data:`~piezonav.nav.params.TABLE_FIELDS`) replaces the vehicle's
        default table whole, as it replaces the paper's."""
        defaults = self.vehicle.default_overrides()
        if not set(TABLE_FIELDS).isdisjoint(overrides):
            defaults = {k: v for k, v in defaults.items() if k not in TABLE_FIELDS}
        return make_params(**{**defaults, **overrides})

    def check_params(self, params: EnvParams) -> None:
        """Concrete (non-traced) checks that depend on this env's static configuration."""
        n = np.asarray(params.world.num_obstacles)
        if np.any(n > self.max_obstacles):
            raise ValueError(
                f"EnvParams.num_obstacles = {n.tolist()} is invalid; allowed: ≤ max_obstacles = {self.max_obstacles} of this env"
            )

    # ── observation ──
    def sensor_directions(self, state: EnvState) -> jax.Array:
        """The 8 unit ray directions (8, 3) at ``state``, in the world frame (:func:`~piezonav.nav.sensors.ray_directions`)."""
        return ray_directions(self.sensors, state.pos, state.vel, state.goal, self.vehicle.rotation(state.vehicle))

    def sensor_distances_m(self, state: EnvState, params: EnvParams) -> jax.Array:
        """Noise-free ray-cast distances (m) of the 8 sensors, capped at the sensor range."""
        return ray_distances(
            state.pos,
            self.sensor_directions(state),
            state.obstacles,
            state.obstacle_mask,
            params.world.obstacle_radius_m,
            params.world.arena_half_m,
            params.world.sensor_range_m,
        )

    def get_obs(self, state: EnvState, params: EnvParams, noise: jax.Array | None = None) -> jax.Array:
        """17-dim observation; ``noise`` is a standard-normal (8,) draw scaled by ``noise_std``."""
        sens = self.sensor_distances_m(state, params) / params.world.sensor_range_m
        if noise is not None:
            sens = sens + params.world.noise_std * noise
        return self.observation(state.goal, state.pos, state.vel, state.battery, sens, state.power_w, params)

    def observation(self, goal, pos, vel, battery_pct, sensors, power_w, params: EnvParams) -> jax.Array:
        """The 17-dim observation (see the class docstring) from its physical parts: goal, position (m) and
        velocity (m/s) in the env frame, battery (%), the 8 sensor readings as fractions of the range, and the
        harvested power (W). Every part is clipped to its bound. The in-process step and the MAVLink runtime
        (:mod:`piezonav.deploy`, which has these parts from telemetry) both build it here."""
        goal, pos, vel = (jnp.asarray(x, jnp.float32) for x in (goal, pos, vel))
        side = 2.0 * params.world.arena_half_m
        disp = jnp.clip((goal - pos) / side, -1.0, 1.0)
        v = jnp.clip(vel / params.common.v_max_mps, -1.0, 1.0)
        bat = jnp.clip(jnp.asarray(battery_pct, jnp.float32) / 100.0, 0.0, 1.0)
        dist = jnp.clip(jnp.linalg.norm(goal - pos) / (side * math.sqrt(3.0)), 0.0, 1.0)
        sens = jnp.clip(jnp.asarray(sensors, jnp.float32), 0.0, 1.0)
        pw = jnp.clip(power_w / jnp.maximum(self.vehicle.max_power_w(params), 1e-30), 0.0, 1.0)
        return jnp.concatenate([disp, v, bat[None], dist[None], sens, pw[None]]).astype(jnp.float32)

    # ── reset ──
    def reset_env(self, key: jax.Array, params: EnvParams | None = None) -> tuple[jax.Array, EnvState]:
        """Start an episode: ``(obs, state)``. ``params=None`` uses this env's vehicle's :meth:`default_params`."""
        params = self.default_params() if params is None else params
        k_u, k_n = jax.random.split(key)
        start, goal, centers, mask = sample_world(k_u, params, self.max_obstacles)
        state = self._start(params, start, jnp.zeros(3, jnp.float32), goal, centers, mask, params.common.battery_init_pct,
                            jax.random.fold_in(key, 7))
        return self.get_obs(state, params, step_noise(k_n, NUM_SENSORS, params)), state

    reset = reset_env

    def init_state(
        self,
        params: EnvParams,
        pos: Any,
        goal: Any,
        obstacles: Any = (),
        vel: Any = (0.0, 0.0, 0.0),
        battery_pct: float | None = None,
    ) -> EnvState:
        """A hand-made episode start (scripted scenarios, tests): obstacle centres (k, 3), k ≤ max_obstacles."""
        c = np.asarray(obstacles, dtype=np.float32).reshape(-1, 3)
        if len(c) > self.max_obstacles:
            raise ValueError(f"{len(c)} obstacles given; this env holds at most {self.max_obstacles}")
        centers = np.zeros((3, self.max_obstacles), np.float32)
        centers[:, : len(c)] = c.T
        mask = np.arange(self.max_obstacles) < len(c)
        battery = params.common.battery_init_pct if battery_pct is None else battery_pct
        return self._start(params, jnp.asarray(pos, jnp.float32), jnp.asarray(vel, jnp.float32),
                           jnp.asarray(goal, jnp.float32), jnp.asarray(centers), jnp.asarray(mask),
                           jnp.asarray(battery, jnp.float32), None)

    def _start(self, params: EnvParams, pos, vel, goal, centers, mask, battery, key) -> EnvState:
        """The episode's first state: the vehicle at rest (:meth:`Dynamics.init`) harvesting what it harvests there
        (:meth:`Dynamics.initial_power_w`)."""
        f0 = jnp.float32(0.0)
        vehicle = self.vehicle.init(pos, params, key)
        return EnvState(pos=pos, vel=vel, goal=goal, obstacles=centers, obstacle_mask=mask, battery=battery,
                        power_w=self.vehicle.initial_power_w(vehicle, params), time=jnp.int32(0), harvested_j=f0,
                        climb_steps=jnp.int32(0), path_length_m=f0, episode_return=f0, vehicle=vehicle)

    # ── step ──
    def accel_from_action(self, action: jax.Array, params: EnvParams) -> jax.Array:
        """Commanded acceleration (m/s², (3,)) from a raw action (index when discrete)."""
        if self.discrete:
            i = jnp.clip(jnp.asarray(action, jnp.int32).reshape(()), 0, 26)  # arithmetic, not a gather
            a = (jnp.stack([i // 9, (i // 3) % 3, i % 3]) - 1).astype(jnp.float32)
        else:
            a = jnp.clip(jnp.asarray(action, jnp.float32).reshape(3), -1.0, 1.0)
        return a * params.common.max_accel_mps2

    def step_env(
        self, key: jax.Array, state: EnvState, action: jax.Array, params: EnvParams
    ) -> tuple[jax.Array, EnvState, jax.Array, jax.Array, jax.Array, dict[str, jax.Array]]:
        """One step without auto-reset (after termination the caller must reset)."""
        z = step_noise(key, 3 + NUM_SENSORS, params)
        acc = self.accel_from_action(action, params)
        vehicle, flight = self.vehicle.step(state.vehicle, state.pos, state.vel, acc, params.world.wind_std * z[:3],
                                            state.time, params)
        pos = flight.pos
        b_raw = state.battery - flight.drain_pct
        battery = jnp.clip(b_raw, 0.0, 100.0)

        d_prev = jnp.linalg.norm(state.goal - state.pos)
        d = jnp.linalg.norm(state.goal - pos)
        o = state.obstacles
        d_obs = jnp.sqrt((o[0] - pos[0]) ** 2 + (o[1] - pos[1]) ** 2 + (o[2] - pos[2]) ** 2)
        crash = jnp.any(state.obstacle_mask & (d_obs <= params.world.obstacle_radius_m + params.world.drone_radius_m))
        oob = (jnp.any(jnp.abs(pos) > params.world.arena_half_m)
               | ((params.world.stop_in_arena > 0) & stop_outside(pos, flight.vel, params))) & ~crash
        success = (d <= params.world.goal_radius_m) & ~crash & ~oob
        depleted = (b_raw <= 0.0) & ~crash & ~oob & ~success
        terminated = crash | oob | success | depleted
        time = state.time + 1
        truncated = (time >= params.world.max_steps) & ~terminated
        reward = step_reward(params, d_prev, d, flight.drain_pct, flight.power_w * 1e3, battery, success, crash, oob,
                             depleted)

        new = EnvState(
            pos=pos,
            vel=flight.vel,
            goal=state.goal,
            obstacles=state.obstacles,
            obstacle_mask=state.obstacle_mask,
            battery=battery,
            power_w=flight.power_w,
            time=time,
            harvested_j=state.harvested_j + flight.power_w * params.world.dt_s,
            climb_steps=state.climb_steps + (flight.rpm >= params.common.climb_rpm).astype(jnp.int32),
            path_length_m=state.path_length_m + jnp.linalg.norm(pos - state.pos),
            episode_return=state.episode_return + reward,
            vehicle=vehicle,
        )
        obs = self.get_obs(new, params, z[3:])
        info = {"done": terminated | truncated, **self._episode_stats(new, success, crash, oob, depleted, params),
                "final_obs": obs, "rpm": flight.rpm, **self.vehicle.episode_info(new.vehicle, flight)}
        return obs, new, reward.astype(jnp.float32), terminated, truncated, info

    @staticmethod
    def _episode_stats(new: EnvState, success, crash, oob, depleted, params: EnvParams) -> dict[str, jax.Array]:
        """The statistics every vehicle reports, in the order of :data:`piezonav.episodes.SCALARS`."""
        values = {"success": success, "crash": crash, "out_of_bounds": oob, "depleted": depleted,
                  "battery_used_pct": params.common.battery_init_pct - new.battery, "harvested_energy_j": new.harvested_j,
                  "climb_fraction": new.climb_steps / new.time.astype(jnp.float32), "path_length_m": new.path_length_m,
                  "steps": new.time, "episode_return": new.episode_return}
        return {k: values[k] for k in episodes.SCALARS}

    def step(
        self, key: jax.Array, state: EnvState, action: jax.Array, params: EnvParams
    ) -> tuple[jax.Array, EnvState, jax.Array, jax.Array, jax.Array, dict[str, jax.Array]]:
        """One step with auto-reset (see the class docstring).

        The step itself is exactly ``step_env(key, …)`` (same noise and wind); the reset, where the episode
        ended, starts from ``fold_in(key, 1)``. So a caller that stops at the episode's end (A*+PID, the
        trajectory recorder) can use ``step_env`` with the same keys and fly the same episode.
        """
        obs_st, st, reward, terminated, truncated, info = self.step_env(key, state, action, params)
        obs_re, st_re = self.reset_env(jax.random.fold_in(key, 1), params)
        done = info["done"]
        state = jax.tree.map(lambda r, s: jnp.where(done, r, s), st_re, st)
        obs = jnp.where(done, obs_re, obs_st)
        return obs, state, reward, terminated, truncated, info


def make_env(dynamics: str = "point-mass", discrete: bool = False, sensors: str = "paper",
             **overrides) -> tuple[DroneNavEnv, EnvParams]:
    """``(env, params)`` for ``dynamics`` and the ``sensors`` layout: the env's :meth:`~DroneNavEnv.default_params`
    with ``overrides``, checked against the env (what the CLI, the experiment runner and the trajectory recorder
    build)."""
    env = DroneNavEnv(discrete=discrete, dynamics=dynamics, sensors=sensors)
    params = env.default_params(**overrides)
    env.check_params(params)
    return env, params


#: The static keys of a run's env settings (the rest are :class:`EnvParams` overrides), with their defaults.
STATIC_SETTINGS = {"dynamics": "point-mass", "sensors": "paper"}


def env_from_settings(settings: dict, discrete: bool = False) -> tuple[DroneNavEnv, EnvParams]:
    """:func:`make_env` from a run's flat env settings: ``dynamics`` and ``sensors`` (:data:`STATIC_SETTINGS`,
    defaults where absent) and param overrides (what run configs, the experiment matrix and ONNX metadata hold)."""
    static = {k: settings.get(k, v) for k, v in STATIC_SETTINGS.items()}
    overrides = {k: v for k, v in settings.items() if k not in STATIC_SETTINGS}
    return make_env(static["dynamics"], discrete=discrete, sensors=static["sensors"], **overrides)


def spec_settings(env_spec: dict) -> dict:
    """The flat env settings of a recorded nav env spec ``{"name": "nav", "params": {...}, "dynamics"?, "sensors"?}``."""
    return {**env_spec.get("params", {}), **{k: env_spec[k] for k in STATIC_SETTINGS if k in env_spec}}
