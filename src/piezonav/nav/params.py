"""The env's traced parameters: :class:`EnvParams` (every leaf a JAX array, so one compiled program serves a sweep
through ``vmap``), their defaults and allowed ranges, and :func:`make_params`, which validates them.

Defaults are the paper's (§3.1–3.3, §4.1, Table 8). The harvest table defaults to the harvest model's, shipped
as package data (:func:`piezonav.data.harvest_table`): the env receives harvest numbers, never the model.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from piezonav.data import harvest_table
from piezonav.pytrees import pytree_dataclass

REWARD_MODES = ("full", "no_energy", "no_bat_scale", "standard")
MAX_OBSTACLES = 16
HARVEST_TABLE_SIZE = 64

#: The paper's Table 6 P3 patch (single arm): hover / climb / max throttle, mW → W. An explicit fallback
#: harvest table, not the default (the default comes from the harvest FE model).
PAPER_P3_RPM = np.array([5200.0, 7100.0, 9000.0])
PAPER_P3_POWER_W = np.array([0.0342, 0.0064, 0.1393]) * 1e-3


@pytree_dataclass
class WorldParams:
    """The episode and its world, for every vehicle: arena, obstacles, goal, sensors, noise and wind, time step."""

    max_steps: jax.Array
    arena_half_m: jax.Array
    spawn_margin_m: jax.Array
    num_obstacles: jax.Array
    obstacle_radius_m: jax.Array
    obstacle_clearance_m: jax.Array
    drone_radius_m: jax.Array
    min_start_goal_dist_m: jax.Array
    goal_radius_m: jax.Array
    sensor_range_m: jax.Array
    noise_std: jax.Array
    wind_std: jax.Array
    dt_s: jax.Array
    stop_in_arena: jax.Array      # 1: also out of bounds when the stopping point (``stop_reaction_s``, braking at
    #                               ``max_accel_mps2``) leaves the arena or comes within ``floor_clearance_m`` of
    #                               the floor — ``piezonav fly``'s envelope; 0 (default, the paper's): the position
    floor_clearance_m: jax.Array  # m: with ``stop_in_arena``, the least height of the stopping point above the floor
    #                               (``fly``'s ``Limits.floor_clearance_m``, 0.3 m)


@pytree_dataclass
class CommonParams:
    """What the env reads of every vehicle (paper §3.1–3.2, §4.1): the action's and the observation's scales, the
    battery at the start, the climb threshold of the episode statistics, and the harvest tables' speed grid and
    instrumented arms. A vehicle's own value of a shared field comes from its ``default_overrides``."""

    max_accel_mps2: jax.Array     # m/s²: an action of ±1 commands ±max_accel_mps2 per axis (2 m/s²)
    v_max_mps: jax.Array          # m/s: the observation's velocity scale; also the point mass's speed limit (3 m/s)
    stop_reaction_s: jax.Array    # s: the stopping point's reaction time with ``stop_in_arena``: ``fly``'s two 20 Hz
    #                               periods and the vehicle's brake lag (``deploy.safety.BRAKE_LAG_S``; 0.2 s for the
    #                               point mass, 0.5 s for the quadrotor: ``benchmarks/env/hold_stops.py``)
    battery_init_pct: jax.Array   # %: the battery at the episode's start
    climb_rpm: jax.Array          # RPM: a step whose mean motor speed reaches it counts as climbing (Table 2);
    #                               the point mass's 7,100 is Table 6's climb throttle, the quadrotor's its own
    harvest_rpm: jax.Array        # (HARVEST_TABLE_SIZE,) RPM: the uniform speed grid of both harvest tables
    harvest_arms: jax.Array       # arms carrying a patch, the first 1–4 (the paper: 1; the quadrotor: 4, §6.5)


