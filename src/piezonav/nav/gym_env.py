"""Gymnasium wrapper of :class:`piezonav.nav.env.DroneNavEnv` (registered as ``"piezonav/DroneNav-v0"``, and
with the quadrotor dynamics as ``"piezonav/DroneNavQuad-v0"``).

``gymnasium.make("piezonav/DroneNav-v0", discrete=False, render_mode=None, **params)``: the keyword
arguments other than ``discrete``, ``max_obstacles``, ``dynamics``, ``sensors`` (the layout,
:mod:`piezonav.nav.sensors`) and ``render_mode`` go to
:func:`piezonav.nav.env.make_params` (validated at construction: a bad value raises ``ValueError``), or
pass a ready ``params=EnvParams``. Spaces: ``Box(−1, 1, (3,), float32)`` actions, or ``Discrete(27)``
when ``discrete=True``; ``Box((17,), float32)`` observations with the bounds of the env docstring.

The wrapper steps the jitted functional core without auto-reset (Gymnasium's convention: the caller
resets after ``terminated or truncated``); truncation at ``max_steps`` comes from the core, so no
``TimeLimit`` wrapper is added. Episode statistics appear in ``info`` on the final step: scalars as Python
numbers, the quadrotor's per-motor and per-arm values (``motor_rpm``, ``arm_harvested_energy_j``) as NumPy
arrays of shape (4,). In ``gymnasium.vector.AsyncVectorEnv`` pass ``context="spawn"`` (or ``"forkserver"``):
the default ``fork`` copies a process whose JAX runtime is already running, and the children can deadlock;
name the env as ``"piezonav.nav:piezonav/DroneNav-v0"`` so a spawned worker imports the package that registers
it. Actions are checked: a wrong shape, NaN or inf raises ``ValueError``; finite continuous actions outside
[−1, 1] are clipped (as in the core). ``render_mode="rgb_array"`` draws top (x–y) and side (x–z) views of the arena,
obstacles, start, goal and trajectory with Matplotlib's Agg canvas; for the quadrotor also its four arms
as they are tilted (drawn × 3 for visibility) and the tilt in the title.
"""

from __future__ import annotations

import functools
from typing import Any

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces

from piezonav.nav.env import (
    MAX_OBSTACLES,
    NUM_SENSORS,
    OBSERVATION_SIZE,
    DroneNavEnv,
    EnvParams,
    EnvState,
)

ENV_ID = "piezonav/DroneNav-v0"
QUAD_ENV_ID = "piezonav/DroneNavQuad-v0"

_OBS_LOW = np.concatenate([-np.ones(6), np.zeros(2 + NUM_SENSORS + 1)]).astype(np.float32)
_OBS_HIGH = np.ones(OBSERVATION_SIZE, dtype=np.float32)


@functools.lru_cache(maxsize=8)
def _compiled(core: DroneNavEnv) -> tuple[Any, Any]:
    # shared by all wrappers of an equal core (DroneNavEnv hashes by its static configuration)
    return jax.jit(core.reset_env), jax.jit(core.step_env)


def _host_value(value: Any) -> bool | int | float | np.ndarray:
    """An info value on the host: a scalar as a Python bool / int / float, a vector (per motor, per arm) as a
    NumPy array."""
    v = np.asarray(value)
    if v.ndim:
        return v.copy()
    return bool(v) if v.dtype == bool else (int(v) if v.dtype.kind in "iu" else float(v))


