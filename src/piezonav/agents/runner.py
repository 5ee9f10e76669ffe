"""Training driver shared by the agents: one jitted program per chunk, vmapped over runs.

A *run* is one (seed, env params) pair; ``R`` runs train together in one compiled program::

    chunk(carry[R], env_params[R]) = vmap(scan_windows(scan_iterations(algo.iteration)))

Each algorithm iteration is one env step + one update (DQN, SAC) or one rollout + PPO update. Curve
points are aggregated over windows of ``curve_every`` env steps (rounded to whole iterations); a
chunk is ``checkpoint_every`` steps (rounded to whole windows). Between chunks the host reports
progress and writes the whole carry — networks, optimiser states, replay buffer, env states, RNG
keys — to an ``.npz`` atomically (temp file + rename). Because the carry is the complete training
state and every chunk runs the same compiled per-step computation, a run resumed from a checkpoint
ends bit-identical to an uninterrupted one.

The total step count is rounded up to a whole number of curve windows.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from piezonav.agents import dqn, ppo, sac
from piezonav.agents.common import EPISODE_STAT_KEYS, config_from_dict, jsonable, read_npz_record

ALGORITHMS = {"dqn": dqn, "ppo": ppo, "sac": sac}
CHECKPOINT_FORMAT = "piezonav-agents-checkpoint/1"


def get_algorithm(name: str):
    if name not in ALGORITHMS:
        raise ValueError(f"algo = {name!r} is invalid; allowed: {', '.join(ALGORITHMS)}")
    return ALGORITHMS[name]


def make_config(algo: str, overrides: dict | None = None):
    """The algorithm's config dataclass with paper defaults, updated by ``overrides``."""
    return config_from_dict(get_algorithm(algo).Config, dict(overrides or {}))


def config_to_dict(cfg) -> dict:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(cfg).items()}


def broadcast_env_params(env_params, num_runs: int):
    """Give every traced leaf a leading run axis. A list/tuple is stacked (one entry per run)."""
    if isinstance(env_params, list | tuple):
        if len(env_params) != num_runs:
            raise ValueError(f"got {len(env_params)} env params for {num_runs} seeds")
        return jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *env_params)
    return jax.tree.map(lambda x: jnp.broadcast_to(jnp.asarray(x), (num_runs, *jnp.shape(x))), env_params)


@dataclass(frozen=True)
class Schedule:
    steps_per_iteration: int
    iterations_per_window: int
    num_windows: int
    windows_per_chunk: int

    @property
    def window_steps(self) -> int:
        return self.steps_per_iteration * self.iterations_per_window

    @property
    def total_steps(self) -> int:
        return self.window_steps * self.num_windows


def make_schedule(algo_mod, cfg, total_steps: int, curve_every: int, checkpoint_every: int) -> Schedule:
    if total_steps <= 0:
        raise ValueError(f"total_steps = {total_steps} is invalid; allowed: > 0")
    if curve_every <= 0 or checkpoint_every <= 0:
        raise ValueError("curve_every and checkpoint_every must be > 0")
    spi = algo_mod.steps_per_iteration(cfg)
    ipw = max(1, round(curve_every / spi))
    nw = math.ceil(total_steps / (spi * ipw))
    wpc = max(1, round(checkpoint_every / (spi * ipw)))
    return Schedule(spi, ipw, nw, wpc)


@dataclass
class TrainResult:
    algo: str
    config: Any
    seeds: list[int]
    state: Any                  # the batched carry (leading axis = run)
    windows_done: int
    schedule: Schedule
    curve_sums: dict            # key -> (R, windows_done) sums over finished episodes; "count" too

    @property
    def steps_done(self) -> int:
        return self.windows_done * self.schedule.window_steps

    @property
    def finished(self) -> bool:
        return self.windows_done >= self.schedule.num_windows

    def curves(self) -> dict:
        """Per-window means over finished episodes, (R, W); NaN where no episode ended in a window."""
        cnt = self.curve_sums["count"]
        with np.errstate(invalid="ignore", divide="ignore"):
            out = {k: np.where(cnt > 0, v / np.maximum(cnt, 1), np.nan)
                   for k, v in self.curve_sums.items() if k != "count"}
        out["episodes"] = cnt
        out["steps"] = (np.arange(self.windows_done) + 1) * self.schedule.window_steps
        return out

    def policy_params(self):
        return get_algorithm(self.algo).policy_params(self.state)


