"""What the off-policy agents (DQN, SAC) share around their replay buffer: when updates start, and one env step
stored as a transition."""

from __future__ import annotations

import jax.numpy as jnp

from piezonav.agents.replay import Transition, replay_add


def updates_start(cfg) -> int:
    """Env steps after which the first update happens (the warm-up, and at least one batch stored)."""
    return max(cfg.warmup_steps, cfg.batch_size)


def step_into_replay(env, env_params, s, action, key):
    """One env step of ``action`` from ``s``'s env state: its transition (reward × ``reward_scale``; the next
    observation of an episode that ended is its final one, so that a truncation bootstraps from it) added to
    ``s.buffer``, and ``s`` moved on to the step's observation. ``(state, info)``."""
    obs2, env_state, reward, terminated, _, info = env.step(key, s.env_state, action, env_params)
    real_next = jnp.where(info["done"], info["final_obs"], obs2)
    tr = Transition(obs=s.obs, action=action, reward=jnp.float32(reward) * s.hp["reward_scale"],
                    next_obs=real_next, terminated=jnp.asarray(terminated, jnp.float32),
                    done=jnp.asarray(info["done"], jnp.float32))
    return s.replace(buffer=replay_add(s.buffer, tr), env_state=env_state, obs=obs2), info
