"""Wall time of ``piezonav reproduce`` and its breakdown per batch and per experiment.

    python benchmarks/reproduce/bench_reproduce.py [--scale full|quick] [--out DIR] [--json PATH]

Runs the real command, ``piezonav reproduce --out DIR --json`` (``--quick`` for the quick scale), in a
fresh interpreter, so import, compile, training, evaluation, A*+PID and the report are all counted,
then prints:

* per batch (runs sharing one compiled program): algorithm, runs, steps per run, seconds, env steps/s;
* per experiment of the paper (main, ablation, harvest, robustness, hyperparameters, density): its runs
  and the seconds attributed to it — each run's share of its batch's time (batch seconds / runs), split
  evenly between the experiments that use that run (e.g. a main SAC run also serves the ablation's
  ``full`` mode, Table 10's energy-aware row and the robustness ``clean`` condition);
* total, training and report seconds, against the targets: the full scale end to end within 90 minutes,
  the quick scale's training within 6 minutes (``TARGET_S``).

``DIR`` must be new or empty (finished runs in an existing directory are skipped and would not be
timed). ``--json`` also writes the whole breakdown there.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

from piezonav.experiments.matrix import experiment_matrix, plan_batches

#: scale → (what is timed, seconds): the full reproduction end to end, the quick one's training.
TARGET_S = {"full": ("total_s", 90 * 60), "quick": ("train_s", 6 * 60)}


def breakdown(scale: str, summary: dict) -> dict:
    """Per-batch and per-experiment seconds from ``piezonav reproduce --json``'s summary."""
    cells = experiment_matrix(scale)
    batch_runs = {b.key: [r.key for r in b.runs] for b in plan_batches(cells)}
    users: dict[str, set[str]] = defaultdict(set)        # run key -> experiments using it
    for c in cells:
        for key in c.run_keys():
            users[key].add(c.experiment)
    per_exp = defaultdict(lambda: {"runs": 0, "seconds": 0.0})
    for exps in users.values():
        for e in exps:
            per_exp[e]["runs"] += 1
    batches = []
    for bkey, t in summary["batches"].items():
        if bkey == "astar":
            per_exp["astar"] = {"runs": 0, "seconds": t["seconds"]}
            continue
        batches.append({"batch": bkey, **t, "steps_per_s": t["runs"] * t["steps"] / max(t["seconds"], 1e-9)})
        for key in batch_runs[bkey]:
            share = t["seconds"] / len(batch_runs[bkey]) / len(users[key])
            for e in users[key]:
                per_exp[e]["seconds"] += share
    return {"batches": batches, "experiments": dict(per_exp)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scale", choices=sorted(TARGET_S), default="full")
    ap.add_argument("--out", default=None, help="results directory (new or empty; default results_bench_SCALE)")
    ap.add_argument("--json", default=None, help="also write the breakdown to this JSON file")
    args = ap.parse_args()
    out = Path(args.out or f"results_bench_{args.scale}")
    if out.exists() and any(out.iterdir()):
        print(f"--out {out} is not empty: finished runs would be skipped, not timed", file=sys.stderr)
        return 2

    cmd = [sys.executable, "-m", "piezonav", "reproduce", "--out", str(out), "--json"]
    if args.scale == "quick":
        cmd.insert(4, "--quick")
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, text=True, check=False)
    total = time.perf_counter() - t0
    if proc.returncode != 0:
        print(f"{' '.join(cmd)} failed (exit {proc.returncode})", file=sys.stderr)
        return proc.returncode
    summary = json.loads(proc.stdout)
    result = {"scale": args.scale, "command": " ".join(cmd[1:]), "total_s": total, "train_s": summary["train_s"],
              "report_s": summary["report_s"], "target": TARGET_S[args.scale], "load_avg_end": os.getloadavg(),
              "cpu_count": os.cpu_count(), **breakdown(args.scale, summary)}

    print(f"\n{'batch':<34} {'algo':<4} {'runs':>4} {'steps/run':>9} {'seconds':>8} {'env steps/s':>11}")
    for b in result["batches"]:
        print(f"{b['batch']:<34} {b['algo']:<4} {b['runs']:>4} {b['steps']:>9,} {b['seconds']:>8.0f} {b['steps_per_s']:>11,.0f}")
    print(f"\n{'experiment':<16} {'runs':>4} {'seconds':>8}")
    for e, v in sorted(result["experiments"].items(), key=lambda kv: -kv[1]["seconds"]):
        print(f"{e:<16} {v['runs']:>4} {v['seconds']:>8.0f}")
    timed, target_s = TARGET_S[args.scale]
    verdict = "within" if result[timed] <= target_s else "OVER"
    print(f"\ntotal {total:.0f} s (training {summary['train_s']:.0f} s, report {summary['report_s']:.0f} s): "
          f"{timed} {verdict} the {target_s // 60} min target")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
