"""Speed before and after a change, back to back on one machine: the harvest model (model build, a 601-speed
response, the whole ``harvest report``, a 61-speed frame power table), the env benchmark (both dynamics) and one
short SAC training, each run alternately in a worktree of ``REV`` and in this checkout, through the interfaces both
share.

Run: ``python benchmarks/quality/before_after.py REV [--rounds 2] [--sac-steps 20000] [--only harvest,env,sac] [--json OUT]``
(a clean worktree of REV is made under a temporary directory; each measurement is the best of ``--rounds``). Prints one table of
before, after and the ratio (after / before; > 1 is faster for rates, slower for times).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _run(tree: Path, args: list[str], out_json: bool = True):
    """Run ``python ARGS`` with ``tree/src`` first on the path; parsed JSON stdout (or the wall time)."""
    env = dict(os.environ, PYTHONPATH=str(tree / "src"))
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, *args], cwd=tree, env=env, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    return json.loads(proc.stdout) if out_json else wall


HARVEST = """
import json, time
import numpy as np
from threadpoolctl import threadpool_limits
from piezonav.harvest import build_model, preset, speed_response
spec = preset("paper").spec_for("P3")
def best(fn, n=5):
    ts = []
    for _ in range(n):
        t0 = time.perf_counter(); fn(); ts.append(time.perf_counter() - t0)
    return min(ts)
with threadpool_limits(1, "blas"):
    model = build_model(spec)
    print(json.dumps({"build_s": best(lambda: build_model(spec)),
                      "response_601_rpm_s": best(lambda: speed_response(model, np.linspace(4000, 10000, 601)))}))
"""


GROUPS = ("harvest", "env", "sac")


def _bench_env(tree: Path) -> str:
    """The env benchmark in ``tree``: ``benchmarks/env/bench_env.py``, or ``benchmarks/bench_env.py`` in revisions
    from before the benchmarks were sorted by topic."""
    return next(p for p in ("benchmarks/env/bench_env.py", "benchmarks/bench_env.py") if (tree / p).exists())


def measure(tree: Path, sac_steps: int, tmp: Path, groups=GROUPS) -> dict[str, float]:
    """One round of the measurements of ``groups`` in ``tree``."""
    out = {}
    if "harvest" in groups:
        out |= {f"harvest {k}": v for k, v in _run(tree, ["-c", HARVEST]).items()}
        report_dir = str(tmp / f"report-{time.time_ns()}")
        out["harvest report wall s"] = _run(tree, ["-m", "piezonav", "harvest", "report", "--out", report_dir], out_json=False)
        table = str(tmp / f"table-{time.time_ns()}.json")
        out["harvest frame table (61 speeds) wall s"] = _run(tree, ["-m", "piezonav", "harvest", "frame", "table", "--out", table,
                                                                   "--points", "61"], out_json=False)
    for dyn in ("point-mass", "quadrotor") if "env" in groups else ():
        env = _run(tree, [_bench_env(tree), "--json", "--dynamics", dyn, "--repeats", "3"])
        out[f"env {dyn} vmapped steps/s"] = env["vmapped_steps_per_s"]
        out[f"env {dyn} single steps/s"] = env["single_steps_per_s"]
    if "sac" in groups:
        run_dir = tmp / f"sac-{tree.name}-{time.time_ns()}"
        out["SAC train + eval wall s"] = _run(tree, ["-m", "piezonav", "train", "--algo", "sac", "--seeds", "42", "--steps",
                                                    str(sac_steps), "--out", str(run_dir), "--json"], out_json=False)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rev", help="the git revision to compare against (e.g. a commit before the change)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--sac-steps", type=int, default=20_000)
    ap.add_argument("--only", default=",".join(GROUPS), help=f"comma-separated subset of {', '.join(GROUPS)}")
    ap.add_argument("--json", help="write the table to this JSON file")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        before = Path(tmp) / "before"
        subprocess.run(["git", "worktree", "add", "-q", "--detach", str(before), args.rev], cwd=ROOT, check=True)
        try:
            rounds = {"before": [], "after": []}
            for _ in range(args.rounds):                  # alternate, so drift of the machine hits both
                groups = tuple(args.only.split(","))
                rounds["before"].append(measure(before, args.sac_steps, Path(tmp), groups))
                rounds["after"].append(measure(ROOT, args.sac_steps, Path(tmp), groups))
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(before)], cwd=ROOT, check=True)
    rows = []
    for key in rounds["after"][0]:
        better = max if "steps/s" in key else min
        b, a = better(r[key] for r in rounds["before"]), better(r[key] for r in rounds["after"])
        rows.append({"measurement": key, "before": b, "after": a, "after_over_before": a / b})
    cpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    model = next((line.split(":", 1)[1].strip() for line in cpu.splitlines() if line.startswith("Model name")), "?")
    print(f"{args.rev} → working tree, best of {args.rounds}, {model}, {os.cpu_count()} CPUs")
    for r in rows:
        print(f"  {r['measurement']:<44}{r['before']:>14,.4g}{r['after']:>14,.4g}{r['after_over_before']:>8.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps({"rev": args.rev, "cpu": model, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
