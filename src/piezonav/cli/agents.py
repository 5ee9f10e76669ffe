"""``piezonav train`` and ``piezonav evaluate``: DRL agents on the navigation env (paper §3.4–3.5).

Thin: parses, builds the env from the run's recorded env spec, calls :mod:`piezonav.agents.rundir`,
prints. The env spec (``{"name": "nav", "params": {...}}``) is stored in the run's config.json, so
``evaluate`` needs nothing but the run directory.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

from piezonav.agents.parallel import default_workers
from piezonav.agents.registry import ALGORITHMS, PAPER_STEPS, default_steps, get_algorithm, make_config
from piezonav.cli.output import format_table, print_json
from piezonav.data import paper_seeds

ENV_NAMES = ("nav", "pendulum", "cartpole")


def _seeds(text: str) -> list[int]:
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds must be comma-separated integers, got {text!r}") from None
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"seeds must be distinct non-negative integers, got {text!r}")
    return seeds


def _override(text: str) -> tuple[str, object]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--set expects NAME=VALUE, got {text!r}")
    k, v = text.split("=", 1)
    try:
        val = json.loads(v)
    except json.JSONDecodeError:
        val = v
    return k.strip(), val


def register(subparsers) -> None:
    """The agents' sub-commands: ``train``, ``plot``, ``evaluate``, ``export``."""
    _add_train(subparsers)
    _add_plot(subparsers)
    _add_evaluate(subparsers)
    _add_export(subparsers)


def _add_train(subparsers) -> None:
    """``piezonav train``: any registered algorithm (``--algo``), its presets, the env's settings, the schedule."""
    labels = " / ".join(get_algorithm(a).LABEL for a in ALGORITHMS)
    t = subparsers.add_parser(
        "train", help=f"train {labels} over several seeds in one jitted, vmapped program",
        description="Train an agent on all seeds at once; checkpoints between chunks, resumes a killed run "
                    "when run again with the same arguments, then evaluates (40 episodes per seed, "
                    "deterministic policy, env seeds + 9999).")
    t.add_argument("--algo", required=True, choices=tuple(ALGORITHMS))
    t.add_argument("--preset", default="default", choices=("default", "paper"),
                   help="default: the configuration measured best on this env (benchmarks/README.md); "
                        "paper: the paper's Table 9 exactly")
    t.add_argument("--seeds", type=_seeds, default=list(paper_seeds()), help="comma-separated seeds (default: Table 11's)")
    quad = ", ".join(f"{get_algorithm(a).LABEL} {default_steps(a, 'quadrotor')}" for a in ALGORITHMS)
    t.add_argument("--steps", type=int, default=None,
                   help=f"env steps per seed (default: {PAPER_STEPS}, the paper's; with the default preset on the "
                        f"quadrotor the algorithm's measured budget there: {quad})")
    t.add_argument("--reward-mode", default="full", choices=("full", "no_energy", "no_bat_scale", "standard"))
    t.add_argument("--harvest-bonus", action=argparse.BooleanOptionalAction, default=True,
                   help="include the harvest bonus in the reward (default on, as the env)")
    t.add_argument("--noise", type=float, default=0.0, help="sensor noise std, fraction of range (default 0)")
    t.add_argument("--wind", type=float, default=0.0, help="wind acceleration std, m/s² (default 0)")
    t.add_argument("--obstacles", type=int, default=8, help="obstacles per episode (default 8, ≤ 16)")
    t.add_argument("--dynamics", choices=("point-mass", "quadrotor"), default="point-mass",
                   help="the paper's point mass (default) or the F450 rigid body behind the same action")
    t.add_argument("--sensors", choices=("paper", "body"), default="paper",
                   help="the proximity sensors (piezonav.nav.sensors): paper (default, the reproduction's: 6 "
                        "world-fixed rays + the goal and velocity directions, which no real sensor gives) or body "
                        "(8 body-fixed VL53L1X: 6 faces + forward-left/right, what `piezonav fly` flies on a real "
                        "frame)")
    t.add_argument("--envelope", action="store_true",
                   help="train inside `piezonav fly`'s envelope: an episode also ends out of bounds when its stopping "
                        "point leaves the arena or comes within 0.3 m of the floor (env param stop_in_arena), so the "
                        "policy learns to arrive slowly enough to be flown (default off: the paper's env)")
    t.add_argument("--frame-table", metavar="PIJ.json",
                   help="with --dynamics quadrotor: a four-arm frame's patch × motor power table "
                        "(`piezonav harvest frame table --out PIJ.json`) for the per-arm harvest (default: each "
                        "arm's one-arm table at its own motor's speed)")
    t.add_argument("--env", default="nav", choices=ENV_NAMES,
                   help="nav (default) or a reference task for checks; nav options apply to nav only")
    t.add_argument("--set", dest="overrides", type=_override, action="append", default=[],
                   metavar="NAME=VALUE", help="override an agent hyperparameter of the preset, e.g. "
                   "--set lr=1e-3 --set hidden=[64,64] (repeatable)")
    t.add_argument("--workers", type=int, default=None,
                   help="training processes, one pinned core each (default: one per core)")
    t.add_argument("--curve-every", type=int, default=5_000, help="env steps per learning-curve point")
    t.add_argument("--checkpoint-every", type=int, default=20_000, help="env steps per checkpoint chunk")
    t.add_argument("--episodes", type=int, default=40, help="evaluation episodes per seed (default 40)")
    t.add_argument("--out", required=True, help="run directory, e.g. runs/sac_full")
    t.add_argument("--json", action="store_true", help="print the final metrics as JSON")
    t.set_defaults(handler=cmd_train)


