"""The Gymnasium wrapper: registration, env_checker, input validation, whole episodes (also in vector envs),
rendering, SB3 smoke."""

import functools

import gymnasium as gym
import numpy as np
import pytest
from _navtest import TABLE
from gymnasium.utils.env_checker import check_env

import piezonav.nav  # noqa: F401  (registers the id)
from piezonav.nav.gym_env import ENV_ID, QUAD_ENV_ID, DroneNavGymEnv


@pytest.fixture(scope="module")
def genv():
    env = gym.make(ENV_ID, render_mode="rgb_array", **TABLE)
    yield env
    env.close()


@pytest.fixture(scope="module")
def denv():
    return DroneNavGymEnv(discrete=True, **TABLE)


def test_registered_and_passes_env_checker(genv, denv):
    assert ENV_ID in gym.registry
    assert isinstance(genv.unwrapped, DroneNavGymEnv)
    check_env(genv.unwrapped)
    check_env(denv)
    assert genv.action_space == gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    assert denv.action_space == gym.spaces.Discrete(27)
    assert genv.observation_space.shape == (17,)


def test_kwargs_become_params_and_bad_params_fail_at_construction():
    env = gym.make(ENV_ID, num_obstacles=12, reward_mode="standard", **TABLE)
    assert int(env.unwrapped.params.world.num_obstacles) == 12 and int(env.unwrapped.params.reward.reward_mode) == 3
    with pytest.raises(ValueError, match="num_obstacles"):
        gym.make(ENV_ID, num_obstacles=40, **TABLE)
    with pytest.raises(ValueError, match="unknown EnvParams field"):
        gym.make(ENV_ID, wind=0.3, **TABLE)
    with pytest.raises(ValueError, match="max_obstacles"):
        DroneNavGymEnv(max_obstacles=4, num_obstacles=8, **TABLE)
    with pytest.raises(ValueError, match="render_mode"):
        DroneNavGymEnv(render_mode="human", **TABLE)


@pytest.mark.parametrize(
    "action, fragment",
    [
        ([np.nan, 0.0, 0.0], "finite"),
        ([0.0, np.inf, 0.0], "finite"),
        ([0.0, 0.0], "shape"),
        (np.zeros((1, 3)), "shape"),
        ("up", "float array"),
    ],
)
def test_bad_continuous_actions_raise(genv, action, fragment):
    genv.reset(seed=0)
    with pytest.raises(ValueError, match=fragment):
        genv.step(action)


@pytest.mark.parametrize("action", [27, -1, 2.5, np.nan, [1, 2]])
def test_bad_discrete_actions_raise(denv, action):
    denv.reset(seed=0)
    with pytest.raises(ValueError, match="integer in"):
        denv.step(action)


def test_seeded_reset_is_reproducible_and_final_step_has_stats(genv):
    def episode(seed):
        obs, _ = genv.reset(seed=seed)
        rng = np.random.default_rng(0)
        seq = [obs]
        for _ in range(600):
            obs, r, term, trunc, info = genv.step(rng.uniform(-1, 1, 3).astype(np.float32))
            seq.append(obs)
            if term or trunc:
                return np.array(seq), term, trunc, info
        raise AssertionError("no episode end within max_steps")

    a, term, trunc, info = episode(3)
    b, *_ = episode(3)
    c, *_ = episode(4)
    np.testing.assert_array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)
    assert term != trunc
    for k in ("success", "crash", "out_of_bounds", "depleted", "battery_used_pct", "steps", "episode_return"):
        assert k in info
    assert info["steps"] == len(a) - 1
    with pytest.raises(RuntimeError, match="reset"):
        genv.step(np.zeros(3, np.float32))  # the episode is over


def test_clips_out_of_box_actions(genv):
    genv.reset(seed=1)
    obs, *_ = genv.step(np.array([5.0, -5.0, 0.0], np.float32))
    genv.reset(seed=1)
    obs2, *_ = genv.step(np.array([1.0, -1.0, 0.0], np.float32))
    np.testing.assert_array_equal(obs, obs2)


def test_render_rgb_array(genv):
    genv.reset(seed=2)
    for _ in range(30):
        genv.step(np.array([0.5, 0.5, 0.2], np.float32))
    img = genv.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.shape[0] >= 200 and img.shape[1] >= 400
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 10  # not blank


def test_sb3_ppo_smoke():
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("torch")
    from stable_baselines3 import PPO

    env = gym.make(ENV_ID, **TABLE)
    model = PPO("MlpPolicy", env, n_steps=1024, batch_size=256, n_epochs=1, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=2048)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action.astype(np.float32))
    assert model.num_timesteps >= 2048


def _random_episodes(env, episodes: int, seed: int) -> list[dict]:
    """Run ``episodes`` complete episodes with random actions; the last info of each."""
    env.action_space.seed(seed)
    ends = []
    obs, _ = env.reset(seed=seed)
    while len(ends) < episodes:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs) and np.isfinite(reward)
        if terminated or truncated:
            ends.append(info)
            obs, _ = env.reset()
    return ends


@pytest.mark.parametrize("env_id", [ENV_ID, QUAD_ENV_ID])
def test_whole_random_episodes_end_with_host_values(env_id):
    """Every episode end returns its statistics: scalars as Python numbers, the quadrotor's per-motor and
    per-arm values as NumPy arrays of shape (4,)."""
    env = gym.make(env_id, max_steps=60, **TABLE)
    for info in _random_episodes(env, 3, seed=5):
        assert isinstance(info["success"], bool) and isinstance(info["steps"], int)
        assert isinstance(info["battery_used_pct"], float) and 0.0 <= info["battery_used_pct"] <= 100.0
        if env_id == QUAD_ENV_ID:
            for key in ("motor_rpm", "arm_harvested_energy_j"):
                assert isinstance(info[key], np.ndarray) and info[key].shape == (4,)
            assert np.all(info["motor_rpm"] > 0) and np.all(info["arm_harvested_energy_j"] >= 0)
    env.close()


@pytest.mark.parametrize("vector", ["sync", "async"])
def test_vector_envs_run_whole_episodes(vector):
    """Both envs side by side in Gymnasium's vector envs; the async one with ``context="spawn"`` (forking a
    process that already runs JAX can deadlock, see the module docstring)."""
    # "module:id" makes Gymnasium import the module (and so register the ids) in a spawned worker too
    fns = [functools.partial(gym.make, f"piezonav.nav:{QUAD_ENV_ID if i else ENV_ID}", max_steps=40, **TABLE)
           for i in range(2)]
    envs = gym.vector.SyncVectorEnv(fns) if vector == "sync" else gym.vector.AsyncVectorEnv(fns, context="spawn")
    envs.action_space.seed(0)
    envs.reset(seed=0)
    finished = np.zeros(2, int)
    for _ in range(130):                                   # ≥ 3 whole episodes of ≤ 40 steps per env
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert obs.shape == (2, 17) and np.all(np.isfinite(reward))
        finished += terminated | truncated
    envs.close()
    assert np.all(finished >= 3), finished
