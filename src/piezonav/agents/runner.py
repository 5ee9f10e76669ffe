"""Training driver shared by the agents: one jitted program per chunk, vmapped over runs, one worker per core.

A *run* is one (seed, env params, agent config) triple; ``R`` runs train together in one compiled program::

    chunk(carry[R], env_params[R], t0) = scan_windows(scan_iterations(vmap(algo.iteration)))

The runs of one program share the *static* part of their agent config (array shapes, program structure);
the *traced* settings (learning rates, γ, τ, α, n-step, ε schedule, …; see each algorithm's
``STATIC_FIELDS``) are per-run values in the training state, so e.g. a learning-rate sweep trains in the
same program as the default runs. The iteration gets the batch's env-step count ``t`` unbatched (every run
of a batch is at the same step), which keeps warm-up tests real ``lax.cond`` branches under ``vmap``.

Each algorithm iteration is one env step + one update (DQN, SAC) or one rollout + PPO update. Curve
points are aggregated over windows of ``curve_every`` env steps (rounded to whole iterations); a chunk
is ``checkpoint_every`` steps (rounded to whole windows). Between chunks the host reports progress and
writes the whole carry — networks, optimiser states, traced settings, replay buffer, env states, RNG
keys — to an ``.npz`` atomically. Because the carry is the complete training state and every chunk runs
the same compiled per-step computation, a resumed run ends bit-identical to an uninterrupted one.

**Workers.** XLA:CPU runs all host devices of one process on one shared thread pool, and a run's work
then migrates between cores (and their L2 caches); measured on the 2-core machine, two pinned processes
train ≈ 30 % faster than two host devices in one process (``benchmarks/README.md``). So with
``workers > 1`` the runs are split into contiguous groups, each trained by its own spawned process
pinned to one core; the parent merges their chunks, writes the single checkpoint and reports progress.
When the runs do not split evenly (5 seeds on 2 cores) a run of a busier core moves to another core
halfway, so every core trains the same share (:func:`_plan_jobs`).
The checkpoint does not depend on the number of workers. A run's numbers do not depend on which runs it
is batched with, up to float rounding of the batched kernels.

The total step count is rounded up to a whole number of curve windows.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import pickle
import queue as queue_mod
import re
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from piezonav.agents import dqn, ppo, sac
from piezonav.agents.common import EPISODE_STAT_KEYS, EPISODE_VECTOR_KEYS, config_from_dict, read_npz_record
from piezonav.agents.precision import resolve_config
from piezonav.util import (
    EVAL_SEED_OFFSET,
    across_seeds,
    atomic_write_bytes,
    episode_means,
    eval_episode_keys,
    eval_step_key,
    jsonable,
)
from piezonav.xla import XLA_CPU_SCHEDULER_FLAG, configure_xla_cpu

ALGORITHMS = {"dqn": dqn, "ppo": ppo, "sac": sac}
PRESET_NAMES = ("default", "paper")
CHECKPOINT_FORMAT = "piezonav-agents-checkpoint/2"


def get_algorithm(name: str):
    if name not in ALGORITHMS:
        raise ValueError(f"algo = {name!r} is invalid; allowed: {', '.join(ALGORITHMS)}")
    return ALGORITHMS[name]


def make_config(algo: str, overrides: dict | None = None, preset: str = "default"):
    """The algorithm's config: the named preset (``default``: measured best; ``paper``: Table 9), then ``overrides``."""
    if preset not in PRESET_NAMES:
        raise ValueError(f"preset = {preset!r} is invalid; allowed: {', '.join(PRESET_NAMES)}")
    mod = get_algorithm(algo)
    return resolve_config(config_from_dict(mod.Config, {**mod.PRESETS[preset], **dict(overrides or {})}),
                          mod.AUTO_MATMUL_DTYPES)


def config_to_dict(cfg) -> dict:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(cfg).items()}


def static_config(algo_mod, cfg):
    """``cfg`` with every traced field at its class default: what identifies the compiled program."""
    defaults = algo_mod.Config()
    return dataclasses.replace(cfg, **{f.name: getattr(defaults, f.name) for f in dataclasses.fields(cfg)
                                       if f.name not in algo_mod.STATIC_FIELDS})


def per_run_configs(algo_mod, config, num_runs: int) -> list:
    """One config per run (``config`` may be one shared config or a list; None: the ``default`` preset); all
    must share one program."""
    default = config_from_dict(algo_mod.Config, algo_mod.PRESETS["default"]) if config is None else config
    cfgs = list(config) if isinstance(config, list | tuple) else [default] * num_runs
    cfgs = [resolve_config(c, algo_mod.AUTO_MATMUL_DTYPES) for c in cfgs]
    if len(cfgs) != num_runs:
        raise ValueError(f"got {len(cfgs)} agent configs for {num_runs} seeds")
    first = static_config(algo_mod, cfgs[0])
    for c in cfgs[1:]:
        if static_config(algo_mod, c) != first:
            diff = [f for f in algo_mod.STATIC_FIELDS if getattr(c, f) != getattr(cfgs[0], f)]
            raise ValueError(f"agent configs differ in static field(s) {', '.join(diff)}: such runs cannot "
                             "train in one program; train them separately")
    return cfgs