@functools.lru_cache(maxsize=32)
def _chunk_fn(algo_mod, cfg, env, sched: Schedule):
    """The jitted chunk program (cached: same algo/config/env/schedule → same compiled program)."""
    def run_windows(carry, env_params, n_windows):
        def window(c, _):
            c, logs = jax.lax.scan(lambda cc, __: algo_mod.iteration(cfg, env, cc, env_params), c, None,
                                   sched.iterations_per_window)
            return c, jax.tree.map(jnp.sum, logs)
        return jax.lax.scan(window, carry, None, n_windows)

    def chunk(carry, env_params, n_windows):
        return jax.vmap(partial(run_windows, n_windows=n_windows))(carry, env_params)

    return jax.jit(chunk, static_argnums=2, donate_argnums=0)


@functools.lru_cache(maxsize=32)
def _init_fn(algo_mod, cfg, env):
    return jax.jit(jax.vmap(partial(algo_mod.init, cfg, env)))


def init_state(algo: str, cfg, env, env_params_batched, seeds: Sequence[int]):
    keys = jax.vmap(jax.random.PRNGKey)(jnp.asarray(seeds, jnp.uint32))
    return _init_fn(get_algorithm(algo), cfg, env)(keys, env_params_batched)


INIT_GROUP = 8


def init_state_in_groups(algo: str, cfg, env, env_params_batched, seeds: Sequence[int], group: int = INIT_GROUP):
    """:func:`init_state` evaluated ``group`` runs at a time and joined on the host.

    Same result; it avoids an XLA:CPU hang (jaxlib 0.10, 2 cores) when one vmapped init produces the
    replay buffers of a dozen or more runs at once.
    """
    seeds = list(seeds)
    parts = []
    for i in range(0, len(seeds), group):
        params = jax.tree.map(lambda x, i=i: x[i:i + group], env_params_batched)
        parts.append(jax.device_get(init_state(algo, cfg, env, params, seeds[i:i + group])))
    return jax.tree.map(lambda *xs: jnp.asarray(np.concatenate(xs)), *parts)


# ── checkpoints ─────────────────────────────────────────────────────────────────────────────────