@pytree_dataclass
class PointMassParams:
    """What only the paper's point mass reads (:class:`piezonav.nav.dynamics.PointMass`): its drag and motor-speed
    proxy (§4.1), its linear battery model (§3.2) and its one-arm harvest table. The quadrotor carries these leaves
    too (a pytree's structure is fixed per program) and ignores them: its speeds come from its airframe."""

    drag: jax.Array                      # velocity damping per step, v ← v·(1 − drag) (§4.1: 0.05)
    rpm_hover: jax.Array                 # RPM: the proxy's speed at zero command, the hover (Table 6 P3: 5,200);
    #                                      the low end of the default harvest table
    rpm_max: jax.Array                   # RPM: the proxy's speed at full throttle (Table 6 P3: 9,000); the table's
    #                                      high end
    full_throttle_accel_mps2: jax.Array  # m/s²: the commanded ‖a‖ that reaches rpm_max (3.46 ≈ 2√3: every axis at
    #                                      the 2 m/s² limit)
    b_hover_pct: jax.Array               # % per step drained at hover (§3.2: 0.10)
    k_thrust_pct_per_mps2: jax.Array     # % per step per m/s² of commanded ‖a‖ (§3.2: 0.05)
    k_harvest_pct_per_mw: jax.Array      # % per step credited per mW harvested (§3.2: 1.5e-8)
    harvest_power_w: jax.Array           # (HARVEST_TABLE_SIZE,) W: one patch's P(rpm) on harvest_rpm; the harvest
    #                                      model's P3 patch by default (package data)


@pytree_dataclass
class QuadrotorParams:
    """What only the quadrotor reads (:class:`piezonav.nav.dynamics.Quadrotor`; its airframe is static,
    :class:`piezonav.nav.quadrotor.QuadParams`): per-episode domain randomisation, the gust, and the frame's
    harvest table. The point mass carries these leaves too and ignores them."""

    dr_mass: jax.Array        # fraction f: mass × U(1 − f, 1 + f) per episode (0 = off, the default)
    dr_inertia: jax.Array     # fraction: inertia, likewise
    dr_thrust: jax.Array      # fraction: thrust coefficient k_f, likewise
    dr_motor_lag: jax.Array   # fraction: motor time constant, likewise
    dr_drag: jax.Array        # fraction: linear drag, likewise
    dr_gust_mps2: jax.Array   # m/s²: peak of one per-episode (1 − cos) horizontal gust (0 = off)
    harvest_frame_w: jax.Array  # (4 patches, 4 motors, HARVEST_TABLE_SIZE) W: P_ij(rpm_j) on harvest_rpm, see
    #                             make_params (default: each patch from its own motor, P_ij = δ_ij·harvest_power_w)


@pytree_dataclass
class RewardParams:
    """The paper's reward (§3.3, Table 8), for every vehicle: its mode, the harvest bonus switch and the weights."""

    reward_mode: jax.Array
    harvest_bonus: jax.Array
    w_step: jax.Array
    w_progress_per_m: jax.Array
    w_energy_per_pct: jax.Array
    w_harvest_per_mw: jax.Array
    goal_bonus: jax.Array
    goal_battery_scale: jax.Array
    crash_penalty: jax.Array
    depletion_penalty: jax.Array


@pytree_dataclass
class EnvParams:
    """Traced environment parameters (every leaf a JAX array; vmap over a stacked batch of them), grouped by who
    reads them: ``world``, ``common`` and ``reward`` by the env for every vehicle, ``point_mass`` and ``quadrotor``
    by that vehicle only. Every EnvParams carries all five groups (one pytree structure serves both vehicles).

    Build with :func:`make_params` (validates; it takes the leaves by their flat names, e.g. ``noise_std``);
    stack several with :func:`stack_params`; :func:`leaf` reads one by its flat name.
    """

    world: WorldParams
    common: CommonParams
    point_mass: PointMassParams
    quadrotor: QuadrotorParams
    reward: RewardParams


#: Group → its class; a leaf's group is :data:`GROUP_OF`.
GROUP_CLASSES = {"world": WorldParams, "common": CommonParams, "point_mass": PointMassParams,
                 "quadrotor": QuadrotorParams, "reward": RewardParams}
GROUP_OF = {f.name: group for group, cls in GROUP_CLASSES.items() for f in dataclasses.fields(cls)}