def broadcast_env_params(env_params, num_runs: int):
    """Give every traced leaf a leading run axis. A list/tuple is stacked (one entry per run)."""
    if isinstance(env_params, list | tuple):
        if len(env_params) != num_runs:
            raise ValueError(f"got {len(env_params)} env params for {num_runs} seeds")
        return jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *env_params)
    return jax.tree.map(lambda x: jnp.broadcast_to(jnp.asarray(x), (num_runs, *jnp.shape(x))), env_params)


def env_params_records(params_b, num_runs: int) -> list[dict]:
    """Each run's env params as a JSON-able ``{path: value}`` dict (recorded in checkpoints)."""
    flat = jax.tree_util.tree_flatten_with_path(params_b)[0]
    names = [jax.tree_util.keystr(p).lstrip(".") for p, _ in flat]
    return [{n: np.asarray(v[i]).tolist() for n, (_, v) in zip(names, flat, strict=True)} for i in range(num_runs)]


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
    configs: list               # one agent config per run
    seeds: list[int]
    state: Any                  # the batched carry (leading axis = run)
    windows_done: int
    schedule: Schedule
    curve_sums: dict            # key -> (R, windows_done) sums over finished episodes; "count" too
    snapshot_steps: tuple[int, ...] = ()
    snapshots: dict = dataclasses.field(default_factory=dict)   # env steps -> batched policy params (host)

    @property
    def config(self):
        """The static config shared by the runs (what acting and evaluation need)."""
        return static_config(get_algorithm(self.algo), self.configs[0])

    @property
    def steps_done(self) -> int:
        return self.windows_done * self.schedule.window_steps

    @property
    def finished(self) -> bool:
        return self.windows_done >= self.schedule.num_windows

    def curves(self) -> dict:
        """Per-window means over finished episodes, (R, W); NaN where no episode ended in a window.

        Keys: each episode statistic the env reports (``steps`` = mean episode length), ``episodes``
        (episodes finished in the window) and ``env_steps`` (per seed, at the end of each window).
        """
        cnt = self.curve_sums["count"]
        with np.errstate(invalid="ignore", divide="ignore"):
            out = {k: np.where(cnt > 0, v / np.maximum(cnt, 1), np.nan)
                   for k, v in self.curve_sums.items() if k != "count"}
        out["episodes"] = cnt
        out["env_steps"] = (np.arange(self.windows_done) + 1) * self.schedule.window_steps
        return out

    def policy_params(self):
        return get_algorithm(self.algo).policy_params(self.state)


# ── compiled programs ───────────────────────────────────────────────────────────────────────────────

@functools.lru_cache(maxsize=32)
def _chunk_fn(algo_mod, cfg, env, sched: Schedule):
    """The jitted chunk program for static config ``cfg`` (cached: same inputs → same compiled program).

    It always scans ``windows_per_chunk`` windows and runs the first ``n_windows`` of them (a traced
    count), so a chunk shortened by a snapshot or by the end of training reuses the one compiled program;
    the logs of the skipped windows are zeros (the caller keeps the first ``n_windows`` columns).
    """
    step = jax.vmap(functools.partial(algo_mod.iteration, cfg, env), in_axes=(0, 0, None))

    def chunk(carry, env_params, t0, n_windows):
        def run_window(c):
            def it(cc, __):
                st, t = cc
                st, log = step(st, env_params, t)
                return (st, t + sched.steps_per_iteration), log
            c, logs = jax.lax.scan(it, c, None, sched.iterations_per_window)
            return c, jax.tree.map(lambda x: jnp.sum(x, axis=0), logs)

        def window(c, i):
            shapes = jax.eval_shape(run_window, c)[1]
            skip = lambda cc: (cc, jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), shapes))  # noqa: E731
            return jax.lax.cond(i < n_windows, run_window, skip, c)

        (carry, _), logs = jax.lax.scan(window, (carry, jnp.int32(t0)), jnp.arange(sched.windows_per_chunk))
        return carry, jax.tree.map(lambda x: x.T, logs)          # (R, windows_per_chunk)

    return jax.jit(chunk, donate_argnums=0)


@functools.lru_cache(maxsize=32)
def _init_fn(algo_mod, cfg, env):
    return jax.jit(jax.vmap(functools.partial(algo_mod.init, cfg, env)))


