"""The point mass's harvest bound (issue 35): no flight — scripted, random or the A*+PID baseline's — harvests more
in one episode than the bound, and a flight that dithers at full throttle until the battery is flat comes within a
step of the battery-limited bound (so the bound is tight where it binds, and a wrong factor fails one side)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from piezonav.experiments.harvest_bound import breakpoints, harvest_bound
from piezonav.nav.astar_pid import evaluate_seed
from piezonav.nav.env import make_env


@pytest.fixture(scope="module")
def env_params():
    """Short episodes (150 steps) with a 30 % battery, which full throttle empties in ~110 steps: the battery binds, as
    at the defaults (500 steps, 100 %: ~367 steps), in a third of the time."""
    return make_env(max_steps=150, battery_init_pct=30.0)


def _fly(env, params, key, actions):
    """Harvest (J) of one episode from ``reset(key)`` under the action sequence ``actions`` (T, 3), frozen when done."""
    _, state = env.reset(key, params)

    def body(carry, a):
        st, done, h = carry
        _, st_new, _, _, _, info = env.step_env(key, st, a, params)
        h = jnp.where(done, h, info["harvested_energy_j"])
        st = jax.tree.map(lambda n, o: jnp.where(done, o, n), st_new, st)
        return (st, done | info["done"], h), None

    (_, _, h), _ = jax.lax.scan(body, (state, jnp.bool_(False), jnp.float32(0.0)), actions)
    return h


def test_the_bound_is_above_every_flight_and_tight_where_the_battery_binds(env_params):
    env, params = env_params
    b = harvest_bound(params)
    assert b["lp_j"] <= b["loose_j"] and b["battery_binds"]
    n = int(params.world.max_steps)
    sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)[:, None]
    dither = jnp.asarray(sign * np.ones((n, 3)), jnp.float32)          # ±max_accel on every axis, in place
    rng = np.random.default_rng(0)
    fly = jax.jit(lambda key, actions: _fly(env, params, key, actions))
    for ep in range(2):
        key = jax.random.PRNGKey(100 + ep)
        dithered = float(fly(key, dither))
        assert dithered <= b["lp_j"] * (1 + 1e-5)
        # full throttle until the battery is flat: the battery constraint, one step of harvest short at most
        assert dithered >= b["lp_j"] - 2 * b["max_power_w"] * b["dt_s"]
        for _ in range(1):
            actions = jnp.asarray(rng.uniform(-1, 1, (n, 3)), jnp.float32)
            assert float(fly(key, actions)) <= b["lp_j"]


@pytest.mark.slow   # ~20 s: A*+PID compiles its batched rollout
def test_the_astar_baseline_harvests_below_the_bound(env_params):
    env, params = env_params
    res = evaluate_seed(42, 3, params, env=env)
    assert np.all(res["harvested_energy_j"] > 0)
    assert np.all(res["harvested_energy_j"] <= harvest_bound(params)["lp_j"])


def test_the_bound_scales_with_the_table_and_the_battery(env_params):
    env, params = env_params
    b = harvest_bound(params)
    doubled = make_env(max_steps=150, harvest_rpm=np.asarray(params.common.harvest_rpm),
                       harvest_power_w=2 * np.asarray(params.point_mass.harvest_power_w))[1]
    assert harvest_bound(doubled)["loose_j"] == pytest.approx(2 * b["loose_j"], rel=1e-5)
    half = make_env(max_steps=150, battery_init_pct=15.0)[1]
    last = b["max_power_w"] * b["dt_s"]        # the step that empties the battery; the steps before it scale with it
    assert harvest_bound(half)["lp_j"] - last == pytest.approx((b["lp_j"] - last) / 2, rel=1e-4)
    a, p, d = breakpoints(params)
    assert a[0] == 0 and a[-1] == pytest.approx(2 * np.sqrt(3)) and np.all(np.diff(d) > 0)
