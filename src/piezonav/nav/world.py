"""The world of an episode: the random layout of start, goal and obstacles, the proximity sensors' ray casts,
and the cheap counter-hash random numbers they are drawn from (pure JAX)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from piezonav.nav.params import EnvParams

GOAL_CANDIDATES = 8
OBSTACLE_CANDIDATES = 4


def sample_world(key: jax.Array, params: EnvParams, max_obstacles: int) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """``(start (3,), goal (3,), obstacle centres (3, max_obstacles), active mask (max_obstacles,))`` in m.

    Start, goal and obstacle centres are uniform in ±(arena_half_m − spawn_margin_m) per axis (:func:`hashed_uniform`,
    2⁻¹⁶ resolution). The goal is the first of ``GOAL_CANDIDATES`` at least ``min_start_goal_dist_m`` from the start
    (the farthest when none is); each obstacle slot keeps the first of ``OBSTACLE_CANDIDATES`` whose surface clears
    start and goal by ``obstacle_clearance_m`` (dropped when none does). The first ``num_obstacles`` slots are
    active, and slot k's layout does not depend on ``num_obstacles`` (a density sweep adds obstacles to the same
    worlds).
    """
    m, g, k = max_obstacles, GOAL_CANDIDATES, OBSTACLE_CANDIDATES
    half = params.world.arena_half_m - params.world.spawn_margin_m
    u = (2.0 * hashed_uniform(key, 3 + 3 * g + 3 * m * k, bits=16) - 1.0) * half
    start = u[:3]
    # structure-of-arrays, squared distances and one-hot selections: vmapped gathers, norms over
    # 3-vectors and cumsums are all slow on CPU, and the auto-reset runs this every step
    gx, gy, gz = u[3 : 3 + 3 * g].reshape(3, g)
    dg2 = (gx - start[0]) ** 2 + (gy - start[1]) ** 2 + (gz - start[2]) ** 2
    ok = dg2 >= params.world.min_start_goal_dist_m**2
    pick = _first_true(jnp.where(jnp.any(ok), ok, dg2 >= jnp.max(dg2))).astype(jnp.float32)
    goal = jnp.stack([jnp.sum(gx * pick), jnp.sum(gy * pick), jnp.sum(gz * pick)])
    need2 = (params.world.obstacle_radius_m + params.world.obstacle_clearance_m) ** 2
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
    mask = ok_c & (jnp.arange(m) < params.world.num_obstacles)
    return start, goal, centers, mask


def stopping_point(pos: jax.Array, vel: jax.Array, max_accel_mps2, reaction_s) -> jax.Array:
    """Where a vehicle at ``pos`` [m] moving at ``vel`` [m/s] stops when it brakes at ``max_accel_mps2`` on each axis
    after ``reaction_s``: p + v·τ + v·|v|/(2·a_max) [m] (``piezonav.deploy.safety.stopping_point`` is its NumPy
    twin, for the flight loop)."""
    return pos + vel * reaction_s + vel * jnp.abs(vel) / (2.0 * max_accel_mps2)


def stop_outside(pos: jax.Array, vel: jax.Array, params: EnvParams) -> jax.Array:
    """Whether the stopping point (``stop_reaction_s``, braking at ``max_accel_mps2``) leaves the arena — |x|, |y|
    or z above ``arena_half_m`` — or comes within ``floor_clearance_m`` of its floor: ``piezonav fly``'s envelope
    (``deploy.safety.envelope_failure``) on the arena's boundary."""
    stop = stopping_point(pos, vel, params.common.max_accel_mps2, params.common.stop_reaction_s)
    half = params.world.arena_half_m
    return (jnp.any(jnp.abs(stop[:2]) > half) | (stop[2] > half)
            | (stop[2] < -half + params.world.floor_clearance_m))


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


def step_noise(key: jax.Array, n: int, params: EnvParams) -> jax.Array:
    """Standard normals for wind / sensor noise; skipped (zeros) when both stds are 0.

    Under ``vmap`` over params the condition is batched and both branches run; otherwise the
    noise-free default pays nothing for the draw.
    """
    need = (params.world.noise_std > 0.0) | (params.world.wind_std > 0.0)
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

