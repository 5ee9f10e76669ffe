"""Training in worker processes, one pinned to each core (``train(..., workers > 1)``).

XLA:CPU runs all host devices of one process on one shared thread pool, and a run's work then migrates between
cores (and their L2 caches); two pinned processes train faster than two host devices in one process
(not recorded by a study in ``benchmarks/``). The runs are split into contiguous groups, each trained by its own spawned process
(:mod:`piezonav.agents.worker`); the parent merges their chunks, writes the single checkpoint and reports
progress. When the runs do not split evenly (5 seeds on 2 cores) a run of a busier core moves to another core
halfway, so every core trains the same share (:func:`plan_jobs`), and an idle worker takes runs of a slow one
(work stealing). The checkpoint does not depend on the number of workers.
"""

from __future__ import annotations

import os
import pickle
import queue as queue_mod
import re
import subprocess
import sys
import threading
import time
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from piezonav.agents.batch import TrainResult, chunks_left, merge_logs, split_runs
from piezonav.agents.registry import get_algorithm
from piezonav.xla import XLA_CPU_SCHEDULER_FLAG, usable_cores


def default_workers() -> int:
    """One worker per CPU core this process may use."""
    return usable_cores()


#: Fewest chunks left at which an uneven split of the runs over the workers moves a run halfway (see
#: :func:`plan_jobs`); only agents that iterate one env step at a time (SAC, DQN) move runs. Each move starts
#: two more worker processes, which the better balance repays for SAC but not for PPO, whose update comes
#: once per rollout (study: ``benchmarks/peers/bench_agents.py``, ``benchmarks/peers/README.md``, "Moving a run").
MIGRATE_MIN_CHUNKS = 6


#: An idle worker takes runs from a busy one only if the busy one's estimated remaining time (its seconds
#: per chunk so far × chunks left) is at least this: a hand-over restarts two worker processes (start-up
#: and compile), which a short remainder does not repay (study: ``benchmarks/agents/bench_work_stealing.py``,
#: ``benchmarks/agents/README.md``, "Work stealing").
STEAL_MIN_S = 120.0


@dataclass
class Job:
    """One worker process's share: ``runs`` from ``windows_done``, for ``max_chunks`` chunks (None: to the end)."""

    runs: range
    slot: int                     # which worker slot (core) trains it
    windows_done: int
    state: list | None            # host leaves of these runs' state, None = fresh
    max_chunks: int | None
    move_to: int | None = None    # after its last chunk its last ``n_move`` runs move to this slot, the others stay
    n_move: int = 1


def runs_to_move(n_runs: int, victim_run_s: float | None, thief_run_s: float | None) -> int:
    """How many of a busy job's ``n_runs`` runs an idle slot takes so that both finish together: with
    seconds per chunk and run ``a_v`` on the busy slot and ``a_t`` on the idle one, the busy slot keeps
    k = n·a_t / (a_v + a_t) (half without both rates), at least one run on each side."""
    if not victim_run_s or not thief_run_s:
        keep = n_runs - n_runs // 2
    else:
        keep = round(n_runs * thief_run_s / (victim_run_s + thief_run_s))
    return n_runs - min(max(keep, 1), n_runs - 1)