def _add_plot(subparsers) -> None:
    """``piezonav plot``: learning curves of run directories."""
    pl = subparsers.add_parser("plot", help="learning curves (success, return vs steps, seed band) of training runs",
                               description="Draw success rate and episode return against env steps for one or more "
                                           "run directories (from their progress.csv) on one figure.")
    pl.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    pl.add_argument("--out", default=None, help="PNG path (default: RUN_DIR/curves.png for one run, curves.png for several)")
    pl.set_defaults(handler=cmd_plot)


def _add_evaluate(subparsers) -> None:
    """``piezonav evaluate``: a trained run's policies again (and one episode's RPM history)."""
    e = subparsers.add_parser("evaluate", help="evaluate a trained run (40 episodes per seed, seed + 9999)")
    e.add_argument("run_dir")
    e.add_argument("--episodes", type=int, default=40, help="evaluation episodes per seed (default 40)")
    e.add_argument("--json", action="store_true", help="print machine-readable JSON")
    e.add_argument("--rpm-csv", metavar="FILE.csv",
                   help="also write one evaluation episode's motor RPM history (time_s,rpm) for "
                        "`piezonav harvest mission --profile`")
    e.add_argument("--seed", type=int, help="the seed of that episode (default: the run's first)")
    e.add_argument("--episode", type=int, default=0, help="which evaluation episode (default 0)")
    e.set_defaults(handler=cmd_evaluate)


def _add_export(subparsers) -> None:
    """``piezonav export``: one seed's policy as ONNX."""
    x = subparsers.add_parser("export", help="write a trained run's policy as ONNX (for `piezonav fly` or a robot)",
                              description="The deterministic actor of one seed as an ONNX graph (input obs float32 "
                                          "[N, 17], output action), with the run's algorithm and env in its metadata.")
    x.add_argument("run_dir")
    x.add_argument("--out", required=True, metavar="policy.onnx")
    x.add_argument("--seed", type=int, help="which seed's policy (default the run's first)")
    x.set_defaults(handler=cmd_export)


def build_env(env_spec: dict, algo: str):
    """(env, params) from a recorded env spec ``{"name": ..., "params": {...}}``."""
    name = env_spec.get("name")
    if name == "nav":
        from piezonav.nav.env import env_from_settings, spec_settings
        return env_from_settings(spec_settings(env_spec), discrete=get_algorithm(algo).DISCRETE)
    from piezonav.agents.reference_envs import CartPole, Pendulum
    if name == "pendulum":
        return Pendulum(), Pendulum().default_params()
    if name == "cartpole":
        return CartPole(), CartPole().default_params()
    raise ValueError(f"env = {name!r} is invalid; allowed: {', '.join(ENV_NAMES)}")


