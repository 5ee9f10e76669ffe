"""Training on the quadrotor with a four-arm frame table.

Shows: the per-patch × per-motor power table P_ij(rpm) of the four-arm X-frame (``piezonav harvest frame table``:
a root patch on each arm, harvesting from all four motors), then a SAC agent trained on the F450 rigid-body
quadrotor whose per-arm harvest comes from that table (``piezonav train --dynamics quadrotor --frame-table``), and
the run evaluated again (``piezonav evaluate``). The budget is tiny (1,000 steps, one seed, a small network): the
point is the pipeline, not a good pilot — the default budgets are in ``piezonav train --help``.

Run: ``python examples/quadrotor_frame_table.py [OUT_DIR]`` — about 150 s on 2 busy cores (mostly JAX compiling).
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

from piezonav.cli import main as piezonav

TINY = ["--seeds", "1", "--steps", "1000", "--curve-every", "500", "--checkpoint-every", "1000", "--episodes", "4",
        "--set", "hidden=[16]", "--set", "warmup_steps=200", "--set", "batch_size=16", "--workers", "1"]


def run(out: Path) -> None:
    table = out / "pij.json"
    assert piezonav(["harvest", "frame", "table", "--preset", "f450-frame", "--points", "13", "--out", str(table)]) == 0
    pij = json.loads(table.read_text())
    print(f"frame table: {len(pij['patches'])} patches × 4 motors × {len(pij['tones'])} tones × {len(pij['rpm'])} speeds")

    run_dir = out / "sac_quad"
    assert piezonav(["train", "--algo", "sac", "--dynamics", "quadrotor", "--frame-table", str(table), *TINY,
                     "--out", str(run_dir)]) == 0
    config = json.loads((run_dir / "config.json").read_text())
    print("the run's env:", config["env"]["dynamics"], "with harvest_arms =", config["env"]["params"]["harvest_arms"])
    assert piezonav(["evaluate", str(run_dir), "--episodes", "4"]) == 0


if __name__ == "__main__":
    if len(sys.argv) > 1:
        run(Path(sys.argv[1]))
    else:
        with tempfile.TemporaryDirectory() as d:
            run(Path(d))
