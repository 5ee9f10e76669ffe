"""``DroneNavEnv(dynamics="quadrotor")``: the same observation, action and reward behind a rigid body;
per-motor RPM into per-arm harvest; a battery in joules."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from piezonav.nav import quadrotor as qd
from piezonav.nav.dynamics import PACK_J
from piezonav.nav.env import DroneNavEnv, make_env
from piezonav.nav.params import default_params, make_params

QUAD, PARAMS = make_env("quadrotor")


def _fly(env, action, steps, params=PARAMS, start=(0.0, 0.0, 0.0)):
    state = env.init_state(params, pos=start, goal=(4.0, 4.0, 4.0))
    step = jax.jit(env.step_env)
    infos = []
    for t in range(steps):
        _, state, _, _, _, info = step(jax.random.PRNGKey(t), state, jnp.asarray(action, jnp.float32), params)
        infos.append(info)
    return state, infos


def test_same_observation_action_and_reward_interface_as_the_point_mass():
    point = DroneNavEnv()
    key = jax.random.PRNGKey(3)
    (o_q, s_q), (o_p, s_p) = QUAD.reset(key, PARAMS), point.reset(key, PARAMS)
    assert o_q.shape == o_p.shape == (17,) and np.allclose(o_q[:16], o_p[:16])    # same world, same start
    out_q = QUAD.step(key, s_q, jnp.zeros(3), PARAMS)
    out_p = point.step(key, s_p, jnp.zeros(3), PARAMS)
    assert out_q[0].shape == out_p[0].shape and out_q[2].dtype == out_p[2].dtype
    assert set(out_p[5]) < set(out_q[5]) and {"motor_rpm", "arm_harvested_energy_j", "energy_used_j"} <= set(out_q[5])
    assert float(out_q[5]["rpm"]) == pytest.approx(float(np.mean(out_q[5]["motor_rpm"])), rel=1e-6)  # the mean motor


def test_straight_line_limit_matches_the_point_mass_kinematics():
    a = 0.5                                        # m/s² along x: action 0.25 of the ±2 m/s² range
    state, _ = _fly(QUAD, [a / 2.0, 0.0, 0.0], 20)   # 1 s
    x, y, z = np.asarray(state.pos)
    # the controller tilts in ≈ 0.15 s, so the quadrotor trails ½·a·t² by about a·t·lag
    assert 0.65 * 0.5 * a < x < 0.5 * a and abs(y) < 1e-3 and abs(z) < 5e-3
    still, _ = _fly(QUAD, [0.0, 0.0, 0.0], 20)
    assert float(jnp.abs(still.pos).max()) < 1e-3


def test_battery_is_the_energy_drawn_less_the_harvest_credit_in_joules():
    _, infos = _fly(QUAD, [0.0, 0.0, 0.5], 20)      # a climb: all motors fast
    last = infos[-1]
    harvest_j = float(np.sum(last["arm_harvested_energy_j"]))
    assert harvest_j == pytest.approx(float(last["harvested_energy_j"]), rel=1e-5)
    assert float(last["battery_used_pct"]) == pytest.approx(100 * (float(last["energy_used_j"]) - harvest_j) / PACK_J,
                                                            rel=1e-4)
    # hover draws ≈ 158 W: the pack lasts minutes, not the paper's 50 s (0.10 %/step)
    _, hover = _fly(QUAD, [0.0, 0.0, 0.0], 20)
    per_step = float(hover[-1]["battery_used_pct"]) / 20
    assert 0.005 < per_step < 0.01
    rpm = np.array([np.asarray(i["motor_rpm"]) for i in infos])
    assert np.all(rpm[-1] > qd.hover_omega(QUAD.quad_params) * qd.RPM_PER_RAD_S)     # climbing needs more


def test_a_lateral_manoeuvre_speeds_two_motors_and_slows_two():
    _, infos = _fly(QUAD, [0.5, 0.0, 0.0], 4)
    rpm = np.asarray(infos[1]["motor_rpm"])
    hover = float(qd.hover_omega(QUAD.quad_params)) * qd.RPM_PER_RAD_S
    assert np.sum(rpm > hover + 20) == 2 and np.sum(rpm < hover - 20) == 2
    arm = np.asarray(infos[1]["arm_harvested_energy_j"])
    assert np.all(arm > 0) and np.ptp(arm) > 0                      # each arm harvests at its own motor's speed


def test_only_the_instrumented_arms_harvest():
    env_params = QUAD.default_params(harvest_arms=1)
    _, infos = _fly(QUAD, [0.0, 0.0, 0.0], 3, params=env_params)
    arm = np.asarray(infos[-1]["arm_harvested_energy_j"])
    assert arm[0] > 0 and np.all(arm[1:] == 0)


def test_default_params_cover_the_quadrotors_motor_range():
    """The quadrotor's table spans its motors' speeds; rpm_hover/rpm_max stay the point mass's (unused here); a
    table in the overrides replaces the quadrotor's whole, as it replaces the paper's."""
    from piezonav.nav.params import PAPER_P3_POWER_W, PAPER_P3_RPM
    p = QUAD.default_params()
    assert float(p.common.harvest_rpm[0]) <= 4000.0 and float(p.common.harvest_rpm[-1]) >= 10_000.0
    pm = default_params()
    assert float(p.point_mass.rpm_hover) == float(pm.point_mass.rpm_hover) == 5200.0
    p3 = QUAD.default_params(harvest_rpm=PAPER_P3_RPM, harvest_power_w=PAPER_P3_POWER_W)
    assert float(p3.common.harvest_rpm[0]) == 5200.0 and int(p3.common.harvest_arms) == 4
    with pytest.raises(ValueError, match="harvest_frame_w"):
        QUAD.default_params(harvest_frame_w=np.asarray(p.quadrotor.harvest_frame_w))     # without its speeds
    assert QUAD.quad_params is QUAD.vehicle.airframe and DroneNavEnv().quad_params is None


def test_vmapped_quadrotor_envs():
    keys = jax.random.split(jax.random.PRNGKey(0), 16)
    obs, states = jax.vmap(QUAD.reset, in_axes=(0, None))(keys, PARAMS)
    out = jax.jit(jax.vmap(QUAD.step, in_axes=(0, 0, 0, None)))(keys, states, jnp.zeros((16, 3)), PARAMS)
    assert out[0].shape == (16, 17) and out[5]["motor_rpm"].shape == (16, 4)


def test_bad_dynamics_and_airframes_are_refused():
    with pytest.raises(ValueError, match="dynamics = 'helicopter' is invalid"):
        DroneNavEnv(dynamics="helicopter")
    with pytest.raises(ValueError, match="quadrotor.mass_kg must be > 0"):
        DroneNavEnv(dynamics="quadrotor", quad_params=qd.f450_params(mass_kg=-1.0))
    with pytest.raises(ValueError, match="RPM limits inverted"):
        DroneNavEnv(dynamics="quadrotor", quad_params=qd.f450_params(omega_min_rad_s=1200.0, omega_max_rad_s=1000.0))


def test_astar_pid_flies_the_quadrotor_through_its_controller(capsys):
    import json

    from piezonav.cli import main

    assert main(["baseline", "astar", "--dynamics", "quadrotor", "--episodes", "6", "--seeds", "42", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["dynamics"] == "quadrotor" and out["mean"]["success"] >= 0.5
    assert 0.0 < out["mean"]["battery_used_pct"] < 2.0            # joules of the pack: well under the point mass's


def test_domain_randomisation_is_off_by_default_and_perturbs_the_flown_airframe_per_episode():
    keys = jax.random.split(jax.random.PRNGKey(5), 64)
    _, off = jax.vmap(QUAD.reset, in_axes=(0, None))(keys, PARAMS)
    assert np.all(np.asarray(off.vehicle.scale) == 1.0)
    dr = QUAD.default_params(dr_mass=0.2, dr_thrust=0.1)
    _, on = jax.vmap(QUAD.reset, in_axes=(0, None))(keys, dr)
    scale = np.asarray(on.vehicle.scale)
    assert np.all(np.abs(scale[:, 0] - 1) <= 0.2) and np.all(np.abs(scale[:, 2] - 1) <= 0.1)
    assert scale[:, 0].std() > 0.05 and np.all(scale[:, [1, 3, 4]] == 1.0)   # only what was asked varies
    # the controller keeps the nominal airframe: a heavier episode sinks, a lighter one rises, at a = 0
    step = jax.jit(jax.vmap(QUAD.step_env, in_axes=(0, 0, None, None)))
    state = on
    for t in range(10):
        _, state, *_ = step(jax.vmap(jax.random.fold_in, in_axes=(0, None))(keys, t), state, jnp.zeros(3), dr)
    weight_ratio = scale[:, 0] / scale[:, 2]                        # m / k_f: > 1 cannot be carried at nominal
    dz = np.asarray(state.pos[:, 2] - on.pos[:, 2])
    heavy, light = weight_ratio > 1.05, weight_ratio < 0.95
    assert np.all(dz[heavy] < 0) and np.all(dz[light] > 0)
    with pytest.raises(ValueError, match="dr_mass"):
        make_params(dr_mass=0.9)


def test_climb_share_means_the_same_command_on_both_dynamics():
    # climb speed = the mean motor speed that accelerates the airframe upward at the point mass's climb
    # threshold: a vertical 1.73 m/s² command at rest (no drag yet) settles the mean RPM just at it
    pm = default_params()
    hover, top = float(pm.point_mass.rpm_hover), float(pm.point_mass.rpm_max)
    a = (float(pm.common.climb_rpm) - hover) / (top - hover) * float(pm.point_mass.full_throttle_accel_mps2)
    assert a == pytest.approx(1.73, abs=0.01)
    assert PARAMS.common.harvest_arms == 4
    hover = float(qd.hover_omega(QUAD.quad_params)) * qd.RPM_PER_RAD_S
    assert float(PARAMS.common.climb_rpm) == pytest.approx(hover * np.sqrt(1 + a / qd.G), rel=1e-6)
    for cmd, climbing in ((1.0 * a, True), (0.8 * a, False)):
        _, infos = _fly(QUAD, [0.0, 0.0, cmd / float(PARAMS.common.max_accel_mps2)], 6)
        assert (np.mean(np.asarray(infos[-1]["motor_rpm"])) >= float(PARAMS.common.climb_rpm) - 5) == climbing


def _linear_table(n_patches=4, n_motors=4):
    """A frame power table linear in rpm (resampling it is exact): P_ij(rpm) = c_ij·(rpm − 3,000)."""
    from piezonav.harvest.coupled.power_table import PowerTable
    rpm = np.linspace(4000.0, 10_000.0, 31)
    c = 1e-10 * (1.0 + np.arange(n_patches * n_motors).reshape(n_patches, n_motors))
    power = (c[:, :, None] * (rpm - 3000.0))[:, :, None, :]           # one tone
    return PowerTable(rpm, power, tuple(f"root{i + 1}" for i in range(n_patches)), ("shaft",))


def test_a_frame_table_gives_each_patch_the_sum_over_motors():
    from piezonav.nav.params import frame_table_overrides
    from piezonav.nav.power import arm_power_w
    table = _linear_table()
    params = QUAD.default_params(**frame_table_overrides(table))
    rpm = jnp.array([4500.0, 6100.0, 7300.0, 9900.0])
    got = np.asarray(arm_power_w(rpm, params))
    np.testing.assert_allclose(got, table.harvest_w(np.asarray(rpm)), rtol=1e-5)     # Σ_j P_ij(rpm_j)
    assert got[0] < got[3]                                           # patch 4 couples most strongly here
    ends = jnp.array([3000.0, 4000.0, 10_000.0, 12_000.0])         # clamped to the table's range at both ends
    np.testing.assert_allclose(np.asarray(arm_power_w(ends, params)),
                               table.harvest_w(np.clip(np.asarray(ends), 4000.0, 10_000.0)), rtol=1e-5)
    # the default is the one-arm table at each arm's own motor: the diagonal
    own = np.asarray(arm_power_w(rpm, PARAMS))
    np.testing.assert_allclose(own, [np.interp(r, PARAMS.common.harvest_rpm, PARAMS.point_mass.harvest_power_w)
                                     for r in rpm], rtol=1e-5)
    two = QUAD.default_params(**frame_table_overrides(_linear_table(n_patches=2)))
    assert int(two.common.harvest_arms) == 2 and np.all(np.asarray(arm_power_w(rpm, two))[2:] == 0)


def test_bad_frame_tables_are_refused_naming_the_field():
    from piezonav.nav.params import frame_table_overrides
    with pytest.raises(ValueError, match="1–4 patches"):
        frame_table_overrides(_linear_table(n_motors=3))
    good = frame_table_overrides(_linear_table())
    with pytest.raises(ValueError, match="harvest_frame_w"):
        make_params(**{**good, "harvest_frame_w": good["harvest_frame_w"][:, :, :5]})
    with pytest.raises(ValueError, match="harvest_frame_w"):
        make_params(**{**good, "harvest_frame_w": -good["harvest_frame_w"]})
    with pytest.raises(ValueError, match="harvest_frame_w"):
        make_params(harvest_frame_w=good["harvest_frame_w"])             # without its speeds


def test_train_takes_a_frame_table_from_the_cli(tmp_path, capsys):
    import json

    from piezonav.cli import build_parser, main
    from piezonav.cli.agents import _env_spec, build_env
    path = tmp_path / "pij.json"
    path.write_text(json.dumps(_linear_table().to_json()))
    args = build_parser().parse_args(["train", "--algo", "sac", "--out", "x", "--dynamics", "quadrotor",
                                      "--frame-table", str(path)])
    env, params = build_env(json.loads(json.dumps(_env_spec(args))), "sac")          # as config.json holds it
    assert env.dynamics == "quadrotor"
    np.testing.assert_allclose(np.asarray(params.quadrotor.harvest_frame_w)[3, 3, -1], 1.6e-9 * 7000.0, rtol=1e-5)
    assert main(["train", "--algo", "sac", "--frame-table", str(path), "--out", str(tmp_path / "r")]) == 2
    assert "--frame-table needs --dynamics quadrotor" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text('{"format": "other"}')
    assert main(["train", "--algo", "sac", "--dynamics", "quadrotor", "--frame-table", str(tmp_path / "bad.json"),
                 "--out", str(tmp_path / "r")]) == 2
    assert "not a piezonav frame power table" in capsys.readouterr().err and not (tmp_path / "r").exists()


def test_a_gust_is_one_horizontal_one_minus_cosine_push_per_episode():
    from piezonav.nav.dynamics import GUST_S
    keys = jax.random.split(jax.random.PRNGKey(8), 32)
    _, off = jax.vmap(QUAD.reset, in_axes=(0, None))(keys, PARAMS)
    assert np.all(np.asarray(off.vehicle.gust)[:, :3] == 0)                # off by default
    gusty = QUAD.default_params(dr_gust_mps2=3.0)
    _, on = jax.vmap(QUAD.reset, in_axes=(0, None))(keys, gusty)
    g = np.asarray(on.vehicle.gust)
    peak = np.linalg.norm(g[:, :3], axis=1)
    assert np.all(g[:, 2] == 0) and np.all(peak <= 3.0) and peak.std() > 0.3      # horizontal, U(0, 3)
    assert np.all((g[:, 3] >= 0) & (g[:, 3] <= float(gusty.world.max_steps) * 0.05 - GUST_S))
    # hovering through it: the drift is along the gust, and the gust has ended by start + GUST_S
    state = jax.tree.map(lambda x: x[0], on)
    state = state.replace(vehicle=state.vehicle.replace(gust=jnp.array([3.0, 0.0, 0.0, 0.5])))
    step = jax.jit(QUAD.step_env)
    for t in range(int((0.5 + GUST_S) / 0.05) + 1):
        _, state, *_ = step(jax.random.PRNGKey(t), state, jnp.zeros(3), gusty)
    v = np.asarray(state.vehicle.body.vel)
    assert v[0] > 0.3 and abs(v[1]) < 0.1 * v[0]
    with pytest.raises(ValueError, match="dr_gust_mps2"):
        make_params(dr_gust_mps2=-1.0)


def test_reset_without_params_uses_the_quadrotors_own_defaults():
    """``reset_env(key)`` on a quadrotor env starts from the quadrotor's params (its hover speed, four harvesting
    arms), not the point mass's: the same episode as ``reset_env(key, QUAD.default_params())``."""
    key = jax.random.PRNGKey(11)
    obs, state = QUAD.reset_env(key)
    obs_q, state_q = QUAD.reset_env(key, QUAD.default_params())
    _, state_p = QUAD.reset_env(key, default_params())
    assert np.array_equal(obs, obs_q) and float(state.power_w) == float(state_q.power_w)
    assert float(state_q.power_w) != float(state_p.power_w)          # 4 arms at 4,923 RPM vs 1 arm at 5,200


