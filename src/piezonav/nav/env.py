"""Energy-aware quadcopter navigation environment: functional JAX core (gymnax 1.x signatures).

The paper's §3.1–3.3 and §4.1 world: a point-mass quadcopter in a 10 m cubic arena (±5 m per axis) with
spherical obstacles (8 of radius 0.6 m by default), a battery drained by hover and thrust and credited by
piezoelectric harvesting, and the Table 8 reward.

Everything an experiment varies is a traced leaf of :class:`EnvParams`, so one compiled program serves a
whole sweep through ``jax.vmap`` (over keys and over params). :class:`DroneNavEnv` holds only static
configuration (discrete or continuous actions, the static maximum number of obstacles).

Dynamics (Δt = 0.05 s, ζ = 0.05)
---------------------------------
``a = max_accel · clip(action, −1, 1)`` (m/s², default ±2 per axis), a wind disturbance ``w ~ N(0, wind_std²)``
(m/s², per axis, every step) is added to the acceleration only (it costs no battery)::

    v ← clamp((v + (a + w)·Δt)·(1 − ζ), ‖v‖ ≤ 3 m/s),    p ← p + v·Δt   (semi-implicit Euler)

Battery and harvest (§3.2, §4.1)
--------------------------------
``RPM(‖a‖) = 5,200 + min(‖a‖/3.46, 1)·(9,000 − 5,200)`` with ``‖a‖`` in m/s² (3.46 ≈ 2√3, full throttle).
The harvested power is ``P = harvest_arms · interp(RPM, harvest_rpm, harvest_power_w)`` in W (the table
comes from :func:`piezonav.harvest.get_harvested_power`, P3 patch, one or four arms). Per step::

    Δb_net = b_hover + k_thrust·‖a‖ − k_harvest·P[mW]       (% of battery, b ∈ [0, 100])

with ``b_hover = 0.10 %/step``, ``k_thrust = 0.05 %/step per m/s²`` and ``k_harvest = 1.5e-8 %/step per mW``
as the paper states. **The harvest effect on the battery is tiny**: the paper's P3 patch gives
0.006–0.14 mW per arm (Table 6) and the FE model's default table ≈ 0.06–0.7 mW, so the battery credit
is ≈ 1e-9–4e-8 % per step against 0.10–0.27 % of drain (seven to eight orders of magnitude smaller,
below float32 resolution of the battery). The harvest *bonus* (0.02 per mW) is ≈ 0.001–0.05 per step,
up to the size of the 0.05 step penalty only with four arms at full throttle on the FE table. The terms
are kept exactly as specified. The table is linearly interpolated on its (uniform, 64-point) RPM grid
and clamped outside it.

``harvest_bonus`` defaults to on (Table 8 lists the bonus as part of the reward); the paper's headline
"energy-aware" SAC rows (Tables 10, 11, 13) are the same reward with the bonus off — set
``harvest_bonus=0`` for those.

Observation (17, float32, all components clipped to the Box bounds)
--------------------------------------------------------------------
=====  =============================================  =============  ===============================
index  quantity                                       range          normalisation
=====  =============================================  =============  ===============================
0–2    goal displacement (goal − position), x y z     [−1, 1]        / arena side (10 m)
3–5    velocity, x y z                                [−1, 1]        / v_max (3 m/s)
6      battery                                        [0, 1]         / 100 %
7      goal distance                                  [0, 1]         / arena diagonal (10√3 m)
8–15   proximity sensors (ray casts, see below)       [0, 1]         / sensor range (4 m); 1 = nothing
16     harvested power of the last action             [0, 1]         / max of the table × arms
=====  =============================================  =============  ===============================

Sensors: ``SENSOR_DIRECTIONS`` — 8 rays from the drone to the nearest obstacle surface or wall, capped at
the VL53L1X-like range of 4 m: ``+x, −x, +y, −y, +z, −z`` (world frame; a point mass has no attitude),
then a ray along the unit goal direction and a ray along the velocity direction (the goal direction
while ‖v‖ < 1 mm/s). Sensor noise: Gaussian with std ``noise_std`` (a fraction of the range) added to the
normalised readings, then clipped to [0, 1]. At reset, index 16 holds the hover power (‖a‖ = 0).

Actions
-------
Continuous: ``Box(−1, 1, (3,))``, scaled by ``max_accel`` (2 m/s²). Discrete: ``Discrete(27)``, index
``i`` → ``DISC_ACTIONS[i]`` ∈ {−1, 0, 1}³ in the paper's order (x slowest, z fastest:
``i = 9·(ax+1) + 3·(ay+1) + (az+1)``), then scaled the same way.

Reward (Table 8; weights carry their sign)
------------------------------------------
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

Episode start, termination and truncation
-----------------------------------------
Start, goal and obstacle centres are uniform in ±(5 − 1) m (drawn from the reset key by a cheap counter
hash, :func:`hashed_uniform`, at 2⁻¹⁶ resolution). The goal is the first of 8 candidates at
least ``min_start_goal_dist_m`` (4 m) from the start (the farthest candidate in the ~1e-6 case that none
is). Each obstacle is the first of 4 candidates whose surface keeps ``obstacle_clearance_m`` (0.5 m) from
both start and goal; an obstacle with no valid candidate (≈ 2e-7) is dropped. The first
``num_obstacles`` of ``max_obstacles`` slots are active (the layout of slot ``k`` does not depend on
``num_obstacles``, so a density sweep adds obstacles to the same worlds).

Terminated (mutually exclusive outcomes, in this priority): ``crash`` (drone centre within
``obstacle_radius_m + drone_radius_m`` of an active obstacle centre), ``out_of_bounds`` (any |p_i| > 5 m),
``success`` (goal distance ≤ ``goal_radius_m`` = 0.5 m), ``depleted`` (battery ≤ 0). Truncated: step count
reaches ``max_steps`` (500 = 25 s) without termination.

Episode info (valid where ``done``): ``success, crash, out_of_bounds, depleted`` (bool),
``battery_used_pct`` (initial − final battery), ``harvested_energy_j`` (Σ P·Δt, J), ``climb_fraction``
(share of the episode's steps at or above the climb RPM 7,100 of Table 2, i.e. ‖a‖ ≥ 1.73 m/s²; note that
holding 1.65 m/s against the drag already needs that much), ``path_length_m``, ``steps``,
``episode_return`` (sum of this episode's rewards, terminal reward included).

The energy term uses Δb_net before clipping; the goal bonus uses the battery after the step.

Evaluation convention (paper §3.5, "seed + 9999 offset"): episode ``i`` of seed ``s`` starts from
``reset(keys[i])`` with ``keys = piezonav.util.eval_episode_keys(s, n) = split(PRNGKey(s + 9999), n)`` and
its step ``t`` is ``step(piezonav.util.eval_step_key(keys[i], t), …)``; the agents' evaluation, the
trajectory recorder and the A*+PID baseline all use these helpers.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from piezonav.nav import quadrotor as quad
from piezonav.util import pytree_dataclass

REWARD_MODES = ("full", "no_energy", "no_bat_scale", "standard")
#: ``point-mass``: the paper's; ``quadrotor``: :mod:`piezonav.nav.quadrotor` behind the same action.
DYNAMICS = ("point-mass", "quadrotor")
#: The quadrotor's pack: 11.1 V × 2.8 Ah [J] (the paper's §2.12 pack).
PACK_J = 11.1 * 2.8 * 3600.0
#: The quadrotor's default env params that differ from the paper's (:meth:`DroneNavEnv.default_params`):
#: the harvest table spans its motors' 4,000–10,000 RPM (``rpm_hover``/``rpm_max`` set only the table there:
#: the point mass's RPM map is not used; its hover is 4,920 RPM, below the paper's 5,200 where the default
#: table starts), and all four arms carry a patch (the paper's §6.5 deployment: patches at the four arm roots).
QUAD_DEFAULTS = {"rpm_hover": 4000.0, "rpm_max": 10_000.0, "harvest_arms": 4}
MAX_OBSTACLES = 16
HARVEST_TABLE_SIZE = 64
OBSERVATION_SIZE = 17
NUM_SENSORS = 8
GOAL_CANDIDATES = 8
OBSTACLE_CANDIDATES = 4

#: The 27 discrete actions, paper order (x slowest, z fastest).
DISC_ACTIONS = np.array(list(itertools.product((-1.0, 0.0, 1.0), repeat=3)), dtype=np.float32)

#: Fixed world-frame sensor rays (indices 8–13 of the observation); 14 = goal direction, 15 = velocity.
SENSOR_DIRECTIONS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.float32)

#: The paper's Table 6 P3 patch (single arm): hover / climb / max throttle, mW → W. An explicit fallback
#: harvest table, not the default (the default comes from the harvest FE model).
PAPER_P3_RPM = np.array([5200.0, 7100.0, 9000.0])
PAPER_P3_POWER_W = np.array([0.0342, 0.0064, 0.1393]) * 1e-3


@pytree_dataclass
class EnvParams:
    """Traced environment parameters (every leaf a JAX array; vmap over a stacked batch of them).

    Build with :func:`make_params` (validates); stack several with :func:`stack_params`.
    """

    # episode / world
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
    # dynamics
    dt_s: jax.Array
    drag: jax.Array
    v_max_mps: jax.Array
    max_accel_mps2: jax.Array
    # battery and harvest
    battery_init_pct: jax.Array
    b_hover_pct: jax.Array
    k_thrust_pct_per_mps2: jax.Array
    k_harvest_pct_per_mw: jax.Array
    rpm_hover: jax.Array
    rpm_max: jax.Array
    full_throttle_accel_mps2: jax.Array
    climb_rpm: jax.Array
    harvest_rpm: jax.Array
    harvest_power_w: jax.Array
    harvest_frame_w: jax.Array   # (4 patches, 4 motors, table) W: the quadrotor's P_ij(rpm_j), see make_params
    harvest_arms: jax.Array
    # reward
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
    dr_mass: jax.Array
    dr_inertia: jax.Array
    dr_thrust: jax.Array
    dr_motor_lag: jax.Array
    dr_drag: jax.Array
    dr_gust_mps2: jax.Array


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
    # quadrotor dynamics only (None for the point mass): the rigid body and per-arm / battery accounts
    quad: quad.QuadState | None = None
    arm_harvested_j: jax.Array | None = None  # (4,) J harvested on each arm this episode
    energy_used_j: jax.Array | None = None    # J drawn from the pack this episode
    quad_scale: jax.Array | None = None       # (5,) this episode's airframe multipliers (DR_FIELDS)
    quad_gust: jax.Array | None = None        # (4,) this episode's gust: peak acceleration (3,) m/s², start s


# ── parameters: defaults, validation ─────────────────────────────────────────────────────────────────

_INF = math.inf
# name: (default, low, high, kind); kind "int" fields must be integral. Ranges are inclusive.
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
}
#: Length of the (1 − cos) discrete gust [s] — the shape of the discrete gust of MIL-F-8785C / CS-25;
#: the length is an assumption (a gust crossing the drone in a few of its body lengths at flight speed,
#: slow enough for the 20 Hz policy to react).
GUST_S = 2.0
#: The randomised quantities, in the order of ``EnvState.quad_scale`` and :func:`quadrotor.randomised`.
DR_FIELDS = ("dr_mass", "dr_inertia", "dr_thrust", "dr_motor_lag", "dr_drag")
_ARRAY_FIELDS = ("harvest_rpm", "harvest_power_w", "harvest_frame_w")
FIELDS = (*_SCALAR_SPEC, "reward_mode", *_ARRAY_FIELDS)


def _fail(name: str, value: Any, allowed: str) -> ValueError:
    return ValueError(f"EnvParams.{name} = {value!r} is invalid; allowed: {allowed}")


def _check_scalar(name: str, value: Any) -> float | int:
    _, lo, hi, kind = _SCALAR_SPEC[name]
    rng = f"{'an integer' if kind == 'int' else 'a finite number'} in [{lo:g}, {hi:g}]"
    if isinstance(value, bool) and name != "harvest_bonus":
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
    if name == "harvest_bonus" and x not in (0.0, 1.0):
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


@functools.lru_cache(maxsize=4)
def _default_harvest_table(rpm_lo: float, rpm_hi: float) -> tuple[np.ndarray, np.ndarray]:
    try:
        from piezonav.harvest import get_harvested_power
    except ImportError as exc:  # the harvest layer is built separately; fail clearly until it is there
        raise RuntimeError(
            "the default harvest table needs piezonav.harvest.get_harvested_power(rpm) (W), which is not "
            f"available ({exc}); pass harvest_rpm= and harvest_power_w= explicitly (e.g. "
            "piezonav.nav.env.PAPER_P3_RPM / PAPER_P3_POWER_W)"
        ) from exc
    rpm = np.linspace(rpm_lo, rpm_hi, HARVEST_TABLE_SIZE)
    power = np.asarray(get_harvested_power(rpm), dtype=float).reshape(-1)
    if power.shape != rpm.shape:
        raise RuntimeError(f"get_harvested_power returned shape {power.shape}, expected {rpm.shape}")
    rpm.setflags(write=False)
    power.setflags(write=False)
    return rpm, power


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
    """``make_params`` overrides that put a four-arm frame's :class:`~piezonav.harvest.frame_response.PowerTable`
    (``piezonav harvest frame table --out pij.json``; one to four patches, one per arm, four motors) into the
    quadrotor env: ``harvest_frame_w`` = its P_ij, ``harvest_power_w`` = the mean patch's own-motor table
    (what the observation's power scale and the point mass read), ``harvest_arms`` = its patch count."""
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
    spaced RPM points over its own range (the env clamps outside it). When
    omitted, the table is ``piezonav.harvest.get_harvested_power`` on 64 RPM points spanning
    [rpm_hover, rpm_max].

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
        rpm, power = _default_harvest_table(vals["rpm_hover"], vals["rpm_max"])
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
    return EnvParams(**out)


def default_params() -> EnvParams:
    """The paper's configuration (needs the harvest model for the default P3 table)."""
    return make_params()


def stack_params(params: list[EnvParams] | tuple[EnvParams, ...]) -> EnvParams:
    """Stack several :class:`EnvParams` along a new leading axis (for ``jax.vmap`` over params)."""
    return jax.tree.map(lambda *xs: jnp.stack(xs), *params)


def params_to_dict(params: EnvParams) -> dict[str, Any]:
    """Plain-Python view of unbatched params (reward_mode as its name), e.g. for run configs."""
    d: dict[str, Any] = {}
    for name in FIELDS:
        v = np.asarray(getattr(params, name))
        d[name] = v.tolist()
    d["reward_mode"] = REWARD_MODES[int(d["reward_mode"])]
    return d


# ── pure physics helpers (public so tests and the baseline use the same code) ────────────────────────


def ray_distances(
    origin: jax.Array,
    directions: jax.Array,
    centers: jax.Array,
    mask: jax.Array,
    radius: jax.Array,
    arena_half: jax.Array,
    max_range: jax.Array,
) -> jax.Array:
    """Distance (m) along unit ``directions`` (R, 3) from ``origin`` to the nearest sphere or wall.

    Spheres are the ``mask``-ed ``centers`` (3, M) (rows x, y, z) of ``radius``; walls are the planes |x_i| = arena_half.
    A ray starting inside a sphere reads 0. Results are capped at ``max_range``.
    """
    # written per component on (R, M) arrays: batched 3-vector dots/norms vectorise poorly on CPU
    oc = [centers[i] - origin[i] for i in range(3)]  # (M,) each
    d = [directions[:, i : i + 1] for i in range(3)]  # (R, 1) each
    b = d[0] * oc[0] + d[1] * oc[1] + d[2] * oc[2]  # (R, M) projection of the centre on the ray
    cc = oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - radius**2  # (M,) > 0: origin outside
    disc = b * b - cc
    t_hit = b - jnp.sqrt(jnp.maximum(disc, 0.0))
    hit = mask & ((cc <= 0.0) | ((disc >= 0.0) & (b > 0.0)))
    t_sph = jnp.where(hit, jnp.where(cc <= 0.0, 0.0, t_hit), jnp.inf)
    t = jnp.min(t_sph, axis=-1, initial=jnp.inf)
    for i in range(3):
        di = directions[:, i]
        safe = jnp.where(di == 0.0, 1.0, di)
        t_wall = jnp.where(
            di > 0.0, (arena_half - origin[i]) / safe, jnp.where(di < 0.0, (-arena_half - origin[i]) / safe, jnp.inf)
        )
        t = jnp.minimum(t, t_wall)
    return jnp.clip(t, 0.0, max_range)


def accel_to_rpm(accel_norm: jax.Array, params: EnvParams) -> jax.Array:
    """Motor RPM proxy from the commanded acceleration norm (m/s²), paper §4.1."""
    frac = jnp.clip(accel_norm / params.full_throttle_accel_mps2, 0.0, 1.0)
    return params.rpm_hover + frac * (params.rpm_max - params.rpm_hover)


def harvested_power_w(rpm: jax.Array, params: EnvParams) -> jax.Array:
    """Harvested power (W) of all instrumented arms at ``rpm``: linear interpolation in the params' table.

    The table's RPM grid is uniform (``make_params`` guarantees it), so the interpolation is a sum of hat
    functions — the same numbers as ``jnp.interp`` (clamped at the ends) without its slow searchsorted.
    """
    r = params.harvest_rpm
    h = (r[-1] - r[0]) / (r.shape[-1] - 1)
    x = jnp.clip(rpm, r[0], r[-1])
    w = jnp.maximum(0.0, 1.0 - jnp.abs(x - r) / h)
    return params.harvest_arms * jnp.sum(w * params.harvest_power_w)


def arm_power_w(motor_rpm: jax.Array, params: EnvParams) -> jax.Array:
    """Harvested power (W) of each arm's patch, (4,): Σ_j P_ij(rpm_j) through ``params.harvest_frame_w`` (by
    default the one-arm table at that arm's own motor speed), on the first ``harvest_arms`` arms."""
    r = params.harvest_rpm
    h = (r[-1] - r[0]) / (r.shape[-1] - 1)
    x = jnp.clip(motor_rpm, r[0], r[-1])
    u = (x - r[0]) / h
    k = jnp.clip(jnp.floor(u).astype(jnp.int32), 0, r.shape[-1] - 2)
    f = u - k
    j = jnp.arange(4)
    pij = params.harvest_frame_w[:, j, k] * (1.0 - f) + params.harvest_frame_w[:, j, k + 1] * f   # (patch, motor)
    return jnp.sum(pij, axis=1) * (jnp.arange(4) < params.harvest_arms)


def reward_flags(params: EnvParams) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(energy_on, battery_scale_on, harvest_on) as floats for ``params.reward_mode``."""
    m = params.reward_mode
    energy_on = ((m == 0) | (m == 2)).astype(jnp.float32)
    bat_scale_on = ((m == 0) | (m == 1)).astype(jnp.float32)
    harvest_on = params.harvest_bonus * (m != 3).astype(jnp.float32)
    return energy_on, bat_scale_on, harvest_on


def _fmix32(h: jax.Array) -> jax.Array:
    """MurmurHash3 32-bit finaliser (a bijective avalanche mix of uint32)."""
    h = h ^ (h >> 16)
    h = h * jnp.uint32(0x85EBCA6B)
    h = h ^ (h >> 13)
    h = h * jnp.uint32(0xC2B2AE35)
    return h ^ (h >> 16)


def hashed_uniform(key: jax.Array, n: int, bits: int = 24) -> jax.Array:
    """``n`` uniforms in [0, 1) from 64 bits of ``key`` expanded by a counter-based hash.

    Threefry draws dominate the cost of a reset (≈ 220 numbers per episode layout, and ``step`` computes a
    reset every step for the auto-reset); expanding 64 threefry bits with two MurmurHash3 finaliser rounds
    per counter is several times cheaper and statistically ample for placing start, goal and obstacles.
    ``bits`` = 24 gives one number per hashed word; ``bits`` = 16 packs two per word (resolution 2⁻¹⁶,
    0.12 mm over the 8 m spawn box), halving the hashing. Deterministic in ``key`` like any JAX draw.
    """
    if bits not in (16, 24):
        raise ValueError(f"bits = {bits!r} is invalid; allowed: 16 or 24")
    words = n if bits == 24 else (n + 1) // 2
    seed = jax.random.bits(key, (2,), jnp.uint32)
    ctr = jnp.arange(words, dtype=jnp.uint32) * jnp.uint32(0x9E3779B9) + seed[0]
    w = _fmix32(_fmix32(ctr) ^ seed[1])
    if bits == 24:
        return (w >> 8).astype(jnp.float32) * jnp.float32(1.0 / (1 << 24))
    halves = jnp.concatenate([w >> 16, w & jnp.uint32(0xFFFF)])[:n]
    return halves.astype(jnp.float32) * jnp.float32(1.0 / (1 << 16))


def hashed_normal(key: jax.Array, n: int) -> jax.Array:
    """``n`` standard normals (Box–Muller on :func:`hashed_uniform`); ``n`` even is cheapest."""
    m = (n + 1) // 2
    u = hashed_uniform(key, 2 * m)
    r = jnp.sqrt(-2.0 * jnp.log1p(-u[:m]))  # 1 − u ∈ (0, 1]: finite
    th = (2.0 * math.pi) * u[m:]
    return jnp.concatenate([r * jnp.cos(th), r * jnp.sin(th)])[:n]


def _noise(key: jax.Array, n: int, params: EnvParams) -> jax.Array:
    """Standard normals for wind / sensor noise; skipped (zeros) when both stds are 0.

    Under ``vmap`` over params the condition is batched and both branches run; otherwise the
    noise-free default pays nothing for the draw.
    """
    need = (params.noise_std > 0.0) | (params.wind_std > 0.0)
    return jax.lax.cond(need, lambda k: hashed_normal(k, n), lambda k: jnp.zeros(n, jnp.float32), key)


def _first_true(b: jax.Array, axis: int = -1) -> jax.Array:
    """One-hot (bool) of the first True along ``axis`` (all False where none is)."""
    # unrolled prefix-or (the axis is short); cumsum lowers to a slow reduce-window on CPU
    b = jnp.moveaxis(b, axis, 0)
    seen = jnp.zeros(b.shape[1:], dtype=bool)
    rows = []
    for j in range(b.shape[0]):
        rows.append(b[j] & ~seen)
        seen = seen | b[j]
    return jnp.moveaxis(jnp.stack(rows), 0, axis)


def _unit(v: jax.Array, fallback: jax.Array, eps: float) -> jax.Array:
    n = jnp.linalg.norm(v)
    return jnp.where(n > eps, v / jnp.maximum(n, eps), fallback)


class DroneNavEnv:
    """Functional energy-aware navigation env (see the module docstring for the full specification).

    Static configuration only; all methods are pure and jit/vmap-able:
    ``reset(key, params) -> (obs, state)`` and
    ``step(key, state, action, params) -> (obs, state, reward, terminated, truncated, info)``.
    ``step`` auto-resets: where ``info["done"]``, ``obs``/``state`` begin the next episode and
    ``info["final_obs"]`` is the last observation of the finished one. ``step_env`` is the same step
    without the reset.
    """

    observation_size = OBSERVATION_SIZE
    action_size = 3
    num_actions = 27

    def __init__(self, discrete: bool = False, max_obstacles: int = MAX_OBSTACLES, dynamics: str = "point-mass",
                 quad_params: quad.QuadParams | None = None):
        if not isinstance(max_obstacles, int) or not 0 <= max_obstacles <= MAX_OBSTACLES:
            raise ValueError(f"max_obstacles = {max_obstacles!r} is invalid; allowed: integer in [0, 16]")
        if dynamics not in DYNAMICS:
            raise ValueError(f"dynamics = {dynamics!r} is invalid; allowed: {', '.join(DYNAMICS)}")
        self.discrete = bool(discrete)
        self.max_obstacles = max_obstacles
        self.dynamics = dynamics
        self.quad_params = (quad.f450_params() if quad_params is None else quad_params) if dynamics == "quadrotor" else None
        if self.quad_params is not None:
            quad.check_params(self.quad_params)
        self._fixed_dirs = jnp.asarray(SENSOR_DIRECTIONS)

    def __repr__(self) -> str:
        return f"DroneNavEnv(discrete={self.discrete}, max_obstacles={self.max_obstacles}, dynamics={self.dynamics!r})"

    def _key(self) -> tuple:
        qp = () if self.quad_params is None else tuple(np.asarray(x).tobytes() for x in jax.tree.leaves(self.quad_params))
        return (self.discrete, self.max_obstacles, self.dynamics, qp)

    # hashable by configuration so that jitted functions closing over / taking it statically are reused
    def __hash__(self) -> int:
        return hash(self._key())

    def __eq__(self, other: object) -> bool:
        return isinstance(other, DroneNavEnv) and self._key() == other._key()

    def default_params(self, **overrides) -> EnvParams:
        """The paper's params with ``overrides``; for the quadrotor first :data:`QUAD_DEFAULTS` and the
        climb speed of :meth:`quad_climb_rpm`."""
        if self.dynamics == "point-mass":
            return make_params(**overrides) if overrides else default_params()
        return make_params(**{**QUAD_DEFAULTS, "climb_rpm": self.quad_climb_rpm(), **overrides})

    def quad_climb_rpm(self) -> float:
        """The quadrotor's climb speed [RPM]: the mean motor speed whose thrust accelerates the airframe
        upward at the point mass's climb threshold (its 7,100 RPM, ‖a‖ = 1.73 m/s²), so that "climb share"
        means the same command on both: ω_hover·√(1 + a/g), 5,337 RPM on the F450 (hover 4,920)."""
        pm = {k: _SCALAR_SPEC[k][0] for k in ("climb_rpm", "rpm_hover", "rpm_max", "full_throttle_accel_mps2")}
        a = (pm["climb_rpm"] - pm["rpm_hover"]) / (pm["rpm_max"] - pm["rpm_hover"]) * pm["full_throttle_accel_mps2"]
        hover = float(quad.hover_omega(self.quad_params)) * quad.RPM_PER_RAD_S
        return hover * math.sqrt(1.0 + a / quad.G)

    def check_params(self, params: EnvParams) -> None:
        """Concrete (non-traced) checks that depend on this env's static configuration."""
        n = np.asarray(params.num_obstacles)
        if np.any(n > self.max_obstacles):
            raise ValueError(
                f"EnvParams.num_obstacles = {n.tolist()} is invalid; allowed: ≤ max_obstacles = {self.max_obstacles} of this env"
            )

    # ── observation ──
    def sensor_directions(self, state: EnvState) -> jax.Array:
        """The 8 unit ray directions (8, 3) at ``state``."""
        goal_dir = _unit(state.goal - state.pos, jnp.array([1.0, 0.0, 0.0]), 1e-6)
        vel_dir = _unit(state.vel, goal_dir, 1e-3)
        return jnp.concatenate([self._fixed_dirs, goal_dir[None], vel_dir[None]], axis=0)

    def sensor_distances_m(self, state: EnvState, params: EnvParams) -> jax.Array:
        """Noise-free ray-cast distances (m) of the 8 sensors, capped at the sensor range."""
        return ray_distances(
            state.pos,
            self.sensor_directions(state),
            state.obstacles,
            state.obstacle_mask,
            params.obstacle_radius_m,
            params.arena_half_m,
            params.sensor_range_m,
        )

    def get_obs(self, state: EnvState, params: EnvParams, noise: jax.Array | None = None) -> jax.Array:
        """17-dim observation; ``noise`` is a standard-normal (8,) draw scaled by ``noise_std``."""
        side = 2.0 * params.arena_half_m
        disp = jnp.clip((state.goal - state.pos) / side, -1.0, 1.0)
        vel = jnp.clip(state.vel / params.v_max_mps, -1.0, 1.0)
        bat = jnp.clip(state.battery / 100.0, 0.0, 1.0)
        dist = jnp.clip(jnp.linalg.norm(state.goal - state.pos) / (side * math.sqrt(3.0)), 0.0, 1.0)
        sens = self.sensor_distances_m(state, params) / params.sensor_range_m
        if noise is not None:
            sens = sens + params.noise_std * noise
        sens = jnp.clip(sens, 0.0, 1.0)
        if self.dynamics == "quadrotor":     # every motor at one speed: the frame table's largest total
            on = (jnp.arange(4) < params.harvest_arms)[:, None, None]
            p_max = jnp.max(jnp.sum(params.harvest_frame_w * on, axis=(0, 1)))
        else:
            p_max = params.harvest_arms * jnp.max(params.harvest_power_w)
        pw = jnp.clip(state.power_w / jnp.maximum(p_max, 1e-30), 0.0, 1.0)
        return jnp.concatenate([disp, vel, bat[None], dist[None], sens, pw[None]]).astype(jnp.float32)

    # ── reset ──
    def reset_env(self, key: jax.Array, params: EnvParams | None = None) -> tuple[jax.Array, EnvState]:
        """Start an episode: ``(obs, state)``. ``params=None`` uses :func:`default_params`."""
        params = default_params() if params is None else params
        m, g, k = self.max_obstacles, GOAL_CANDIDATES, OBSTACLE_CANDIDATES
        k_u, k_n = jax.random.split(key)
        half = params.arena_half_m - params.spawn_margin_m
        u = (2.0 * hashed_uniform(k_u, 3 + 3 * g + 3 * m * k, bits=16) - 1.0) * half
        start = u[:3]
        # structure-of-arrays, squared distances and one-hot selections: vmapped gathers, norms over
        # 3-vectors and cumsums are all slow on CPU, and the auto-reset runs this every step
        gx, gy, gz = u[3 : 3 + 3 * g].reshape(3, g)
        dg2 = (gx - start[0]) ** 2 + (gy - start[1]) ** 2 + (gz - start[2]) ** 2
        ok = dg2 >= params.min_start_goal_dist_m**2
        pick = _first_true(jnp.where(jnp.any(ok), ok, dg2 >= jnp.max(dg2))).astype(jnp.float32)
        goal = jnp.stack([jnp.sum(gx * pick), jnp.sum(gy * pick), jnp.sum(gz * pick)])
        need2 = (params.obstacle_radius_m + params.obstacle_clearance_m) ** 2
        cand = u[3 + 3 * g :].reshape(k, 3, m)  # candidate j: rows x, y, z over the m slots

        def valid(c: jax.Array) -> jax.Array:
            ds2 = (c[0] - start[0]) ** 2 + (c[1] - start[1]) ** 2 + (c[2] - start[2]) ** 2
            dg2 = (c[0] - goal[0]) ** 2 + (c[1] - goal[1]) ** 2 + (c[2] - goal[2]) ** 2
            return (ds2 >= need2) & (dg2 >= need2)

        # rejection sampling, unrolled: keep the first valid candidate of each slot
        c, ok_c = cand[0], valid(cand[0])
        for j in range(1, k):
            c = jnp.where(ok_c, c, cand[j])
            ok_c = valid(c)
        centers = c
        mask = ok_c & (jnp.arange(m) < params.num_obstacles)
        f0 = jnp.float32(0.0)
        state = EnvState(
            pos=start,
            vel=jnp.zeros(3, jnp.float32),
            goal=goal,
            obstacles=centers,
            obstacle_mask=mask,
            battery=params.battery_init_pct,
            power_w=harvested_power_w(params.rpm_hover, params),
            time=jnp.int32(0),
            harvested_j=f0,
            climb_steps=jnp.int32(0),
            path_length_m=f0,
            episode_return=f0,
            **self._quad_fields(start, params, jax.random.fold_in(key, 7)),
        )
        return self.get_obs(state, params, _noise(k_n, NUM_SENSORS, params)), state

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
        f0 = jnp.float32(0.0)
        return EnvState(
            pos=jnp.asarray(pos, jnp.float32),
            vel=jnp.asarray(vel, jnp.float32),
            goal=jnp.asarray(goal, jnp.float32),
            obstacles=jnp.asarray(centers),
            obstacle_mask=jnp.asarray(mask),
            battery=jnp.asarray(params.battery_init_pct if battery_pct is None else battery_pct, jnp.float32),
            power_w=harvested_power_w(params.rpm_hover, params),
            time=jnp.int32(0),
            harvested_j=f0,
            climb_steps=jnp.int32(0),
            path_length_m=f0,
            episode_return=f0,
            **self._quad_fields(jnp.asarray(pos, jnp.float32), params, None),
        )

    def _quad_fields(self, pos: jax.Array, params: EnvParams, key: jax.Array | None) -> dict:
        """The quadrotor's episode start: at rest at ``pos``, and (with a ``key``) this episode's airframe
        multipliers U(1 − f, 1 + f) for the ``dr_*`` fractions f (exactly 1 where f = 0) and its gust: peak
        U(0, dr_gust_mps2) in a uniformly random horizontal direction, starting at U(0, episode − GUST_S)."""
        if self.dynamics != "quadrotor":
            return {}
        frac = jnp.stack([getattr(params, f) for f in DR_FIELDS])
        u = jnp.zeros(len(DR_FIELDS)) if key is None else jax.random.uniform(key, (len(DR_FIELDS),), minval=-1.0)
        scale = (1.0 + frac * u).astype(jnp.float32)
        g = jnp.zeros(3) if key is None else jax.random.uniform(jax.random.fold_in(key, 1), (3,))
        heading, start = 2.0 * math.pi * g[0], g[2] * jnp.maximum(params.max_steps * params.dt_s - GUST_S, 0.0)
        peak = params.dr_gust_mps2 * g[1] * jnp.stack([jnp.cos(heading), jnp.sin(heading), 0.0])
        return {"quad": quad.rest_state(pos, quad.randomised(self.quad_params, scale)),
                "arm_harvested_j": jnp.zeros(4, jnp.float32), "energy_used_j": jnp.float32(0.0), "quad_scale": scale,
                "quad_gust": jnp.concatenate([peak, start[None]]).astype(jnp.float32)}

    # ── step ──
    def accel_from_action(self, action: jax.Array, params: EnvParams) -> jax.Array:
        """Commanded acceleration (m/s², (3,)) from a raw action (index when discrete)."""
        if self.discrete:
            i = jnp.clip(jnp.asarray(action, jnp.int32).reshape(()), 0, 26)  # arithmetic, not a gather
            a = (jnp.stack([i // 9, (i // 3) % 3, i % 3]) - 1).astype(jnp.float32)
        else:
            a = jnp.clip(jnp.asarray(action, jnp.float32).reshape(3), -1.0, 1.0)
        return a * params.max_accel_mps2

    def step_env(
        self, key: jax.Array, state: EnvState, action: jax.Array, params: EnvParams
    ) -> tuple[jax.Array, EnvState, jax.Array, jax.Array, jax.Array, dict[str, jax.Array]]:
        """One step without auto-reset (after termination the caller must reset)."""
        z = _noise(key, 3 + NUM_SENSORS, params)
        acc = self.accel_from_action(action, params)
        a_norm = jnp.linalg.norm(acc)
        extra = {}
        if self.dynamics == "quadrotor":
            qp = quad.randomised(self.quad_params, state.quad_scale)         # what flies; the controller
            phase = (state.time * params.dt_s - state.quad_gust[3]) / GUST_S
            gust = jnp.where((phase >= 0) & (phase <= 1), 0.5 * (1.0 - jnp.cos(2.0 * math.pi * phase)), 0.0)
            wind = params.wind_std * z[:3] + gust * state.quad_gust[:3]
            q, energy_j, omega = quad.agent_step(state.quad, acc, qp.mass_kg * wind, params.dt_s, qp,
                                                 p_ctrl=self.quad_params)      # keeps the nominal airframe
            motor_rpm = omega * quad.RPM_PER_RAD_S
            rpm = jnp.mean(motor_rpm)
            arm_w = arm_power_w(motor_rpm, params)
            p_w = jnp.sum(arm_w)
            db = 100.0 * (energy_j - p_w * params.dt_s) / PACK_J      # the harvest credit, in joules
            pos, v = q.pos, q.vel
            extra = {"quad": q, "arm_harvested_j": state.arm_harvested_j + arm_w * params.dt_s,
                     "energy_used_j": state.energy_used_j + energy_j, "quad_scale": state.quad_scale,
                     "quad_gust": state.quad_gust}
        else:
            rpm = accel_to_rpm(a_norm, params)
            p_w = harvested_power_w(rpm, params)
            db = params.b_hover_pct + params.k_thrust_pct_per_mps2 * a_norm - params.k_harvest_pct_per_mw * p_w * 1e3
            v = (state.vel + (acc + params.wind_std * z[:3]) * params.dt_s) * (1.0 - params.drag)
            speed = jnp.linalg.norm(v)
            v = v * jnp.minimum(1.0, params.v_max_mps / jnp.maximum(speed, 1e-12))
            pos = state.pos + v * params.dt_s
        p_mw = p_w * 1e3
        b_raw = state.battery - db
        battery = jnp.clip(b_raw, 0.0, 100.0)

        d_prev = jnp.linalg.norm(state.goal - state.pos)
        d = jnp.linalg.norm(state.goal - pos)
        o = state.obstacles
        d_obs = jnp.sqrt((o[0] - pos[0]) ** 2 + (o[1] - pos[1]) ** 2 + (o[2] - pos[2]) ** 2)
        crash = jnp.any(state.obstacle_mask & (d_obs <= params.obstacle_radius_m + params.drone_radius_m))
        oob = jnp.any(jnp.abs(pos) > params.arena_half_m) & ~crash
        success = (d <= params.goal_radius_m) & ~crash & ~oob
        depleted = (b_raw <= 0.0) & ~crash & ~oob & ~success
        terminated = crash | oob | success | depleted
        time = state.time + 1
        truncated = (time >= params.max_steps) & ~terminated

        energy_on, bat_scale_on, harvest_on = reward_flags(params)
        reward = (
            params.w_step
            + params.w_progress_per_m * (d_prev - d)
            + energy_on * params.w_energy_per_pct * db
            + harvest_on * params.w_harvest_per_mw * p_mw
            + success * params.goal_bonus * (1.0 + bat_scale_on * params.goal_battery_scale * battery / 100.0)
            + (crash | oob) * params.crash_penalty
            + depleted * params.depletion_penalty
        )

        new = EnvState(
            pos=pos,
            vel=v,
            goal=state.goal,
            obstacles=state.obstacles,
            obstacle_mask=state.obstacle_mask,
            battery=battery,
            power_w=p_w,
            time=time,
            harvested_j=state.harvested_j + p_w * params.dt_s,
            climb_steps=state.climb_steps + (rpm >= params.climb_rpm).astype(jnp.int32),
            path_length_m=state.path_length_m + jnp.linalg.norm(pos - state.pos),
            episode_return=state.episode_return + reward,
            **extra,
        )
        obs = self.get_obs(new, params, z[3:])
        done = terminated | truncated
        info = {
            "done": done,
            "success": success,
            "crash": crash,
            "out_of_bounds": oob,
            "depleted": depleted,
            "battery_used_pct": params.battery_init_pct - battery,
            "harvested_energy_j": new.harvested_j,
            "climb_fraction": new.climb_steps / time.astype(jnp.float32),
            "path_length_m": new.path_length_m,
            "steps": time,
            "episode_return": new.episode_return,
            "final_obs": obs,
        }
        if self.dynamics == "quadrotor":
            info |= {"motor_rpm": motor_rpm, "arm_harvested_energy_j": new.arm_harvested_j,
                     "energy_used_j": new.energy_used_j}
        return obs, new, reward.astype(jnp.float32), terminated, truncated, info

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


def as_numpy_info(info: Mapping[str, Any]) -> dict[str, Any]:
    """Info dict with NumPy values (helper for host-side code)."""
    return {k: np.asarray(v) for k, v in info.items()}


def make_env(dynamics: str = "point-mass", discrete: bool = False, **overrides) -> tuple[DroneNavEnv, EnvParams]:
    """``(env, params)`` for ``dynamics``: the env's :meth:`~DroneNavEnv.default_params` with ``overrides``,
    checked against the env (what the CLI, the experiment runner and the trajectory recorder build)."""
    env = DroneNavEnv(discrete=discrete, dynamics=dynamics)
    params = env.default_params(**overrides)
    env.check_params(params)
    return env, params