def init_run(algo: str, cfg, env, key, env_params):
    """One run's fresh training state, unbatched (what :func:`init_state` vmaps; for tests and single runs)."""
    mod = get_algorithm(algo)
    lrs = {k: jnp.float32(v) for k, v in mod.learning_rates(cfg).items()}
    return mod.init(static_config(mod, cfg), env, key, env_params, mod.hyperparams(cfg), lrs)


def _stack(dicts: list[dict]) -> dict:
    return jax.tree.map(lambda *xs: jnp.stack(xs), *dicts)


def init_state(algo: str, cfgs: list, env, env_params_batched, seeds: Sequence[int]):
    """Fresh training states of the runs (``cfgs``: one config per run, sharing one program)."""
    mod = get_algorithm(algo)
    keys = jax.vmap(jax.random.PRNGKey)(jnp.asarray(seeds, jnp.uint32))
    hp = _stack([mod.hyperparams(c) for c in cfgs])
    lrs = _stack([{k: jnp.float32(v) for k, v in mod.learning_rates(c).items()} for c in cfgs])
    return _init_fn(mod, static_config(mod, cfgs[0]), env)(keys, env_params_batched, hp, lrs)


INIT_GROUP = 8


def init_state_in_groups(algo: str, cfgs: list, env, env_params_batched, seeds: Sequence[int],
                         group: int = INIT_GROUP):
    """:func:`init_state` evaluated ``group`` runs at a time and joined on the host.

    Same result; it avoids an XLA:CPU hang (jaxlib 0.10, 2 cores) when one vmapped init produces the
    replay buffers of a dozen or more runs at once.
    """
    seeds = list(seeds)
    parts = []
    for i in range(0, len(seeds), group):
        params = jax.tree.map(lambda x, i=i: x[i:i + group], env_params_batched)
        parts.append(jax.device_get(init_state(algo, cfgs[i:i + group], env, params, seeds[i:i + group])))
    return jax.tree.map(lambda *xs: jnp.asarray(np.concatenate(xs)), *parts)


# ── checkpoints ─────────────────────────────────────────────────────────────────────────────────────

def save_checkpoint(path: str, result: TrainResult, meta: dict) -> None:
    arrays = {f"leaf_{i:05d}": np.asarray(x) for i, x in enumerate(jax.tree.leaves(result.state))}
    arrays.update({f"curve_{k}": np.asarray(v) for k, v in result.curve_sums.items()})
    for steps, pp in result.snapshots.items():
        arrays.update({f"snap_{steps}_{i:05d}": np.asarray(x) for i, x in enumerate(jax.tree.leaves(pp))})
    full_meta = dict(meta, format=CHECKPOINT_FORMAT, windows_done=result.windows_done,
                     snapshots_taken=sorted(result.snapshots))
    arrays["meta"] = np.frombuffer(json.dumps(jsonable(full_meta)).encode(), dtype=np.uint8)
    atomic_write_bytes(path, lambda f: np.savez(f, **arrays))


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
    meta["snapshot_leaves"] = {int(s): [files[f"snap_{s}_{i:05d}"] for i in range(len(
        [k for k in files if k.startswith(f"snap_{s}_")]))] for s in meta.get("snapshots_taken", [])}
    return state, curves, meta


def _check_resumable(path: str, saved: dict, meta: dict) -> None:
    """Refuse a checkpoint made for another run: algorithm, configs, seeds, schedule or env params."""
    for k in ("algo", "seeds", "schedule", "configs", "snapshot_steps"):
        if saved.get(k) != json.loads(json.dumps(jsonable(meta[k]))):
            raise ValueError(f"{path}: the checkpoint's {k} do not match this run ({saved.get(k)!r} there, "
                             f"{meta[k]!r} now); use another checkpoint path or the original settings")
    new = json.loads(json.dumps(jsonable(meta["env_params"])))
    for i, (old_run, new_run) in enumerate(zip(saved.get("env_params") or [{}] * len(new), new, strict=True)):
        for name in sorted(set(old_run) | set(new_run)):
            if old_run.get(name) != new_run.get(name):
                raise ValueError(f"{path}: checkpoint was made under other env params (run {i}, {name}: "
                                 f"{old_run.get(name)!r} there, {new_run.get(name)!r} now); use another "
                                 "checkpoint path or the original env settings")


# ── training ────────────────────────────────────────────────────────────────────────────────────────

