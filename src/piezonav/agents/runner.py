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

With ``workers > 1`` the runs train in pinned worker processes (:mod:`piezonav.agents.parallel`). A run's
numbers do not depend on which runs it is batched with, up to float rounding of the batched kernels. The
pieces: :mod:`~piezonav.agents.registry` (algorithms and configs), :mod:`~piezonav.agents.batch` (schedule,
result, placement), :mod:`~piezonav.agents.checkpoint`, :mod:`~piezonav.agents.evaluation`.

The total step count is rounded up to a whole number of curve windows.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import time
from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from piezonav.agents.batch import (
    Schedule,
    TrainResult,
    broadcast_env_params,
    env_params_records,
    make_schedule,
    merge_logs,
    next_chunk_windows,
    run_placement,
    split_runs,
)
from piezonav.agents.checkpoint import check_resumable, load_checkpoint, save_checkpoint
from piezonav.agents.parallel import default_workers, train_in_workers
from piezonav.agents.registry import config_to_dict, get_algorithm, per_run_configs, static_config
from piezonav.xla import configure_xla_cpu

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


# ── training ────────────────────────────────────────────────────────────────────────────────────────


#: Runs one compiled chunk program trains at once on a core. More runs per program amortise nothing
#: (the cost is per run) but no longer fit the core's cache (study: ``benchmarks/agents/bench_group_size.py``,
#: ``benchmarks/agents/README.md``, "Runs per program").
GROUP_SIZE = 6


def train(algo: str, env, env_params, seeds: Sequence[int], total_steps: int, config=None, *,
          curve_every: int = 5_000, checkpoint_every: int = 20_000, checkpoint_path: str | None = None,
          progress: Callable[[dict], None] | None = None, max_chunks: int | None = None,
          on_chunk: Callable[[TrainResult], None] | None = None, workers: int = 1,
          snapshot_steps: Sequence[int] = (), group_size: int = GROUP_SIZE) -> TrainResult:
    """Train ``len(seeds)`` runs of ``algo`` together; resumes from ``checkpoint_path`` if it exists.

    ``env_params``: one params pytree shared by all runs, or a list with one per run (a sweep); ``config``
    likewise (the configs must share their static fields). ``workers`` > 1 trains the runs in that many
    pinned processes (see the module docstring; :func:`default_workers` is one per core).
    ``max_chunks`` stops early after that many chunks (the run can be resumed later); ``progress``
    gets a dict (steps, ETA, latest episode statistics) and ``on_chunk`` the result after each chunk.
    ``snapshot_steps`` (multiples of the curve window) keep the policy parameters at those step counts in
    ``result.snapshots`` (and the checkpoint): e.g. the paper's 50k budget read off a 200k-step run, which
    is exactly what a 50k-step run would end with (nothing in training depends on the total budget).
    ``group_size``: runs per compiled program in one process on one host device (:data:`GROUP_SIZE`).
    """
    algo_mod = get_algorithm(algo)
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must not be empty")
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers = {workers!r} is invalid; allowed: integer >= 1")
    cfgs = per_run_configs(algo_mod, config, len(seeds))
    sched = make_schedule(algo_mod, cfgs[0], total_steps, curve_every, checkpoint_every)
    snapshot_steps = _snapshot_steps(snapshot_steps, sched)
    params_b = broadcast_env_params(env_params, len(seeds))
    meta = {"algo": algo, "configs": [config_to_dict(c) for c in cfgs], "seeds": seeds,
            "schedule": dataclasses.asdict(sched), "snapshot_steps": list(snapshot_steps),
            "env_params": env_params_records(params_b, len(seeds))}

    template = jax.eval_shape(lambda p: init_state(algo, cfgs, env, p, seeds), params_b)
    state, curve_sums, windows_done, snapshots = _resume(algo_mod, checkpoint_path, template, meta)
    result = TrainResult(algo, cfgs, seeds, state, windows_done, sched, curve_sums, snapshot_steps, snapshots)
    if result.finished:
        return result
    after_chunk = _after_chunk(checkpoint_path, meta, on_chunk, progress)
    n_workers = min(workers, len(seeds))
    if n_workers > 1:
        train_in_workers(result, env, params_b, template, n_workers, max_chunks, after_chunk,
                          want_state=bool(checkpoint_path or on_chunk))
    else:
        if result.state is None:
            result.state = init_state_in_groups(algo, cfgs, env, params_b, seeds)
        train_in_process(result, env, params_b, max_chunks, after_chunk,
                          group_size=group_size if jax.local_device_count() == 1 else None)
    return result


