"""Properties of the functional navigation env (piezonav.nav.env)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _navtest import mk

from piezonav import episodes
from piezonav.nav import env as E
from piezonav.nav import params as P
from piezonav.nav import world as W
from piezonav.nav.env import DISC_ACTIONS, DroneNavEnv
from piezonav.nav.params import REWARD_MODES, make_params, stack_params

KEY = jax.random.PRNGKey(0)


# ── parameters ────────────────────────────────────────────────────────────────────────────────────────


@pytest.mark.parametrize(
    "field, value, fragment",
    [
        ("num_obstacles", 17, "num_obstacles"),
        ("num_obstacles", 2.5, "num_obstacles"),
        ("noise_std", -0.1, "noise_std"),
        ("wind_std", float("nan"), "wind_std"),
        ("max_steps", 0, "max_steps"),
        ("harvest_arms", 5, "harvest_arms"),
        ("harvest_bonus", 0.5, "harvest_bonus"),
        ("reward_mode", "bogus", "reward_mode"),
        ("reward_mode", 4, "reward_mode"),
        ("drag", 1.0, "drag"),
        ("goal_bonus", float("inf"), "goal_bonus"),
        ("dt_s", [0.05, 0.1], "dt_s"),
    ],
)
def test_make_params_rejects_bad_values(field, value, fragment):
    with pytest.raises(ValueError, match=fragment) as exc:
        mk(**{field: value})
    msg = str(exc.value)
    assert "allowed" in msg and repr(value)[:3] in msg


def test_make_params_rejects_unknown_and_bad_tables():
    with pytest.raises(ValueError, match="unknown EnvParams field"):
        mk(reward_weight=1.0)
    with pytest.raises(ValueError, match="harvest_rpm"):
        make_params(harvest_rpm=[5200, 5000, 9000], harvest_power_w=[1e-5, 1e-5, 1e-5])
    with pytest.raises(ValueError, match="harvest_power_w"):
        make_params(harvest_rpm=[5200, 9000], harvest_power_w=[1e-5, -1e-5])
    with pytest.raises(ValueError, match="harvest_power_w"):
        make_params(harvest_rpm=[5200, 9000], harvest_power_w=[1e-5])
    with pytest.raises(ValueError, match="together"):
        make_params(harvest_rpm=[5200, 9000])
    with pytest.raises(ValueError, match="rpm_max"):
        mk(rpm_hover=9000.0, rpm_max=8000.0)


def test_make_params_modes_and_table_resampling():
    for i, name in enumerate(REWARD_MODES):
        assert int(mk(reward_mode=name).reward.reward_mode) == i == int(mk(reward_mode=i).reward.reward_mode)
    p = mk()
    assert p.common.harvest_rpm.shape == p.point_mass.harvest_power_w.shape == (P.HARVEST_TABLE_SIZE,)
    np.testing.assert_allclose(np.diff(np.asarray(p.common.harvest_rpm)), 3800 / 63, rtol=1e-4)
    # a 3-point table is resampled onto the uniform grid by linear interpolation
    np.testing.assert_allclose(
        p.point_mass.harvest_power_w, np.interp(np.asarray(p.common.harvest_rpm), P.PAPER_P3_RPM, P.PAPER_P3_POWER_W), rtol=1e-5
    )
    d = P.params_to_dict(mk(reward_mode="standard"))
    assert d["reward_mode"] == "standard" and d["num_obstacles"] == 8


#: The public override names (run configs, run keys and goldens store them): renaming one is a breaking change.
OVERRIDE_NAMES = (
    "max_steps", "arena_half_m", "spawn_margin_m", "num_obstacles", "obstacle_radius_m", "obstacle_clearance_m",
    "drone_radius_m", "min_start_goal_dist_m", "goal_radius_m", "sensor_range_m", "noise_std", "wind_std", "dt_s",
    "drag", "v_max_mps", "max_accel_mps2", "battery_init_pct", "b_hover_pct", "k_thrust_pct_per_mps2",
    "k_harvest_pct_per_mw", "rpm_hover", "rpm_max", "full_throttle_accel_mps2", "climb_rpm", "harvest_arms",
    "harvest_bonus", "w_step", "w_progress_per_m", "w_energy_per_pct", "w_harvest_per_mw", "goal_bonus",
    "goal_battery_scale", "crash_penalty", "depletion_penalty", "dr_mass", "dr_inertia", "dr_thrust", "dr_motor_lag",
    "dr_drag", "dr_gust_mps2", "stop_in_arena", "floor_clearance_m", "stop_reaction_s", "reward_mode", "harvest_rpm",
    "harvest_power_w", "harvest_frame_w",
)


def test_override_names_are_unchanged_and_each_leaf_has_one_group():
    assert P.FIELDS == OVERRIDE_NAMES and list(P.params_to_dict(mk())) == list(OVERRIDE_NAMES)
    assert set(P.GROUP_OF) == set(OVERRIDE_NAMES) and len(jax.tree.leaves(mk())) == len(OVERRIDE_NAMES)
    assert {n for n, g in P.GROUP_OF.items() if g == "quadrotor"} == {*P.DR_FIELDS, "dr_gust_mps2", "harvest_frame_w"}
    assert {n for n, g in P.GROUP_OF.items() if g == "point_mass"} == {
        "drag", "rpm_hover", "rpm_max", "full_throttle_accel_mps2", "b_hover_pct", "k_thrust_pct_per_mps2",
        "k_harvest_pct_per_mw", "harvest_power_w"}
    p = mk(drag=0.07, dr_mass=0.1)
    assert float(p.point_mass.drag) == pytest.approx(0.07) and float(P.leaf(p, "dr_mass")) == pytest.approx(0.1)


def test_env_needs_no_harvest_model(monkeypatch):
    import sys

    for name in [m for m in sys.modules if m.startswith("piezonav.harvest")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "piezonav.harvest", None)        # importing it now fails
    p = make_params()
    assert float(np.max(p.point_mass.harvest_power_w)) > 0.0
    obs, _ = DroneNavEnv().reset(KEY, p)
    assert np.all(np.isfinite(np.asarray(obs)))


def test_default_table_range_error_names_the_fields():
    with pytest.raises(ValueError, match=r"rpm_hover/rpm_max.*\[4000, 10000\].*harvest_rpm="):
        make_params(rpm_hover=3000.0)


# ── reset ─────────────────────────────────────────────────────────────────────────────────────────────


def test_reset_world_constraints(env, params):
    keys = jax.random.split(KEY, 256)
    obs, st = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(keys, params)
    obs, pos, goal = np.asarray(obs), np.asarray(st.pos), np.asarray(st.goal)
    c, mask = np.swapaxes(np.asarray(st.obstacles), 1, 2), np.asarray(st.obstacle_mask)
    assert obs.shape == (256, 17) and obs.dtype == np.float32
    assert np.all(np.abs(pos) <= 4.0) and np.all(np.abs(goal) <= 4.0)
    assert np.all(np.linalg.norm(goal - pos, axis=1) >= 4.0)
    assert np.all(mask.sum(1) == 8) and not mask[:, 8:].any()
    need = 0.6 + 0.5
    for k in range(256):
        cc = c[k][mask[k]]
        assert np.all(np.linalg.norm(cc - pos[k], axis=1) >= need - 1e-5)
        assert np.all(np.linalg.norm(cc - goal[k], axis=1) >= need - 1e-5)
        assert np.all(np.abs(cc) <= 4.0)
    # observation layout
    np.testing.assert_allclose(obs[:, :3], (goal - pos) / 10.0, atol=1e-6)
    np.testing.assert_array_equal(obs[:, 3:6], 0.0)
    np.testing.assert_array_equal(obs[:, 6], 1.0)
    np.testing.assert_allclose(obs[:, 7], np.linalg.norm(goal - pos, axis=1) / (10 * math.sqrt(3)), atol=1e-6)
    assert np.all((obs[:, 8:16] >= 0) & (obs[:, 8:16] <= 1))
    hover = np.interp(5200, P.PAPER_P3_RPM, P.PAPER_P3_POWER_W) / P.PAPER_P3_POWER_W.max()
    np.testing.assert_allclose(obs[:, 16], hover, rtol=1e-4)
    # spread: starts are not all alike
    assert pos.std(0).min() > 1.5


def test_density_sweep_keeps_the_same_world(env):
    reset = jax.jit(env.reset)
    _, s4 = reset(KEY, mk(num_obstacles=4))
    _, s16 = reset(KEY, mk(num_obstacles=16))
    np.testing.assert_array_equal(s4.pos, s16.pos)
    np.testing.assert_array_equal(s4.obstacles[:, :4], s16.obstacles[:, :4])
    assert int(s4.obstacle_mask.sum()) == 4 and int(s16.obstacle_mask.sum()) == 16
    with pytest.raises(ValueError, match="max_obstacles"):
        DroneNavEnv(max_obstacles=8).check_params(mk(num_obstacles=12))


# ── determinism ───────────────────────────────────────────────────────────────────────────────────────


def _rollout(env, params, key, n=120):
    obs, st = env.reset(key, params)

    def body(st, k):
        ka, ks = jax.random.split(k)
        a = jax.random.uniform(ka, (3,), minval=-1, maxval=1)
        obs, st, r, te, tr, info = env.step(ks, st, a, params)
        return st, (obs, st.pos, r, info["done"])

    _, out = jax.lax.scan(body, st, jax.random.split(key, n))
    return out


# one compiled rollout shared by the tests (params are traced, so every variant reuses it)
_rollout_jit = jax.jit(_rollout, static_argnames=("env", "n"))


def test_same_key_same_trajectory(env):
    p = mk(noise_std=0.05, wind_std=0.3)
    a, b, c = (_rollout_jit(env, p, k, n=120) for k in (KEY, KEY, jax.random.PRNGKey(1)))
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[1], c[1])


# ── sensors ───────────────────────────────────────────────────────────────────────────────────────────


def _rays(origin, dirs, centers, radius=0.6, half=5.0, rng=4.0, mask=None):
    centers = np.asarray(centers, np.float32).reshape(-1, 3)
    mask = np.ones(len(centers), bool) if mask is None else np.asarray(mask)
    return np.asarray(
        W.ray_distances(
            jnp.asarray(origin, jnp.float32),
            jnp.asarray(dirs, jnp.float32),
            jnp.asarray(centers.T),
            jnp.asarray(mask),
            jnp.float32(radius),
            jnp.float32(half),
            jnp.float32(rng),
        )
    )


def test_ray_cast_against_analytic_distances():
    dirs = E.SENSOR_DIRECTIONS
    # walls only (obstacle masked out), origin (1, 2, -3.5): +x 4, −x 6→4 cap, +y 3, −y 7→4, +z 8.5→4, −z 1.5
    d = _rays([1, 2, -3.5], dirs, [[0, 0, 0]], mask=[False])
    np.testing.assert_allclose(d, [4, 4, 3, 4, 4, 1.5], atol=1e-5)
    d = _rays([1, 2, -3.5], dirs, [[0, 0, 0]], mask=[False], rng=100.0)
    np.testing.assert_allclose(d, [4, 6, 3, 7, 8.5, 1.5], atol=1e-5)
    # sphere on the +x axis: surface at 2 − 0.6; off-axis by h: chord formula
    np.testing.assert_allclose(_rays([0, 0, 0], [[1, 0, 0]], [[2, 0, 0]]), [1.4], atol=1e-5)
    h = 0.35
    expect = 2 - math.sqrt(0.6**2 - h**2)
    np.testing.assert_allclose(_rays([0, 0, 0], [[1, 0, 0]], [[2, h, 0]]), [expect], atol=1e-5)
    # miss (passes 0.7 m from the centre), behind the ray, inside the sphere
    np.testing.assert_allclose(_rays([0, 0, 0], [[1, 0, 0]], [[2, 0.7, 0]]), [4.0], atol=1e-5)
    np.testing.assert_allclose(_rays([0, 0, 0], [[-1, 0, 0]], [[2, 0, 0]]), [4.0], atol=1e-5)
    np.testing.assert_allclose(_rays([2.1, 0, 0], [[1, 0, 0]], [[2, 0, 0]]), [0.0], atol=1e-6)
    # diagonal to a corner wall: from origin along (1,1,1)/√3 the first wall is at t = 5√3 → capped
    u = np.ones(3) / math.sqrt(3)
    np.testing.assert_allclose(_rays([0, 0, 0], [u], [[0, 0, 0]], mask=[False], rng=20), [5 * math.sqrt(3)], rtol=1e-5)
    # the nearest of two spheres wins
    np.testing.assert_allclose(_rays([0, 0, 0], [[0, 1, 0]], [[0, 3, 0], [0, 1.5, 0]]), [0.9], atol=1e-5)


def test_env_sensors_goal_and_velocity_rays(env, params):
    st = env.init_state(params, pos=[0, 0, 0], goal=[0, 3, 0], obstacles=[[0, 2, 0]], vel=[0, 0, 1.0])
    d = np.asarray(env.sensor_distances_m(st, params))
    np.testing.assert_allclose(d[:6], [4, 4, 1.4, 4, 4, 4], atol=1e-5)
    np.testing.assert_allclose(d[6], 1.4, atol=1e-5)  # along the goal direction (+y)
    np.testing.assert_allclose(d[7], 4.0, atol=1e-5)  # along the velocity (+z): wall at 5 m, capped
    obs = np.asarray(env.get_obs(st, params))
    np.testing.assert_allclose(obs[8:16], d / 4.0, atol=1e-6)


# ── dynamics, battery, reward: a scripted episode against a NumPy hand computation ────────────────────


def _hand_step(pos, vel, goal, battery, a_unit, p, mode, bonus):
    a = 2.0 * np.clip(a_unit, -1, 1)
    an = np.linalg.norm(a)
    rpm = 5200 + min(an / 3.46, 1.0) * 3800
    pw = np.interp(rpm, np.asarray(p.common.harvest_rpm), np.asarray(p.point_mass.harvest_power_w))  # the resampled table
    db = 0.10 + 0.05 * an - 1.5e-8 * pw * 1e3
    v = (vel + a * 0.05) * 0.95
    s = np.linalg.norm(v)
    v = v * min(1.0, 3.0 / s) if s > 0 else v
    new = pos + v * 0.05
    d_prev, d = np.linalg.norm(goal - pos), np.linalg.norm(goal - new)
    energy_on = mode in ("full", "no_bat_scale")
    harvest_on = bonus and mode != "standard"
    r = -0.05 + 2.0 * (d_prev - d) - 0.20 * db * energy_on + 0.02 * pw * 1e3 * harvest_on
    return new, v, battery - db, r, rpm, pw


@pytest.mark.parametrize(
    "mode, bonus", [("full", 1.0), ("full", 0.0), ("no_energy", 1.0), ("no_bat_scale", 1.0), ("standard", 1.0)]
)
def test_scripted_episode_matches_hand_computation(env, mode, bonus):
    p = mk(reward_mode=mode, harvest_bonus=bonus)
    start, goal = np.array([-3.0, 0.0, 0.0]), np.array([3.0, 0.5, 0.0])
    st = env.init_state(p, pos=start, goal=goal, obstacles=[[0.0, 3.0, 0.0]])
    rng = np.random.default_rng(0)
    actions = np.concatenate([np.tile([1.0, 0.1, 0.0], (20, 1)), rng.uniform(-1.5, 1.5, (40, 3))])
    step = jax.jit(env.step_env)
    pos, vel, bat = start.copy(), np.zeros(3), 100.0
    harvest, climb, path, ret = 0.0, 0, 0.0, 0.0
    for t, a in enumerate(actions):
        obs, st, r, term, trunc, info = step(jax.random.PRNGKey(t), st, jnp.asarray(a, jnp.float32), p)
        new, vel, bat, r_hand, rpm, pw = _hand_step(pos, vel, goal, bat, a, p, mode, bonus)
        harvest += pw * 0.05
        climb += rpm >= 7100
        path += np.linalg.norm(new - pos)
        ret += r_hand
        pos = new
        np.testing.assert_allclose(np.asarray(st.pos), pos, atol=2e-5)
        np.testing.assert_allclose(np.asarray(st.vel), vel, atol=2e-5)
        np.testing.assert_allclose(float(st.battery), bat, atol=2e-4)
        np.testing.assert_allclose(float(r), r_hand, atol=2e-4)
        assert not bool(term) and not bool(trunc)
    np.testing.assert_allclose(float(info["battery_used_pct"]), 100.0 - bat, atol=2e-4)
    np.testing.assert_allclose(float(info["harvested_energy_j"]), harvest, rtol=1e-4)
    np.testing.assert_allclose(float(info["climb_fraction"]), climb / len(actions), atol=1e-6)
    np.testing.assert_allclose(float(info["path_length_m"]), path, rtol=1e-4)
    np.testing.assert_allclose(float(info["episode_return"]), ret, atol=5e-3)
    assert int(info["steps"]) == len(actions)
    assert 0 < climb < len(actions)


def test_harvest_effect_is_tiny_and_scales_with_arms(env):
    p1, p4 = mk(harvest_arms=1), mk(harvest_arms=4)
    st = env.init_state(p1, pos=[0, 0, 0], goal=[3, 0, 0])
    full = jnp.ones(3)
    _, s1, *_ = env.step_env(KEY, st, full, p1)
    _, s4, *_ = env.step_env(KEY, st, full, p4)
    np.testing.assert_allclose(float(s4.power_w), 4 * float(s1.power_w), rtol=1e-6)
    np.testing.assert_allclose(float(s1.power_w), P.PAPER_P3_POWER_W[-1], rtol=1e-5)  # 9,000 RPM: max throttle
    # the credit is ~1e-9 %/step against ~0.27 %/step of drain: invisible in float32 battery arithmetic
    drain = 0.10 + 0.05 * 2 * math.sqrt(3)
    credit = 1.5e-8 * 4 * P.PAPER_P3_POWER_W[-1] * 1e3
    assert credit / drain < 1e-7
    np.testing.assert_allclose(100 - float(s4.battery), drain - credit, atol=1e-5)


def test_discrete_actions_follow_paper_order(params):
    paper = np.array([[a, b, c] for a in [-1.0, 0.0, 1.0] for b in [-1.0, 0.0, 1.0] for c in [-1.0, 0.0, 1.0]])
    np.testing.assert_array_equal(DISC_ACTIONS, paper)
    denv = DroneNavEnv(discrete=True)
    acc = jax.vmap(lambda i: denv.accel_from_action(i, params))(jnp.arange(27))
    np.testing.assert_allclose(acc, 2.0 * paper)
    assert denv.num_actions == 27 and denv.observation_size == 17


# ── termination, truncation, auto-reset ───────────────────────────────────────────────────────────────


def _fly(env, p, st, action, n):
    step = jax.jit(env.step_env)
    for t in range(n):
        obs, st, r, term, trunc, info = step(jax.random.PRNGKey(t), st, jnp.asarray(action, jnp.float32), p)
        if bool(info["done"]):
            return t + 1, r, term, trunc, info
    raise AssertionError("episode did not end")


def _outcome(info):
    return [k for k in ("success", "crash", "out_of_bounds", "depleted") if bool(info[k])]


def test_crash_terminates_with_penalty(env, params):
    st = env.init_state(params, pos=[0, 0, 0], goal=[0, 4, 0], obstacles=[[1.5, 0, 0]])
    n, r, term, trunc, info = _fly(env, params, st, [1, 0, 0], 100)
    assert bool(term) and not bool(trunc) and _outcome(info) == ["crash"]
    assert float(r) < -99.0


def test_out_of_bounds_terminates(env, params):
    st = env.init_state(params, pos=[0, 0, 4.5], goal=[0, 4, 0])
    n, r, term, trunc, info = _fly(env, params, st, [0, 0, 1], 100)
    assert bool(term) and _outcome(info) == ["out_of_bounds"] and float(r) < -99.0


@pytest.mark.parametrize("pos, vel, outside", [
    ([1.0, 0.0, 0.0], [3.0, 0.0, 0.0], False),     # after the step (drag: 2.85 m/s) 1.14 + 0.57 + 2.03 = 3.7 m
    ([2.5, 0.0, 0.0], [3.0, 0.0, 0.0], True),      # ≈ 5.2 m: past the 5 m wall
    ([0.0, -2.5, 0.0], [0.0, -3.0, 0.0], True),    # the other side, the other axis
    ([0.0, 0.0, 2.5], [0.0, 0.0, 3.0], True),      # the ceiling
    ([0.0, 0.0, -3.5], [0.0, 0.0, -2.0], True),    # ≈ −4.9 m: within 0.3 m of the −5 m floor
    ([0.0, 0.0, -3.3], [0.0, 0.0, -2.0], False),   # ≈ −4.68 m: 2 cm above the clearance
])
def test_stop_in_arena_ends_the_episode_where_the_stopping_point_leaves_the_arena(env, pos, vel, outside):
    """With ``stop_in_arena`` an episode ends out of bounds (with the crash penalty) as soon as the stopping point
    p + v·τ + v·|v|/(2·a_max), τ = 0.2 s, leaves the arena or nears its floor; without it only the position counts."""
    for flag in (0, 1):
        p = mk(stop_in_arena=flag, num_obstacles=0)
        st = env.init_state(p, pos=pos, goal=[-4.0, 4.0, 4.0], vel=vel)
        _, _, r, term, _, info = jax.jit(env.step_env)(jax.random.PRNGKey(0), st, jnp.zeros(3, jnp.float32), p)
        ends = bool(flag) and outside
        assert bool(term) == ends and bool(info["out_of_bounds"]) == ends
        assert (float(r) < -99.0) == ends


def test_the_stopping_point_brakes_at_the_action_limit_after_the_reaction_time():
    p = mk(stop_in_arena=1)
    stop = W.stopping_point(jnp.array([1.0, 0.0, -1.0]), jnp.array([3.0, -1.0, 0.0]), p.common.max_accel_mps2,
                            p.common.stop_reaction_s)
    np.testing.assert_allclose(stop, [1.0 + 0.6 + 2.25, -0.2 - 0.25, -1.0], rtol=1e-6)


@pytest.mark.parametrize("value", [0.5, -1.0, 2.0, float("nan")])
def test_stop_in_arena_is_off_or_on(value):
    with pytest.raises(ValueError, match="stop_in_arena"):
        mk(stop_in_arena=value)


@pytest.mark.parametrize("mode, scaled", [("full", True), ("no_energy", True), ("no_bat_scale", False), ("standard", False)])
def test_success_bonus_battery_scaling(env, mode, scaled):
    p = mk(reward_mode=mode, harvest_bonus=0.0)
    st = env.init_state(p, pos=[0, 0, 0], goal=[0.7, 0, 0])
    _, r, term, trunc, info = _fly(env, p, st, [1, 0, 0], 50)
    assert _outcome(info) == ["success"] and bool(term)
    final = 100.0 - float(info["battery_used_pct"])
    bonus = 200.0 * (1 + 0.5 * final / 100) if scaled else 200.0
    assert abs(float(r) - bonus) < 1.0  # the step terms are < 1 in total


def test_depletion_and_truncation(env):
    p = mk(battery_init_pct=0.25)
    st = env.init_state(p, pos=[0, 0, 0], goal=[0, 4, 0])
    n, r, term, trunc, info = _fly(env, p, st, [0, 0, 0], 10)  # hover drains 0.10 %/step
    assert n == 3 and _outcome(info) == ["depleted"] and bool(term) and not bool(trunc)
    np.testing.assert_allclose(float(r), -0.05 - 0.20 * 0.10 + 0.02 * 0.0342 - 50.0, atol=1e-3)
    p = mk(max_steps=7)
    st = env.init_state(p, pos=[0, 0, 0], goal=[0, 4, 0])
    n, r, term, trunc, info = _fly(env, p, st, [0, 0, 0], 10)
    assert n == 7 and bool(trunc) and not bool(term) and _outcome(info) == []


def test_crash_takes_priority_over_goal(env, params):
    # one step (0.147 m at 3 m/s) enters both the goal sphere and an obstacle: a crash only
    st = env.init_state(params, pos=[-0.25, 0, 0], vel=[3, 0, 0], goal=[0.3, 0, 0], obstacles=[[0.45, 0, 0]])
    n, r, term, trunc, info = _fly(env, params, st, [1, 0, 0], 1)
    assert n == 1 and _outcome(info) == ["crash"] and float(r) < -99.0


def test_step_auto_resets(env, params):
    st = env.init_state(params, pos=[0, 0, 0], goal=[0.502, 0, 0])  # the first step moves 4.75 mm
    k = jax.random.PRNGKey(7)
    a = jnp.array([1.0, 0, 0])

    @jax.jit
    def pieces(st):
        k_step, k_reset = jax.random.split(k)
        out = env.step(k, st, a, params)
        reset = env.reset(k_reset, params)
        plain = env.step_env(k_step, st, a, params)
        cont = env.step(k, reset[1], jnp.zeros(3), params)  # a not-done step continues
        return out, reset, plain, cont

    (obs, new, r, term, trunc, info), (obs_re, st_re), plain, cont = pieces(st)
    assert bool(info["done"]) and bool(term) and bool(info["success"]) and int(info["steps"]) == 1
    np.testing.assert_array_equal(obs, obs_re)
    np.testing.assert_array_equal(new.pos, st_re.pos)
    np.testing.assert_array_equal(new.obstacles, st_re.obstacles)
    assert int(new.time) == 0 and float(new.episode_return) == 0.0
    np.testing.assert_array_equal(info["final_obs"], plain[0])
    obs2, new2, _, _, _, info2 = cont
    assert not bool(info2["done"]) and int(new2.time) == 1
    np.testing.assert_array_equal(obs2, info2["final_obs"])


def test_info_keys(env, params):
    info = jax.eval_shape(lambda: env.step(KEY, env.reset(KEY, params)[1], jnp.zeros(3), params)[-1])
    expected = {
        "done",
        "success",
        "crash",
        "out_of_bounds",
        "depleted",
        "battery_used_pct",
        "harvested_energy_j",
        "climb_fraction",
        "path_length_m",
        "steps",
        "episode_return",
        "final_obs",
        "rpm",
    }
    assert set(info) == expected == {*episodes.SCALARS, *episodes.PER_STEP}    # the one list consumers read
    _, _, _, _, _, at_rest = env.step(KEY, env.reset(KEY, params)[1], jnp.zeros(3), params)
    assert float(at_rest["rpm"]) == pytest.approx(float(params.point_mass.rpm_hover))      # no thrust command: hover RPM


# ── vmap over params ──────────────────────────────────────────────────────────────────────────────────


def test_vmap_over_params_equals_separate_runs(env):
    variants = [
        mk(),
        mk(reward_mode="standard", harvest_bonus=0.0),
        mk(num_obstacles=16, noise_std=0.1),
        mk(num_obstacles=4, wind_std=0.5, harvest_arms=4, reward_mode="no_bat_scale"),
    ]
    batch = stack_params(variants)
    together = jax.jit(jax.vmap(lambda p: _rollout(env, p, KEY, n=120)))(batch)
    for i, p in enumerate(variants):
        alone = _rollout_jit(env, p, KEY, n=120)
        for x, y in zip(alone, together, strict=True):
            np.testing.assert_allclose(np.asarray(x), np.asarray(y)[i], rtol=1e-5, atol=1e-5)
    # the variants really differ
    assert not np.allclose(np.asarray(together[2])[0], np.asarray(together[2])[1])


def test_vmap_over_keys_and_discrete(params):
    denv = DroneNavEnv(discrete=True)
    keys = jax.random.split(KEY, 8)
    obs, st = jax.jit(jax.vmap(denv.reset, in_axes=(0, None)))(keys, params)
    acts = jnp.arange(8) * 3
    out = jax.jit(jax.vmap(denv.step, in_axes=(0, 0, 0, None)))(keys, st, acts, params)
    assert out[0].shape == (8, 17) and out[2].shape == (8,)
    assert all(np.isfinite(np.asarray(x)).all() for x in jax.tree.leaves(out))


def test_hashed_draws_are_uniform_and_normal():
    u = np.asarray(jax.jit(jax.vmap(lambda k: W.hashed_uniform(k, 64)))(jax.random.split(KEY, 2000))).ravel()
    assert abs(u.mean() - 0.5) < 0.005 and abs(u.var() - 1 / 12) < 0.002 and u.min() >= 0 and u.max() < 1
    hist = np.histogram(u, bins=16, range=(0, 1))[0] / u.size
    assert np.all(np.abs(hist - 1 / 16) < 0.004)
    z = np.asarray(jax.jit(jax.vmap(lambda k: W.hashed_normal(k, 11)))(jax.random.split(KEY, 20000))).ravel()
    assert abs(z.mean()) < 0.02 and abs(z.std() - 1) < 0.02 and np.isfinite(z).all()
    u16 = np.asarray(jax.jit(jax.vmap(lambda k: W.hashed_uniform(k, 63, bits=16)))(jax.random.split(KEY, 2000)))
    assert u16.shape == (2000, 63) and abs(u16.mean() - 0.5) < 0.005 and abs(u16.var() - 1 / 12) < 0.002
    assert abs(np.corrcoef(u16[:, 0], u16[:, 32])[0, 1]) < 0.05  # the two halves of one word
    with pytest.raises(ValueError, match="bits"):
        W.hashed_uniform(KEY, 4, bits=8)
    # neighbouring keys are uncorrelated
    a = np.asarray(jax.jit(jax.vmap(lambda k: W.hashed_uniform(k, 8)))(jax.random.split(KEY, 4000)))
    assert abs(np.corrcoef(a[:-1, 0], a[1:, 0])[0, 1]) < 0.05


def test_obstacle_free_env_compiles_and_senses_only_walls():
    e0 = DroneNavEnv(max_obstacles=0)
    p = mk(num_obstacles=0)
    obs, st = jax.jit(e0.reset)(KEY, p)
    assert st.obstacles.shape == (3, 0)
    d = np.asarray(e0.sensor_distances_m(st, p))
    pos = np.asarray(st.pos)
    walls = np.minimum(np.stack([5 - pos, 5 + pos], axis=1).reshape(-1), 4.0)  # +x −x +y −y +z −z
    np.testing.assert_allclose(d[:6], walls, atol=1e-5)
