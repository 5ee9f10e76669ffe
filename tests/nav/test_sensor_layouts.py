"""The sensor layouts (:mod:`piezonav.nav.sensors`): the body ring is eight fixed, physical rays that turn with the
quadrotor's attitude; the paper's layout keeps its steered rays; the layout is part of the env's identity."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from piezonav.nav import sensors as S
from piezonav.nav.env import DroneNavEnv, env_from_settings, make_env, spec_settings


def test_the_body_ring_is_eight_unit_rays_six_faces_and_two_horizontal_front_diagonals():
    rays = S.BODY_RAYS
    assert rays.shape == (S.NUM_SENSORS, 3)
    np.testing.assert_allclose(np.linalg.norm(rays, axis=1), 1.0, atol=1e-7)
    np.testing.assert_array_equal(rays[:6], S.AXIS_RAYS)
    # the two diagonals: horizontal, forward, ±45° from the nose, mirror images across the body's x-z plane
    d = rays[6:]
    np.testing.assert_allclose(d[:, 2], 0.0)
    np.testing.assert_allclose(np.degrees(np.arctan2(d[:, 1], d[:, 0])), [45.0, -45.0], atol=1e-5)


def _quad_state(env, params, pos, quat):
    st = env.init_state(params, pos=pos, goal=[4.0, 4.0, 4.0])
    body = dataclasses.replace(st.vehicle.body, quat=jnp.asarray(quat, jnp.float32))
    return dataclasses.replace(st, vehicle=dataclasses.replace(st.vehicle, body=body))


@pytest.mark.parametrize("tilt_deg", [0.0, 10.0, 25.0])
def test_body_rays_tilt_with_the_quadrotor_so_the_down_sensor_reads_the_floor_at_h_over_cos(tilt_deg):
    env, params = make_env("quadrotor", sensors="body")
    h = 1.5                                                  # m above the floor z = −5
    th = math.radians(tilt_deg)                              # roll about the body x axis
    st = _quad_state(env, params, [0.0, 0.0, -5.0 + h], [math.cos(th / 2), math.sin(th / 2), 0.0, 0.0])
    d = np.asarray(env.sensor_distances_m(st, params))
    assert d[5] == pytest.approx(h / math.cos(th), rel=1e-5)                   # down
    assert d[0] == pytest.approx(4.0, abs=1e-5)                               # forward (+x): the wall is 5 m away
    # a positive roll about x lifts the left ray (+y body): (0, cos θ, sin θ)
    left = np.asarray(env.sensor_directions(st))[2]
    np.testing.assert_allclose(left, [0.0, math.cos(th), math.sin(th)], atol=1e-6)


def test_the_point_mass_body_ring_holds_the_env_heading_and_ignores_goal_and_velocity():
    env, params = make_env("point-mass", sensors="body")
    a = env.init_state(params, pos=[0, 0, 0], goal=[0, 3, 0], vel=[0, 0, 1.0])
    b = env.init_state(params, pos=[0, 0, 0], goal=[-3, -1, 2], vel=[1.0, -1.0, 0])
    np.testing.assert_allclose(env.sensor_directions(a), S.BODY_RAYS, atol=1e-7)
    np.testing.assert_allclose(env.sensor_directions(b), S.BODY_RAYS, atol=1e-7)
    # the paper's layout steers rays 6 and 7 with the goal and the velocity
    paper, _ = make_env("point-mass")
    np.testing.assert_allclose(np.asarray(paper.sensor_directions(a))[6:], [[0, 1, 0], [0, 0, 1]], atol=1e-6)


def test_the_diagonal_sensor_sees_an_obstacle_the_faces_miss():
    env, params = make_env("point-mass", sensors="body")
    c = np.array([1.5, 1.5, 0.0])                          # 45° to the front-left, 2.12 m away
    st = env.init_state(params, pos=[0, 0, 0], goal=[-4, -4, 0], obstacles=[c])
    d = np.asarray(env.sensor_distances_m(st, params))
    assert d[6] == pytest.approx(np.linalg.norm(c) - float(params.world.obstacle_radius_m), abs=1e-5)
    assert d[7] == pytest.approx(4.0, abs=1e-5) and np.all(d[:4] == pytest.approx(4.0, abs=1e-5))


def test_the_layout_is_part_of_the_env_identity_and_an_unknown_one_is_refused():
    assert DroneNavEnv(sensors="body") != DroneNavEnv() and hash(DroneNavEnv(sensors="body")) != hash(DroneNavEnv())
    assert DroneNavEnv(sensors="body") == DroneNavEnv(sensors="body")
    with pytest.raises(ValueError, match="sensors = 'ring'.*allowed: paper, body"):
        DroneNavEnv(sensors="ring")


def test_a_run_spec_names_its_layout_and_builds_that_env():
    spec = {"name": "nav", "params": {"num_obstacles": 4}, "dynamics": "quadrotor", "sensors": "body"}
    env, params = env_from_settings(spec_settings(spec))
    assert (env.dynamics, env.sensors, int(params.world.num_obstacles)) == ("quadrotor", "body", 4)
    env, _ = env_from_settings(spec_settings({"name": "nav", "params": {}}))      # written before the layouts existed
    assert (env.dynamics, env.sensors) == ("point-mass", "paper")


def test_an_episode_on_the_body_ring_steps_and_observes_in_range():
    env, params = make_env("quadrotor", sensors="body")
    obs, st = env.reset(jax.random.PRNGKey(3), params)
    for t in range(20):
        obs, st, *_ = env.step(jax.random.PRNGKey(t), st, jnp.array([1.0, -1.0, 0.5]), params)
    sens = np.asarray(obs[8:16])
    assert np.all((sens >= 0) & (sens <= 1)) and np.isfinite(sens).all()
