"""rejax's vmapped SAC on the nav env beside ours, in one run: the strongest JAX peer (issue 18).

    python benchmarks/peers/bench_rejax.py [--seeds 42,123,456,789,1011] [--steps 20000] [--json out.json]

Needs ``pip install rejax`` (it brings flax, gymnax and distrax; install it in its own virtual environment
with ``--system-site-packages`` so it cannot change the project's JAX). rejax trains gymnax environments, so
:class:`NavGymnax` is a thin gymnax-style wrapper of :class:`~piezonav.nav.env.DroneNavEnv` (the
reproduction's main env: energy-aware reward, no harvest bonus, 8 obstacles): ``step`` returns the 5-tuple
``(obs, state, reward, done, info)`` of our auto-resetting step. Both agents get the paper's Table 9 settings
(lr 3e-4, batch 64, buffer 40k, 128 × 128 ReLU, γ 0.99, τ 0.005, 1,500 warm-up steps, one update per env
step). rejax tunes α itself (our ``--preset paper`` keeps α = 0.2) and bootstraps through time-limit ends;
neither changes the cost of a step. rejax runs as its README shows, ``jax.jit(jax.vmap(algo.train))`` over
the seeds on one XLA device; ours is ``runner.train`` with its defaults (one worker process per core).
Times include compile; per-seed time = wall ÷ seeds. Evaluation is left out of both (rejax's evaluation
callback is replaced by a no-op).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import math
import os
import sys
import time

from piezonav.agents.runner import enable_cpu_devices

enable_cpu_devices()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from piezonav.agents import runner  # noqa: E402
from piezonav.agents.parallel import default_workers  # noqa: E402
from piezonav.agents.precision import cpu_description  # noqa: E402
from piezonav.agents.registry import make_config  # noqa: E402
from piezonav.experiments.matrix import ENERGY, PAPER_SEEDS  # noqa: E402
from piezonav.files import atomic_write_json  # noqa: E402
from piezonav.nav.env import make_env  # noqa: E402


def nav_gymnax(env, params):
    """``(env, params)`` as a gymnax environment: the 5-tuple step, auto-reset by our env."""
    from gymnax.environments import environment, spaces

    class NavGymnax(environment.Environment):
        @property
        def default_params(self):
            return params

        def step(self, key, state, action, params=params):
            obs, state, reward, _terminated, _truncated, info = env.step(key, state, action, params)
            return obs, state, reward, info["done"], {}

        def reset(self, key, params=params):
            return env.reset(key, params)

        def observation_space(self, params=params):
            return spaces.Box(-jnp.inf, jnp.inf, (env.observation_size,), jnp.float32)

        def action_space(self, params=params):
            return spaces.Box(-1.0, 1.0, (env.action_size,), jnp.float32)

    return NavGymnax()


def _timing(wall_s: float, seeds: list[int], steps: int) -> dict:
    return {"wall_s": wall_s, "per_seed_s": wall_s / len(seeds), "per_seed_200k_s": wall_s / len(seeds) * 200_000 / steps}


def time_rejax(seeds: list[int], steps: int) -> dict:
    from rejax import SAC

    env, params = make_env("point-mass", **ENERGY)
    algo = SAC.create(env=nav_gymnax(env, params), env_params=params, total_timesteps=steps, eval_freq=steps,
                      skip_initial_evaluation=True,
                      learning_rate=3e-4, gamma=0.99, num_envs=1, buffer_size=40_000, fill_buffer=1_500,
                      batch_size=64, polyak=0.995, target_update_freq=1, num_epochs=1,
                      hidden_layer_sizes=(128, 128), agent_kwargs={"activation": "relu"})
    algo = algo.replace(eval_callback=lambda algo, ts, rng: jnp.float32(0.0))      # no evaluation: time training only
    train = jax.jit(jax.vmap(algo.train))
    t0 = time.perf_counter()
    ts, _ = train(jnp.stack([jax.random.PRNGKey(s) for s in seeds]))
    jax.block_until_ready(ts)
    return _timing(time.perf_counter() - t0, seeds, steps)


def time_ours(seeds: list[int], steps: int) -> dict:
    env, params = make_env("point-mass", **ENERGY)
    cfg = make_config("sac", {}, preset="paper")
    t0 = time.perf_counter()
    runner.train("sac", env, params, seeds, steps, cfg, curve_every=min(5_000, steps), checkpoint_every=steps,
                 workers=default_workers())
    return _timing(time.perf_counter() - t0, seeds, steps)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default=",".join(map(str, PAPER_SEEDS)))
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    out = {"seeds": seeds, "steps": args.steps, "cpu": cpu_description(), "cpu_count": os.cpu_count(),
           "jax": jax.__version__, "rejax_version": importlib.metadata.version("rejax")}
    out["ours_paper_preset"] = ours = time_ours(seeds, args.steps)
    print(f"piezonav SAC (--preset paper): {ours['wall_s']:.0f} s for {len(seeds)} × {args.steps:,} steps", flush=True)
    out["rejax"] = rj = time_rejax(seeds, args.steps)
    print(f"rejax SAC: {rj['wall_s']:.0f} s for {len(seeds)} × {args.steps:,} steps", flush=True)
    out["ratio"] = rj["wall_s"] / ours["wall_s"]
    print(json.dumps(out, indent=1))
    if args.json:
        atomic_write_json(args.json, out)
    return 0 if math.isfinite(out["ratio"]) else 1


if __name__ == "__main__":
    sys.exit(main())
