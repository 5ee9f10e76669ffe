"""The agents' evaluation, the trajectory recorder and A*+PID fly the same evaluation episodes."""

from __future__ import annotations

import jax
import numpy as np

from piezonav.agents import runner
from piezonav.agents.evaluation import evaluate
from piezonav.agents.policy import EnvSpec, Policy, save_policy
from piezonav.agents.registry import make_config
from piezonav.episodes import eval_episode_keys
from piezonav.experiments.trajectories import record_episode
from piezonav.nav import astar_pid
from piezonav.nav.env import DroneNavEnv, make_params

SETTINGS = {"noise_std": 0.1, "wind_std": 0.8, "num_obstacles": 8}   # randomness in every step


def test_same_seed_same_episodes_with_noise_and_wind(tmp_path):
    env, params = DroneNavEnv(), make_params(**SETTINGS)
    cfg = make_config("sac", {"hidden": (16,)})
    state = runner.init_run("sac", cfg, env, jax.random.PRNGKey(3), params)
    actor = jax.device_get(state.actor_params)
    seed, n = 42, 3
    stats = evaluate("sac", cfg, env, jax.tree.map(lambda x: x[None], actor), params, [seed], episodes=n)
    path = str(tmp_path / "p.npz")
    save_policy(path, Policy("sac", cfg, EnvSpec.of(env), actor))
    for i in range(n):
        ep = record_episode(path, SETTINGS, seed, i)
        steps = len(ep["positions_m"]) - 1
        assert steps == int(stats["steps"][0, i])
        assert ep["success"] == bool(stats["success"][0, i])
        length = np.linalg.norm(np.diff(ep["positions_m"], axis=0), axis=1).sum()
        np.testing.assert_allclose(length, stats["path_length_m"][0, i], rtol=1e-4)
    # A*+PID: the same worlds (start, goal, obstacles) as the agents' episodes, and its noisy, windy flights
    # repeat exactly
    a = astar_pid.evaluate_seed(seed, n, params, return_trajectories=True)
    b = astar_pid.evaluate_seed(seed, n, params)
    np.testing.assert_array_equal(a["episode_return"], b["episode_return"])
    for i, key in enumerate(eval_episode_keys(seed, n)):
        _, st = env.reset(key, params)
        np.testing.assert_array_equal(a["trajectories"][i, 0], np.asarray(st.pos))
        if i == 0:
            ep = record_episode(path, SETTINGS, seed, 0)
            np.testing.assert_array_equal(ep["goal_m"], np.asarray(st.goal))


def test_env_step_and_step_env_fly_the_same_noisy_windy_step_for_a_key():
    """A*+PID and the trajectory recorder call ``step_env(eval_step_key(k, t))``, the agents' evaluation
    ``step(eval_step_key(k, t))``: the same noise and wind as long as the episode runs."""
    from piezonav.episodes import eval_step_key

    env, params = DroneNavEnv(), make_params(**SETTINGS)
    key = eval_episode_keys(7, 1)[0]
    obs_a, st_a = env.reset(key, params)
    st_b = st_a
    actions = np.random.default_rng(0).uniform(-1, 1, size=(40, env.action_size)).astype(np.float32)
    step, step_env = jax.jit(env.step), jax.jit(env.step_env)
    for t, a in enumerate(actions):
        k = eval_step_key(key, t)
        obs_a, st_a, r_a, _, _, info = step(k, st_a, a, params)
        obs_b, st_b, r_b, _, _, _ = step_env(k, st_b, a, params)
        if bool(info["done"]):
            break
        np.testing.assert_array_equal(np.asarray(obs_a), np.asarray(obs_b))
        np.testing.assert_array_equal(np.asarray(st_a.pos), np.asarray(st_b.pos))
        assert float(r_a) == float(r_b)
    assert t > 5                                          # the comparison covered several noisy steps
