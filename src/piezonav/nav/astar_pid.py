"""Classical baseline (paper §5.3): A* on a 3-D occupancy grid with obstacle inflation + PID tracking.

The planner knows the obstacles (it reads them from the episode's initial state), as in the paper.

Planning (NumPy, host side)
    The arena minus ``wall_margin_m`` is discretised at ``grid_resolution_m``; a cell is occupied when its
    centre is within ``obstacle_radius + drone_radius + inflation_m`` of an active obstacle centre. A*
    searches the 26-connected grid (Euclidean step costs, Euclidean heuristic, so the path is optimal on the
    grid). The cell path is then shortened by greedy line-of-sight "string pulling" checked against the
    exact spheres (segment–centre distance ≥ inflated radius, segment inside the margin box), which gives
    a near-shortest path of a few straight segments.

Tracking (JAX, through the env's own ``step_env``: same dynamics, battery and reward)
    Pure pursuit along the legs: the drone aims ``lookahead_m`` down the current leg from its closest
    point on it (so cross-track error is corrected), and switches to the next leg within
    ``waypoint_switch_m`` of the waypoint or once past it. The desired velocity points at that aim
    point with a speed that is ``cruise_speed_mps`` on straight legs and
    limited before a turn so that the braking distance (at ``brake_accel_mps2``) reaches the corner speed,
    which depends on the turn angle (``corner_speed_mps`` for a 90° turn, full speed for none). The goal
    is flown through, not stopped at (success is entering the goal sphere). A PID on the velocity error,
    plus a feed-forward that cancels the linear drag, gives the acceleration command, scaled down as a
    whole vector when a component exceeds the action box (a per-axis clip would bend the direction).

Evaluation: the agents' evaluation episodes (:func:`piezonav.episodes.eval_episode_keys` and
:func:`piezonav.episodes.eval_step_key`, the paper's seed + 9999 offset), flown with the same step, so
A*+PID and the agents face the same worlds, sensor noise and wind (``env.step`` is ``step_env`` plus the reset).
"""

from __future__ import annotations

import functools
import heapq
import itertools
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from piezonav import episodes
from piezonav.episodes import across_seeds, episode_means, eval_episode_keys, eval_step_key
from piezonav.nav.env import DroneNavEnv, EnvState
from piezonav.nav.params import EnvParams

#: The env's episode statistics (:mod:`piezonav.episodes`) and whether the episode ran to ``max_steps``.
METRIC_KEYS = (*episodes.SCALARS, "truncated")


@dataclass(frozen=True)
class AStarPIDConfig:
    """Planner and controller settings (SI units). Validated on construction."""

    grid_resolution_m: float = 0.25
    inflation_m: float = 0.35
    wall_margin_m: float = 0.4
    max_waypoints: int = 48
    cruise_speed_mps: float = 2.6
    corner_speed_mps: float = 1.2
    brake_accel_mps2: float = 1.2
    waypoint_switch_m: float = 0.45
    lookahead_m: float = 0.6
    kp: float = 4.0
    ki: float = 0.5
    kd: float = 0.02
    integral_limit: float = 1.0

    def __post_init__(self) -> None:
        ranges = {
            "grid_resolution_m": (0.05, 2.0),
            "inflation_m": (0.0, 5.0),
            "wall_margin_m": (0.0, 5.0),
            "max_waypoints": (2, 4096),
            "cruise_speed_mps": (0.05, 100.0),
            "corner_speed_mps": (0.0, 100.0),
            "brake_accel_mps2": (0.01, 100.0),
            "waypoint_switch_m": (0.01, 10.0),
            "lookahead_m": (0.0, 10.0),
            "kp": (0.0, 1e3),
            "ki": (0.0, 1e3),
            "kd": (0.0, 1e3),
            "integral_limit": (0.0, 1e3),
        }
        for f in fields(self):
            v = getattr(self, f.name)
            lo, hi = ranges[f.name]
            ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and lo <= v <= hi
            if f.name == "max_waypoints":
                ok = ok and isinstance(v, int)
            if not ok:
                raise ValueError(f"AStarPIDConfig.{f.name} = {v!r} is invalid; allowed: [{lo:g}, {hi:g}]")