def pick_victim(jobs: list[Job], running: dict[int, int], idle_slot: int, remaining_s: dict[int, float],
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


def plan_jobs(n_runs: int, n_slots: int, windows_done: int, state_leaves, chunks_left: int,
               max_chunks: int | None, steps_per_iteration: int = 1) -> list[Job]:
    """The first job of each worker slot.

    With ``n_runs`` not a multiple of the slots, contiguous shares differ by one run and the slots with
    the extra run finish last (5 seeds on 2 cores: 3 runs against 2, 1.5× the time). McNaughton's
    wrap-around rule balances this: a slot with an extra run trains it for the first half of the chunks
    only; then a slot without one trains it for the second half, after its own runs (which take longer
    than that first half, so the moved run's state is ready by then). Each slot then trains
    ≈ n_runs / slots runs' worth. A run's numbers do not depend on where it trains, up to float rounding
    of the batched kernels (as for any grouping of runs).
    """
    parts = split_runs(n_runs, n_slots)
    sizes = [len(r) for r in parts]
    heavy = [k for k, n in enumerate(sizes) if n > min(sizes)]
    light = [k for k, n in enumerate(sizes) if n == min(sizes)]
    worth_it = max_chunks is None and chunks_left >= MIGRATE_MIN_CHUNKS and steps_per_iteration == 1
    moves = dict(zip(heavy, light, strict=False)) if worth_it else {}
    return [Job(runs, k, windows_done, None if state_leaves is None else [x[runs.start:runs.stop] for x in state_leaves],
                 (chunks_left + 1) // 2 if k in moves else max_chunks, moves.get(k))
            for k, runs in enumerate(parts)]


def train_in_workers(result: TrainResult, env, params_b, template, n_workers: int, max_chunks, after_chunk,
                      want_state: bool) -> None:
    """Train ``result`` in ``n_workers`` processes (:mod:`piezonav.agents.worker`), one pinned core each.

    Workers are started with ``python -m piezonav.agents.worker`` (not ``multiprocessing``, so a user's
    script needs no ``__main__`` guard); each reads its job (runs, state, chunks) from stdin and writes
    pickled messages to a pipe: ``("chunk", job, windows_done, state leaves | None, logs, snapshot leaves |
    None)``, ``("done", job)`` or ``("error", job, kind, text)``. A chunk is merged here once the jobs'
    messages for it cover every run. An uneven split moves a run from a busier slot halfway
    (:func:`plan_jobs`): that job stops there and two jobs go on from its state, the other runs in the
    same slot and the moved run in a slot that has finished its own. And whenever a slot has nothing left
    to do while another still trains two or more runs with at least :data:`STEAL_MIN_S` seconds to go (its
    seconds per chunk so far × chunks left), the busy job is asked to stop at its next chunk boundary (a
    ``stop`` line on its stdin) and the idle slot goes on with as many of its runs as makes both finish
    together (:func:`runs_to_move`; work stealing: a core slowed by another process no longer holds up runs
    the other core could train).
    """
    pool = _WorkerPool(result, env, params_b, template, n_workers, want_state)
    host_state = jax.device_get(result.state)
    sched = result.schedule
    for job in plan_jobs(len(result.seeds), n_workers, result.windows_done,
                         None if host_state is None else [np.asarray(x) for x in jax.tree.leaves(host_state)],
                         chunks_left(sched, result.windows_done, result.snapshot_steps), max_chunks,
                         sched.steps_per_iteration):
        pool.start(job)
    t0, steps0 = time.perf_counter(), result.steps_done
    try:
        while pool.running:
            msg = pool.messages.get()
            if msg[0] == "error":
                _, job_id, kind, text = msg
                raise ValueError(text) if kind == "ValueError" else RuntimeError(f"training worker {job_id} failed:\n{text}")
            if msg[0] == "eof":
                raise RuntimeError(f"training worker {msg[1]} exited without finishing "
                                   f"(exit code {pool.procs[msg[1]].wait()}); see its output above")
            if msg[0] == "done":
                pool.finish(msg[1])
            else:
                logs = pool.merge_chunk(*msg[1:])
                if logs is None:                     # the chunk still waits for other jobs' runs
                    continue
                after_chunk(result, t0, steps0, logs)
            pool.steal_for_idle_slots()
    finally:
        pool.close()


class _WorkerPool:
    """The parent's side of :func:`train_in_workers`: which job trains in which slot, the jobs waiting for a
    slot, the chunks being merged and the estimates that decide a hand-over."""

    def __init__(self, result: TrainResult, env, params_b, template, n_workers: int, want_state: bool):
        try:
            self.cores = sorted(os.sched_getaffinity(0))
        except AttributeError:  # pragma: no cover
            self.cores = list(range(os.cpu_count() or 1))
        self.result, self.env, self.want_state, self.n_workers = result, env, want_state, n_workers
        self.host_params = jax.device_get(params_b)
        self.sched = result.schedule
        self.treedef = jax.tree.structure(template)
        self.pp_def = jax.tree.structure(get_algorithm(result.algo).policy_params(template))
        self.jobs: list[Job] = []                                          # index = job id
        self.messages: queue_mod.Queue = queue_mod.Queue()
        self.procs: dict[int, subprocess.Popen] = {}
        self.queued: dict[int, list[Job]] = {k: [] for k in range(n_workers)}   # jobs waiting for their slot
        self.running: dict[int, int] = {}                                  # slot → job id
        self.last_leaves: dict[int, tuple[int, list]] = {}  # job id → (windows_done, leaves), jobs that hand runs on
        self.first_chunk: dict[int, tuple[float, int]] = {}  # job id → (time of its first chunk, windows done then)
        self.remaining_s: dict[int, float] = {}              # job id → estimated seconds left
        self.run_chunk_s: dict[int, float] = {}              # slot → seconds per chunk and run, its latest job
        self.pending: dict[int, dict] = {}                   # windows_done → runs.start → (runs, leaves, logs, snap)

    def start(self, job: Job) -> None:
        job_id = len(self.jobs)
        self.jobs.append(job)
        res, sl = self.result, slice(job.runs.start, job.runs.stop)
        spec = {"algo": res.algo, "configs": res.configs[sl], "seeds": res.seeds[sl], "env": self.env,
                "env_params": jax.tree.map(lambda x: np.asarray(x)[sl], self.host_params),
                "state": None if job.state is None else jax.tree.unflatten(self.treedef, job.state),
                "windows_done": job.windows_done, "schedule": self.sched, "max_chunks": job.max_chunks,
                "snapshot_steps": res.snapshot_steps, "want_state": self.want_state, "part": job_id}
        self.procs[job_id] = start_worker(spec, self.cores[job.slot % len(self.cores)], job_id, self.messages)
        self.running[job.slot] = job_id

    def next_job(self, slot: int) -> None:
        self.running.pop(slot, None)
        if self.queued[slot]:
            self.start(self.queued[slot].pop(0))

    def finish(self, job_id: int) -> None:
        """A job is done: its planned or stolen hand-over starts (the others go on in its slot, the last
        runs in the other), and its slot takes its next job."""
        job = self.jobs[job_id]
        self.remaining_s.pop(job_id, None)
        w, leaves = self.last_leaves.pop(job_id, (self.sched.num_windows, None))
        if job.move_to is not None and w < self.sched.num_windows:
            n_stay = len(job.runs) - job.n_move
            self.queued[job.slot].insert(0, Job(job.runs[:n_stay], job.slot, w, [x[:n_stay] for x in leaves], None))
            self.queued[job.move_to].append(Job(job.runs[n_stay:], job.move_to, w, [x[n_stay:] for x in leaves], None))
            if job.move_to not in self.running:
                self.next_job(job.move_to)
        self.next_job(job.slot)

    def merge_chunk(self, job_id: int, windows_done: int, leaves, logs, snap) -> dict | None:
        """Book one job's chunk; once the chunk covers every run, merge it into the result and return its
        logs (else None)."""
        self.track(job_id, windows_done)
        if leaves is not None and self.jobs[job_id].move_to is not None:
            self.last_leaves[job_id] = (windows_done, leaves)
        runs = self.jobs[job_id].runs
        self.pending.setdefault(windows_done, {})[runs.start] = (runs, leaves, logs, snap)
        if sum(len(g[0]) for g in self.pending[windows_done].values()) < len(self.result.seeds):
            return None
        got = [g for _, g in sorted(self.pending.pop(windows_done).items())]
        logs = {k: np.concatenate([g[2][k] for g in got]) for k in got[0][2]}
        res = self.result
        if all(g[1] is not None for g in got):
            merged = [np.concatenate(xs) for xs in zip(*[g[1] for g in got], strict=True)]
            res.state = jax.tree.unflatten(self.treedef, [jnp.asarray(x) for x in merged])
        if got[0][3] is not None:
            snap = [np.concatenate(xs) for xs in zip(*[g[3] for g in got], strict=True)]
            res.snapshots[windows_done * self.sched.window_steps] = jax.tree.unflatten(self.pp_def, snap)
        merge_logs(res, logs)
        res.windows_done = windows_done
        return logs

    def track(self, job_id: int, windows_done: int) -> None:
        """A job's estimated seconds left: its time per chunk since its first chunk (compile excluded)."""
        now = time.perf_counter()
        if job_id not in self.first_chunk:
            self.first_chunk[job_id] = (now, windows_done)
            return
        t_first, w_first = self.first_chunk[job_id]
        steps = self.result.snapshot_steps
        left = chunks_left(self.sched, windows_done, steps)
        per_chunk = (now - t_first) / max(chunks_left(self.sched, w_first, steps) - left, 1)
        self.remaining_s[job_id] = per_chunk * left
        self.run_chunk_s[self.jobs[job_id].slot] = per_chunk / len(self.jobs[job_id].runs)

    def steal_for_idle_slots(self) -> None:
        """Each idle slot asks the busiest stealable job to stop and hand it some of its runs."""
        for slot in range(self.n_workers):
            if slot in self.running or self.queued[slot] or any(self.jobs[j].move_to == slot for j in self.running.values()):
                continue
            victim = pick_victim(self.jobs, self.running, slot, self.remaining_s, STEAL_MIN_S)
            if victim is None:
                continue
            job = self.jobs[victim]
            job.move_to, job.n_move = slot, runs_to_move(len(job.runs), self.run_chunk_s.get(job.slot),
                                                         self.run_chunk_s.get(slot))
            try:
                self.procs[victim].stdin.write(b"stop\n")
                self.procs[victim].stdin.flush()
            except OSError:          # it has finished already: its "done" comes with nothing left to move
                pass

    def close(self) -> None:
        for p in self.procs.values():
            if p.poll() is None and self.running:
                p.kill()
            p.wait()
            try:
                p.stdin.close()
            except OSError:
                pass


def start_worker(spec: dict, core: int, part: int, messages: queue_mod.Queue) -> subprocess.Popen:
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