def leaf(params: EnvParams, name: str) -> jax.Array:
    """The leaf ``name`` (a flat name such as ``noise_std``) of ``params``."""
    return getattr(getattr(params, GROUP_OF[name]), name)


_INF = math.inf
# The flat names are the public override names (run configs, run keys and goldens store them); a name's group is
# GROUP_OF, its unit and source the group's field comment. name: (default, low, high, kind); kind "int" fields must
# be integral. Ranges are inclusive.
_SCALAR_SPEC: dict[str, tuple[float, float, float, str]] = {
    "max_steps": (500, 1, 1_000_000, "int"),
    "arena_half_m": (5.0, 1.0, 1000.0, "float"),
    "spawn_margin_m": (1.0, 0.0, 1000.0, "float"),
    "num_obstacles": (8, 0, MAX_OBSTACLES, "int"),
    "obstacle_radius_m": (0.6, 0.0, 100.0, "float"),
    "obstacle_clearance_m": (0.5, 0.0, 100.0, "float"),
    "drone_radius_m": (0.0, 0.0, 10.0, "float"),
    "min_start_goal_dist_m": (4.0, 0.0, 1000.0, "float"),
    "goal_radius_m": (0.5, 1e-3, 100.0, "float"),
    "sensor_range_m": (4.0, 1e-3, 1000.0, "float"),
    "noise_std": (0.0, 0.0, 10.0, "float"),
    "wind_std": (0.0, 0.0, 100.0, "float"),
    "dt_s": (0.05, 1e-4, 1.0, "float"),
    "drag": (0.05, 0.0, 0.999, "float"),
    "v_max_mps": (3.0, 1e-3, 100.0, "float"),
    "max_accel_mps2": (2.0, 1e-3, 100.0, "float"),
    "battery_init_pct": (100.0, 1e-6, 100.0, "float"),
    "b_hover_pct": (0.10, 0.0, 100.0, "float"),
    "k_thrust_pct_per_mps2": (0.05, 0.0, 100.0, "float"),
    "k_harvest_pct_per_mw": (1.5e-8, 0.0, 100.0, "float"),
    "rpm_hover": (5200.0, 0.0, 1e6, "float"),
    "rpm_max": (9000.0, 1.0, 1e6, "float"),
    "full_throttle_accel_mps2": (3.46, 1e-3, 1000.0, "float"),
    "climb_rpm": (7100.0, 0.0, 1e6, "float"),
    "harvest_arms": (1, 1, 4, "int"),
    "harvest_bonus": (1.0, 0.0, 1.0, "float"),
    "w_step": (-0.05, -_INF, _INF, "float"),
    "w_progress_per_m": (2.0, -_INF, _INF, "float"),
    "w_energy_per_pct": (-0.20, -_INF, _INF, "float"),
    "w_harvest_per_mw": (0.02, -_INF, _INF, "float"),
    "goal_bonus": (200.0, -_INF, _INF, "float"),
    "goal_battery_scale": (0.5, -_INF, _INF, "float"),
    "crash_penalty": (-100.0, -_INF, _INF, "float"),
    "depletion_penalty": (-50.0, -_INF, _INF, "float"),
    # quadrotor domain randomisation: per-episode multipliers U(1 − f, 1 + f); 0 = off (the default)
    "dr_mass": (0.0, 0.0, 0.5, "float"),
    "dr_inertia": (0.0, 0.0, 0.5, "float"),
    "dr_thrust": (0.0, 0.0, 0.5, "float"),
    "dr_motor_lag": (0.0, 0.0, 0.9, "float"),
    "dr_drag": (0.0, 0.0, 0.9, "float"),
    # quadrotor gust: peak of one per-episode (1 − cos) horizontal gust, m/s² (0 = off, the default)
    "dr_gust_mps2": (0.0, 0.0, 20.0, "float"),
    # fly's envelope in training (``piezonav train --envelope``): off by default, the paper's env
    "stop_in_arena": (0.0, 0.0, 1.0, "float"),
    "floor_clearance_m": (0.3, 0.0, 10.0, "float"),
    "stop_reaction_s": (0.2, 0.0, 10.0, "float"),
}
#: The quadrotor's randomised quantities, in the order of :func:`piezonav.nav.quadrotor.randomised`.
DR_FIELDS = ("dr_mass", "dr_inertia", "dr_thrust", "dr_motor_lag", "dr_drag")
#: The harvest tables' array fields: an override of any of them replaces a vehicle's default table whole
#: (:meth:`piezonav.nav.env.DroneNavEnv.default_params`).
TABLE_FIELDS = ("harvest_rpm", "harvest_power_w", "harvest_frame_w")
#: The on/off params: 0 or 1 (a bool is taken).
FLAG_FIELDS = ("harvest_bonus", "stop_in_arena")
FIELDS = (*_SCALAR_SPEC, "reward_mode", *TABLE_FIELDS)


