"""Roll a saved policy out on one evaluation episode and record its path (Figure 3a)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from piezonav.agents.policy import load_policy
from piezonav.agents.registry import get_algorithm
from piezonav.episodes import eval_episode_keys, eval_step_key
from piezonav.nav.env import env_from_settings


def record_episode(policy_path: str, env_settings: dict, seed: int, episode: int = 0) -> dict:
    """Positions [m] (until the episode ends), the motor RPM of each step, obstacles, goal and outcome of
    evaluation ``episode`` of ``seed``.

    ``env_settings``: the run's env params, with ``dynamics`` and ``sensors`` (defaults ``point-mass``,
    ``paper``) among them. The
    episode is the one the agents' evaluation flies (same reset and step keys, noise and wind included).
    ``rpm``: the point mass's thrust → RPM map, (steps,); the quadrotor's four motors, (steps, 4).
    """
    policy = load_policy(policy_path)
    mod = get_algorithm(policy.algo)
    env, params = env_from_settings(env_settings, discrete=policy.spec.discrete)
    key = eval_episode_keys(seed, episode + 1)[episode]
    n = int(params.world.max_steps)

    def rollout(policy_params, key):
        obs, state = env.reset(key, params)

        def body(carry, t):
            obs, st, done = carry
            a = mod.deterministic_action(policy.config, policy.spec, policy_params, obs)
            nobs, nst, _, _, _, info = env.step_env(eval_step_key(key, t), st, a, params)   # env.step without its reset
            keep = lambda new, old: jax.tree.map(lambda x, y: jnp.where(done, y, x), new, old)  # noqa: E731
            now_done = done | info["done"]
            rpm = info.get("motor_rpm", info["rpm"])                                      # per motor where known
            return (keep(nobs, obs), keep(nst, st), now_done), (nst.pos, now_done, info["success"] & ~done, rpm)

        return state, jax.lax.scan(body, (obs, state, jnp.bool_(False)), jnp.arange(n))[1]

    # one compiled program (reset and episode), as the agents' evaluation runs it, not one per operation of the reset
    state, (pos, done, success, rpm) = jax.jit(rollout)(policy.params, key)
    done, success = np.asarray(done), np.asarray(success)
    end = int(np.argmax(done)) + 1 if done.any() else n
    path = np.concatenate([np.asarray(state.pos)[None], np.asarray(pos)[:end]])
    mask = np.asarray(state.obstacle_mask)
    return {"positions_m": path, "rpm": np.asarray(rpm)[:end], "dt_s": float(params.world.dt_s),
            "goal_m": np.asarray(state.goal), "obstacles_m": np.asarray(state.obstacles).T[mask],
            "obstacle_radius_m": float(params.world.obstacle_radius_m), "success": bool(success[:end].any())}