class DroneNavGymEnv(gym.Env):
    """Gymnasium ``Env`` over the functional JAX core (one environment, host-side NumPy I/O)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        discrete: bool = False,
        max_obstacles: int = MAX_OBSTACLES,
        render_mode: str | None = None,
        params: EnvParams | None = None,
        dynamics: str = "point-mass",
        sensors: str = "paper",
        **param_overrides: Any,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r} is invalid; allowed: None or 'rgb_array'")
        if params is not None and param_overrides:
            raise ValueError("pass either params= or parameter keywords, not both")
        self.core = DroneNavEnv(discrete=discrete, max_obstacles=max_obstacles, dynamics=dynamics, sensors=sensors)
        self.params = params if params is not None else self.core.default_params(**param_overrides)
        if np.ndim(self.params.world.num_obstacles) != 0:
            raise ValueError("params must be a single (unbatched) EnvParams")
        self.core.check_params(self.params)
        self.render_mode = render_mode
        self.observation_space = spaces.Box(_OBS_LOW, _OBS_HIGH, dtype=np.float32)
        if discrete:
            self.action_space: spaces.Space = spaces.Discrete(self.core.num_actions)
        else:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self._reset_fn, self._step_fn = _compiled(self.core)
        self._key: jax.Array | None = None
        self._state: EnvState | None = None
        self._needs_reset = True
        self._trajectory: list[np.ndarray] = []

    # ── helpers ──
    def _check_action(self, action: Any) -> jax.Array:
        if self.core.discrete:
            arr = np.asarray(action)
            if arr.shape not in ((), (1,)) or not np.issubdtype(arr.dtype, np.number):
                raise ValueError(f"action must be an integer in [0, 27), got {action!r}")
            x = float(arr.reshape(()))
            if not np.isfinite(x) or x != int(x) or not 0 <= int(x) < self.core.num_actions:
                raise ValueError(f"action must be an integer in [0, 27), got {action!r}")
            return jnp.int32(int(x))
        try:
            arr = np.asarray(action, dtype=np.float32)
        except (TypeError, ValueError):
            raise ValueError(f"action must be a float array of shape (3,), got {action!r}") from None
        if arr.shape != (3,):
            raise ValueError(f"action must have shape (3,), got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"action must be finite (no NaN/inf), got {arr.tolist()}")
        return jnp.asarray(arr)

    def _next_key(self) -> jax.Array:
        assert self._key is not None
        self._key, sub = jax.random.split(self._key)
        return sub

    # ── Gymnasium API ──
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None or self._key is None:
            # derive the JAX key from Gymnasium's seeded generator: same seed, same episodes
            self._key = jax.random.PRNGKey(int(self.np_random.integers(0, 2**31 - 1)))
        obs, self._state = self._reset_fn(self._next_key(), self.params)
        self._needs_reset = False
        self._trajectory = [np.asarray(self._state.pos, dtype=np.float64)]
        return np.asarray(obs, dtype=np.float32), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._state is None or self._needs_reset:
            raise RuntimeError("call reset() before step() (and after an episode ends)")
        a = self._check_action(action)
        obs, self._state, reward, term, trunc, info = self._step_fn(self._next_key(), self._state, a, self.params)
        terminated, truncated = bool(term), bool(trunc)
        self._needs_reset = terminated or truncated
        self._trajectory.append(np.asarray(self._state.pos, dtype=np.float64))
        out = {k: _host_value(v) for k, v in info.items() if k not in ("final_obs", "done")} if self._needs_reset else {}
        return np.asarray(obs, dtype=np.float32), float(reward), terminated, truncated, out

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; use render_mode='rgb_array'")
            return None
        if self._state is None:
            raise RuntimeError("call reset() before render()")
        return render_rgb(self._state, self.params, np.asarray(self._trajectory), vehicle=self.core.vehicle)

    def close(self) -> None:
        self._state = None


def render_rgb(
    state: EnvState, params: EnvParams, trajectory: np.ndarray | None = None, size_px: tuple[int, int] = (800, 400),
    vehicle=None,
) -> np.ndarray:
    """(H, W, 3) uint8 image: top (x–y) and side (x–z) views of one (unbatched) state (with the attitude and arms
    of a ``vehicle`` that has them, :mod:`piezonav.nav.dynamics`)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    half = float(params.world.arena_half_m)
    radius = float(params.world.obstacle_radius_m)
    goal_r = float(params.world.goal_radius_m)
    centers = np.asarray(state.obstacles).T[np.asarray(state.obstacle_mask)]
    traj = np.asarray(trajectory if trajectory is not None else np.asarray(state.pos)[None])
    goal = np.asarray(state.goal)
    rotation = None if vehicle is None else vehicle.rotation(state.vehicle)
    rot = None if rotation is None else np.asarray(rotation)
    dpi = 100
    fig = Figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    for ax, (i, j), title in zip(fig.subplots(1, 2), ((0, 1), (0, 2)), ("top view (x–y)", "side view (x–z)"), strict=True):
        ax.set_xlim(-half, half)
        ax.set_ylim(-half, half)
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("x (m)", fontsize=8)
        ax.set_ylabel(("y", "z")[j - 1] + " (m)", fontsize=8)
        ax.tick_params(labelsize=7)
        for c in centers:
            ax.add_patch(Circle((c[i], c[j]), radius, color="0.45", alpha=0.6))
        ax.add_patch(Circle((goal[i], goal[j]), goal_r, color="tab:green", alpha=0.35))
        ax.plot(traj[:, i], traj[:, j], "-", color="tab:blue", lw=1.2)
        ax.plot(traj[0, i], traj[0, j], "o", color="tab:blue", ms=5)
        ax.plot(traj[-1, i], traj[-1, j], "^", color="tab:red", ms=6)
        if rot is not None:
            ang = np.asarray(vehicle.airframe.rotor_angles_rad)
            arms = 3.0 * float(vehicle.airframe.arm_m) * np.stack([np.cos(ang), np.sin(ang), np.zeros(4)])
            tips = np.asarray(state.pos)[:, None] + rot @ arms
            for k in range(4):
                ax.plot([traj[-1, i], tips[i, k]], [traj[-1, j], tips[j, k]], "-", color=("k", "tab:orange")[k % 2], lw=1.5)
    title = f"battery {float(state.battery):.1f} %   step {int(state.time)}"
    if rot is not None:
        tilt = np.degrees(np.arccos(np.clip(rot[2, 2], -1.0, 1.0)))
        title += f"   tilt {tilt:.1f}°"
    fig.suptitle(title, fontsize=9)
    canvas.draw()
    img = np.asarray(canvas.buffer_rgba())[..., :3].copy()
    return img
