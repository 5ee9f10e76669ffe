"""What the scripts that train part of ``piezonav reproduce --dynamics quadrotor --sensors body`` share
(``harvest_claim.py``, ``sensor_layouts.py``): their command line, the results directory prepared with the whole
full-scale matrix's manifest (the same run keys, so that ``reproduce`` later finishes the matrix there), and the
timed training of batches.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def parse_args(doc: str, json_help: str, report_only_help: str) -> argparse.Namespace:
    """``--out DIR`` (required), ``--json PATH``, ``--report-only``; the description is ``doc``'s first paragraph."""
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=Path,
                    help="results directory (resumable; the same as reproduce's --out)")
    ap.add_argument("--json", help=json_help)
    ap.add_argument("--report-only", action="store_true", help=report_only_help)
    return ap.parse_args()


def full_matrix(out: Path) -> list:
    """The cells of the full-scale matrix with the quadrotor and the body-fixed sensors, ``out`` prepared with its
    manifest (a foreign or different directory is refused there)."""
    from piezonav.experiments.execution import manifest_for, prepare_results_dir
    from piezonav.experiments.matrix import experiment_matrix, plan_batches

    cells = experiment_matrix("full", dynamics="quadrotor", sensors="body")
    prepare_results_dir(out, manifest_for("full", cells, plan_batches(cells), dynamics="quadrotor", sensors="body"))
    return cells


def train(out: Path, batches, timings: dict) -> None:
    """Train ``batches`` in their order at the full scale's settings, each one's status and seconds into ``timings``
    under its key (and a line on stderr)."""
    from piezonav.cli.agents import _progress_printer
    from piezonav.experiments.execution import run_batch
    from piezonav.experiments.matrix import SCALE

    s = SCALE["full"]
    for b in batches:
        t0 = time.perf_counter()
        status = run_batch(out, b, s.eval_episodes, s.curve_every, _progress_printer(b.describe()),
                           checkpoint_every=s.checkpoint_every, snapshot_steps=(s.paper_budget_steps,))
        timings[b.key] = {"batch": b.describe(), "runs": len(b.runs), "status": status,
                          "seconds": time.perf_counter() - t0}
        print(f"{b.describe()}: {status} in {timings[b.key]['seconds']:.0f} s", file=sys.stderr)