def paper_default(name: str) -> float:
    """The paper's (default) value of the scalar param ``name``."""
    return _SCALAR_SPEC[name][0]


def _fail(name: str, value: Any, allowed: str) -> ValueError:
    return ValueError(f"EnvParams.{name} = {value!r} is invalid; allowed: {allowed}")


def _check_scalar(name: str, value: Any) -> float | int:
    _, lo, hi, kind = _SCALAR_SPEC[name]
    rng = f"{'an integer' if kind == 'int' else 'a finite number'} in [{lo:g}, {hi:g}]"
    if isinstance(value, bool) and name not in FLAG_FIELDS:
        raise _fail(name, value, rng)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise _fail(name, value, rng) from None
    if arr.shape != ():
        raise _fail(name, value, rng + " (a scalar)")
    x = float(arr)
    if not math.isfinite(x) or x < lo or x > hi:
        raise _fail(name, value, rng)
    if kind == "int":
        if x != round(x):
            raise _fail(name, value, rng)
        return int(round(x))
    if name in FLAG_FIELDS and x not in (0.0, 1.0):
        raise _fail(name, value, "0 or 1 (off / on)")
    return x


def _check_reward_mode(value: Any) -> int:
    allowed = f"one of {REWARD_MODES} or its index 0–{len(REWARD_MODES) - 1}"
    if isinstance(value, str):
        if value not in REWARD_MODES:
            raise _fail("reward_mode", value, allowed)
        return REWARD_MODES.index(value)
    if isinstance(value, bool):
        raise _fail("reward_mode", value, allowed)
    try:
        code = int(np.asarray(value))
        ok = float(np.asarray(value)) == code and 0 <= code < len(REWARD_MODES)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise _fail("reward_mode", value, allowed)
    return code



def _default_harvest_table(rpm_lo: float, rpm_hi: float, names: str) -> tuple[np.ndarray, np.ndarray]:
    """The harvest model's table (package data, :func:`piezonav.data.harvest_table`) on ``HARVEST_TABLE_SIZE``
    points spanning [rpm_lo, rpm_hi] RPM, linearly interpolated as ``piezonav.harvest.get_harvested_power`` does;
    a range outside the package table's raises ``ValueError`` naming ``names``, the fields that set it."""
    table = harvest_table()
    lo, hi = table["rpm"][0], table["rpm"][-1]
    if rpm_lo < lo or rpm_hi > hi:
        raise _fail(names, (rpm_lo, rpm_hi), f"within the default harvest table's [{lo:g}, {hi:g}] RPM, "
                    "or pass harvest_rpm= and harvest_power_w= (e.g. piezonav.nav.params.PAPER_P3_RPM / PAPER_P3_POWER_W)")
    rpm = np.linspace(rpm_lo, rpm_hi, HARVEST_TABLE_SIZE)
    return rpm, np.interp(rpm, table["rpm"], table["power_w"])


