"""Env steps per second of the jitted navigation env (piezonav.nav.env), single and vmapped.

    python benchmarks/env/bench_env.py [--envs 1024] [--steps 1000] [--repeats 3] [--json]

Each measurement is one jitted ``lax.scan`` of ``--steps`` auto-resetting ``env.step`` calls with uniform
random actions drawn inside the scan (as a rollout does), over 1 env and over ``--envs`` envs
(``vmap``); the whole final state and the reward sum are returned, so nothing is dead-code eliminated.
Compile time is excluded (a warm-up call) and the best of ``--repeats`` runs is reported.

XLA:CPU runs one vmapped program on one thread, so the batch is also split over one host device per
CPU core (``XLA_FLAGS=--xla_force_host_platform_device_count``, set here before JAX starts unless
already set) with ``jax.pmap`` — the way to use all cores. Also reported:
the per-call latency of a host loop calling a jitted ``step`` (what the Gymnasium wrapper pays),
``step_env`` without the auto-reset, and steps per CPU-second of the process (on a shared machine the
wall-clock figures drop with other load; CPU-seconds do much less).
"""

from __future__ import annotations

import argparse
import json
import os
import time

if "xla_force_host_platform_device_count" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (
        os.environ.get("XLA_FLAGS", "") + f" --xla_force_host_platform_device_count={os.cpu_count() or 1}"
    ).strip()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from piezonav.nav.env import DroneNavEnv
from piezonav.nav.params import PAPER_P3_POWER_W, PAPER_P3_RPM, make_params


def _scan_rollout(env, params, steps, auto_reset=True):
    step = env.step if auto_reset else env.step_env

    def one(key):
        k0, k1 = jax.random.split(key)
        _, st = env.reset(k0, params)

        def body(carry, k):
            st, acc = carry
            ka, ks = jax.random.split(k)
            a = jax.random.uniform(ka, (3,), minval=-1.0, maxval=1.0)
            obs, st, r, term, trunc, info = step(ks, st, a, params)
            return (st, acc + r + obs[0]), None

        (st, acc), _ = jax.lax.scan(body, (st, jnp.float32(0.0)), jax.random.split(k1, steps))
        return acc + jax.tree.reduce(lambda x, y: x + jnp.sum(y.astype(jnp.float32)), st, jnp.float32(0.0))

    return one


def _time(fn, arg, repeats):
    """Best wall time of ``repeats`` runs, and the process CPU time of that run (all threads)."""
    jax.block_until_ready(fn(arg))  # compile + warm-up
    best, cpu = np.inf, np.inf
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        jax.block_until_ready(fn(arg))
        wall, used = time.perf_counter() - t0, time.process_time() - c0
        if wall < best:
            best, cpu = wall, used
    return best, cpu


def run(envs: int, steps: int, repeats: int, dynamics: str = "point-mass") -> dict:
    env = DroneNavEnv(dynamics=dynamics)
    params = make_params(harvest_rpm=PAPER_P3_RPM, harvest_power_w=PAPER_P3_POWER_W)
    key = jax.random.PRNGKey(0)
    out = {"jax": jax.__version__, "cpu_count": os.cpu_count(), "envs": envs, "steps": steps, "dynamics": dynamics}

    one = _scan_rollout(env, params, steps)
    t, _ = _time(jax.jit(one), key, repeats)
    out["single_steps_per_s"] = steps / t

    batched = jax.jit(lambda k: jax.vmap(one)(jax.random.split(k, envs)))
    t, cpu = _time(batched, key, repeats)
    out["vmapped_steps_per_s"] = envs * steps / t
    out["vmapped_steps_per_cpu_s"] = envs * steps / cpu

    ndev = jax.local_device_count()
    per_dev = envs // ndev
    sharded = jax.pmap(lambda k: jax.vmap(one)(jax.random.split(k, per_dev)))
    t, cpu = _time(sharded, jax.random.split(key, ndev), repeats)
    out["host_devices"] = ndev
    out["vmapped_all_cores_steps_per_s"] = per_dev * ndev * steps / t
    out["vmapped_all_cores_steps_per_cpu_s"] = per_dev * ndev * steps / cpu

    no_reset = _scan_rollout(env, params, steps, auto_reset=False)
    batched = jax.jit(lambda k: jax.vmap(no_reset)(jax.random.split(k, envs)))
    t, _ = _time(batched, key, repeats)
    out["vmapped_step_env_no_reset_steps_per_s"] = envs * steps / t

    step = jax.jit(env.step)
    _, st = jax.jit(env.reset)(key, params)
    a = jnp.zeros(3)
    jax.block_until_ready(step(key, st, a, params))
    n = 2000
    t0 = time.perf_counter()
    for _ in range(n):
        _, st, *_ = step(key, st, a, params)
    jax.block_until_ready(st)
    out["host_loop_step_latency_us"] = (time.perf_counter() - t0) / n * 1e6
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--dynamics", choices=("point-mass", "quadrotor"), default="point-mass",
                    help="the env's dynamics (quadrotor: 12 physics sub-steps per agent step)")
    args = ap.parse_args()
    res = run(args.envs, args.steps, args.repeats, args.dynamics)
    if args.json:
        print(json.dumps(res, indent=2))
        return
    print(f"jax {res['jax']}, {res['cpu_count']} CPUs, {args.envs} envs, scans of {args.steps} steps, {res['dynamics']}")
    rows = [
        ("single env", res["single_steps_per_s"]),
        ("vmapped, auto-reset step", res["vmapped_steps_per_s"]),
        (f"vmapped over {res['host_devices']} host devices", res["vmapped_all_cores_steps_per_s"]),
        ("vmapped, step_env (no reset)", res["vmapped_step_env_no_reset_steps_per_s"]),
    ]
    for name, v in rows:
        print(f"  {name:<34}{v:>14,.0f} steps/s")
    print(
        f"  steps per CPU-second (contention-insensitive): vmapped {res['vmapped_steps_per_cpu_s']:,.0f}, "
        f"over all devices {res['vmapped_all_cores_steps_per_cpu_s']:,.0f}"
    )
    print(f"  {'host loop, one jitted step call':<34}{res['host_loop_step_latency_us']:>14.1f} µs/step")


if __name__ == "__main__":
    main()
