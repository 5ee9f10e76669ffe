"""Where SAC's training time goes: per-step cost of each phase of one iteration, on one pinned core.

    python benchmarks/agents/profile_sac.py [--runs 3] [--steps 1000] [--batch-sizes 16,32,64,128] [--json out.json]

Times, on this process pinned to one core with one XLA host device (what a training worker has), the
per-env-step cost for ``--runs`` vmapped runs (5 seeds on 2 cores = 3 runs on the busier core) of the library's
own functions, each in a jitted ``lax.scan`` and waited for with ``jax.block_until_ready``:

* ``iteration``   — :func:`piezonav.agents.sac.iteration` past the warm-up (act, env step, buffer add, update), as
  in training;
* ``iteration, no update`` — the same function inside the warm-up (act, env step, buffer add; the update's
  ``lax.cond`` takes its empty branch);
* ``env step``    — the nav env's auto-resetting ``step`` alone (zero action);
* ``replay add``  — :func:`piezonav.agents.replay.replay_add` of one transition into the 40k ring buffer;
* ``n-step sample`` — :func:`piezonav.agents.replay.replay_sample_nstep`, a batch of 64 five-step transitions
  from a 20k-full buffer;
* ``update``      — :func:`piezonav.agents.sac.update` alone (critic, actor, α, Polyak),

each for float32, bfloat16 and bfloat16_all matrix products (``piezonav.agents.networks``), compile
excluded, best of 3. Also the FLOPs of one update (XLA's cost analysis of :func:`~piezonav.agents.sac.update`),
and the full iteration (default preset) at each of ``--batch-sizes``: a straight-line fit t = t₀ + b·t₁ separates
the part of an update that does not scale with the batch (optimiser and Polyak steps over the weights, weight
casts, op dispatch) from the part that does. Prints tables. ``bench_dtype_auto.py`` imports
:func:`prepared_state`, :func:`seconds_per_step` and :func:`pieces` from here.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})   # before JAX sizes its thread pool

from piezonav.xla import configure_xla_cpu  # noqa: E402

configure_xla_cpu(1)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from piezonav.agents import runner, sac  # noqa: E402
from piezonav.agents.batch import broadcast_env_params  # noqa: E402
from piezonav.agents.registry import make_config, static_config  # noqa: E402
from piezonav.agents.replay import Transition, replay_add, replay_sample_nstep  # noqa: E402
from piezonav.files import atomic_write_json  # noqa: E402
from piezonav.nav.env import DroneNavEnv, make_params  # noqa: E402


def prepared_state(cfg, env, params, runs: int, fill: int = 20_000):
    """Fresh states of ``runs`` runs (:func:`piezonav.agents.runner.init_state`) with ``fill`` transitions counted
    as stored, and the env params batched over the runs."""
    pb = broadcast_env_params(params, runs)
    st = runner.init_state("sac", [cfg] * runs, env, pb, list(range(runs)))
    buf = st.buffer.replace(size=jnp.full((runs,), fill, jnp.int32), pos=jnp.full((runs,), fill, jnp.int32))
    return st.replace(buffer=buf), pb


def seconds_per_step(body, st, pb, steps: int) -> float:
    """Seconds per env step of ``body(state, env_params, t) -> state`` vmapped over the runs."""
    step = jax.vmap(body, in_axes=(0, 0, None))
    f = jax.jit(lambda s, p: jax.lax.scan(lambda c, t: (step(c, p, t), None), s, jnp.arange(steps) + 5_000)[0])
    copy = lambda: jax.tree.map(jnp.copy, st)  # noqa: E731
    jax.block_until_ready(f(copy(), pb))
    best = float("inf")
    for _ in range(3):
        s = copy()
        t0 = time.perf_counter()
        jax.block_until_ready(f(s, pb))
        best = min(best, time.perf_counter() - t0)
    return best / steps


def pieces(cfg, env):
    """The timed phases, each ``body(state, env_params, t) -> state`` of one run, calling the library's functions."""
    static = static_config(sac, cfg)

    def iteration(s, p, t):
        return sac.iteration(static, env, s, p, t)[0]

    def iteration_no_update(s, p, t):
        # t inside the warm-up (still traced, so nothing is folded away): act, step, store, and no update
        return sac.iteration(static, env, s, p, t % max(static.warmup_steps, 1))[0]

    def env_step(s, p, t):
        key, k = jax.random.split(s.key)
        obs, es, *_ = env.step(k, s.env_state, jnp.zeros(env.action_size), p)
        return s.replace(env_state=es, obs=obs, key=key)

    def add(s, p, t):
        tr = Transition(obs=s.obs, action=jnp.zeros(env.action_size), reward=jnp.float32(0), next_obs=s.obs,
                        terminated=jnp.float32(0), done=jnp.float32(0))
        return s.replace(buffer=replay_add(s.buffer, tr), obs=s.obs + 1e-3)

    def sample(s, p, t):
        key, k = jax.random.split(s.key)
        b = replay_sample_nstep(s.buffer, k, static.batch_size, static.max_n_step, s.hp["gamma"], s.hp["n_step"])
        return s.replace(key=key, obs=s.obs + 1e-9 * (jnp.sum(b.obs) + jnp.sum(b.next_obs) + jnp.sum(b.reward)))

    def update(s, p, t):
        key, k = jax.random.split(s.key)
        return sac.update(static, env, s, k).replace(key=key)

    return {"iteration": iteration, "iteration, no update": iteration_no_update, "env step": env_step,
            "replay add": add, "n-step sample": sample, "update": update}


