"""What ``matmul_dtype = "auto"`` picks on each instruction set this CPU can run, and what each precision costs.

    python benchmarks/agents/bench_dtype_auto.py [--isas native,AVX2,AVX] [--steps 200] [--repeats N] [--load K]
                                                 [--json out.json [--label NAME]]

For each instruction-set level (``native``: whatever XLA finds; else XLA held to it with
``XLA_FLAGS=--xla_cpu_max_isa=LEVEL``), in a fresh process pinned to one core with one XLA host device (what a
training worker has):

* the micro-benchmark ``auto`` runs on first use (``piezonav.agents.precision.time_update_products``: value and
  gradient of a critic-shaped MLP in float32, bfloat16 and bfloat16_all) and the precisions it picks for SAC
  and DQN;
* one real SAC training iteration (env step, replay, update; 3 vmapped runs, default preset) in each
  precision, µs per env step (compile excluded, best of 3),

and checks that SAC's pick is within 5 % of the fastest iteration. Levels above the CPU's own are skipped.
Learning with each precision (5 seeds × 200k) is in ``benchmarks/studies/README.md`` ("Agent settings") and
``benchmarks/peers/README.md`` ("Agents").

Whether the pick is stable: ``--repeats N`` measures the micro-benchmark N more times per level, each in a fresh
process as ``auto`` does (``precision.measure_in_fresh_process``), with the picks of the rule (``precision.choose``)
and the spread of each precision's time; ``--load K`` runs everything with K CPU-burning processes alongside
(stopped at the end). ``--label NAME`` stores the run under NAME in the ``--json`` file, beside earlier runs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

CHILD = r'''
import json, os, sys
os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
sys.path.insert(0, sys.argv[2])
os.environ["PIEZONAV_CACHE_DIR"] = sys.argv[3]            # measure afresh, do not touch the user's cache
from piezonav.xla import configure_xla_cpu
configure_xla_cpu(1)
import profile_sac
from piezonav.agents import dqn, precision, runner, sac
from piezonav.agents.networks import MATMUL_DTYPES
from piezonav.nav.env import DroneNavEnv, make_params
from piezonav.agents.registry import make_config  # noqa: E402
micro = precision.measured_times()["times_us"]
repeats = [precision.measure_in_fresh_process() for _ in range(int(sys.argv[4]))]
env, params = DroneNavEnv(), make_params()
iteration = {}
for dtype in MATMUL_DTYPES:
    cfg = make_config("sac", {"matmul_dtype": dtype})
    st, pb = profile_sac.prepared_state(cfg, env, params, 3)
    iteration[dtype] = profile_sac.seconds_per_step(profile_sac.pieces(cfg, env)["iteration"], st, pb,
                                                    int(sys.argv[1])) * 1e6
picks = lambda t: {"sac": precision.choose(t, sac.AUTO_MATMUL_DTYPES),  # noqa: E731
                    "dqn": precision.choose(t, dqn.AUTO_MATMUL_DTYPES)}
print(json.dumps({"micro_us": micro, "iteration_us": iteration,
                  "auto_sac": precision.choose(micro, sac.AUTO_MATMUL_DTYPES),
                  "auto_dqn": precision.choose(micro, dqn.AUTO_MATMUL_DTYPES),
                  "repeats": [{"micro_us": t, "auto": picks(t)} for t in repeats],
                  "rule": {"min_gain": precision.MIN_GAIN, "rounds": precision.ROUNDS, "steps": precision.STEPS},
                  "cpu": precision.cpu_description()}))
'''

ORDER = ("SSE4_2", "AVX", "AVX2", "AVX512", "AVX512_VNNI", "AVX512_BF16", "AMX")
NEEDS = {"AVX": "avx", "AVX2": "avx2", "AVX512": "avx512f", "AVX512_VNNI": "avx512_vnni",
         "AVX512_BF16": "avx512_bf16", "AMX": "amx_bf16"}


def cpu_flags() -> set[str]:
    try:
        text = open("/proc/cpuinfo").read()
    except OSError:
        return set()
    line = next((x for x in text.splitlines() if x.startswith("flags")), "")
    return set(line.split(":", 1)[-1].split())


def measure(isa: str, steps: int, cache_dir: str, repeats: int = 0) -> dict:
    env = dict(os.environ)
    flags = env.get("XLA_FLAGS", "")
    env["XLA_FLAGS"] = flags if isa == "native" else f"{flags} --xla_cpu_max_isa={isa}".strip()
    here = os.path.dirname(os.path.abspath(__file__))
    out = subprocess.run([sys.executable, "-c", CHILD, str(steps), here, os.path.join(cache_dir, isa), str(repeats)],
                         env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def print_level(isa: str, r: dict) -> None:
    it = r["iteration_us"]
    fastest = min(it, key=it.get)
    print(f"\n{isa} ({r['cpu']['model']}; flags {','.join(r['cpu']['flags'])})")
    print(f"{'precision':14s} {'micro µs':>9s} {'SAC iteration µs (3 runs)':>26s} {'vs fastest':>11s}")
    for d in it:
        print(f"{d:14s} {r['micro_us'][d]:9.0f} {it[d]:26.0f} {it[d] / it[fastest]:10.2f}×")
    print(f"auto picks: SAC {r['auto_sac']} ({r['auto_sac_vs_fastest']:.2f}× the fastest iteration), "
          f"DQN {r['auto_dqn']}")
    for i, rep in enumerate(r["repeats"]):
        times = " / ".join(f"{rep['micro_us'][d]:.0f}" for d in it)
        print(f"  repeat {i + 1}: micro µs {times}; picks SAC {rep['auto']['sac']}, DQN {rep['auto']['dqn']}")
    sys.stdout.flush()


def burners(count: int) -> list[subprocess.Popen]:
    """``count`` processes that keep one core busy each (``--load``)."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]


def save(path: str, label: str | None, rows: dict) -> None:
    from piezonav.files import atomic_write_json

    if label is None:
        atomic_write_json(path, rows)
        return
    try:
        with open(path) as f:
            old = json.load(f)
    except (OSError, ValueError):
        old = {}
    atomic_write_json(path, {**old, label: rows})


def main(argv=None) -> int:
    import tempfile

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--isas", default="native,AVX2,AVX")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=0, help="more fresh-process measurements of the micro-benchmark")
    ap.add_argument("--load", type=int, default=0, help="CPU-burning processes alongside")
    ap.add_argument("--json")
    ap.add_argument("--label", help="store this run under LABEL in the --json file, keeping its other runs")
    args = ap.parse_args(argv)
    have = cpu_flags()
    rows, ok = {}, True
    busy = burners(args.load)
    try:
        with tempfile.TemporaryDirectory() as cache:
            for isa in args.isas.split(","):
                if isa != "native" and isa in NEEDS and NEEDS[isa] not in have:
                    print(f"{isa}: not on this CPU, skipped")
                    continue
                load_before = os.getloadavg()[0]
                r = rows[isa] = measure(isa, args.steps, cache, args.repeats)
                it = r["iteration_us"]
                r["auto_sac_vs_fastest"] = it[r["auto_sac"]] / it[min(it, key=it.get)]
                r.update(load=args.load, loadavg_1min=[load_before, os.getloadavg()[0]],
                         measured=time.strftime("%Y-%m-%d %H:%M"))
                ok &= r["auto_sac_vs_fastest"] <= 1.05
                print_level(isa, r)
    finally:
        for p in busy:
            p.kill()
            p.wait()
    if args.json:
        save(args.json, args.label, rows)
    print("\nauto within 5 % of the fastest SAC iteration on every level: " + ("yes" if ok else "NO"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
