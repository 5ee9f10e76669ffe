"""A batch of runs trained together: env params with a run axis, the schedule (iterations, curve windows,
chunks), the result being trained, and the placement of the run axis on the host devices."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from piezonav.agents.registry import get_algorithm, static_config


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


def merge_logs(result: TrainResult, logs: dict) -> None:
    result.curve_sums = logs if not result.curve_sums else {
        k: np.concatenate([result.curve_sums[k], logs[k]], axis=1) for k in logs}


def next_chunk_windows(sched: Schedule, windows_done: int, snapshot_steps: Sequence[int]) -> int:
    """Windows in the next chunk: a full chunk, cut at the end of training and at the next snapshot."""
    return min(sched.windows_per_chunk, sched.num_windows - windows_done,
               *[s // sched.window_steps - windows_done for s in snapshot_steps if s > windows_done * sched.window_steps])


def chunks_left(sched: Schedule, windows_done: int, snapshot_steps: Sequence[int]) -> int:
    n = 0
    while windows_done < sched.num_windows:
        windows_done += next_chunk_windows(sched, windows_done, snapshot_steps)
        n += 1
    return n


def run_placement(num_runs: int) -> Callable:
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


def split_runs(n: int, parts: int) -> list[range]:
    """``parts`` contiguous, near-equal index ranges covering ``range(n)`` (larger ones first)."""
    base, extra = divmod(n, parts)
    out, start = [], 0
    for k in range(parts):
        size = base + (1 if k < extra else 0)
        out.append(range(start, start + size))
        start += size
    return out