def default_workers() -> int:
    """One worker per CPU core this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - platforms without sched_getaffinity
        return os.cpu_count() or 1


def train(algo: str, env, env_params, seeds: Sequence[int], total_steps: int, config=None, *,
          curve_every: int = 5_000, checkpoint_every: int = 20_000, checkpoint_path: str | None = None,
          progress: Callable[[dict], None] | None = None, max_chunks: int | None = None,
          on_chunk: Callable[[TrainResult], None] | None = None, workers: int = 1,
          snapshot_steps: Sequence[int] = ()) -> TrainResult:
    """Train ``len(seeds)`` runs of ``algo`` together; resumes from ``checkpoint_path`` if it exists.

    ``env_params``: one params pytree shared by all runs, or a list with one per run (a sweep); ``config``
    likewise (the configs must share their static fields). ``workers`` > 1 trains the runs in that many
    pinned processes (see the module docstring; :func:`default_workers` is one per core).
    ``max_chunks`` stops early after that many chunks (the run can be resumed later); ``progress``
    gets a dict (steps, ETA, latest episode statistics) and ``on_chunk`` the result after each chunk.
    ``snapshot_steps`` (multiples of the curve window) keep the policy parameters at those step counts in
    ``result.snapshots`` (and the checkpoint): e.g. the paper's 50k budget read off a 200k-step run, which
    is exactly what a 50k-step run would end with (nothing in training depends on the total budget).
    """
    algo_mod = get_algorithm(algo)
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must not be empty")
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers = {workers!r} is invalid; allowed: integer >= 1")
    cfgs = per_run_configs(algo_mod, config, len(seeds))
    sched = make_schedule(algo_mod, cfgs[0], total_steps, curve_every, checkpoint_every)
    snapshot_steps = tuple(sorted({int(s) for s in snapshot_steps}))
    for s in snapshot_steps:
        if s <= 0 or s > sched.total_steps or s % sched.window_steps:
            raise ValueError(f"snapshot_steps = {s} is invalid; allowed: multiples of the curve window "
                             f"({sched.window_steps} steps) up to {sched.total_steps}")
    params_b = broadcast_env_params(env_params, len(seeds))
    meta = {"algo": algo, "configs": [config_to_dict(c) for c in cfgs], "seeds": seeds,
            "schedule": dataclasses.asdict(sched), "snapshot_steps": list(snapshot_steps),
            "env_params": env_params_records(params_b, len(seeds))}

    template = jax.eval_shape(lambda p: init_state(algo, cfgs, env, p, seeds), params_b)
    if checkpoint_path and os.path.exists(checkpoint_path):
        state, curve_sums, saved = load_checkpoint(checkpoint_path, template)
        _check_resumable(checkpoint_path, saved, meta)
        windows_done = int(saved["windows_done"])
        pp_def = jax.tree.structure(algo_mod.policy_params(template))
        snapshots = {s: jax.tree.unflatten(pp_def, leaves) for s, leaves in saved["snapshot_leaves"].items()}
    else:
        state, curve_sums, windows_done, snapshots = None, {}, 0, {}
    result = TrainResult(algo, cfgs, seeds, state, windows_done, sched, curve_sums, snapshot_steps, snapshots)
    if result.finished:
        return result

    def after_chunk(res: TrainResult, t0: float, steps0: int, logs: dict) -> None:
        if checkpoint_path:
            save_checkpoint(checkpoint_path, res, meta)
        if on_chunk is not None:
            on_chunk(res)
        if progress is not None:
            elapsed = time.perf_counter() - t0
            rate = (res.steps_done - steps0) / max(elapsed, 1e-9)
            progress(dict(steps_done=res.steps_done, total_steps=sched.total_steps, elapsed_s=elapsed,
                          eta_s=(sched.total_steps - res.steps_done) / max(rate, 1e-9), **_last_window_means(logs)))

    n_workers = min(workers, len(seeds))
    if n_workers > 1:
        _train_in_workers(result, env, params_b, template, n_workers, max_chunks, after_chunk,
                          want_state=bool(checkpoint_path or on_chunk))
    else:
        if result.state is None:
            result.state = init_state_in_groups(algo, cfgs, env, params_b, seeds)
        _train_in_process(result, env, params_b, max_chunks, after_chunk,
                          group_size=GROUP_SIZE if jax.local_device_count() == 1 else None)
    return result


def _merge_logs(result: TrainResult, logs: dict) -> None:
    result.curve_sums = logs if not result.curve_sums else {
        k: np.concatenate([result.curve_sums[k], logs[k]], axis=1) for k in logs}


def _train_in_process(result: TrainResult, env, params_b, max_chunks, after_chunk, group_size: int | None = None,
                      stop: Callable[[], bool] = lambda: False) -> None:
    """Train ``result`` in this process, its runs sharded over the local devices, until it is finished,
    ``max_chunks`` chunks are done or ``stop()`` says so after a chunk.

    ``group_size``: run the chunk program on groups of at most this many runs one after the other instead
    of on all runs at once (each group's networks, optimiser states and replay buffers then stay in the
    core's cache for the whole chunk; see :data:`GROUP_SIZE`).
    """
    algo_mod = get_algorithm(result.algo)
    sched = result.schedule
    chunk = _chunk_fn(algo_mod, result.config, env, sched)
    n_runs = len(result.seeds)
    groups = _split(n_runs, -(-n_runs // group_size)) if group_size else [range(n_runs)]
    places = [_run_placement(len(g)) for g in groups]
    params_dev = [pl(jax.tree.map(lambda x, g=g: x[g.start:g.stop], params_b)) for pl, g in zip(places, groups, strict=True)]
    t0, steps0, chunks = time.perf_counter(), result.steps_done, 0
    while not result.finished and (max_chunks is None or chunks < max_chunks) and not stop():
        n = _next_chunk_windows(sched, result.windows_done, result.snapshot_steps)
        states, logs = [], []
        for g, pl, pd in zip(groups, places, params_dev, strict=True):
            part = jax.tree.map(lambda x, g=g: x[g.start:g.stop], result.state) if len(groups) > 1 else result.state
            st, lg = chunk(pl(part), pd, result.steps_done, jnp.int32(n))
            size = len(g)
            states.append(jax.tree.map(lambda x, size=size: x[:size], st))      # drop the placement's padding
            logs.append({k: np.asarray(v)[:size, :n] for k, v in lg.items()})
        result.state = states[0] if len(states) == 1 else jax.tree.map(lambda *xs: jnp.concatenate(xs), *states)
        logs = {k: np.concatenate([lg[k] for lg in logs]) for k in logs[0]}
        _merge_logs(result, logs)
        result.windows_done += n
        if result.steps_done in result.snapshot_steps:
            result.snapshots[result.steps_done] = jax.device_get(result.policy_params())
        chunks += 1
        after_chunk(result, t0, steps0, logs)


def _next_chunk_windows(sched: Schedule, windows_done: int, snapshot_steps: Sequence[int]) -> int:
    """Windows in the next chunk: a full chunk, cut at the end of training and at the next snapshot."""
    return min(sched.windows_per_chunk, sched.num_windows - windows_done,
               *[s // sched.window_steps - windows_done for s in snapshot_steps if s > windows_done * sched.window_steps])


def _chunks_left(sched: Schedule, windows_done: int, snapshot_steps: Sequence[int]) -> int:
    n = 0
    while windows_done < sched.num_windows:
        windows_done += _next_chunk_windows(sched, windows_done, snapshot_steps)
        n += 1
    return n


def _run_placement(num_runs: int) -> Callable:
    """Spread the run axis over all local devices (pads with copies of the last run).

    With one device (what a worker has) this is the identity. Padded copies are dropped after each chunk.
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


#: Runs one compiled chunk program trains at once on a core. More runs per program amortise nothing
#: (the cost is per run) but no longer fit the core's cache: measured per-run cost per env step on the
#: 2-core machine in benchmarks/README.md ("Runs per program").
GROUP_SIZE = 6


# ── worker processes ────────────────────────────────────────────────────────────────────────────────

def _split(n: int, parts: int) -> list[range]:
    """``parts`` contiguous, near-equal index ranges covering ``range(n)`` (larger ones first)."""
    base, extra = divmod(n, parts)
    out, start = [], 0
    for k in range(parts):
        size = base + (1 if k < extra else 0)
        out.append(range(start, start + size))
        start += size
    return out


#: Fewest chunks left at which an uneven split of the runs over the workers moves a run halfway (see
#: :func:`_plan_jobs`); only agents with one update per env step move runs. Each move starts two more
#: worker processes (≈ 9 s of start-up and compile each on the 2-core machine), which the better balance
#: repays for SAC (5 seeds × 200k, 10 chunks: 50.4 → 45.4 s per seed) but not for PPO, whose update comes
#: once per 2,048-step rollout (7.7 → 8.9 s per seed; the moved half-run is ≈ 4 s of work).
MIGRATE_MIN_CHUNKS = 6


#: An idle worker takes runs from a busy one only if the busy one's estimated remaining time (its seconds
#: per chunk so far × chunks left) is at least this: a hand-over restarts two worker processes (≈ 9 s of
#: start-up and compile each on an idle core, twice that on the slowed one). ``benchmarks/bench_work_stealing.py``
#: (4 SAC runs × 20k, one core shared with a spin loop, AVX2 EPYC) found no gain when ≈ 2 minutes were left
#: (0.79× and 0.98× in the two orders), so only longer remainders are split.
STEAL_MIN_S = 120.0


@dataclass
class _Job:
    """One worker process's share: ``runs`` from ``windows_done``, for ``max_chunks`` chunks (None: to the end)."""

    runs: range
    slot: int                     # which worker slot (core) trains it
    windows_done: int
    state: list | None            # host leaves of these runs' state, None = fresh
    max_chunks: int | None
    move_to: int | None = None    # after its last chunk its last ``n_move`` runs move to this slot, the others stay
    n_move: int = 1


def _runs_to_move(n_runs: int, victim_run_s: float | None, thief_run_s: float | None) -> int:
    """How many of a busy job's ``n_runs`` runs an idle slot takes so that both finish together: with
    seconds per chunk and run ``a_v`` on the busy slot and ``a_t`` on the idle one, the busy slot keeps
    k = n·a_t / (a_v + a_t) (half without both rates), at least one run on each side."""
    if not victim_run_s or not thief_run_s:
        keep = n_runs - n_runs // 2
    else:
        keep = round(n_runs * thief_run_s / (victim_run_s + thief_run_s))
    return n_runs - min(max(keep, 1), n_runs - 1)


def _pick_victim(jobs: list[_Job], running: dict[int, int], idle_slot: int, remaining_s: dict[int, float],
                 min_s: float) -> int | None:
    """The running job an idle slot should take runs from (:data:`STEAL_MIN_S`): the one with the most
    estimated seconds left, among jobs that have at least two runs, run to the end, have no hand-over
    planned already, and have at least ``min_s`` left; None if there is none."""
    best, best_s = None, min_s
    for slot, job_id in running.items():
        job = jobs[job_id]
        if slot == idle_slot or len(job.runs) < 2 or job.max_chunks is not None or job.move_to is not None:
            continue
        left = remaining_s.get(job_id)
        if left is not None and left >= best_s:
            best, best_s = job_id, left
    return best


def _plan_jobs(n_runs: int, n_slots: int, windows_done: int, state_leaves, chunks_left: int,
               max_chunks: int | None, steps_per_iteration: int = 1) -> list[_Job]:
    """The first job of each worker slot.

    With ``n_runs`` not a multiple of the slots, contiguous shares differ by one run and the slots with
    the extra run finish last (5 seeds on 2 cores: 3 runs against 2, 1.5× the time). McNaughton's
    wrap-around rule balances this: a slot with an extra run trains it for the first half of the chunks
    only; then a slot without one trains it for the second half, after its own runs (which take longer
    than that first half, so the moved run's state is ready by then). Each slot then trains
    ≈ n_runs / slots runs' worth. A run's numbers do not depend on where it trains, up to float rounding
    of the batched kernels (as for any grouping of runs).
    """
    parts = _split(n_runs, n_slots)
    sizes = [len(r) for r in parts]
    heavy = [k for k, n in enumerate(sizes) if n > min(sizes)]
    light = [k for k, n in enumerate(sizes) if n == min(sizes)]
    worth_it = max_chunks is None and chunks_left >= MIGRATE_MIN_CHUNKS and steps_per_iteration == 1
    moves = dict(zip(heavy, light, strict=False)) if worth_it else {}
    return [_Job(runs, k, windows_done, None if state_leaves is None else [x[runs.start:runs.stop] for x in state_leaves],
                 (chunks_left + 1) // 2 if k in moves else max_chunks, moves.get(k))
            for k, runs in enumerate(parts)]


def _train_in_workers(result: TrainResult, env, params_b, template, n_workers: int, max_chunks, after_chunk,
                      want_state: bool) -> None:
    """Train ``result`` in ``n_workers`` processes (:mod:`piezonav.agents.worker`), one pinned core each.

    Workers are started with ``python -m piezonav.agents.worker`` (not ``multiprocessing``, so a user's
    script needs no ``__main__`` guard); each reads its job (runs, state, chunks) from stdin and writes
    pickled messages to a pipe: ``("chunk", job, windows_done, state leaves | None, logs, snapshot leaves |
    None)``, ``("done", job)`` or ``("error", job, kind, text)``. A chunk is merged here once the jobs'
    messages for it cover every run. An uneven split moves a run from a busier slot halfway
    (:func:`_plan_jobs`): that job stops there and two jobs go on from its state, the other runs in the
    same slot and the moved run in a slot that has finished its own. And whenever a slot has nothing left
    to do while another still trains two or more runs with at least :data:`STEAL_MIN_S` seconds to go (its
    seconds per chunk so far × chunks left), the busy job is asked to stop at its next chunk boundary (a
    ``stop`` line on its stdin) and the idle slot goes on with as many of its runs as makes both finish
    together (:func:`_runs_to_move`; work stealing: a core slowed by another process no longer holds up runs
    the other core could train).
    """
    try:
        cores = sorted(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        cores = list(range(os.cpu_count() or 1))
    host_params, host_state = jax.device_get(params_b), jax.device_get(result.state)
    n_runs, sched = len(result.seeds), result.schedule
    treedef = jax.tree.structure(template)
    pp_def = jax.tree.structure(get_algorithm(result.algo).policy_params(template))
    first = _plan_jobs(n_runs, n_workers, result.windows_done,
                       None if host_state is None else [np.asarray(x) for x in jax.tree.leaves(host_state)],
                       _chunks_left(sched, result.windows_done, result.snapshot_steps), max_chunks,
                       sched.steps_per_iteration)
    jobs: list[_Job] = []                                                  # index = job id
    messages: queue_mod.Queue = queue_mod.Queue()
    procs: dict[int, subprocess.Popen] = {}
    queued: dict[int, list[_Job]] = {k: [] for k in range(n_workers)}     # jobs waiting for their slot
    running: dict[int, int] = {}                                           # slot → job id
    last_leaves: dict[int, tuple[int, list]] = {}      # job id → (windows_done, leaves), jobs that hand a run on
    first_chunk: dict[int, tuple[float, int]] = {}     # job id → (time of its first chunk, windows done then)
    remaining_s: dict[int, float] = {}                 # job id → estimated seconds left
    run_chunk_s: dict[int, float] = {}                 # slot → seconds per chunk and run, its latest job

    def start(job: _Job) -> None:
        job_id = len(jobs)
        jobs.append(job)
        sl = slice(job.runs.start, job.runs.stop)
        spec = {"algo": result.algo, "configs": result.configs[sl], "seeds": result.seeds[sl], "env": env,
                "env_params": jax.tree.map(lambda x: np.asarray(x)[sl], host_params),
                "state": None if job.state is None else jax.tree.unflatten(treedef, job.state),
                "windows_done": job.windows_done, "schedule": sched, "max_chunks": job.max_chunks,
                "snapshot_steps": result.snapshot_steps, "want_state": want_state, "part": job_id}
        procs[job_id] = _start_worker(spec, cores[job.slot % len(cores)], job_id, messages)
        running[job.slot] = job_id

    def next_job(slot: int) -> None:
        running.pop(slot, None)
        if queued[slot]:
            start(queued[slot].pop(0))

    def steal_for_idle_slots() -> None:
        """Each idle slot asks the busiest stealable job to stop and hand it some of its runs."""
        for slot in range(n_workers):
            if slot in running or queued[slot] or any(jobs[j].move_to == slot for j in running.values()):
                continue
            victim = _pick_victim(jobs, running, slot, remaining_s, STEAL_MIN_S)
            if victim is None:
                continue
            jobs[victim].move_to, jobs[victim].n_move = slot, _runs_to_move(
                len(jobs[victim].runs), run_chunk_s.get(jobs[victim].slot), run_chunk_s.get(slot))
            try:
                procs[victim].stdin.write(b"stop\n")
                procs[victim].stdin.flush()
            except OSError:          # it has finished already: its "done" comes with nothing left to move
                pass

    def track(job_id: int, windows_done: int) -> None:
        """A job's estimated seconds left: its time per chunk since its first chunk (compile excluded)."""
        now = time.perf_counter()
        if job_id not in first_chunk:
            first_chunk[job_id] = (now, windows_done)
            return
        t_first, w_first = first_chunk[job_id]
        done = _chunks_left(sched, w_first, result.snapshot_steps) - _chunks_left(sched, windows_done, result.snapshot_steps)
        left = _chunks_left(sched, windows_done, result.snapshot_steps)
        per_chunk = (now - t_first) / max(done, 1)
        remaining_s[job_id] = per_chunk * left
        run_chunk_s[jobs[job_id].slot] = per_chunk / len(jobs[job_id].runs)

    for job in first:
        start(job)
    t0, steps0 = time.perf_counter(), result.steps_done
    pending: dict[int, dict] = {}          # windows_done → runs.start → (runs, leaves, logs, snapshot)
    try:
        while running:
            msg = messages.get()
            if msg[0] == "error":
                _, job_id, kind, text = msg
                raise ValueError(text) if kind == "ValueError" else RuntimeError(f"training worker {job_id} failed:\n{text}")
            if msg[0] == "eof":
                raise RuntimeError(f"training worker {msg[1]} exited without finishing "
                                   f"(exit code {procs[msg[1]].wait()}); see its output above")
            if msg[0] == "done":
                job = jobs[msg[1]]
                remaining_s.pop(msg[1], None)
                w, leaves = last_leaves.pop(msg[1], (sched.num_windows, None))
                if job.move_to is not None and w < sched.num_windows:   # the others go on here, the last runs there
                    n_stay = len(job.runs) - job.n_move
                    queued[job.slot].insert(0, _Job(job.runs[:n_stay], job.slot, w, [x[:n_stay] for x in leaves], None))
                    queued[job.move_to].append(_Job(job.runs[n_stay:], job.move_to, w, [x[n_stay:] for x in leaves], None))
                    if job.move_to not in running:
                        next_job(job.move_to)
                next_job(job.slot)
                steal_for_idle_slots()
                continue
            _, job_id, windows_done, leaves, logs, snap = msg
            track(job_id, windows_done)
            if leaves is not None and jobs[job_id].move_to is not None:
                last_leaves[job_id] = (windows_done, leaves)
            runs = jobs[job_id].runs
            pending.setdefault(windows_done, {})[runs.start] = (runs, leaves, logs, snap)
            if sum(len(g[0]) for g in pending[windows_done].values()) < n_runs:
                continue
            got = [g for _, g in sorted(pending.pop(windows_done).items())]
            logs = {k: np.concatenate([g[2][k] for g in got]) for k in got[0][2]}
            if all(g[1] is not None for g in got):
                merged = [np.concatenate(xs) for xs in zip(*[g[1] for g in got], strict=True)]
                result.state = jax.tree.unflatten(treedef, [jnp.asarray(x) for x in merged])
            if got[0][3] is not None:
                snap = [np.concatenate(xs) for xs in zip(*[g[3] for g in got], strict=True)]
                result.snapshots[windows_done * sched.window_steps] = jax.tree.unflatten(pp_def, snap)
            _merge_logs(result, logs)
            result.windows_done = windows_done
            after_chunk(result, t0, steps0, logs)
            steal_for_idle_slots()
    finally:
        for p in procs.values():
            if p.poll() is None and running:
                p.kill()
            p.wait()
            try:
                p.stdin.close()
            except OSError:
                pass


def _start_worker(spec: dict, core: int, part: int, messages: queue_mod.Queue) -> subprocess.Popen:
    """Spawn one worker pinned to ``core`` with one XLA host device; a thread forwards its messages."""
    env_vars = dict(os.environ)
    flags = re.sub(r"--xla_force_host_platform_device_count=\d+", "", env_vars.get("XLA_FLAGS", ""))
    env_vars["XLA_FLAGS"] = f"{flags} {XLA_CPU_SCHEDULER_FLAG}".strip()
    env_vars["PIEZONAV_WORKER_CORE"] = str(core)
    r, w = os.pipe()
    proc = subprocess.Popen([sys.executable, "-m", "piezonav.agents.worker", str(w)], stdin=subprocess.PIPE,
                            pass_fds=(w,), env=env_vars, stdout=2)   # fd 2: keep the parent's stdout clean (--json)
    os.close(w)
    proc.stdin.write(pickle.dumps(spec))
    proc.stdin.flush()                        # stdin stays open: a "stop" line may follow (work stealing)

    def forward() -> None:
        with os.fdopen(r, "rb") as f:
            while True:
                try:
                    msg = pickle.load(f)
                except EOFError:
                    messages.put(("eof", part))
                    return
                messages.put(msg)
                if msg[0] in ("done", "error"):
                    return

    threading.Thread(target=forward, daemon=True).start()
    return proc


def enable_cpu_devices(count: int | None = None) -> None:
    """Ask XLA for one host device per CPU core; must run before JAX initialises its backend.

    Leaves an explicit ``--xla_force_host_platform_device_count`` in ``XLA_FLAGS`` alone and does
    nothing when the backend is already up (then evaluation simply runs on the existing devices).
    """
    configure_xla_cpu(count or default_workers())


def _last_window_means(logs: dict) -> dict:
    """Mean over runs and the chunk's windows of each finished-episode statistic."""
    cnt = float(np.sum(logs["count"]))
    return {k: (float(np.sum(v)) / cnt if cnt > 0 else float("nan"))
            for k, v in logs.items() if k != "count"}


# ── evaluation ──────────────────────────────────────────────────────────────────────────────────────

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
    """Deterministic-policy evaluation: ``episodes`` episodes per run (:func:`piezonav.util.eval_episode_keys`).

    ``policy_params`` and ``env_params`` carry a leading run axis (``env_params`` may be shared).
    Returns per-episode statistics, each ``(R, episodes)`` NumPy arrays (``(R, episodes, 4)`` for the
    quadrotor's per-arm harvest).
    """
    seeds = [int(s) for s in seeds]
    algo_mod = get_algorithm(algo)
    params_b = broadcast_env_params(env_params, len(seeds))
    fn = _eval_fn(algo_mod, static_config(algo_mod, cfg), env, int(episodes), int(seed_offset), int(max_steps))
    place = _run_placement(len(seeds))
    out = fn(place(policy_params), place(params_b), place(jnp.asarray(seeds, jnp.uint32)))
    return {k: np.asarray(v)[: len(seeds)] for k, v in out.items()}


def summarize_evaluation(stats: dict, seeds: Sequence[int]) -> dict:
    """Per-seed means of the evaluation statistics and their mean and sample std across seeds
    (the metric scheme of :mod:`piezonav.util`: env ``info`` names, ``success`` as a rate 0–1)."""
    return across_seeds([episode_means({k: v[i] for k, v in stats.items()}, s) for i, s in enumerate(seeds)])