def _env_spec(args) -> dict:
    if args.env != "nav":
        return {"name": args.env, "params": {}}
    spec = {"name": "nav", "params": {"reward_mode": args.reward_mode,
                                      "harvest_bonus": 1.0 if args.harvest_bonus else 0.0,
                                      "noise_std": args.noise, "wind_std": args.wind,
                                      "num_obstacles": args.obstacles}}
    if args.envelope:
        spec["params"]["stop_in_arena"] = 1.0
    if args.frame_table:
        if args.dynamics != "quadrotor":
            raise ValueError("--frame-table needs --dynamics quadrotor (the point mass has one speed for all motors)")
        from piezonav.files import read_json
        from piezonav.harvest.coupled.power_table import PowerTable
        from piezonav.nav.params import frame_table_overrides
        table = PowerTable.from_json(read_json(args.frame_table, "frame table"), args.frame_table)
        spec["params"] |= {k: (v.tolist() if hasattr(v, "tolist") else v)
                           for k, v in frame_table_overrides(table).items()}
    from piezonav.nav.env import STATIC_SETTINGS

    static = {"dynamics": args.dynamics, "sensors": args.sensors}
    return spec | {k: v for k, v in static.items() if v != STATIC_SETTINGS[k]}


def _fmt_s(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def _progress_printer(algo: str):
    tty = sys.stderr.isatty()

    def show(d: dict) -> None:
        frac = d["steps_done"] / max(d["total_steps"], 1)
        bar = "#" * int(24 * frac) + "-" * (24 - int(24 * frac))
        parts = [f"[{algo}] [{bar}] {d['steps_done']:,}/{d['total_steps']:,} steps"]
        if "success" in d:
            parts.append(f"success {100 * d['success']:.1f}%")
        parts.append(f"return {d.get('episode_return', float('nan')):.1f}")
        if "battery_used_pct" in d:
            parts.append(f"battery {d['battery_used_pct']:.1f}%")
        parts.append(f"ETA {_fmt_s(d['eta_s'])}")
        print(("\r" if tty else "") + " | ".join(parts), end="" if tty else "\n", file=sys.stderr, flush=True)
        if tty and d["steps_done"] >= d["total_steps"]:
            print(file=sys.stderr)

    return show


def _check_counts(args) -> None:
    for name in ("steps", "curve_every", "checkpoint_every", "episodes", "workers"):
        v = getattr(args, name, None)
        if v is not None and v < 1:
            raise ValueError(f"--{name.replace('_', '-')} = {v} is invalid; allowed: ≥ 1")


def cmd_train(args: argparse.Namespace) -> int:
    _check_counts(args)
    from piezonav.agents.runner import enable_cpu_devices
    enable_cpu_devices()                 # before JAX starts: one host device per core
    from piezonav.agents import rundir

    dynamics = args.dynamics if args.env == "nav" else "point-mass"
    # "auto" stays a request here: train_run resolves it, to the recorded precision when the run resumes
    cfg = make_config(args.algo, dict(args.overrides), preset=args.preset, dynamics=dynamics, resolve=False)
    spec = _env_spec(args)
    env, params = build_env(spec, args.algo)
    workers = default_workers() if args.workers is None else args.workers
    steps = args.steps if args.steps is not None else default_steps(args.algo, dynamics, args.preset)
    t0 = time.perf_counter()
    out = rundir.train_run(args.out, args.algo, env, params, args.seeds, steps, cfg, preset=args.preset,
                           env_spec=spec, curve_every=args.curve_every, checkpoint_every=args.checkpoint_every,
                           eval_episodes=args.episodes, progress=_progress_printer(args.algo), workers=workers)
    if out["status"] == "done":
        print(f"piezonav: {args.out} is already trained; showing its metrics", file=sys.stderr)
    else:
        print(f"piezonav: trained {args.algo} in {time.perf_counter() - t0:.1f} s -> {args.out}",
              file=sys.stderr)
    _print_metrics(out["metrics"], args.json)
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from piezonav.agents.plots import plot_runs

    out = args.out or (os.path.join(args.run_dirs[0], "curves.png") if len(args.run_dirs) == 1 else "curves.png")
    print(f"piezonav: learning curves -> {plot_runs(args.run_dirs, out)}")
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    _check_counts(args)
    from piezonav.agents.runner import enable_cpu_devices
    enable_cpu_devices()
    from piezonav.agents import rundir

    conf = rundir.read_config(args.run_dir)
    env, params = build_env(conf["env"], conf["algo"])
    metrics = rundir.evaluate_run(args.run_dir, env, params, episodes=args.episodes)
    if args.rpm_csv:
        metrics["rpm_csv"] = _write_episode_rpm(args, conf)
    _print_metrics(metrics, args.json)
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from piezonav.agents import rundir
    from piezonav.agents.policy import export_onnx, load_policy

    conf = rundir.read_config(args.run_dir)
    seed = rundir.run_seed(conf, args.seed)
    if not args.out.endswith(".onnx"):
        raise ValueError(f"--out = {args.out!r} is invalid; allowed: a path ending in .onnx")
    policy = load_policy(rundir.policy_path(args.run_dir, seed))
    export_onnx(policy, args.out, {"algo": conf["algo"], "env": conf["env"], "seed": seed, "run": args.run_dir})
    print(f"piezonav: {conf['algo']} policy of seed {seed} -> {args.out}")
    return 0


def _write_episode_rpm(args, conf: dict) -> dict:
    """Fly one evaluation episode again and write its per-step motor RPM (the point mass's thrust → RPM map;
    the quadrotor's four motors as ``rpm_1`` … ``rpm_4``)."""
    import numpy as np

    from piezonav.agents import rundir
    from piezonav.experiments.trajectories import record_episode
    from piezonav.files import atomic_write_text
    from piezonav.nav.env import spec_settings

    if conf["env"].get("name") != "nav":
        raise ValueError(f"--rpm-csv needs a navigation run (env nav), this one is {conf['env'].get('name')!r}")
    seed = rundir.run_seed(conf, args.seed)
    if not 0 <= args.episode < args.episodes:
        raise ValueError(f"--episode must be in 0 … {args.episodes - 1}, got {args.episode}")
    settings = spec_settings(conf["env"])
    ep = record_episode(rundir.policy_path(args.run_dir, seed), settings, seed, args.episode)
    rpm = np.asarray(ep["rpm"]).reshape(len(ep["rpm"]), -1)        # one column, or one per motor (quadrotor)
    head = "rpm" if rpm.shape[1] == 1 else ",".join(f"rpm_{i + 1}" for i in range(rpm.shape[1]))
    lines = [f"# piezonav nav episode: run {args.run_dir}, seed {seed}, episode {args.episode}, "
             f"{'success' if ep['success'] else 'no success'}", f"time_s,{head}"]
    lines += [f"{i * ep['dt_s']:.4f}," + ",".join(f"{float(x):.2f}" for x in r) for i, r in enumerate(rpm)]
    atomic_write_text(args.rpm_csv, "\n".join(lines) + "\n")
    return {"path": args.rpm_csv, "seed": seed, "episode": args.episode, "steps": len(ep["rpm"]),
            "success": ep["success"]}


_COLUMNS = (("success", "success_%", 100.0), ("battery_used_pct", "battery_used_%", 1.0),
            ("episode_return", "return", 1.0), ("steps", "steps", 1.0),
            ("crash", "crash_%", 100.0), ("harvested_energy_j", "harvest_mJ", 1e3))


def _print_metrics(metrics: dict, as_json: bool) -> None:
    if as_json:
        print_json(metrics)
        return
    cols = [c for c in _COLUMNS if c[0] in metrics["mean"]]
    rows = [[r["seed"], *[r[k] * s for k, _, s in cols]] for r in metrics["per_seed"]]
    rows.append(["mean", *[metrics["mean"][k] * s for k, _, s in cols]])
    rows.append(["std (ddof 1)", *[metrics["std"][k] * s for k, _, s in cols]])
    print(f"{metrics['algo']}: {metrics['episodes_per_seed']} deterministic episodes per seed "
          f"(env seeds + {metrics['eval_seed_offset']}), after {metrics['steps']:,} steps")
    print(format_table(["seed", *[h for _, h, _ in cols]], rows, floatfmt=".2f"))