def test_reset_power_is_what_the_quadrotor_harvests_hovering():
    """The first observation's power is the frame table at the rotors' hover speed (4 arms × P(4,923 RPM) =
    0.2366 mW), what the first hover step harvests, not the point mass's table at its rpm_hover (5,200 RPM), nor
    the table's low end (4 × P(4,000 RPM) = 0.1929 mW, before issue 33)."""
    from piezonav.nav.power import arm_power_w, harvested_power_w
    obs, state = QUAD.reset_env(jax.random.PRNGKey(3), PARAMS)
    hover = float(qd.hover_omega(QUAD.quad_params)) * qd.RPM_PER_RAD_S
    table = float(jnp.sum(arm_power_w(jnp.full(4, hover), PARAMS)))
    assert float(state.power_w) == pytest.approx(table, rel=1e-6) and table == pytest.approx(2.366e-4, rel=1e-3)
    assert float(obs[16]) == pytest.approx(table / float(QUAD.vehicle.max_power_w(PARAMS)), rel=1e-5)
    _, first, *_ = QUAD.step_env(jax.random.PRNGKey(0), state, jnp.zeros(3), PARAMS)
    assert float(first.power_w) == pytest.approx(float(state.power_w), rel=1e-5)
    for wrong in (float(harvested_power_w(PARAMS.point_mass.rpm_hover, PARAMS)), 4 * float(PARAMS.point_mass.harvest_power_w[0])):
        assert abs(float(state.power_w) - wrong) > 0.05 * table
    # a heavier episode hovers faster and harvests that from its first observation on
    heavy = QUAD.default_params(dr_mass=0.5)
    _, st = QUAD.reset_env(jax.random.PRNGKey(3), heavy)
    rpm = st.vehicle.body.omega * qd.RPM_PER_RAD_S
    assert float(np.ptp(np.asarray(rpm))) == 0 and abs(float(rpm[0]) - hover) > 10
    assert float(st.power_w) == pytest.approx(float(jnp.sum(arm_power_w(rpm, heavy))), rel=1e-6)