def default_table_overrides(rpm_lo: float, rpm_hi: float) -> dict[str, np.ndarray]:
    """``make_params`` overrides that give the harvest model's default table on [rpm_lo, rpm_hi] RPM explicitly: for a
    vehicle whose motors do not span the point mass's [rpm_hover, rpm_max] (the quadrotor's
    :meth:`~piezonav.nav.dynamics.Quadrotor.default_overrides`). The same arrays ``make_params`` builds itself for
    that range (its resampling of a table already on the uniform grid is exact)."""
    rpm, power = _default_harvest_table(rpm_lo, rpm_hi, "harvest_rpm")
    return {"harvest_rpm": rpm, "harvest_power_w": power}


def _check_harvest_table(rpm: Any, power: Any) -> tuple[np.ndarray, np.ndarray]:
    try:
        r = np.asarray(rpm, dtype=float).reshape(-1) if rpm is not None else None
        p = np.asarray(power, dtype=float).reshape(-1) if power is not None else None
    except (TypeError, ValueError):
        raise _fail("harvest_rpm/harvest_power_w", (rpm, power), "1-D numeric arrays") from None
    if r is None or p is None:
        raise _fail(
            "harvest_rpm" if r is None else "harvest_power_w",
            None,
            "harvest_rpm and harvest_power_w must be given together",
        )
    if r.size < 2 or not np.all(np.isfinite(r)) or not np.all(np.diff(r) > 0):
        raise _fail("harvest_rpm", r.tolist(), "≥ 2 finite, strictly increasing RPM values")
    if p.shape != r.shape or not np.all(np.isfinite(p)) or np.any(p < 0):
        raise _fail("harvest_power_w", p.tolist(), f"{r.size} finite values ≥ 0 W (one per harvest_rpm)")
    # resample onto a fixed-length uniform grid: params then stack / vmap, and the env interpolates cheaply
    grid = np.linspace(r[0], r[-1], HARVEST_TABLE_SIZE)
    r, p = grid, np.interp(grid, r, p)
    return r, p


def _check_frame_table(frame: Any, given_rpm: Any, grid: np.ndarray) -> np.ndarray:
    """``harvest_frame_w`` on the given ``harvest_rpm``, resampled onto the params' uniform ``grid``."""
    if given_rpm is None:
        raise _fail("harvest_frame_w", "…", "given with harvest_rpm/harvest_power_w (the table's speeds)")
    r = np.asarray(given_rpm, dtype=float).reshape(-1)
    try:
        f = np.asarray(frame, dtype=float)
    except (TypeError, ValueError):
        raise _fail("harvest_frame_w", "…", "a numeric (4, 4, len(harvest_rpm)) array") from None
    if f.shape != (4, 4, r.size) or not np.all(np.isfinite(f)) or np.any(f < 0):
        raise _fail("harvest_frame_w", f"shape {f.shape}", f"(4, 4, {r.size}) finite values ≥ 0 W (patch × motor × harvest_rpm)")
    return np.stack([[np.interp(grid, r, f[i, j]) for j in range(4)] for i in range(4)])


def frame_table_overrides(table) -> dict[str, Any]:
    """``make_params`` overrides that put a four-arm frame's :class:`~piezonav.harvest.coupled.power_table.PowerTable`
    (``piezonav harvest frame table --out pij.json``; one to four patches, one per arm, four motors) into the
    quadrotor env: ``harvest_frame_w`` = its P_ij (what the quadrotor reads), ``harvest_power_w`` = the mean patch's
    own-motor table (the point mass's one-arm table, required beside ``harvest_rpm``), ``harvest_arms`` = its patch
    count."""
    pij = np.asarray(table.per_motor(), float)
    n_p, n_m = pij.shape[:2]
    if n_m != 4 or not 1 <= n_p <= 4:
        raise ValueError(f"frame table: the env takes 1–4 patches (one per arm) × 4 motors; this one is {n_p} × {n_m}")
    frame = np.zeros((4, 4, pij.shape[2]))
    frame[:n_p] = pij
    own = np.mean([pij[i, i] for i in range(n_p)], axis=0)
    return {"harvest_rpm": np.asarray(table.rpm, float), "harvest_power_w": own, "harvest_frame_w": frame,
            "harvest_arms": n_p}



