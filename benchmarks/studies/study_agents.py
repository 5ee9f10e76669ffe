"""Which SAC and DQN settings learn the navigation env: the study behind the agents' ``default`` preset.

    python benchmarks/studies/study_agents.py                         # SAC and DQN, 5 seeds × 200k each (~1 h)
    python benchmarks/studies/study_agents.py --algos dqn --steps 50000 --json out.json

Every variant trains 5 seeds × 200k steps on the default nav env (full reward, harvest bonus on,
8 obstacles) and is evaluated on 40 deterministic episodes per seed (env keys from seed + 9999). Variants
that differ only in traced settings (n-step, α tuning, reward scale, learning rate …) train in one compiled
program; those differing in static ones (matmul precision, double Q) in their own. Success is reported
per seed and as the interquartile mean with a 95 % stratified-bootstrap CI (Agarwal et al. 2021).

SAC: one-step targets with fixed α = 0.2 (the paper), one-step with automatic α (target entropy −|A|,
Haarnoja et al. 2018b), one-step with rewards ×10, n-step 3/5/10 with fixed and automatic α.
DQN: one-step (the paper), n-step 3/5/10, double DQN with one- and 5-step targets.
Then the best variant (highest IQM success; ties: higher mean, then lower battery use) is trained again
with bfloat16 matrix products (``matmul_dtype``) to check that the faster precision learns as well.

Prints a Markdown table per algorithm and writes everything to ``--json`` (default: the record beside this
script, ``results_study_agents.json``), after each batch, so an interrupted study keeps what it finished; an
existing file is resumed (variants already in it are not trained again), so give a new path to measure afresh.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from piezonav.agents.runner import enable_cpu_devices

enable_cpu_devices()    # before JAX starts (evaluation uses one host device per core)

import numpy as np  # noqa: E402

from piezonav.agents import runner  # noqa: E402
from piezonav.agents.evaluation import evaluate  # noqa: E402
from piezonav.agents.parallel import default_workers  # noqa: E402
from piezonav.agents.registry import config_to_dict, get_algorithm, make_config, static_config  # noqa: E402
from piezonav.experiments import stats  # noqa: E402
from piezonav.files import jsonable  # noqa: E402
from piezonav.nav.env import DroneNavEnv, make_params  # noqa: E402

PAPER_SEEDS = (42, 123, 456, 789, 1011)

VARIANTS = {
    "sac": [
        ("1-step, α 0.2 (paper)", {}),
        ("1-step, auto α", {"autotune_alpha": True}),
        ("1-step, α 0.2, reward ×10", {"reward_scale": 10.0}),
        ("3-step, α 0.2", {"n_step": 3}),
        ("5-step, α 0.2", {"n_step": 5}),
        ("10-step, α 0.2", {"n_step": 10}),
        ("3-step, auto α", {"n_step": 3, "autotune_alpha": True}),
        ("5-step, auto α", {"n_step": 5, "autotune_alpha": True}),
        ("10-step, auto α", {"n_step": 10, "autotune_alpha": True}),
    ],
    "dqn": [
        ("1-step (paper)", {}),
        ("3-step", {"n_step": 3}),
        ("5-step", {"n_step": 5}),
        ("10-step", {"n_step": 10}),
        ("double DQN, 1-step", {"double_q": True}),
        ("double DQN, 5-step", {"double_q": True, "n_step": 5}),
    ],
}


def train_variants(algo: str, variants: list[tuple[str, dict]], seeds: list[int], steps: int, episodes: int,
                   workers: int) -> dict:
    """Train every variant (grouped into one program per static config) and evaluate; per-variant results."""
    env, params = DroneNavEnv(discrete=algo == "dqn"), make_params()
    mod = get_algorithm(algo)
    cfgs = {name: make_config(algo, over, preset="paper") for name, over in variants}
    groups: dict = {}
    for name, cfg in cfgs.items():
        groups.setdefault(static_config(mod, cfg), []).append(name)
    out = {}
    for names in groups.values():
        run_cfgs = [cfgs[n] for n in names for _ in seeds]
        run_seeds = [s for _ in names for s in seeds]
        t0 = time.perf_counter()
        res = runner.train(algo, env, params, run_seeds, steps, run_cfgs, workers=workers)
        train_s = time.perf_counter() - t0
        ev = evaluate(algo, res.config, env, res.policy_params(), params, run_seeds, episodes=episodes)
        curves = res.curves()
        for k, name in enumerate(names):
            sl = slice(k * len(seeds), (k + 1) * len(seeds))
            succ = 100.0 * np.mean(ev["success"][sl], axis=1)
            iqm, lo, hi = stats.stratified_bootstrap_ci(succ, n_boot=2000)
            out[name] = {"overrides": dict(variants)[name], "config": config_to_dict(cfgs[name]),
                         "seeds": seeds, "success_pct": succ.tolist(), "iqm_success_pct": iqm,
                         "iqm_ci95": [lo, hi], "mean_success_pct": float(np.mean(succ)),
                         "battery_used_pct": np.mean(ev["battery_used_pct"][sl], axis=1).tolist(),
                         "return": np.mean(ev["episode_return"][sl], axis=1).tolist(),
                         "training_success_curve": {"env_steps": curves["env_steps"].tolist(),
                                                    "mean_over_seeds": np.nanmean(curves["success"][sl], axis=0).tolist()},
                         "batch_runs": len(run_seeds), "batch_train_s": train_s}
        print(f"[{algo}] trained {', '.join(names)} ({len(run_seeds)} runs) in {train_s:.0f} s", file=sys.stderr,
              flush=True)
    return out


def best_variant(results: dict) -> str:
    return max(results, key=lambda n: (round(results[n]["iqm_success_pct"], 6), round(results[n]["mean_success_pct"], 6),
                                       -float(np.mean(results[n]["battery_used_pct"]))))


def table(algo: str, results: dict) -> str:
    rows = ["| variant | success per seed (%) | IQM success % [95 % CI] | mean | battery % | batch (runs, s) |",
            "|---|---|---|---:|---:|---|"]
    for name, r in results.items():
        rows.append(f"| {name} | {' / '.join(f'{v:.1f}' for v in r['success_pct'])} | {r['iqm_success_pct']:.1f} "
                    f"[{r['iqm_ci95'][0]:.1f}, {r['iqm_ci95'][1]:.1f}] | {r['mean_success_pct']:.1f} | "
                    f"{np.mean(r['battery_used_pct']):.1f} | {r['batch_runs']}, {r['batch_train_s']:.0f} |")
    return f"### {algo.upper()}\n\n" + "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--algos", default="sac,dqn")
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--seeds", default=",".join(map(str, PAPER_SEEDS)))
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--workers", type=int, default=default_workers())
    ap.add_argument("--json", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "results_study_agents.json"))
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    report = {"steps": args.steps, "seeds": seeds, "episodes": args.episodes, "cpu_count": os.cpu_count(),
              "load_avg_start": os.getloadavg(), "algos": {}}
    if os.path.exists(args.json):
        with open(args.json) as f:
            report = json.load(f)
    for algo in args.algos.split(","):
        done = report["algos"].setdefault(algo, {})
        todo = [(n, o) for n, o in VARIANTS[algo] if n not in done]
        if todo:
            done.update(train_variants(algo, todo, seeds, args.steps, args.episodes, args.workers))
            _save(args.json, report)
        best = best_variant({n: done[n] for n, _ in VARIANTS[algo]})
        check = f"{best}, bfloat16"
        if check not in done:
            over = {**dict(VARIANTS[algo])[best], "matmul_dtype": "bfloat16"}
            done.update(train_variants(algo, [(check, over)], seeds, args.steps, args.episodes, args.workers))
            _save(args.json, report)
        report.setdefault("best", {})[algo] = best
        print(table(algo, done) + f"\n\nbest ({args.steps:,} steps): {best}\n", flush=True)
    report["load_avg_end"] = os.getloadavg()
    _save(args.json, report)
    return 0


def _save(path: str, report: dict) -> None:
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump(jsonable(report), f, indent=2)
    os.replace(tmp, path)


if __name__ == "__main__":
    sys.exit(main())