def _rollout(env, params, steps=12):
    """Observations, rewards and infos of ``steps`` auto-resetting steps under a fixed action sequence (params traced)."""
    actions = jnp.asarray(np.random.default_rng(1).uniform(-1, 1, (steps, 3)), jnp.float32)

    def run(p):
        obs, state = env.reset(jax.random.PRNGKey(2), p)

        def body(st, xs):
            k, a = xs
            o, st, r, *_, info = env.step(k, st, a, p)
            return st, (o, r, {k_: v for k_, v in info.items() if k_ != "final_obs"})
        return obs, jax.lax.scan(body, state, (jax.random.split(jax.random.PRNGKey(4), steps), actions))[1]
    return jax.jit(run)


@pytest.mark.parametrize("dynamics, other", [("point-mass", "quadrotor"), ("quadrotor", "point_mass")])
def test_each_vehicle_ignores_the_other_vehicles_params(dynamics, other):
    """EnvParams carries both vehicles' groups; changing every leaf of the other vehicle's group changes nothing."""
    env, params = make_env(dynamics, wind_std=0.3)
    group = getattr(params, other)
    changed = params.replace(**{other: jax.tree.map(lambda x: x * 1.37 + (0.1 if x.ndim == 0 else 1e-4), group)})
    run = _rollout(env, params)
    for x, y in zip(jax.tree.leaves(run(params)), jax.tree.leaves(run(changed)), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
