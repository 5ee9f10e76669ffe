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

import json
import sys

from partial_matrix import full_matrix, parse_args, train

from piezonav.agents.runner import enable_cpu_devices

#: Training order: the quadrotor's pilot (the vehicle ``fly`` flies) before the point mass's.
VEHICLE_ORDER = {"quadrotor": 0, "point-mass": 1}


def _quadrotor_first(batches) -> list:
    return sorted(batches, key=lambda b: VEHICLE_ORDER.get(b.dynamics, len(VEHICLE_ORDER)))


def main() -> int:
    args = parse_args(__doc__, "write timings, the stage-2 plans and the verdicts here",
                      "train nothing: the section from the runs finished")
    enable_cpu_devices()
    from piezonav.experiments import claim_report, sequential
    from piezonav.experiments.execution import load_results, plan_stage2
    from piezonav.experiments.matrix import SCALE, plan_batches
    from piezonav.experiments.reproduction_report import summaries
    from piezonav.files import jsonable

    cells = full_matrix(args.out)
    pilot = [c for pair in sequential.pilot_cells(cells).values() for c in pair]
    timings = {}
    if not args.report_only:
        train(args.out, _quadrotor_first(plan_batches(pilot)), timings)
        train(args.out, _quadrotor_first(plan_stage2(args.out, cells, SCALE["full"].stage2_max_seeds)), timings)
    results = load_results(args.out)
    sums, manifest = summaries(results), results["manifest"]
    print("\n".join(claim_report.section(sums, manifest)))
    if args.json:
        claims = {v: claim_report.vehicle_claim(sums, manifest, v) for v in sequential.VEHICLES}
        with open(args.json, "w") as f:
            json.dump(jsonable({"timings": timings, "stage2": manifest.get("stage2"), "claims": claims}), f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
