"""The sensor layouts side by side (issue 34 item 1): the main comparison — SAC, PPO and DQN, 5 seeds, the full
matrix's budgets — on the paper's layout and on the body-fixed ring, on the point mass and the quadrotor.

    python benchmarks/reproduce/sensor_layouts.py --out results_sensors [--json sensors.json]
    piezonav reproduce --dynamics quadrotor --sensors body --out results_sensors   # later: the rest + the report

Trains only the cells ``main/ALGO``, ``quadrotor-main/ALGO``, ``body-sensors/ALGO`` and
``quadrotor-body-sensors/ALGO`` of ``piezonav reproduce --dynamics quadrotor --sensors body`` (the same run keys,
so that command later finishes the matrix in the same directory), then prints the report's "Sensor layouts"
section. ``--json`` writes the batch timings and the comparison rows.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from piezonav.agents.runner import enable_cpu_devices

EXPERIMENTS = ("main", "quadrotor-main", "body-sensors", "quadrotor-body-sensors")


#: Training order: the quadrotor (what ``fly`` flies) before the point mass, its body ring before the paper's layout,
#: and cheap algorithms first (measured costs, ``benchmarks/reproduce/README.md``: PPO < DQN < SAC), so that an
#: interrupted run has the quadrotor's pairs first.
ORDER = {"ppo": 0, "dqn": 1, "sac": 2}


def _training_order(batch) -> tuple:
    return batch.dynamics != "quadrotor", batch.sensors != "body", ORDER.get(batch.algo, len(ORDER))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="results directory (resumable; the same as reproduce's --out)")
    ap.add_argument("--json", help="write timings and the comparison here")
    ap.add_argument("--report-only", action="store_true", help="train nothing: the comparison of the runs finished")
    args = ap.parse_args()
    out = Path(args.out)
    enable_cpu_devices()
    from piezonav.cli.agents import _progress_printer
    from piezonav.experiments import sensors_report
    from piezonav.experiments.execution import load_results, manifest_for, prepare_results_dir, run_batch
    from piezonav.experiments.matrix import SCALE, algorithms, experiment_matrix, plan_batches
    from piezonav.experiments.reproduction_report import summaries
    from piezonav.files import jsonable

    cells = experiment_matrix("full", dynamics="quadrotor", sensors="body")
    prepare_results_dir(out, manifest_for("full", cells, plan_batches(cells), dynamics="quadrotor", sensors="body"))
    chosen = [c for c in cells if c.experiment in EXPERIMENTS and c.label in algorithms()]
    s = SCALE["full"]
    timings = {}
    for b in ([] if args.report_only else sorted(plan_batches(chosen), key=_training_order)):
        t0 = time.perf_counter()
        status = run_batch(out, b, s.eval_episodes, s.curve_every, _progress_printer(b.describe()),
                           checkpoint_every=s.checkpoint_every, snapshot_steps=(s.paper_budget_steps,))
        timings[b.key] = {"batch": b.describe(), "status": status, "seconds": time.perf_counter() - t0}
        print(f"{b.describe()}: {status} in {timings[b.key]['seconds']:.0f} s", file=sys.stderr)

    sums = summaries(load_results(out))
    print("\n".join(sensors_report.section(sums)))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(jsonable({"timings": timings, "comparison": sensors_report.comparison(sums)}), f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