def _atomic_write_bytes(path: str, write: Callable) -> None:
    tmp = f"{path}.tmp-{os.getpid()}"
    with open(tmp, "wb") as f:
        write(f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def atomic_write_json(path: str, obj: Any) -> None:
    data = json.dumps(jsonable(obj), indent=2).encode()
    _atomic_write_bytes(path, lambda f: f.write(data))


def save_checkpoint(path: str, result: TrainResult, meta: dict) -> None:
    arrays = {f"leaf_{i:05d}": np.asarray(x) for i, x in enumerate(jax.tree.leaves(result.state))}
    arrays.update({f"curve_{k}": np.asarray(v) for k, v in result.curve_sums.items()})
    full_meta = dict(meta, format=CHECKPOINT_FORMAT, windows_done=result.windows_done)
    arrays["meta"] = np.frombuffer(json.dumps(full_meta).encode(), dtype=np.uint8)
    _atomic_write_bytes(path, lambda f: np.savez(f, **arrays))


def load_checkpoint(path: str, template_state) -> tuple[Any, dict, dict]:
    """(state, curve_sums, meta); ValueError if the file is not a checkpoint matching the template."""
    files, meta = read_npz_record(path, "checkpoint", CHECKPOINT_FORMAT)
    leaves_t, treedef = jax.tree.flatten(template_state)
    leaves = [files.get(f"leaf_{i:05d}") for i in range(len(leaves_t))]
    for i, (a, t) in enumerate(zip(leaves, leaves_t, strict=True)):
        if a is None or a.shape != t.shape or a.dtype != t.dtype:
            raise ValueError(f"{path}: checkpoint leaf {i} does not match this config "
                             f"({None if a is None else (a.shape, a.dtype)} vs {(t.shape, t.dtype)})")
    state = jax.tree.unflatten(treedef, [jnp.asarray(a) for a in leaves])
    curves = {k[len("curve_"):]: v for k, v in files.items() if k.startswith("curve_")}
    return state, curves, meta


# ── training ────────────────────────────────────────────────────────────────────────────────────

def train(algo: str, env, env_params, seeds: Sequence[int], total_steps: int, config=None, *,
          curve_every: int = 5_000, checkpoint_every: int = 20_000, checkpoint_path: str | None = None,
          progress: Callable[[dict], None] | None = None, max_chunks: int | None = None,
          on_chunk: Callable[[TrainResult], None] | None = None) -> TrainResult:
    """Train ``len(seeds)`` runs of ``algo`` together; resumes from ``checkpoint_path`` if it exists.

    ``env_params``: one params pytree shared by all runs, or a list with one per run (a sweep).
    ``max_chunks`` stops early after that many chunks (the run can be resumed later); ``progress``
    gets a dict (steps, ETA, latest episode statistics) and ``on_chunk`` the result after each chunk.
    """
    algo_mod = get_algorithm(algo)
    cfg = config if config is not None else algo_mod.Config()
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must not be empty")
    sched = make_schedule(algo_mod, cfg, total_steps, curve_every, checkpoint_every)
    params_b = broadcast_env_params(env_params, len(seeds))
    meta = {"algo": algo, "config": config_to_dict(cfg), "seeds": seeds,
            "schedule": dataclasses.asdict(sched)}

    template = jax.eval_shape(lambda p: init_state(algo, cfg, env, p, seeds), params_b)
    if checkpoint_path and os.path.exists(checkpoint_path):
        state, curve_sums, saved = load_checkpoint(checkpoint_path, template)
        for k in ("algo", "config", "seeds", "schedule"):
            if saved.get(k) != json.loads(json.dumps(meta[k])):
                raise ValueError(f"{checkpoint_path}: checkpoint {k} differs from this run "
                                 f"({saved.get(k)!r} vs {meta[k]!r})")
        windows_done = int(saved["windows_done"])
    else:
        state = init_state_in_groups(algo, cfg, env, params_b, seeds)
        curve_sums, windows_done = None, 0

    result = TrainResult(algo, cfg, seeds, state, windows_done, sched, curve_sums or {})
    chunk = _chunk_fn(algo_mod, cfg, env, sched)
    place = _run_placement(len(seeds))
    params_dev = place(params_b)
    t0, steps0, chunks = time.perf_counter(), result.steps_done, 0
    while not result.finished and (max_chunks is None or chunks < max_chunks):
        n = min(sched.windows_per_chunk, sched.num_windows - result.windows_done)
        state, logs = chunk(place(result.state), params_dev, n)
        state = jax.tree.map(lambda x: x[: len(seeds)], state)
        logs = {k: np.asarray(v)[: len(seeds)] for k, v in logs.items()}
        if not result.curve_sums:
            result.curve_sums = logs
        else:
            result.curve_sums = {k: np.concatenate([result.curve_sums[k], logs[k]], axis=1) for k in logs}
        result.state, result.windows_done, chunks = state, result.windows_done + n, chunks + 1
        if checkpoint_path:
            save_checkpoint(checkpoint_path, result, meta)
        if on_chunk is not None:
            on_chunk(result)
        if progress is not None:
            elapsed = time.perf_counter() - t0
            rate = (result.steps_done - steps0) / max(elapsed, 1e-9)
            last = _last_window_means(logs)
            progress(dict(steps_done=result.steps_done, total_steps=sched.total_steps, elapsed_s=elapsed,
                          eta_s=(sched.total_steps - result.steps_done) / max(rate, 1e-9), **last))
    return result


def _run_placement(num_runs: int) -> Callable:
    """Spread the run axis over all local devices (pads with copies of the last run).

    On a CPU host, XLA gives each *device* one compute thread for these small matmuls, so the
    vmapped runs use one core however many there are. ``enable_cpu_devices()`` (called by the CLI
    and the benchmark before JAX starts) exposes one host device per core; sharding the runs over
    them uses every core. Runs never interact, so the partitioned program has no communication, and
    padded copies are dropped after each chunk. With one device this is the identity.
    """
    devices = jax.local_devices()
    if len(devices) == 1:
        return lambda tree: tree
    pad = (-num_runs) % len(devices)
    mesh = jax.sharding.Mesh(np.array(devices), ("runs",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("runs"))

    def place(tree):
        if pad:
            tree = jax.tree.map(lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], pad, axis=0)]), tree)
        return jax.device_put(tree, sharding)

    return place


# XLA:CPU (jaxlib 0.10) deadlocks executing the vmapped init of ≥ 12 runs with 20k+-slot replay
# buffers on 2 cores under its concurrency-optimised scheduler; the default scheduler runs it fine and
# no slower here.
XLA_CPU_SCHEDULER_FLAG = "--xla_cpu_enable_concurrency_optimized_scheduler=false"


def configure_xla_cpu(device_count: int | None = None) -> None:
    """Add the scheduler work-around (and ``device_count`` host devices) to ``XLA_FLAGS``.

    Must run before JAX initialises its backend (importing :mod:`piezonav.agents` does the first part);
    flags already present in ``XLA_FLAGS`` are left alone.
    """
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_enable_concurrency_optimized_scheduler" not in flags:
        flags = f"{flags} {XLA_CPU_SCHEDULER_FLAG}"
    if device_count and device_count > 1 and "xla_force_host_platform_device_count" not in flags:
        flags = f"{flags} --xla_force_host_platform_device_count={device_count}"
    os.environ["XLA_FLAGS"] = flags.strip()


