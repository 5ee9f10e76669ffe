"""How far each golden quantity moves under round-off, and under a real physics change: the study behind the
golden tolerances of ``tests/golden/_golden.py`` (``TOLERANCES``).

For each harvest golden it recomputes the fingerprint with the harvest presets' inputs perturbed by a relative
``--rel`` (default 1e-12, what another BLAS kernel, thread count or instruction set does; ``--seeds`` draws) and
with the arm's Young's modulus 1 % higher, and prints per quantity (list indices folded to ``[*]``) the largest
relative and absolute change of each. A tolerance must sit above the round-off column and below the physics one.

    python benchmarks/goldens/conditioning.py [--goldens harvest_commands harvest_report] [--seeds 3]
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
import time
from pathlib import Path

TESTS = Path(__file__).parents[2] / "tests"
sys.path[:0] = [str(TESTS), str(TESTS / "golden")]
import _golden as g  # noqa: E402

import _machines as machines  # noqa: E402
from piezonav.xla import configure_xla_cpu  # noqa: E402

RUNS = {"harvest_commands": g.harvest_commands,
        "harvest_report": lambda tmp: g.harvest_report(tmp)[0],
        "harvest_report_full": lambda tmp: g.harvest_report(tmp, frame=True, circuit=True)[0]}


def leaves(obj, path=""):
    """(path, number) for every number of a fingerprint."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from leaves(v, f"{path}/{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from leaves(v, f"{path}[{i}]")
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        yield path, float(obj)


def changes(a, b) -> dict[str, tuple[float, float]]:
    """Per folded path: (max relative change, max absolute change) of ``a`` against ``b``."""
    base = dict(leaves(b))
    out: dict[str, tuple[float, float]] = {}
    for path, x in leaves(a):
        if path not in base:
            continue
        d = abs(x - base[path])
        r = d / abs(base[path]) if base[path] else (0.0 if d == 0 else float("inf"))
        key = re.sub(r"\[\d+\]", "[*]", path)
        old = out.get(key, (0.0, 0.0))
        out[key] = (max(old[0], r), max(old[1], d))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--goldens", nargs="+", default=["harvest_commands", "harvest_report"], choices=list(RUNS))
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--rel", type=float, default=1e-12)
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("results_conditioning.json"))
    args = ap.parse_args(argv)
    configure_xla_cpu()
    result = {}
    for name in args.goldens:
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            base = RUNS[name](Path(tmp))
            noise: dict[str, tuple[float, float]] = {}
            for seed in range(args.seeds):
                with machines.harvest_inputs(machines.round_off(args.rel, seed)):
                    for k, v in changes(RUNS[name](Path(tmp)), base).items():
                        old = noise.get(k, (0.0, 0.0))
                        noise[k] = (max(old[0], v[0]), max(old[1], v[1]))
            with machines.harvest_inputs(machines.scaled("arm.material.youngs_modulus_pa", 1.01)):
                physics = changes(RUNS[name](Path(tmp)), base)
        result[name] = {k: {"round_off_rel": noise[k][0], "round_off_abs": noise[k][1],
                            "youngs_1pct_rel": physics.get(k, (None, None))[0],
                            "youngs_1pct_abs": physics.get(k, (None, None))[1]} for k in sorted(noise)}
        print(f"{name}: {len(noise)} quantities, {time.perf_counter() - t0:.0f} s")
        for k, v in result[name].items():
            print(f"  {k:90s} round-off {v['round_off_rel']:9.2e} rel {v['round_off_abs']:9.2e} abs   "
                  f"E+1 % {v['youngs_1pct_rel'] if v['youngs_1pct_rel'] is not None else float('nan'):9.2e} rel")
    args.out.write_text(json.dumps({"rel": args.rel, "seeds": args.seeds, "goldens": result}, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
