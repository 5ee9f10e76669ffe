"""Policies trained inside ``fly``'s envelope against policies trained without it, both flown with it.

    python benchmarks/env/envelope_training.py --plain RUN_DIR [RUN_DIR ...] --envelope RUN_DIR [RUN_DIR ...]
        [--episodes 200] [--json PATH]

Each run directory is a ``piezonav train`` run (every seed counts); ``--plain`` ones were trained in the paper's
env, ``--envelope`` ones with ``piezonav train --envelope`` (an episode also ends when its stopping point leaves the
arena or nears the floor). Every seed's policy flies ``--episodes`` evaluation episodes with ``fly``'s envelope
checked before every step (``envelope_stops.fly_episodes``). Per algorithm: success with the envelope per seed, its
mean and sample std for each kind of training, the change and Welch's p on the per-seed successes, and the env's own
success of the plain runs (what the envelope takes from them).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from envelope_stops import _runs_of, fly_episodes
from scipy import stats


def _flown(runs: list[Path], episodes: int) -> dict[str, list[dict]]:
    """Every seed of ``runs`` flown with the envelope, by algorithm."""
    out: dict[str, list[dict]] = {}
    for run in runs:
        for of in _runs_of(run):
            row = fly_episodes(run, *of, episodes)
            out.setdefault(row["algo"], []).append(row)
    return out


def _mean_std(x: list[float]) -> str:
    return f"{np.mean(x):.1f} ± {np.std(x, ddof=1):.1f}" if len(x) > 1 else f"{x[0]:.1f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--plain", nargs="+", type=Path, required=True, help="runs trained without the envelope")
    ap.add_argument("--envelope", nargs="+", type=Path, required=True, help="runs trained with --envelope")
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args()
    plain, inside = _flown(args.plain, args.episodes), _flown(args.envelope, args.episodes)
    print("| algorithm | seeds | env success, plain | flown with the envelope: plain | trained with it | change pp "
          "| Welch p |\n|---|---:|---:|---:|---:|---:|---:|")
    for algo in (a for a in ("sac", "ppo", "dqn") if a in plain and a in inside):
        a = [r["success_pct"] for r in plain[algo]]
        b = [r["success_pct"] for r in inside[algo]]
        env = [r["env_success_pct"] for r in plain[algo]]
        p = stats.ttest_ind(b, a, equal_var=False).pvalue if min(len(a), len(b)) > 1 else float("nan")
        print(f"| {algo.upper()} | {len(a)} / {len(b)} | {_mean_std(env)} | {_mean_std(a)} | {_mean_std(b)} | "
              f"{np.mean(b) - np.mean(a):+.1f} | {p:.2g} |")
    if args.json:
        Path(args.json).write_text(json.dumps({"plain": plain, "envelope": inside}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