def enable_cpu_devices(count: int | None = None) -> None:
    """Ask XLA for one host device per CPU core; must run before JAX initialises its backend.

    Leaves an explicit ``--xla_force_host_platform_device_count`` in ``XLA_FLAGS`` alone and does
    nothing when the backend is already up (then training simply runs on the existing devices).
    """
    configure_xla_cpu(count or os.cpu_count() or 1)


def _last_window_means(logs: dict) -> dict:
    """Mean over runs and the chunk's windows of each finished-episode statistic."""
    cnt = float(np.sum(logs["count"]))
    return {k: (float(np.sum(v)) / cnt if cnt > 0 else float("nan"))
            for k, v in logs.items() if k != "count"}


# ── evaluation ──────────────────────────────────────────────────────────────────────────────────

@functools.lru_cache(maxsize=32)
def _eval_fn(algo_mod, cfg, env, episodes: int, seed_offset: int, max_steps: int):
    """The jitted evaluation program, vmapped over runs and episodes (cached like ``_chunk_fn``)."""
    def one_episode(pp, ep, key):
        obs, st = env.reset(key, ep)      # episode i starts from reset(split(PRNGKey(seed+offset))[i])
        _, _, _, _, _, info0 = env.step(key, st, algo_mod.deterministic_action(cfg, env, pp, obs), ep)
        stats0 = {k: jnp.zeros((), jnp.float32) for k in EPISODE_STAT_KEYS if k in info0}

        def cond(c):
            return (~c[0]) & (c[1] < max_steps)

        def body(c):
            done, t, st, obs, key, stats = c
            k = jax.random.fold_in(key, t)
            obs, st, _, _, _, info = env.step(k, st, algo_mod.deterministic_action(cfg, env, pp, obs), ep)
            stats = {kk: jnp.where(info["done"], jnp.asarray(info[kk], jnp.float32), v)
                     for kk, v in stats.items()}
            return info["done"], t + 1, st, obs, key, stats

        out = jax.lax.while_loop(cond, body, (jnp.bool_(False), jnp.int32(0), st, obs, key, stats0))
        return out[5]

    def per_run(pp, ep, seed):
        keys = jax.random.split(jax.random.PRNGKey(seed + seed_offset), episodes)
        return jax.vmap(one_episode, in_axes=(None, None, 0))(pp, ep, keys)

    return jax.jit(jax.vmap(per_run))


def evaluate(algo: str, cfg, env, policy_params, env_params, seeds: Sequence[int], *, episodes: int = 40,
             seed_offset: int = 9_999, max_steps: int = 100_000) -> dict:
    """Deterministic-policy evaluation: ``episodes`` episodes per run, env keys from ``seed + offset``.

    ``policy_params`` and ``env_params`` carry a leading run axis (``env_params`` may be shared).
    Returns per-episode statistics, each ``(R, episodes)`` NumPy arrays.
    """
    seeds = [int(s) for s in seeds]
    params_b = broadcast_env_params(env_params, len(seeds))
    fn = _eval_fn(get_algorithm(algo), cfg, env, int(episodes), int(seed_offset), int(max_steps))
    place = _run_placement(len(seeds))
    out = fn(place(policy_params), place(params_b), place(jnp.asarray(seeds, jnp.uint32)))
    return {k: np.asarray(v)[: len(seeds)] for k, v in out.items()}


def summarize_evaluation(stats: dict, seeds: Sequence[int]) -> dict:
    """Per-seed means of the evaluation statistics, plus mean and std across seeds."""
    per_seed = []
    for i, s in enumerate(seeds):
        row = {"seed": int(s), "episodes": int(stats["episode_return"].shape[1])}
        for k, v in stats.items():
            name = {"success": "success_rate", "crash": "crash_rate", "out_of_bounds": "out_of_bounds_rate",
                    "depleted": "depleted_rate"}.get(k, f"{k}_mean")
            row[name] = float(np.mean(v[i]))
        per_seed.append(row)
    keys = [k for k in per_seed[0] if k not in ("seed", "episodes")]
    return {"per_seed": per_seed,
            "mean": {k: float(np.mean([r[k] for r in per_seed])) for k in keys},
            "std": {k: float(np.std([r[k] for r in per_seed])) for k in keys}}
