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

import json
import sys

from partial_matrix import full_matrix, parse_args, train

from piezonav.agents.runner import enable_cpu_devices

EXPERIMENTS = ("main", "quadrotor-main", "body-sensors", "quadrotor-body-sensors")


#: Training order: the quadrotor (what ``fly`` flies) before the point mass, its body ring before the paper's layout,
#: and cheap algorithms first (measured costs, ``benchmarks/reproduce/README.md``: PPO < DQN < SAC), so that an
#: interrupted run has the quadrotor's pairs first.
ORDER = {"ppo": 0, "dqn": 1, "sac": 2}


def _training_order(batch) -> tuple:
    return batch.dynamics != "quadrotor", batch.sensors != "body", ORDER.get(batch.algo, len(ORDER))


def main() -> int:
    args = parse_args(__doc__, "write timings and the comparison here",
                      "train nothing: the comparison of the runs finished")
    enable_cpu_devices()
    from piezonav.experiments import sensors_report
    from piezonav.experiments.execution import load_results
    from piezonav.experiments.matrix import algorithms, plan_batches
    from piezonav.experiments.reproduction_report import summaries
    from piezonav.files import jsonable

    cells = full_matrix(args.out)
    chosen = [c for c in cells if c.experiment in EXPERIMENTS and c.label in algorithms()]
    timings = {}
    if not args.report_only:
        train(args.out, sorted(plan_batches(chosen), key=_training_order), timings)
    sums = summaries(load_results(args.out))
    print("\n".join(sensors_report.section(sums)))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(jsonable({"timings": timings, "comparison": sensors_report.comparison(sums)}), f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