def update_flops(cfg, env, params) -> float:
    st, _ = prepared_state(cfg, env, params, 1)
    one = jax.tree.map(lambda x: x[0], st)
    static = static_config(sac, cfg)
    ca = jax.jit(lambda s, k: sac.update(static, env, s, k)).lower(one, jax.random.PRNGKey(0)).compile().cost_analysis()
    ca = ca[0] if isinstance(ca, list) else ca
    return float(ca["flops"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--steps", type=int, default=1_000)
    ap.add_argument("--batch-sizes", default="16,32,64,128")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    env, params = DroneNavEnv(), make_params()
    out = {"runs": args.runs, "steps": args.steps, "us_per_step": {}}
    dtypes = ("float32", "bfloat16", "bfloat16_all")
    for dtype in dtypes:
        cfg = make_config("sac", {"n_step": 5, "matmul_dtype": dtype}, preset="paper")
        st, pb = prepared_state(cfg, env, params, args.runs)
        for name, body in pieces(cfg, env).items():
            us = 1e6 * seconds_per_step(body, st, pb, args.steps)
            out["us_per_step"].setdefault(name, {})[dtype] = us
            print(f"{name:22s} {dtype:9s} {us:8.1f} µs per step ({args.runs} runs)", file=sys.stderr, flush=True)
    flops = update_flops(make_config("sac", {"n_step": 5}, preset="paper"), env, params)
    out["update_mflop"] = flops / 1e6
    print(f"\nSAC on one pinned core, {args.runs} runs vmapped, µs per env step (all runs); one update = "
          f"{flops / 1e6:.1f} MFLOP per run")
    print(f"{'phase':<22}" + "".join(f" {d:>12}" for d in dtypes))
    for name, v in out["us_per_step"].items():
        print(f"{name:<22}" + "".join(f" {v[d]:>12.0f}" for d in dtypes))
    it = out["us_per_step"]["iteration"]
    for dtype in dtypes:
        total = it[dtype] * 200_000 / 1e6
        print(f"{dtype}: iteration × 200k = {total:.0f} s for these {args.runs} runs; 5 seeds on 2 cores are 2.5 runs "
              f"per core (a run moves halfway), so ≈ {total * 2.5 / args.runs / 5:.1f} s per seed (compile excluded)")
    sizes = [int(b) for b in args.batch_sizes.split(",") if b]
    if sizes:
        per = {}
        for bs in sizes:
            cfg = make_config("sac", {"batch_size": bs})          # the default preset
            st, pb = prepared_state(cfg, env, params, args.runs)
            per[bs] = 1e6 * seconds_per_step(pieces(cfg, env)["iteration"], st, pb, args.steps)
        slope, t0 = np.polyfit(sizes, [per[b] for b in sizes], 1)
        out["iteration_us_by_batch"] = per
        out["batch_fit_us"] = {"fixed": float(t0), "per_sample": float(slope)}
        print(f"\ndefault-preset iteration vs batch size ({args.runs} runs): "
              + ", ".join(f"{b}: {per[b]:.0f} µs" for b in sizes)
              + f"; fit {t0:.0f} µs + {slope:.1f} µs per sample (at 64: {100 * t0 / (t0 + 64 * slope):.0f} % does not "
                "scale with the batch)")
    if args.json:
        atomic_write_json(args.json, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