# ── planning ───────────────────────────────────────────────────────────────────────────────────────────

_NEIGHBOURS = np.array([d for d in itertools.product((-1, 0, 1), repeat=3) if d != (0, 0, 0)], dtype=np.int64)
_NEIGHBOUR_COST = np.linalg.norm(_NEIGHBOURS, axis=1)


def segment_clear(a: np.ndarray, b: np.ndarray, centers: np.ndarray, clearance: float, box_half: float) -> bool:
    """True when segment a–b stays ≥ ``clearance`` from every centre and inside the box |x_i| ≤ box_half."""
    if np.any(np.abs(a) > box_half + 1e-9) or np.any(np.abs(b) > box_half + 1e-9):
        return False
    if len(centers) == 0:
        return True
    ab = b - a
    denom = float(ab @ ab)
    t = np.zeros(len(centers)) if denom == 0.0 else np.clip((centers - a) @ ab / denom, 0.0, 1.0)
    closest = a + t[:, None] * ab
    return bool(np.all(np.linalg.norm(centers - closest, axis=1) >= clearance))


def astar_grid(occupied: np.ndarray, start: tuple[int, int, int], goal: tuple[int, int, int]) -> list | None:
    """Shortest 26-connected path of free cells from ``start`` to ``goal`` (list of index triples)."""
    shape = occupied.shape
    if occupied[start] or occupied[goal]:
        return None
    goal_arr = np.array(goal, dtype=float)
    g_cost = {start: 0.0}
    parent: dict[tuple, tuple | None] = {start: None}
    closed: set[tuple] = set()
    counter = itertools.count()
    heap = [(float(np.linalg.norm(np.array(start) - goal_arr)), next(counter), start)]
    while heap:
        _, _, node = heapq.heappop(heap)
        if node in closed:
            continue
        if node == goal:
            path = []
            while node is not None:
                path.append(node)
                node = parent[node]
            return path[::-1]
        closed.add(node)
        nbrs = np.array(node) + _NEIGHBOURS
        inside = np.all((nbrs >= 0) & (nbrs < np.array(shape)), axis=1)
        g0 = g_cost[node]
        for nb, cost in zip(nbrs[inside], _NEIGHBOUR_COST[inside], strict=True):
            t = (int(nb[0]), int(nb[1]), int(nb[2]))
            if occupied[t] or t in closed:
                continue
            g = g0 + float(cost)
            if g < g_cost.get(t, math.inf):
                g_cost[t] = g
                parent[t] = node
                h = math.dist(t, goal)
                heapq.heappush(heap, (g + h, next(counter), t))
    return None


def plan_path(
    start: np.ndarray,
    goal: np.ndarray,
    centers: np.ndarray,
    obstacle_radius: float,
    arena_half: float,
    config: AStarPIDConfig = AStarPIDConfig(),
    drone_radius: float = 0.0,
) -> tuple[np.ndarray, bool]:
    """Waypoints (K, 3) from ``start`` to ``goal`` around the (active) ``centers``; and whether A* found
    a path (if not, the straight line is returned)."""
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    clearance = obstacle_radius + drone_radius + config.inflation_m
    box = arena_half - config.wall_margin_m
    n = int(math.floor(2 * box / config.grid_resolution_m)) + 1
    axis = -box + config.grid_resolution_m * np.arange(n)
    gx, gy, gz = np.meshgrid(axis, axis, axis, indexing="ij")
    cells = np.stack([gx, gy, gz], axis=-1)
    occupied = np.zeros((n, n, n), dtype=bool)
    for c in centers:
        occupied |= np.linalg.norm(cells - c, axis=-1) < clearance

    def nearest_free(p: np.ndarray) -> tuple[int, int, int] | None:
        free = np.argwhere(~occupied)
        if len(free) == 0:
            return None
        k = np.argmin(np.linalg.norm(cells[~occupied] - p, axis=1))
        return tuple(int(i) for i in free[k])

    s_idx, g_idx = nearest_free(start), nearest_free(goal)
    cell_path = astar_grid(occupied, s_idx, g_idx) if s_idx is not None and g_idx is not None else None
    if cell_path is None:
        return np.stack([start, goal]), False
    pts = [start] + [cells[i] for i in cell_path] + [goal]
    # string pulling on the exact geometry (consecutive points are always accepted)
    out = [pts[0]]
    i = 0
    while i < len(pts) - 1:
        j = len(pts) - 1
        while j > i + 1 and not segment_clear(pts[i], pts[j], centers, clearance, box + 1e-6):
            j -= 1
        out.append(pts[j])
        i = j
    return np.stack(out), True


