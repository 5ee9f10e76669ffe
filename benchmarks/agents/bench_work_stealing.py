"""Work stealing between training workers when one core is slowed by another process.

    python benchmarks/agents/bench_work_stealing.py [--runs 4] [--steps 20000] [--chunk 2000] [--json out.json]

Starts a busy process (a pure-Python spin loop) pinned to the first core, so the training worker on that
core gets about half of it, then trains SAC (default preset, ``--runs`` seeds × ``--steps`` steps on one
worker per core, a chunk boundary every ``--chunk`` steps) twice: with work stealing as shipped
(``piezonav.agents.parallel.STEAL_MIN_S``) and with it switched off (``STEAL_MIN_S = inf``), and prints the
wall time of each and the worker jobs each started (runs, from which step). A moved run continues from its
exact state; that the results do not change (to the rounding of another batch position) is a test
(tests/agents/test_training.py), not measured here. The busy process is stopped at the end, whatever happens.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

from piezonav.agents.runner import enable_cpu_devices

enable_cpu_devices()

from piezonav.agents import parallel, runner  # noqa: E402
from piezonav.agents.parallel import default_workers  # noqa: E402
from piezonav.agents.registry import make_config  # noqa: E402
from piezonav.files import atomic_write_json  # noqa: E402
from piezonav.nav.env import DroneNavEnv, make_params  # noqa: E402

SPIN = "import os, sys; os.sched_setaffinity(0, {int(sys.argv[1])})\nwhile True: pass"


def train_once(seeds: list[int], steps: int, chunk: int, steal_min_s: float) -> dict:
    env, params = DroneNavEnv(), make_params()
    cfg = make_config("sac")
    started = []
    real_start = parallel.start_worker

    def start(spec, *a):
        started.append({"seeds": spec["seeds"], "from_step": spec["windows_done"] * spec["schedule"].window_steps,
                        "t_s": round(time.perf_counter() - t0, 1)})
        return real_start(spec, *a)

    parallel.start_worker, parallel.STEAL_MIN_S = start, steal_min_s
    t0 = time.perf_counter()
    try:
        res = runner.train("sac", env, params, seeds, steps, cfg, curve_every=chunk, checkpoint_every=chunk,
                           workers=default_workers())
    finally:
        parallel.start_worker = real_start
    assert res.finished
    return {"wall_s": time.perf_counter() - t0, "jobs": started}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--chunk", type=int, default=2_000)
    ap.add_argument("--no-stealing-first", action="store_true", help="time the run without stealing first")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) < 2:
        print("needs at least two cores", file=sys.stderr)
        return 2
    seeds = list(range(42, 42 + args.runs))
    busy = subprocess.Popen([sys.executable, "-c", SPIN, str(cores[0])])
    try:
        out = {"cpu": os.uname().machine, "runs": args.runs, "steps": args.steps, "chunk": args.chunk}
        modes = [("stealing", parallel.STEAL_MIN_S), ("no stealing", float("inf"))]
        for name, min_s in modes[::-1] if args.no_stealing_first else modes:
            out[name] = train_once(seeds, args.steps, args.chunk, min_s)
            print(f"{name:12s} {out[name]['wall_s']:7.1f} s   jobs: "
                  + "; ".join(f"{j['seeds']} from {j['from_step']:,} at {j['t_s']} s" for j in out[name]["jobs"]))
            sys.stdout.flush()
    finally:
        busy.kill()
        busy.wait()
    ratio = out["no stealing"]["wall_s"] / out["stealing"]["wall_s"]
    print(f"one core shared with a spin loop: {ratio:.2f}× faster with stealing")
    if args.json:
        atomic_write_json(args.json, {**out, "speedup": ratio})
    return 0


if __name__ == "__main__":
    sys.exit(main())
