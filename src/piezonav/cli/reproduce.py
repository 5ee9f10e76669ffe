"""``piezonav reproduce``: the paper's whole experiment matrix, its statistics, figures and report."""

from __future__ import annotations

import argparse
import json
import sys
import time


def cmd_reproduce(args: argparse.Namespace) -> int:
    from piezonav.agents.runner import enable_cpu_devices

    enable_cpu_devices()  # before JAX starts: one host device per core
    from piezonav.cli.agents import _progress_printer
    from piezonav.experiments.report import write_report
    from piezonav.experiments.runner import reproduce

    scale = "quick" if args.quick else "full"
    t0 = time.perf_counter()
    timings = reproduce(args.out, scale=scale, executor=args.executor, address=args.address,
                        log=lambda m: print(m, file=sys.stderr), progress_factory=_progress_printer)
    t1 = time.perf_counter()
    path = write_report(args.out, timings)
    summary = {"report": str(path), "html": str(path.with_suffix(".html")), "scale": scale,
               "train_s": t1 - t0, "report_s": time.perf_counter() - t1, "batches": timings}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"{scale} reproduction: trained in {t1 - t0:.0f} s, report in {summary['report_s']:.0f} s -> {path}")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from piezonav.experiments.report import write_report

    path = write_report(args.results)
    print(f"report written to {path}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="run the paper's experiment matrix and write the report")
    p.add_argument("--out", default="results", help="results directory (default results/); rerun to resume")
    p.add_argument("--quick", action="store_true", help="reduced matrix (fewer seeds and steps, same code paths)")
    p.add_argument("--executor", default="local", help="local (default, in-process) | ray")
    p.add_argument("--address", default=None, help="Ray cluster address (with --executor ray; default: start locally)")
    p.add_argument("--json", action="store_true", help="print a machine-readable summary")
    p.set_defaults(handler=cmd_reproduce)

    p = sub.add_parser("report", help="(re)write the reproduction report of a results directory")
    p.add_argument("results", help="a results directory written by `piezonav reproduce`")
    p.set_defaults(handler=cmd_report)
