"""How fast the default agents learn the nav env: evaluation success against training steps.

    python benchmarks/studies/learning_speed.py [--algos sac,dqn,ppo] [--seeds 42,123,456,789,1011] [--steps 150000]
                                                [--every 10000] [--dynamics point-mass|quadrotor] [--json PATH]

Trains each algorithm's ``default`` preset (``--preset paper`` for Table 9's) on the reproduction's main
env (energy-aware reward, no harvest bonus, 8 obstacles) and evaluates the policy every ``--every`` steps
(snapshots of the same run) on ``--episodes`` deterministic episodes per seed. This is the measurement
behind the quick reproduction's budget (``piezonav.experiments.matrix.SCALE["quick"]``): the smallest step
count where SAC and DQN are reliably past 80 % success (``--dynamics quadrotor``: the budget of the quadrotor
cells, ``Scale.quadrotor_steps``). Prints one row per snapshot, the step from which each seed stays at or above
80 % and the quick budget issue 18 asks for (every seed settled by 75 % of it); ``--json`` writes them.
``--variant`` trains variants of the traced settings (learning rate, n-step, τ, …) beside each other in one batch.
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
from piezonav.agents.evaluation import evaluate  # noqa: E402
from piezonav.agents.parallel import default_workers  # noqa: E402
from piezonav.agents.registry import PRESET_NAMES, config_to_dict, make_config  # noqa: E402
from piezonav.experiments.matrix import ENERGY  # noqa: E402
from piezonav.files import atomic_write_json  # noqa: E402
from piezonav.nav.env import make_env  # noqa: E402


def parse_override(text: str) -> tuple[str, object]:
    """``NAME=VALUE`` → (name, value), the value read as JSON where it is JSON (``1e-3``, ``true``)."""
    name, _, value = text.partition("=")
    try:
        return name.strip(), json.loads(value)
    except json.JSONDecodeError:
        return name.strip(), value


def settled_step(points: list[dict], seed_index: int, threshold: float = 0.8) -> int | None:
    """The first snapshot from which this seed's success stays at or above ``threshold`` (None: never)."""
    settled = None
    for p in points:
        if p["success_per_seed"][seed_index] >= threshold:
            settled = p["steps"] if settled is None else settled
        else:
            settled = None
    return settled


def quick_budget(points: list[dict], n_seeds: int, every: int, share: float = 0.75) -> int | None:
    """Issue 18's rule for the quick budget: every seed has settled above 80 % by ``share`` of it
    (rounded up to the snapshot interval); None if some seed never settles within the curve."""
    steps = [settled_step(points, i) for i in range(n_seeds)]
    if any(s is None for s in steps):
        return None
    return int(-(-max(steps) / share // every) * every)


def learning_curve(algo: str, seeds: list[int], steps: int, every: int, episodes: int, preset: str,
                   dynamics: str = "point-mass", variants: list[dict] | None = None) -> list[dict]:
    """One curve per agent-config variant (overrides of ``preset``); all variants × seeds train in one
    batch (variants may differ only in traced settings)."""
    variants = variants or [{}]
    env, params = make_env(dynamics, discrete=algo == "dqn", **ENERGY)
    cfgs = [make_config(algo, v, preset=preset, dynamics=dynamics) for v in variants]
    curve_every = every if algo != "ppo" else 2_048 * max(1, round(every / 2_048))
    snaps = tuple(range(curve_every, steps, curve_every))
    t0 = time.perf_counter()
    res = runner.train(algo, env, params, seeds * len(variants), steps, [c for c in cfgs for _ in seeds],
                       curve_every=curve_every, checkpoint_every=steps, workers=default_workers(),
                       snapshot_steps=snaps)
    train_s = time.perf_counter() - t0
    points = {**res.snapshots, res.steps_done: res.policy_params()}
    rows = [[] for _ in variants]
    for s in sorted(points):
        ev = evaluate(algo, res.config, env, points[s], params, seeds * len(variants), episodes=episodes)
        success = np.mean(ev["success"], axis=1)
        battery = np.mean(ev["battery_used_pct"], axis=1)
        for k in range(len(variants)):
            part = slice(k * len(seeds), (k + 1) * len(seeds))
            rows[k].append({"steps": int(s), "success_per_seed": success[part].tolist(),
                            "battery_used_pct": float(np.mean(battery[part]))})
    return [{"algo": algo, "preset": preset, "overrides": v, "config": config_to_dict(c), "dynamics": dynamics,
             "seeds": seeds, "train_s": train_s, "train_runs": len(seeds) * len(variants), "points": r,
             "settled_at": [settled_step(r, i) for i in range(len(seeds))],
             "quick_budget": quick_budget(r, len(seeds), curve_every)}
            for v, c, r in zip(variants, cfgs, rows, strict=True)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--algos", default="sac,dqn,ppo")
    ap.add_argument("--seeds", default="42,123,456,789,1011")
    ap.add_argument("--steps", type=int, default=150_000)
    ap.add_argument("--every", type=int, default=10_000)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--preset", default="default", choices=PRESET_NAMES)
    ap.add_argument("--dynamics", default="point-mass", choices=("point-mass", "quadrotor"))
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="NAME=VALUE",
                    help="override a preset field for every algorithm, e.g. --set lr=1e-3 (repeatable)")
    ap.add_argument("--variant", dest="variants", action="append", default=[], metavar="NAME=VALUE[;NAME=VALUE]",
                    help="a variant of the traced settings trained beside the others in one batch, e.g. "
                         "--variant 'lr=1e-3' --variant 'lr=1e-3;n_step=10' (repeatable; default: one, the preset)")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    overrides = dict(parse_override(o) for o in args.overrides)
    seeds = [int(s) for s in args.seeds.split(",")]
    out = []
    for algo in args.algos.split(","):
        variants = [{**overrides, **dict(parse_override(o) for o in v.split(";"))} for v in args.variants] or [overrides]
        for r in learning_curve(algo, seeds, args.steps, args.every, args.episodes, args.preset, args.dynamics, variants):
            out.append(r)
            print(f"\n{algo.upper()} ({args.preset} preset {r['overrides'] or ''}, {args.dynamics}), seeds {seeds}, "
                  f"{r['train_runs']} runs trained together in {r['train_s']:.0f} s (incl. compile and snapshot copies)")
            print(f"{'steps':>8} {'success per seed (%)':>24} {'mean':>6}")
            for p in r["points"]:
                s = p["success_per_seed"]
                print(f"{p['steps']:>8,} {' / '.join(f'{100 * v:5.1f}' for v in s):>24} {100 * np.mean(s):6.1f}")
            print(f"settled at ≥ 80 % from (per seed): {r['settled_at']}; quick budget (every seed settled by 75 % "
                  f"of it): {r['quick_budget']}")
            sys.stdout.flush()
    if args.json:
        atomic_write_json(args.json, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
