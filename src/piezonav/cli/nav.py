"""``piezonav baseline astar …``: the A*+PID classical baseline on the navigation env (paper §5.3)."""

from __future__ import annotations

import argparse
import sys
import time

from piezonav.cli.output import format_table, print_json
from piezonav.data import paper_seeds


def _seeds(text: str) -> list[int]:
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds must be comma-separated integers, got {text!r}") from None
    if not seeds:
        raise argparse.ArgumentTypeError("at least one seed is needed")
    return seeds


def register(subparsers) -> None:
    p = subparsers.add_parser("baseline", help="classical navigation baselines")
    sub = p.add_subparsers(dest="baseline", required=True, metavar="BASELINE")
    a = sub.add_parser(
        "astar",
        help="A* on an inflated occupancy grid + PID tracking, evaluated like the agents",
        description=(
            "Plan with A* (knows the obstacles) and fly with a PID through the env's own dynamics, battery "
            "and reward. Episode i of seed s resets from jax.random.split(PRNGKey(s + 9999), episodes)[i]."
        ),
    )
    a.add_argument("--episodes", type=int, default=40, help="evaluation episodes per seed (default 40)")
    a.add_argument("--seeds", type=_seeds, default=list(paper_seeds()), help="comma-separated seeds (default: Table 11's)")
    a.add_argument("--num-obstacles", type=int, default=None, help="obstacles per episode (default 8, ≤ 16)")
    a.add_argument("--noise-std", type=float, default=None, help="sensor noise std (fraction of range)")
    a.add_argument("--wind-std", type=float, default=None, help="wind acceleration std, m/s²")
    a.add_argument("--reward-mode", default=None, help="full | no_energy | no_bat_scale | standard")
    a.add_argument("--harvest-arms", type=int, default=None, help="1 or 4 instrumented arms")
    a.add_argument(
        "--harvest-table",
        choices=("model", "paper-p3"),
        default="model",
        help="harvest table: the FE model's P3 (default) or the paper's Table 6 P3 three points",
    )
    a.add_argument("--dynamics", choices=("point-mass", "quadrotor"), default="point-mass",
                   help="fly the point mass (default) or the F450 rigid body through its controller")
    a.add_argument("--json", action="store_true", help="print machine-readable JSON")
    a.set_defaults(handler=cmd_astar)


def cmd_astar(args: argparse.Namespace) -> int:
    from piezonav.nav import astar_pid
    from piezonav.nav.env import make_env
    from piezonav.nav.params import PAPER_P3_POWER_W, PAPER_P3_RPM

    if args.episodes < 1:
        raise ValueError(f"--episodes = {args.episodes} is invalid; allowed: ≥ 1")
    overrides = {
        k: v
        for k, v in {
            "num_obstacles": args.num_obstacles,
            "noise_std": args.noise_std,
            "wind_std": args.wind_std,
            "reward_mode": args.reward_mode,
            "harvest_arms": args.harvest_arms,
        }.items()
        if v is not None
    }
    if args.harvest_table == "paper-p3":
        overrides.update(harvest_rpm=PAPER_P3_RPM, harvest_power_w=PAPER_P3_POWER_W)
    env, params = make_env(args.dynamics, **overrides)
    t0 = time.perf_counter()
    n = len(args.seeds)

    def progress(i: int, summary: dict) -> None:
        elapsed = time.perf_counter() - t0
        eta = elapsed / (i + 1) * (n - i - 1)
        print(
            f"[{i + 1}/{n}] seed {summary['seed']}: success {100 * summary['success']:.1f} %  "
            f"(elapsed {elapsed:.0f} s, eta {eta:.0f} s)",
            file=sys.stderr,
            flush=True,
        )

    result = astar_pid.evaluate(args.seeds, args.episodes, params, astar_pid.AStarPIDConfig(), on_seed=progress, env=env)
    per_seed, mean, std = result["per_seed"], result["mean"], result["std"]
    if args.json:
        print_json(
            {
                "method": "astar_pid",
                "dynamics": args.dynamics,
                "episodes_per_seed": args.episodes,
                "seeds": args.seeds,
                "env_overrides": {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in overrides.items()},
                "config": result["config"],
                "per_seed": per_seed,
                "mean": mean,
                "std": std,
            }
        )
        return 0
    print(f"A*+PID baseline, {args.episodes} episodes per seed (env seeds s + 9999)")
    print(_astar_table(per_seed, mean, std))
    return 0


def _astar_table(per_seed: list[dict], mean: dict, std: dict) -> str:
    """The A*+PID result as a text table: one row per seed, then mean ± std."""
    rows = [[r["seed"], f"{100 * r['success']:.1f}", f"{100 * r['crash']:.1f}", f"{100 * r['out_of_bounds']:.1f}",
             f"{100 * (r['truncated'] + r['depleted']):.1f}", f"{r['battery_used_pct']:.2f}",
             f"{r['episode_return']:.1f}", f"{r['steps']:.1f}"] for r in per_seed]

    def ms(k: str, fmt: str, scale: float = 1.0) -> str:
        return f"{scale * mean[k]:{fmt}} ± {scale * std[k]:{fmt}}"

    rows.append(["mean ± std", ms("success", ".1f", 100), ms("crash", ".1f", 100), ms("out_of_bounds", ".1f", 100), "",
                 ms("battery_used_pct", ".2f"), ms("episode_return", ".1f"), ms("steps", ".1f")])
    headers = ["seed", "success (%)", "crash (%)", "oob (%)", "timeout+empty (%)", "battery (%)", "reward", "steps"]
    return format_table(headers, rows)
