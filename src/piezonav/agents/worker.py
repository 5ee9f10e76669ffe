"""A training worker process: ``python -m piezonav.agents.worker FD`` (started by :mod:`piezonav.agents.parallel`).

Reads its share of the runs (a pickled spec) from stdin, pins itself to the core in
``PIEZONAV_WORKER_CORE`` with one XLA host device (set by the parent in ``XLA_FLAGS``), trains chunk by
chunk with :func:`piezonav.agents.runner.train_in_process` and writes pickled messages to file
descriptor ``FD`` (see :func:`piezonav.agents.parallel.train_in_workers` for the protocol). A ``stop``
line on stdin (an idle worker wants some of its runs) ends it after the chunk in progress, its state sent.

``PIEZONAV_WORKER_CHUNK_DELAY`` (``CORE:SECONDS``, for tests of the scheduling only) makes the worker on
that core sleep after every chunk, as if another process slowed the core.
"""

from __future__ import annotations

import os
import pickle
import select
import sys
import time
import traceback


def _stop_requested() -> bool:
    """Whether the parent has written ``stop`` on stdin (never blocks)."""
    readable, _, _ = select.select([0], [], [], 0)
    return bool(readable) and b"stop" in os.read(0, 64)


def _chunk_delay_s() -> float:
    core, _, seconds = os.environ.get("PIEZONAV_WORKER_CHUNK_DELAY", "").partition(":")
    return float(seconds) if seconds and core == os.environ.get("PIEZONAV_WORKER_CORE") else 0.0


def main(fd: int) -> None:
    # Pin first: unpickling the spec imports JAX, whose CPU client sizes its thread pool from the
    # affinity mask at start-up (one thread per allowed core).
    if hasattr(os, "sched_setaffinity") and "PIEZONAV_WORKER_CORE" in os.environ:
        os.sched_setaffinity(0, {int(os.environ["PIEZONAV_WORKER_CORE"])})
    spec = pickle.load(sys.stdin.buffer)
    part = spec["part"]
    out = os.fdopen(fd, "wb")

    def send(msg) -> None:
        pickle.dump(msg, out)
        out.flush()

    try:
        import jax
        import jax.numpy as jnp
        import numpy as np

        from piezonav.agents import runner
        from piezonav.agents.batch import TrainResult

        cfgs, seeds, env, max_chunks = spec["configs"], spec["seeds"], spec["env"], spec["max_chunks"]
        params_b = jax.tree.map(jnp.asarray, spec["env_params"])
        state = (runner.init_state_in_groups(spec["algo"], cfgs, env, params_b, seeds) if spec["state"] is None
                 else jax.tree.map(jnp.asarray, spec["state"]))
        res = TrainResult(spec["algo"], cfgs, seeds, state, spec["windows_done"], spec["schedule"], {},
                                 spec["snapshot_steps"])
        chunks, stopped, delay_s = [0], [False], _chunk_delay_s()

        def report(r, _t0, _steps0, logs) -> None:
            chunks[0] += 1
            time.sleep(delay_s)
            stopped[0] = stopped[0] or _stop_requested()
            last = r.finished or stopped[0] or (max_chunks is not None and chunks[0] >= max_chunks)
            leaves = [np.asarray(x) for x in jax.tree.leaves(r.state)] if (spec["want_state"] or last) else None
            snap = r.snapshots.get(r.steps_done)
            send(("chunk", part, r.windows_done, leaves, logs,
                  None if snap is None else [np.asarray(x) for x in jax.tree.leaves(snap)]))

        runner.train_in_process(res, env, params_b, max_chunks, report, group_size=runner.GROUP_SIZE,
                                 stop=lambda: stopped[0])
        send(("done", part))
    except Exception as exc:  # noqa: BLE001 — every failure is reported to the parent
        kind = "ValueError" if isinstance(exc, ValueError) else type(exc).__name__
        send(("error", part, kind, str(exc) if kind == "ValueError" else traceback.format_exc()))
    finally:
        out.close()


if __name__ == "__main__":
    main(int(sys.argv[1]))
