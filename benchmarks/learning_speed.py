"""How fast the default agents learn the nav env: evaluation success against training steps.

    python benchmarks/learning_speed.py [--algos sac,dqn,ppo] [--seeds 42,123] [--steps 150000] [--every 10000]
                                        [--dynamics point-mass|quadrotor]

Trains each algorithm's ``default`` preset (``--preset paper`` for Table 9's) on the reproduction's main
env (energy-aware reward, no harvest bonus, 8 obstacles) and evaluates the policy every ``--every`` steps
(snapshots of the same run) on ``--episodes`` deterministic episodes per seed. This is the measurement
behind the quick reproduction's budget (``piezonav.experiments.matrix.SCALE["quick"]``): the smallest step
count where SAC and DQN are reliably past 80 % success (``--dynamics quadrotor``: the budget of the quadrotor
cells, ``Scale.quadrotor_steps``). Prints one row per snapshot; ``--json`` writes them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from piezonav.agents.runner import enable_cpu_devices

enable_cpu_devices()

import numpy as np  # noqa: E402

from piezonav.agents import runner  # noqa: E402
from piezonav.experiments.matrix import ENERGY  # noqa: E402
from piezonav.nav.env import make_env  # noqa: E402
from piezonav.util import atomic_write_json  # noqa: E402


def parse_override(text: str) -> tuple[str, object]:
    """``NAME=VALUE`` → (name, value), the value read as JSON where it is JSON (``1e-3``, ``true``)."""
    name, _, value = text.partition("=")
    try:
        return name.strip(), json.loads(value)
    except json.JSONDecodeError:
        return name.strip(), value


def learning_curve(algo: str, seeds: list[int], steps: int, every: int, episodes: int, preset: str,
                   dynamics: str = "point-mass", overrides: dict | None = None) -> dict:
    env, params = make_env(dynamics, discrete=algo == "dqn", **ENERGY)
    cfg = runner.make_config(algo, overrides, preset=preset)
    curve_every = every if algo != "ppo" else 2_048 * max(1, round(every / 2_048))
    snaps = tuple(range(curve_every, steps, curve_every))
    t0 = time.perf_counter()
    res = runner.train(algo, env, params, seeds, steps, cfg, curve_every=curve_every, checkpoint_every=steps,
                       workers=runner.default_workers(), snapshot_steps=snaps)
    train_s = time.perf_counter() - t0
    points = {**res.snapshots, res.steps_done: res.policy_params()}
    rows = []
    for s in sorted(points):
        ev = runner.evaluate(algo, res.config, env, points[s], params, seeds, episodes=episodes)
        rows.append({"steps": int(s), "success_per_seed": np.mean(ev["success"], axis=1).tolist(),
                     "battery_used_pct": float(np.mean(ev["battery_used_pct"]))})
    return {"algo": algo, "preset": preset, "overrides": dict(overrides or {}), "config": runner.config_to_dict(res.config),
            "dynamics": dynamics, "seeds": seeds, "train_s": train_s, "points": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--algos", default="sac,dqn,ppo")
    ap.add_argument("--seeds", default="42,123")
    ap.add_argument("--steps", type=int, default=150_000)
    ap.add_argument("--every", type=int, default=10_000)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--preset", default="default", choices=runner.PRESET_NAMES)
    ap.add_argument("--dynamics", default="point-mass", choices=("point-mass", "quadrotor"))
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="NAME=VALUE",
                    help="override a preset field for every algorithm, e.g. --set lr=1e-3 (repeatable)")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    overrides = dict(parse_override(o) for o in args.overrides)
    seeds = [int(s) for s in args.seeds.split(",")]
    out = []
    for algo in args.algos.split(","):
        r = learning_curve(algo, seeds, args.steps, args.every, args.episodes, args.preset, args.dynamics, overrides)
        out.append(r)
        print(f"\n{algo.upper()} ({args.preset} preset {overrides or ''}, {args.dynamics}), seeds {seeds}, "
              f"trained {r['train_s']:.0f} s "
              f"(incl. compile and snapshot copies)")
        print(f"{'steps':>8} {'success per seed (%)':>24} {'mean':>6}")
        for p in r["points"]:
            s = p["success_per_seed"]
            print(f"{p['steps']:>8,} {' / '.join(f'{100 * v:5.1f}' for v in s):>24} {100 * np.mean(s):6.1f}")
        sys.stdout.flush()
    if args.json:
        atomic_write_json(args.json, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