# ── tracking ───────────────────────────────────────────────────────────────────────────────────────────


def _pad_waypoints(wp: np.ndarray, size: int) -> tuple[np.ndarray, int]:
    if len(wp) > size:  # keep the goal; subsample the middle (rare: string pulling leaves few points)
        idx = np.unique(np.round(np.linspace(0, len(wp) - 1, size)).astype(int))
        wp = wp[idx]
    k = len(wp)
    return np.concatenate([wp, np.repeat(wp[-1:], size - k, axis=0)]), k


def _controller(config: AStarPIDConfig, params: EnvParams, max_accel: jax.Array) -> Any:
    cfg = config

    def act(state: EnvState, ctrl: tuple, wps: jax.Array, n_wp: jax.Array):
        idx, integ, prev_err = ctrl
        seg_a, target = wps[idx - 1], wps[idx]
        leg = target - seg_a
        leg_len2 = jnp.maximum(leg @ leg, 1e-12)
        t_proj = (state.pos - seg_a) @ leg / leg_len2
        close = (jnp.linalg.norm(target - state.pos) < cfg.waypoint_switch_m) | (t_proj >= 1.0)
        idx = jnp.where(close & (idx < n_wp - 1), idx + 1, idx)
        seg_a, target = wps[idx - 1], wps[idx]
        nxt = wps[jnp.minimum(idx + 1, n_wp - 1)]
        # pure pursuit: aim a look-ahead distance down the leg from the closest point on it (cancels
        # cross-track error), or at the waypoint itself once it is nearer than that
        leg = target - seg_a
        leg_len = jnp.sqrt(jnp.maximum(leg @ leg, 1e-12))
        leg_dir = leg / leg_len
        t_along = jnp.clip((state.pos - seg_a) @ leg_dir, 0.0, leg_len)
        remaining = leg_len - t_along
        aim = jnp.where(remaining > cfg.lookahead_m, seg_a + (t_along + cfg.lookahead_m) * leg_dir, target)
        to_aim = aim - state.pos
        direction = to_aim / jnp.maximum(jnp.linalg.norm(to_aim), 1e-6)
        dist = jnp.linalg.norm(target - state.pos)
        direction = jnp.where(dist > 1e-6, direction, leg_dir)
        out_leg = nxt - target
        out_len = jnp.linalg.norm(out_leg)
        cos_turn = jnp.where(out_len > 1e-6, leg_dir @ out_leg / jnp.maximum(out_len, 1e-6), 1.0)
        is_last = idx >= n_wp - 1
        # corner speed: full speed for a straight continuation, corner_speed at 90°, less beyond
        v_corner = cfg.corner_speed_mps + (cfg.cruise_speed_mps - cfg.corner_speed_mps) * jnp.clip(cos_turn, 0.0, 1.0)
        v_corner = jnp.where(cos_turn < 0.0, cfg.corner_speed_mps * (1.0 + cos_turn) + 0.3, v_corner)
        v_corner = jnp.where(is_last, cfg.cruise_speed_mps, v_corner)
        speed = jnp.minimum(cfg.cruise_speed_mps, jnp.sqrt(v_corner**2 + 2.0 * cfg.brake_accel_mps2 * dist))
        v_des = direction * speed
        err = v_des - state.vel
        integ = jnp.clip(integ + err * params.world.dt_s, -cfg.integral_limit, cfg.integral_limit)
        deriv = (err - prev_err) / params.world.dt_s
        # the feed-forward cancels the point mass's per-step drag ζ (a point-mass param): the quadrotor flies it too,
        # its controller cancels its own drag and the PID loop the surplus
        drag = params.point_mass.drag
        feed_forward = v_des * drag / ((1.0 - drag) * params.world.dt_s)
        a_cmd = feed_forward + cfg.kp * err + cfg.ki * integ + cfg.kd * deriv
        # saturate by scaling the whole vector (a per-axis clip would bend the flight direction)
        a_unit = a_cmd / max_accel
        action = a_unit / jnp.maximum(1.0, jnp.max(jnp.abs(a_unit)))
        return action, (idx, integ, err)

    return act


