"""How many runs one compiled program should train at once on a core (``piezonav.agents.runner.GROUP_SIZE``).

    python benchmarks/agents/bench_group_size.py [--algos sac,dqn] [--runs 1,2,3,4,6,8,12,24] [--steps 1000]

On one pinned core with one XLA host device (a training worker), times one chunk of ``--steps`` env steps
of each algorithm's ``default`` preset for R vmapped runs with full 40k replay buffers, past the warm-up, through
the runner's own loop (:func:`piezonav.agents.runner.train_in_process` with all R runs in one program, one chunk
per call; compile excluded, best of 3) and reports the cost per run and env step. Vmapping more runs amortises
almost nothing (the work is per run) while the runs' networks, optimiser states and buffers outgrow the core's
caches, so the cost per run rises with R; the runner therefore trains a worker's runs in groups of
``GROUP_SIZE``, one group after the other per chunk.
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

from piezonav.agents import runner  # noqa: E402
from piezonav.agents.batch import TrainResult, broadcast_env_params, make_schedule  # noqa: E402
from piezonav.agents.registry import get_algorithm, make_config  # noqa: E402
from piezonav.nav.env import DroneNavEnv, make_params  # noqa: E402

#: Env steps already done when the timed chunks start: past every preset's warm-up, so each step updates.
START_STEPS = 10_000


def per_run_step_us(algo: str, runs: int, steps: int) -> float:
    env, params = DroneNavEnv(discrete=algo == "dqn"), make_params()
    mod = get_algorithm(algo)
    cfg = make_config(algo)
    pb = broadcast_env_params(params, runs)
    st = runner.init_state_in_groups(algo, [cfg] * runs, env, pb, list(range(runs)))
    full = cfg.buffer_size
    st = st.replace(buffer=st.buffer.replace(size=jnp.full((runs,), full, jnp.int32), pos=jnp.zeros((runs,), jnp.int32)))
    start = -(-START_STEPS // steps)                      # chunks (of one curve window each) already done
    sched = make_schedule(mod, cfg, (start + 4) * steps, steps, steps)
    result = TrainResult(algo, [cfg] * runs, list(range(runs)), st, start, sched, {})

    def one_chunk() -> float:
        t0 = time.perf_counter()
        runner.train_in_process(result, env, pb, 1, lambda *_: None)     # returns once the chunk's logs are on the host
        jax.block_until_ready(result.state)
        return time.perf_counter() - t0

    one_chunk()                                           # compile
    best = min(one_chunk() for _ in range(3))
    return 1e6 * best / sched.window_steps / runs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--algos", default="sac,dqn")
    ap.add_argument("--runs", default="1,2,3,4,6,8,12,24")
    ap.add_argument("--steps", type=int, default=1_000)
    args = ap.parse_args(argv)
    sizes = [int(r) for r in args.runs.split(",")]
    print(f"µs per run and env step, one pinned core, default presets, full 40k buffers ({args.steps} steps, best of 3)")
    print(f"{'runs':>5} " + " ".join(f"{a:>8}" for a in args.algos.split(",")))
    for r in sizes:
        vals = [per_run_step_us(a, r, args.steps) for a in args.algos.split(",")]
        print(f"{r:>5} " + " ".join(f"{v:>8.0f}" for v in vals), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