def _snapshot_steps(steps: Sequence[int], sched: Schedule) -> tuple[int, ...]:
    """The requested snapshot step counts, sorted and deduplicated; each a multiple of the curve window."""
    out = tuple(sorted({int(s) for s in steps}))
    for s in out:
        if s <= 0 or s > sched.total_steps or s % sched.window_steps:
            raise ValueError(f"snapshot_steps = {s} is invalid; allowed: multiples of the curve window "
                             f"({sched.window_steps} steps) up to {sched.total_steps}")
    return out


def _resume(algo_mod, checkpoint_path: str | None, template, meta: dict) -> tuple:
    """(state, curve sums, windows done, snapshots) of the checkpoint at ``checkpoint_path`` if there is one (it must
    be of the same training, ``meta``); else a fresh start (no state yet)."""
    if not (checkpoint_path and os.path.exists(checkpoint_path)):
        return None, {}, 0, {}
    state, curve_sums, saved = load_checkpoint(checkpoint_path, template)
    check_resumable(checkpoint_path, saved, meta)
    pp_def = jax.tree.structure(algo_mod.policy_params(template))
    snapshots = {s: jax.tree.unflatten(pp_def, leaves) for s, leaves in saved["snapshot_leaves"].items()}
    return state, curve_sums, int(saved["windows_done"]), snapshots


def _after_chunk(checkpoint_path: str | None, meta: dict, on_chunk, progress):
    """What runs after each chunk: the checkpoint, ``on_chunk``, and ``progress`` with steps, ETA and the latest
    episode statistics."""
    def after_chunk(res: TrainResult, t0: float, steps0: int, logs: dict) -> None:
        if checkpoint_path:
            save_checkpoint(checkpoint_path, res, meta)
        if on_chunk is not None:
            on_chunk(res)
        if progress is not None:
            total = res.schedule.total_steps
            elapsed = time.perf_counter() - t0
            rate = (res.steps_done - steps0) / max(elapsed, 1e-9)
            progress(dict(steps_done=res.steps_done, total_steps=total, elapsed_s=elapsed,
                          eta_s=(total - res.steps_done) / max(rate, 1e-9), **_last_window_means(logs)))

    return after_chunk


def train_in_process(result: TrainResult, env, params_b, max_chunks, after_chunk, group_size: int | None = None,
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
    groups = split_runs(n_runs, -(-n_runs // group_size)) if group_size else [range(n_runs)]
    places = [run_placement(len(g)) for g in groups]
    params_dev = [pl(jax.tree.map(lambda x, g=g: x[g.start:g.stop], params_b)) for pl, g in zip(places, groups, strict=True)]
    t0, steps0, chunks = time.perf_counter(), result.steps_done, 0
    while not result.finished and (max_chunks is None or chunks < max_chunks) and not stop():
        n = next_chunk_windows(sched, result.windows_done, result.snapshot_steps)
        states, logs = [], []
        for g, pl, pd in zip(groups, places, params_dev, strict=True):
            part = jax.tree.map(lambda x, g=g: x[g.start:g.stop], result.state) if len(groups) > 1 else result.state
            st, lg = chunk(pl(part), pd, result.steps_done, jnp.int32(n))
            size = len(g)
            states.append(jax.tree.map(lambda x, size=size: x[:size], st))      # drop the placement's padding
            logs.append({k: np.asarray(v)[:size, :n] for k, v in lg.items()})
        result.state = states[0] if len(states) == 1 else jax.tree.map(lambda *xs: jnp.concatenate(xs), *states)
        logs = {k: np.concatenate([lg[k] for lg in logs]) for k in logs[0]}
        merge_logs(result, logs)
        result.windows_done += n
        if result.steps_done in result.snapshot_steps:
            result.snapshots[result.steps_done] = jax.device_get(result.policy_params())
        chunks += 1
        after_chunk(result, t0, steps0, logs)


# ── process set-up ──────────────────────────────────────────────────────────────────────────────────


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