def rollout_episode(
    env: DroneNavEnv,
    params: EnvParams,
    key: jax.Array,
    waypoints: jax.Array,
    n_waypoints: jax.Array,
    num_steps: int,
    config: AStarPIDConfig = AStarPIDConfig(),
) -> tuple[dict[str, jax.Array], jax.Array]:
    """Fly one episode from ``reset(key)`` along ``waypoints``; returns (metrics, positions (T+1, 3)).

    Pure and jit/vmap-able (``num_steps`` and ``config`` static). After the episode ends the state is
    frozen; metrics are those of the finished episode (``truncated`` if it ran to ``max_steps``).
    """
    if env.discrete:
        raise ValueError("the A*+PID baseline needs the continuous-action env (discrete=False)")
    _, state = env.reset(key, params)
    act = _controller(config, params, params.common.max_accel_mps2)
    ctrl0 = (jnp.int32(1), jnp.zeros(3), jnp.zeros(3))
    info = jax.eval_shape(env.step_env, key, state, jnp.zeros(3, jnp.float32), params)[5]
    kept = [k for k in (*episodes.SCALARS, *episodes.QUADROTOR) if k in info]   # what this vehicle reports
    m0 = {k: jnp.zeros(info[k].shape, info[k].dtype) for k in kept} | {"truncated": jnp.bool_(False)}

    def body(carry, t):
        st, ctrl, done, metrics = carry
        action, ctrl_new = act(st, ctrl, waypoints, n_waypoints)
        # the evaluation step keys: the same noise and wind as an agent's evaluation (env.step's step is step_env)
        _, st_new, _, _, trunc, info = env.step_env(eval_step_key(key, t), st, action, params)
        step_done = info["done"]
        new_metrics = {key_: info[key_] for key_ in kept} | {"truncated": trunc}
        metrics = jax.tree.map(lambda n, o: jnp.where(done, o, n.astype(o.dtype)), new_metrics, metrics)
        st = jax.tree.map(lambda n, o: jnp.where(done, o, n), st_new, st)
        ctrl = jax.tree.map(lambda n, o: jnp.where(done, o, n), ctrl_new, ctrl)
        return (st, ctrl, done | step_done, metrics), st.pos

    (_, _, _, metrics), traj = jax.lax.scan(body, (state, ctrl0, jnp.bool_(False), m0), jnp.arange(num_steps))
    return metrics, jnp.concatenate([state.pos[None], traj])


