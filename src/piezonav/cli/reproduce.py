"""``piezonav reproduce`` and ``piezonav report``: the paper's whole experiment matrix, its statistics, figures, report."""

from __future__ import annotations

import argparse
import sys
import time

from piezonav.cli.output import print_json

#: ``--no-cache`` of both commands.
NO_CACHE_HELP = ("compute the report's Section 2 afresh, neither reading nor writing its user cache (default: reused "
                 "across reports of this installation; also $PIEZONAV_REPORT_CACHE=0)")


def cmd_reproduce(args: argparse.Namespace) -> int:
    from piezonav.agents.runner import enable_cpu_devices

    enable_cpu_devices()  # before JAX starts: evaluation uses one host device per core
    from piezonav.cli.agents import _progress_printer
    from piezonav.experiments.execution import load_results, reproduce
    from piezonav.experiments.reproduction_report import best_agent, cell_table, summaries, write_report

    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers = {args.workers} is invalid; allowed: ≥ 1")
    scale = "quick" if args.quick else "full"
    t0 = time.perf_counter()
    timings = reproduce(args.out, scale=scale, executor=args.executor, address=args.address,
                        log=lambda m: print(m, file=sys.stderr), progress_factory=_progress_printer,
                        agent_preset=args.agent_preset, workers=args.workers, dynamics=args.dynamics,
                        sensors=args.sensors)
    t1 = time.perf_counter()
    path = write_report(args.out, timings, cache=False if args.no_cache else None)
    summary = {"report": str(path), "html": str(path.with_suffix(".html")), "scale": scale,
               "agent_preset": args.agent_preset, "dynamics": args.dynamics, "sensors": args.sensors,
               "train_s": t1 - t0,
               "report_s": time.perf_counter() - t1,
               "batches": timings}
    results = load_results(args.out)
    summary |= {"cells": cell_table(results), "best_agent": best_agent(summaries(results))}
    if args.json:
        print_json(summary)
    else:
        print(f"{scale} reproduction: trained in {t1 - t0:.0f} s, report in {summary['report_s']:.0f} s -> {path}")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from piezonav.experiments.reproduction_report import write_report

    path = write_report(args.results, cache=False if args.no_cache else None)
    print(f"report written to {path}")
    return 0


def register(sub) -> None:
    p = sub.add_parser(
        "reproduce", help="run the paper's experiment matrix and write the report",
        description="Train and evaluate every cell of the paper's Sections 4–5 (resumable: rerun to continue), then "
                    "write report.md and report.html. --json prints: report, html, scale, agent_preset, dynamics, "
                    "sensors, train_s, report_s, batches (per batch: status, seconds, …) and cells (per cell: algo, "
                    "steps, per_seed "
                    "[{seed, episodes, success, battery_used_pct, episode_return}], mean {…}, std {…} (sample std "
                    "across seeds), mean_at_paper_budget {…}; success is a rate 0–1, battery in %; best_agent (best: the "
                    "main agent significantly above the others by Student's t with Bonferroni, or null; top, runner_up, "
                    "means in %, test: the closest pair's t-test); with --dynamics "
                    "quadrotor also "
                    "the quadrotor-… cells and astar_quadrotor).")
    p.add_argument("--out", default="results", help="results directory (default results/); rerun to resume")
    p.add_argument("--quick", action="store_true",
                   help="reduced matrix (fewer seeds, steps and conditions; same code paths, every table and figure)")
    p.add_argument("--agent-preset", default="default", choices=("default", "paper"),
                   help="agents' settings: default (measured best on this env) or paper (Table 9)")
    p.add_argument("--dynamics", default="point-mass", choices=("point-mass", "quadrotor"),
                   help="point-mass (default, the paper's matrix) or quadrotor: the same matrix plus its main comparison, "
                        "ablation and Table 10 on the quadrotor, side by side in the report, and SAC on the "
                        "quadrotor with and without domain randomisation and gusts")
    p.add_argument("--sensors", default="paper", choices=("paper", "body"),
                   help="paper (default: the paper's sensor layout only) or body: also the main comparison on the "
                        "body-fixed sensor ring a real frame carries, on each vehicle, beside the paper layout's in "
                        "the report")
    p.add_argument("--executor", default="local", help="local (default, in-process) | ray")
    p.add_argument("--address", default=None, help="Ray cluster address (with --executor ray; default: start locally)")
    p.add_argument("--workers", type=int, default=None, help="training processes per batch (default: one per core)")
    p.add_argument("--json", action="store_true", help="print a machine-readable summary (keys above)")
    p.add_argument("--no-cache", action="store_true", help=NO_CACHE_HELP)
    p.set_defaults(handler=cmd_reproduce)

    p = sub.add_parser("report", help="(re)write the reproduction report of a results directory")
    p.add_argument("results", help="a results directory written by `piezonav reproduce`")
    p.add_argument("--no-cache", action="store_true", help=NO_CACHE_HELP)
    p.set_defaults(handler=cmd_report)
