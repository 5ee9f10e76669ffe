"""The harvest-bonus claim at full scale (issue 35): the sequential design's pilot and stage 2 on both vehicles.

    python benchmarks/reproduce/harvest_claim.py --out results_sensors [--json claim.json] [--report-only]
    piezonav reproduce --dynamics quadrotor --sensors body --out results_sensors   # later: the rest + the report

Trains only the harvest-bonus pilot cells of ``piezonav reproduce --dynamics quadrotor --sensors body`` at full scale
(``harvest/energy_no_bonus``, ``harvest/energy_bonus`` and their ``quadrotor-`` twins, 5 seeds; the no-bonus cells
share their runs with ``main/sac``), then plans stage 2 from the finished pilot exactly as ``reproduce`` does
(:func:`piezonav.experiments.execution.plan_stage2`: the power analysis on the pilot's spread, seeds added up to the
cap) and trains it, then prints the report's "The harvest-bonus claim" section. The run keys and the manifest's
``stage2`` are the matrix's own, so the command above later finishes the matrix in the same directory. ``--json``
writes the batch timings, the stage-2 plans and each vehicle's verdict.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from piezonav.agents.runner import enable_cpu_devices

#: Training order: the quadrotor's pilot (the vehicle ``fly`` flies) before the point mass's.
VEHICLE_ORDER = {"quadrotor": 0, "point-mass": 1}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="results directory (resumable; the same as reproduce's --out)")
    ap.add_argument("--json", help="write timings, the stage-2 plans and the verdicts here")
    ap.add_argument("--report-only", action="store_true", help="train nothing: the section from the runs finished")
    args = ap.parse_args()
    out = Path(args.out)
    enable_cpu_devices()
    from piezonav.cli.agents import _progress_printer
    from piezonav.experiments import claim_report, sequential
    from piezonav.experiments.execution import load_results, manifest_for, plan_stage2, prepare_results_dir, run_batch
    from piezonav.experiments.matrix import SCALE, experiment_matrix, plan_batches
    from piezonav.experiments.reproduction_report import summaries
    from piezonav.files import jsonable

    cells = experiment_matrix("full", dynamics="quadrotor", sensors="body")
    prepare_results_dir(out, manifest_for("full", cells, plan_batches(cells), dynamics="quadrotor", sensors="body"))
    pilot = [c for pair in sequential.pilot_cells(cells).values() for c in pair]
    s = SCALE["full"]
    timings = {}

    def train(batches):
        for b in sorted(batches, key=lambda b: VEHICLE_ORDER.get(b.dynamics, len(VEHICLE_ORDER))):
            t0 = time.perf_counter()
            status = run_batch(out, b, s.eval_episodes, s.curve_every, _progress_printer(b.describe()),
                               checkpoint_every=s.checkpoint_every, snapshot_steps=(s.paper_budget_steps,))
            timings[b.key] = {"batch": b.describe(), "runs": len(b.runs), "status": status,
                              "seconds": time.perf_counter() - t0}
            print(f"{b.describe()}: {status} in {timings[b.key]['seconds']:.0f} s", file=sys.stderr)

    if not args.report_only:
        train(plan_batches(pilot))
        train(plan_stage2(out, cells, s.stage2_max_seeds))
    results = load_results(out)
    sums, manifest = summaries(results), results["manifest"]
    print("\n".join(claim_report.section(sums, manifest)))
    if args.json:
        claims = {v: claim_report.vehicle_claim(sums, manifest, v) for v in sequential.VEHICLES}
        with open(args.json, "w") as f:
            json.dump(jsonable({"timings": timings, "stage2": manifest.get("stage2"), "claims": claims}), f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
