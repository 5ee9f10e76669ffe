"""Deterministic-policy evaluation of trained runs, on the evaluation keys every consumer shares
(:func:`piezonav.episodes.eval_episode_keys`: seed + 9999), and its per-seed summary."""

from __future__ import annotations

import functools
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from piezonav.agents.batch import broadcast_env_params, run_placement
from piezonav.agents.common import EPISODE_STAT_KEYS, EPISODE_VECTOR_KEYS
from piezonav.agents.registry import get_algorithm, static_config
from piezonav.episodes import EVAL_SEED_OFFSET, across_seeds, episode_means, eval_episode_keys, eval_step_key


@functools.lru_cache(maxsize=32)
def _eval_fn(algo_mod, cfg, env, episodes: int, seed_offset: int, max_steps: int):
    """The jitted evaluation program, vmapped over runs and episodes (cached like ``_chunk_fn``)."""
    def one_episode(pp, ep, key):
        obs, st = env.reset(key, ep)
        act = functools.partial(algo_mod.deterministic_action, cfg, env, pp)
        _, _, _, _, _, info0 = env.step(key, st, act(obs), ep)        # only for the info structure
        stats0 = {k: jnp.zeros(jnp.shape(info0[k]), jnp.float32) for k in EPISODE_STAT_KEYS + EPISODE_VECTOR_KEYS
                  if k in info0}

        def cond(c):
            return (~c[0]) & (c[1] < max_steps)

        def body(c):
            done, t, st, obs, stats = c
            obs, st, _, _, _, info = env.step(eval_step_key(key, t), st, act(obs), ep)
            stats = {kk: jnp.where(info["done"], jnp.asarray(info[kk], jnp.float32), v) for kk, v in stats.items()}
            return info["done"], t + 1, st, obs, stats

        return jax.lax.while_loop(cond, body, (jnp.bool_(False), jnp.int32(0), st, obs, stats0))[4]

    def per_run(pp, ep, seed):
        keys = eval_episode_keys(seed, episodes, seed_offset)
        return jax.vmap(one_episode, in_axes=(None, None, 0))(pp, ep, keys)

    return jax.jit(jax.vmap(per_run))


def evaluate(algo: str, cfg, env, policy_params, env_params, seeds: Sequence[int], *, episodes: int = 40,
             seed_offset: int = EVAL_SEED_OFFSET, max_steps: int = 100_000) -> dict:
    """Deterministic-policy evaluation: ``episodes`` episodes per run (:func:`piezonav.episodes.eval_episode_keys`).

    ``policy_params`` and ``env_params`` carry a leading run axis (``env_params`` may be shared).
    Returns per-episode statistics, each ``(R, episodes)`` NumPy arrays (``(R, episodes, 4)`` for the
    quadrotor's per-arm harvest).
    """
    seeds = [int(s) for s in seeds]
    algo_mod = get_algorithm(algo)
    params_b = broadcast_env_params(env_params, len(seeds))
    fn = _eval_fn(algo_mod, static_config(algo_mod, cfg), env, int(episodes), int(seed_offset), int(max_steps))
    place = run_placement(len(seeds))
    out = fn(place(policy_params), place(params_b), place(jnp.asarray(seeds, jnp.uint32)))
    return {k: np.asarray(v)[: len(seeds)] for k, v in out.items()}


def summarize_evaluation(stats: dict, seeds: Sequence[int]) -> dict:
    """Per-seed means of the evaluation statistics and their mean and sample std across seeds
    (the metric scheme of :mod:`piezonav.episodes`: env ``info`` names, ``success`` as a rate 0–1)."""
    return across_seeds([episode_means({k: v[i] for k, v in stats.items()}, s) for i, s in enumerate(seeds)])
