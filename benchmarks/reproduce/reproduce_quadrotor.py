"""The quadrotor half of the full matrix (issue 20 item 5): every quadrotor batch of ``piezonav reproduce
--dynamics quadrotor`` at full scale, trained into a results directory that the command itself then finishes.

    python benchmarks/reproduce/reproduce_quadrotor.py --out results_full_quad [--json quad.json]
    piezonav reproduce --dynamics quadrotor --out results_full_quad     # later: the point-mass half + the report

Trains the quadrotor cells (main comparison, reward ablation, Table 10, and SAC's robustness pair without / with
domain randomisation and gusts; 5 seeds at the budgets of ``matrix.FULL_QUADROTOR_STEPS``) and A*+PID on the
quadrotor, then prints the per-seed success of each quadrotor cell and the report's "Point mass vs quadrotor"
section as far as the quadrotor results go (its point-mass columns stay empty until the point-mass half ran):
the harvest-bonus test, its power analysis and the robustness pair. ``--json`` writes the batch timings, the
cells' per-seed results and those three analyses.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from piezonav.agents.runner import enable_cpu_devices


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="results directory (resumable; the same as reproduce's --out)")
    ap.add_argument("--json", help="write timings, per-seed results and the analyses here")
    args = ap.parse_args()
    out = Path(args.out)
    enable_cpu_devices()
    from piezonav.cli.agents import _progress_printer
    from piezonav.experiments import dynamics_report
    from piezonav.experiments.execution import load_results, manifest_for, prepare_results_dir, run_astar, run_batch
    from piezonav.experiments.matrix import SCALE, experiment_matrix, plan_batches
    from piezonav.experiments.reproduction_report import cell_table, summaries
    from piezonav.files import jsonable

    cells = experiment_matrix("full", dynamics="quadrotor")
    batches = plan_batches(cells)
    prepare_results_dir(out, manifest_for("full", cells, batches, dynamics="quadrotor"))
    s = SCALE["full"]
    timings = {}
    for b in (b for b in batches if b.dynamics == "quadrotor"):
        t0 = time.perf_counter()
        status = run_batch(out, b, s.eval_episodes, s.curve_every, _progress_printer(b.describe()),
                           checkpoint_every=s.checkpoint_every, snapshot_steps=(s.paper_budget_steps,))
        timings[b.key] = {"batch": b.describe(), "status": status, "seconds": time.perf_counter() - t0}
        print(f"{b.describe()}: {status} in {timings[b.key]['seconds']:.0f} s", file=sys.stderr)
    t0 = time.perf_counter()
    run_astar(out, s.seeds, s.eval_episodes, "quadrotor")
    timings["astar_quadrotor"] = {"seconds": time.perf_counter() - t0}

    results = load_results(out)
    sums = summaries(results)
    table = {c: v for c, v in cell_table(results).items() if c.startswith("quadrotor-") or c == "astar_quadrotor"}
    for c, v in table.items():
        seeds = " / ".join(f"{100 * p['success']:.1f}" for p in v["per_seed"])
        print(f"{c:40s} success per seed {seeds} %")
    print("\n".join(dynamics_report.section(sums, results["manifest"]["cells"])))
    if args.json:
        summary = {"timings": timings, "cells": table,
                   "harvest_effect": dynamics_report.harvest_effect(sums, "quadrotor-"),
                   "harvest_power": dynamics_report.harvest_power(sums, "quadrotor-"),
                   "robustness": dynamics_report.robustness_pair(sums)}
        with open(args.json, "w") as f:
            json.dump(jsonable(summary), f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
