"""Wall time of the reproduction report (``write_report``, the report stage of ``piezonav reproduce``), cold and warm,
with a breakdown per section.

    python benchmarks/report/bench_report.py [--out DIR] [--cache-dir DIR] [--warm N] [--sobol-n N] [--json PATH]

Writes a quick-scale results directory of synthetic finished runs into ``--out`` (every cell of
``experiment_matrix("quick")``, evaluations, curves, the paper's-budget snapshots, A*+PID, and untrained SAC and
DQN policies so that Figure 3's trajectories are flown as in a real run; no training), then times the report in a
fresh interpreter each time (as ``reproduce`` does, after importing the report module):

* ``cold``: an empty user cache (``$PIEZONAV_CACHE_DIR`` = ``--cache-dir``, default a new temporary folder): Section 2
  is computed and stored — the first report of an installation, and what every report cost before the cache;
* ``warm`` × N: the same cache, Section 2 read back — every later report of that installation.

Per run: total seconds and those of each part (loading the results, the summaries, Figures 1–5, Section 2 with its
FE studies and circuits, its figures and its cache read/write, the Markdown, the HTML) — module functions of the
report wrapped with a timer; ``other`` is the rest of ``write_report``. Also checks that the warm report's
``report.md`` and ``report.html`` are byte-identical to the cold one's.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: (module, function, label) of the parts timed; nested parts (Section 2's) are indented in the table.
PARTS = (("piezonav.experiments.reproduction_report", "load_results", "load results"),
         ("piezonav.experiments.reproduction_report", "summaries", "summaries"),
         ("piezonav.experiments.reproduction_report", "draw_figures", "Figures 1–5"),
         ("piezonav.experiments.reproduction_report", "harvest_section", "Section 2"),
         ("piezonav.experiments.report_harvest", "compute", "  FE studies + circuits"),
         ("piezonav.experiments.report_harvest", "draw_figures", "  its figures"),
         ("piezonav.experiments.report_harvest", "read_entry", "  cache read"),
         ("piezonav.experiments.report_harvest", "write_entry", "  cache write"),
         ("piezonav.experiments.reproduction_report", "render", "Markdown"),
         ("piezonav.experiments.reproduction_report", "markdown_to_html", "HTML"))


def _evaluation(rng, p: float, n: int) -> dict:
    """A synthetic ``eval.json``: ``n`` episodes succeeding with probability ``p``."""
    succ = (rng.random(n) < p).astype(float)
    return {"success": succ.tolist(), "battery_used_pct": (30 + 10 * rng.random(n)).tolist(),
            "episode_return": (100 * succ).tolist(), "harvested_energy_j": (1e-3 * rng.random(n)).tolist(),
            "climb_fraction": rng.random(n).tolist(), "crash": (1 - succ).tolist(), "steps": [100.0] * n}


def _policy(path: Path, algo: str, cell: dict) -> None:
    """An untrained policy of ``cell``'s algorithm and env at ``path`` (what Figure 3's trajectories load)."""
    import jax

    from piezonav.agents import runner
    from piezonav.agents.policy import EnvSpec, Policy, save_policy
    from piezonav.agents.registry import get_algorithm, make_config
    from piezonav.nav.env import env_from_settings

    cfg = make_config(algo, {**cell["config"], "matmul_dtype": "float32"})     # no `auto` measurement here
    env, params = env_from_settings(cell["env"], discrete=algo == "dqn")
    state = runner.init_run(algo, cfg, env, jax.random.PRNGKey(0), params)
    save_policy(str(path), Policy(algo, cfg, EnvSpec.of(env), jax.device_get(get_algorithm(algo).policy_params(state))))


def write_results(out: Path) -> None:
    """A quick-scale results directory of synthetic finished runs (see the module docstring)."""
    import numpy as np

    from piezonav.experiments.execution import manifest_for, prepare_results_dir
    from piezonav.experiments.matrix import SCALE, experiment_matrix, plan_batches

    cells = experiment_matrix("quick")
    manifest = manifest_for("quick", cells, plan_batches(cells))
    prepare_results_dir(out, manifest)
    rng, n = np.random.default_rng(0), SCALE["quick"].eval_episodes
    level = {"sac": 0.8, "ppo": 0.6, "dqn": 0.4}
    for name, cell in manifest["cells"].items():
        for key, seed in zip(cell["runs"], cell["seeds"], strict=True):
            d = out / "runs" / key
            if (d / "eval.json").exists():
                continue
            d.mkdir(parents=True, exist_ok=True)
            p = level[cell["algo"]]
            run = {"algo": cell["algo"], "agent": cell["config"], "env": cell["env"], "steps": cell["steps"], "seed": seed}
            (d / "run.json").write_text(json.dumps(run))
            (d / f"eval_at_{manifest['paper_budget_steps']}.json").write_text(json.dumps(_evaluation(rng, p / 2, n)))
            (d / "curves.json").write_text(json.dumps({
                "env_steps": np.linspace(1000, cell["steps"], 10).tolist(), "success": np.linspace(0, p, 10).tolist(),
                "episode_return": np.linspace(-50, 100, 10).tolist(), "battery_used_pct": [40.0] * 10}))
            if name in ("main/sac", "main/dqn"):
                _policy(d / "policy.npz", cell["algo"], cell)
            (d / "eval.json").write_text(json.dumps(_evaluation(rng, p, n)))
    (out / "astar").mkdir(exist_ok=True)
    for seed in manifest["cells"]["main/sac"]["seeds"]:
        (out / "astar" / f"{seed}.json").write_text(json.dumps(_evaluation(rng, 1.0, n)))


def child(out: str, sobol_n: int) -> dict:
    """One report of ``out`` in this interpreter, its parts timed (seconds by label, ``total``)."""
    import importlib

    from piezonav.experiments import reproduction_report

    times: dict[str, float] = {}

    def timed(fn, label):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                times[label] = times.get(label, 0.0) + time.perf_counter() - t0
        return wrapper

    for mod, name, label in PARTS:
        m = importlib.import_module(mod)
        setattr(m, name, timed(getattr(m, name), label))
    t0 = time.perf_counter()
    reproduction_report.write_report(out, sobol_n=sobol_n)
    total = time.perf_counter() - t0
    top = sum(v for k, v in times.items() if not k.startswith(" "))
    return {"total": total, **times, "other": total - top}


def run_child(out: Path, cache_dir: Path, sobol_n: int) -> dict:
    env = {**os.environ, "PIEZONAV_CACHE_DIR": str(cache_dir), "PIEZONAV_REPORT_CACHE": "1"}
    res = subprocess.run([sys.executable, __file__, "--child", str(out), "--sobol-n", str(sobol_n)], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=None, help="results directory to write and report (default: a temporary one)")
    ap.add_argument("--cache-dir", default=None, help="user cache for the runs (default: a new, empty temporary one)")
    ap.add_argument("--warm", type=int, default=2, help="warm reports after the cold one (default 2)")
    ap.add_argument("--sobol-n", type=int, default=128, help="Sobol base samples of Section 2 (the report's 128)")
    ap.add_argument("--json", default=None, help="also write the timings there")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.child, args.sobol_n)))
        return
    tmp = Path(tempfile.mkdtemp(prefix="bench_report_"))
    out, cache = Path(args.out or tmp / "results"), Path(args.cache_dir or tmp / "cache")
    write_results(out)
    load, runs = os.getloadavg(), []
    for i in range(1 + args.warm):
        t = run_child(out, cache, args.sobol_n)
        runs.append({"run": f"{'cold' if '  FE studies + circuits' in t else 'warm'} {i + 1}", **t})   # computed or read
        text = ((out / "report.md").read_bytes(), (out / "report.html").read_bytes())
        if i == 0:
            cold_text = text
        elif text != cold_text:
            raise SystemExit(f"{runs[-1]['run']}: report.md / report.html differ from the first report's")
    labels = ["total", *(label for _, _, label in PARTS), "other"]
    print("| part | " + " | ".join(r["run"] for r in runs) + " |")
    print("|---|" + "---:|" * len(runs))
    for label in labels:
        print(f"| {label} | " + " | ".join(f"{r[label]:.1f}" if label in r else "—" for r in runs) + " |")
    print("every report's report.md and report.html byte-identical to the first one's: yes")
    if args.json:
        from piezonav.agents.precision import cpu_description

        meta = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "cpu": cpu_description(),
                "cores": os.cpu_count(), "load_avg_before": load, "load_avg_after": os.getloadavg(), "sobol_n": args.sobol_n}
        Path(args.json).write_text(json.dumps({"meta": meta, "runs": runs}, indent=1))


if __name__ == "__main__":
    main()