def make_params(**overrides: Any) -> EnvParams:
    """Validated :class:`EnvParams`; unknown names or out-of-range values raise ``ValueError``.

    ``reward_mode`` takes a name from ``REWARD_MODES`` or its index. ``harvest_rpm`` / ``harvest_power_w``
    (W) are given together; any table (length ≥ 2) is resampled linearly onto ``HARVEST_TABLE_SIZE`` uniformly
    spaced RPM points over its own range (the env clamps outside it). When omitted, the table is the harvest
    model's (``piezonav.harvest.get_harvested_power``, shipped as package data) on 64 RPM points spanning the point
    mass's [rpm_hover, rpm_max] (a vehicle with other motor speeds passes its table, :func:`default_table_overrides`).

    ``harvest_frame_w`` (quadrotor only): P_ij(rpm) [W], patch i's power from motor j at that motor's speed,
    shape (4, 4, len(harvest_rpm)) on the given ``harvest_rpm`` (resampled with it); patch i harvests
    Σ_j P_ij(rpm_j) (a four-arm frame's table, :func:`frame_table_overrides`). Omitted: each patch from its
    own motor through ``harvest_power_w`` (P_ij = δ_ij·table).
    """
    unknown = sorted(set(overrides) - set(FIELDS))
    if unknown:
        raise ValueError(f"unknown EnvParams field(s) {unknown}; known: {', '.join(FIELDS)}")
    vals: dict[str, Any] = {}
    for name, (default, *_rest) in _SCALAR_SPEC.items():
        vals[name] = _check_scalar(name, overrides.get(name, default))
    vals["reward_mode"] = _check_reward_mode(overrides.get("reward_mode", "full"))
    if vals["rpm_max"] <= vals["rpm_hover"]:
        raise _fail("rpm_max", vals["rpm_max"], f"> rpm_hover = {vals['rpm_hover']:g}")
    if vals["spawn_margin_m"] >= vals["arena_half_m"]:
        raise _fail("spawn_margin_m", vals["spawn_margin_m"], f"< arena_half_m = {vals['arena_half_m']:g}")
    if "harvest_rpm" in overrides or "harvest_power_w" in overrides:
        rpm, power = _check_harvest_table(overrides.get("harvest_rpm"), overrides.get("harvest_power_w"))
    else:
        rpm, power = _default_harvest_table(vals["rpm_hover"], vals["rpm_max"], "rpm_hover/rpm_max")
    if "harvest_frame_w" in overrides:
        frame = _check_frame_table(overrides["harvest_frame_w"], overrides.get("harvest_rpm"), rpm)
    else:   # each patch from its own motor only, through the one-arm table
        frame = np.eye(4)[:, :, None] * power[None, None, :]
    out: dict[str, jax.Array] = {}
    for name, v in vals.items():
        is_int = name == "reward_mode" or _SCALAR_SPEC[name][3] == "int"
        out[name] = jnp.asarray(v, dtype=jnp.int32 if is_int else jnp.float32)
    out["harvest_rpm"] = jnp.asarray(rpm, dtype=jnp.float32)
    out["harvest_power_w"] = jnp.asarray(power, dtype=jnp.float32)
    out["harvest_frame_w"] = jnp.asarray(frame, dtype=jnp.float32)
    return EnvParams(**{group: cls(**{f.name: out[f.name] for f in dataclasses.fields(cls)})
                        for group, cls in GROUP_CLASSES.items()})


def default_params() -> EnvParams:
    """The paper's configuration."""
    return make_params()


def stack_params(params: list[EnvParams] | tuple[EnvParams, ...]) -> EnvParams:
    """Stack several :class:`EnvParams` along a new leading axis (for ``jax.vmap`` over params)."""
    return jax.tree.map(lambda *xs: jnp.stack(xs), *params)


def params_to_dict(params: EnvParams) -> dict[str, Any]:
    """Plain-Python view of unbatched params (reward_mode as its name), e.g. for run configs."""
    d: dict[str, Any] = {}
    for name in FIELDS:
        v = np.asarray(leaf(params, name))
        d[name] = v.tolist()
    d["reward_mode"] = REWARD_MODES[int(d["reward_mode"])]
    return d