def evaluate_seed(
    seed: int,
    episodes: int,
    params: EnvParams,
    config: AStarPIDConfig = AStarPIDConfig(),
    env: DroneNavEnv | None = None,
    return_trajectories: bool = False,
) -> dict[str, Any]:
    """Plan and fly ``episodes`` evaluation episodes of ``seed``; per-episode metrics as NumPy arrays."""
    env = env or DroneNavEnv()
    env.check_params(params)
    keys = eval_episode_keys(seed, episodes)
    _, states = _batched_reset(env)(keys, params)
    pos0 = np.asarray(states.pos)
    goals = np.asarray(states.goal)
    obstacles = np.swapaxes(np.asarray(states.obstacles), 1, 2)  # (episodes, max_obstacles, 3)
    masks = np.asarray(states.obstacle_mask)
    radius = float(params.world.obstacle_radius_m)
    half = float(params.world.arena_half_m)
    drone_r = float(params.world.drone_radius_m)
    wps, nwp, found = [], [], []
    for i in range(episodes):
        wp, ok = plan_path(pos0[i], goals[i], obstacles[i][masks[i]], radius, half, config, drone_r)
        padded, k = _pad_waypoints(wp, config.max_waypoints)
        wps.append(padded)
        nwp.append(k)
        found.append(ok)
    num_steps = int(params.world.max_steps)
    metrics, traj = _batched_rollout(env, config, num_steps)(
        params, keys, jnp.asarray(np.stack(wps), jnp.float32), jnp.asarray(nwp, jnp.int32)
    )
    out = {k: np.asarray(v) for k, v in metrics.items()}
    out["path_found"] = np.asarray(found)
    out["waypoints"] = np.asarray(nwp)
    if return_trajectories:
        out["trajectories"] = np.asarray(traj)
    return out


@functools.cache
def _batched_reset(env: DroneNavEnv):
    """The env's reset, vmapped over keys and compiled once per env (the env is hashable and immutable)."""
    return jax.jit(jax.vmap(env.reset_env, in_axes=(0, None)))


@functools.cache
def _batched_rollout(env: DroneNavEnv, config: AStarPIDConfig, num_steps: int):
    """The rollout vmapped over episodes, compiled once per env, controller config and episode length."""

    def run(params, keys, wps, nwp):
        return jax.vmap(lambda k, w, n: rollout_episode(env, params, k, w, n, num_steps, config))(keys, wps, nwp)

    return jax.jit(run)


def summarize(per_episode: dict[str, np.ndarray], seed: int = 0) -> dict[str, float]:
    """One seed's summary in the metric scheme of :mod:`piezonav.episodes` (means of the env's episode statistics),
    plus ``path_found`` (share of episodes with a plan) and ``battery_used_pct_on_success``."""
    keys = (*METRIC_KEYS, *episodes.QUADROTOR, "path_found")
    out = episode_means({k: per_episode[k] for k in keys if k in per_episode}, seed)
    s = np.asarray(per_episode["success"], bool)
    out["battery_used_pct_on_success"] = float(np.mean(per_episode["battery_used_pct"][s])) if s.any() else math.nan
    return out


def evaluate(
    seeds: list[int] | tuple[int, ...],
    episodes: int,
    params: EnvParams,
    config: AStarPIDConfig = AStarPIDConfig(),
    on_seed: Callable[[int, dict[str, Any]], None] | None = None,
    env: DroneNavEnv | None = None,
) -> dict[str, Any]:
    """Per-seed summaries and their mean and sample std across seeds (:func:`piezonav.episodes.across_seeds`).

    ``on_seed(index, summary)`` is called after each seed (progress reporting); ``env`` (default the point
    mass) is flown as it is — a quadrotor env flies the PID's acceleration set-points through its controller.
    """
    if episodes < 1:
        raise ValueError(f"episodes = {episodes!r} is invalid; allowed: ≥ 1")
    if not seeds:
        raise ValueError("seeds must not be empty")
    per_seed = []
    for seed in seeds:
        per_seed.append(summarize(evaluate_seed(int(seed), episodes, params, config, env), seed))
        if on_seed is not None:
            on_seed(len(per_seed) - 1, per_seed[-1])
    return {"config": asdict(config), "episodes_per_seed": episodes, **across_seeds(per_seed)}
