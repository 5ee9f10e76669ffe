"""Mutation testing of the physics core with mutmut: how many deliberate bugs the tests catch, per file.

    python benchmarks/quality/mutation.py [--only fe,closed_form,piezo,section,circuits,quadrotor] [--max-children 2]
                                          [--json out.json]

mutmut (``pip install mutmut``; its configuration is ``[tool.mutmut]`` in ``pyproject.toml``: the physics
modules and the tests that cover them) rewrites one operator, constant or argument at a time and runs the
tests that call the mutated function; a mutant is *killed* when a test fails. Its workers start from a
forkserver that has only imported (forking a process with JAX running deadlocks) and each mutant runs in a
fresh process, so no jit cache hides a mutant. ``circuits`` is limited to the three textbook optima
(``ac_optimum``, ``rectified_power_w``, ``rectified_optimum``: the rest of that module is the time-domain
circuit, whose tests take minutes per mutant) and ``quadrotor`` to its dynamics and controller
(:data:`QUAD_DYNAMICS`). mutmut writes ``mutants/`` (git-ignored) in the project root.
Prints one row per file (killed, survived, timed out, other) and the survivors by name; ``mutmut show NAME``
prints a survivor's diff.
"""

from __future__ import annotations

import argparse
import collections
import fnmatch
import subprocess
import sys
from pathlib import Path

from piezonav.files import atomic_write_json

ROOT = Path(__file__).resolve().parents[2]
#: the quadrotor's dynamics and controller (its parameter sets and checks are tested against their sources
#: and bounds directly, and each of their mutants costs a jit compile of every quadrotor test)
QUAD_DYNAMICS = ("hover_omega", "rotation", "mixer", "motor_commands", "_vee", "desired_force", "desired_attitude",
                 "controller", "physics_step", "electrical_power_w", "agent_step")
OPTIMA = ("ac_optimum", "rectified_power_w", "rectified_optimum")
MODULES = {
    "fe": ["piezonav.harvest.structure.arm_mesh.*", "piezonav.harvest.structure.beam_elements.*",
           "piezonav.harvest.structure.stations.*"],
    "closed_form": ["piezonav.harvest.structure.closed_form.*"],
    "piezo": ["piezonav.harvest.coupled.piezo.*"],
    "section": ["piezonav.harvest.structure.section.*"],
    "circuits": [f"piezonav.harvest.circuits.optima.x_{f}__*" for f in OPTIMA],
    "quadrotor": [f"piezonav.nav.quadrotor.x_{f}__*" for f in QUAD_DYNAMICS],
}


def tally(results: str, modules: list[str]) -> dict[str, dict]:
    """Per module (short name): counts by status and the survivors' names, from ``mutmut results --all true``
    (lines ``NAME: STATUS``; a mutant belongs to the module whose :data:`MODULES` pattern its name matches)."""
    rows = {m: {"counts": collections.Counter(), "survived": []} for m in modules}
    for line in results.splitlines():
        name, sep, status = line.strip().rpartition(": ")
        module = next((m for m in modules if any(fnmatch.fnmatch(name, p) for p in MODULES[m])), None) if sep else None
        if module is None:
            continue
        rows[module]["counts"][status] += 1
        if status == "survived":
            rows[module]["survived"].append(name)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", default=",".join(MODULES), help="comma-separated modules (default: all six)")
    ap.add_argument("--max-children", type=int, default=2)
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    modules = [m.strip() for m in args.only.split(",") if m.strip()]
    unknown = set(modules) - set(MODULES)
    if unknown:
        print(f"--only: unknown module(s) {sorted(unknown)}; allowed: {', '.join(MODULES)}", file=sys.stderr)
        return 2
    patterns = [p for m in modules for p in MODULES[m]]
    run = subprocess.run(["mutmut", "run", "--max-children", str(args.max_children), *patterns], cwd=ROOT)
    if run.returncode != 0:
        print(f"mutmut run failed (exit {run.returncode})", file=sys.stderr)
        return 1
    results = subprocess.run(["mutmut", "results", "--all", "true"], cwd=ROOT, capture_output=True, text=True).stdout
    rows = tally(results, modules)
    print("\n| file | mutants | killed | survived | timed out | other | kill rate |\n|---|---:|---:|---:|---:|---:|---:|")
    for m in modules:
        c = rows[m]["counts"]
        total = sum(c.values())
        other = total - c["killed"] - c["survived"] - c["timeout"]
        rate = 100 * c["killed"] / total if total else float("nan")
        print(f"| {m}.py | {total} | {c['killed']} | {c['survived']} | {c['timeout']} | {other} | {rate:.1f} % |")
    for m in modules:
        for name in rows[m]["survived"]:
            print(f"survived: {name}")
    if args.json:
        atomic_write_json(args.json, {m: {"counts": dict(r["counts"]), "survived": r["survived"]} for m, r in rows.items()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
