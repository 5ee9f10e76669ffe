"""Run directories: config, checkpoint, curves, policies and metrics of one multi-seed training run.

Layout (every file written atomically, temp file + rename)::

    runs/NAME/
      config.json        format tag, algo, agent config, env spec, seeds, steps, curve/checkpoint intervals
      checkpoint.npz     full batched training state after the last finished chunk (resume point)
      curves.json        per-seed learning curves: steps, episode_return, success, battery_used_pct, …
      policies/seed_S.npz  the trained actor of seed S (:func:`piezonav.agents.policy.load_policy`)
      metrics.json       evaluation: per-seed and across-seed statistics (40 episodes, seed + 9999)

Running the same training again resumes from ``checkpoint.npz`` and skips a finished run; a directory
that is not a run (no or foreign ``config.json``), or whose config differs from the request, is
refused with a ``ValueError`` that says what is wrong.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from typing import Any

import jax
import numpy as np

from piezonav.agents import runner
from piezonav.agents.common import jsonable
from piezonav.agents.policy import EnvSpec, Policy, save_policy

RUN_FORMAT = "piezonav-agents-run/1"
CONFIG, CHECKPOINT, CURVES, METRICS, POLICIES = (
    "config.json", "checkpoint.npz", "curves.json", "metrics.json", "policies")


def run_config(algo: str, cfg, env_spec: dict, seeds: Sequence[int], total_steps: int, curve_every: int,
               checkpoint_every: int) -> dict:
    return {"format": RUN_FORMAT, "algo": algo, "agent_config": runner.config_to_dict(cfg),
            "env": env_spec, "seeds": [int(s) for s in seeds], "total_steps": int(total_steps),
            "curve_every": int(curve_every), "checkpoint_every": int(checkpoint_every)}


def read_config(run_dir: str) -> dict:
    """The run's config.json; ValueError if ``run_dir`` is not a piezonav agents run."""
    path = os.path.join(run_dir, CONFIG)
    if not os.path.isdir(run_dir):
        raise ValueError(f"{run_dir}: no such run directory")
    if not os.path.exists(path):
        raise ValueError(f"{run_dir}: not a piezonav run directory (no {CONFIG})")
    try:
        with open(path) as f:
            conf = json.load(f)
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: unreadable run config ({exc})") from exc
    if not isinstance(conf, dict) or conf.get("format") != RUN_FORMAT:
        raise ValueError(f"{path}: not a piezonav agents run config (format "
                         f"{conf.get('format') if isinstance(conf, dict) else None!r}, expected {RUN_FORMAT!r})")
    return conf


def _prepare(run_dir: str, conf: dict) -> None:
    if os.path.isdir(run_dir) and os.listdir(run_dir):
        old = read_config(run_dir)
        diff = [k for k in conf if old.get(k) != jsonable(conf[k])]
        if diff:
            k = diff[0]
            raise ValueError(f"{run_dir}: holds a different run ({k}: {old.get(k)!r} there, "
                             f"{jsonable(conf[k])!r} requested); use another --out")
        return
    os.makedirs(run_dir, exist_ok=True)
    runner.atomic_write_json(os.path.join(run_dir, CONFIG), conf)


def write_curves(run_dir: str, result: runner.TrainResult) -> None:
    c = result.curves()
    runner.atomic_write_json(os.path.join(run_dir, CURVES), {
        "seeds": result.seeds, "steps": c.pop("steps"),
        "episodes": c.pop("episodes"), **{k: v for k, v in c.items()}})


def train_run(run_dir: str, algo: str, env, env_params, seeds: Sequence[int], total_steps: int, config=None,
              *, env_spec: dict | None = None, curve_every: int = 5_000, checkpoint_every: int = 20_000,
              eval_episodes: int = 40, seed_offset: int = 9_999, progress: Callable | None = None,
              max_chunks: int | None = None) -> dict:
    """Train (or resume, or skip if done) into ``run_dir``; returns ``{"status", "steps_done", "metrics"}``.

    ``env_spec`` is recorded in config.json so that the env can be rebuilt (CLI: name + params).
    """
    cfg = config if config is not None else runner.make_config(algo)
    conf = run_config(algo, cfg, env_spec or {}, seeds, total_steps, curve_every, checkpoint_every)
    _prepare(run_dir, conf)
    metrics_path = os.path.join(run_dir, METRICS)
    if os.path.exists(metrics_path):
        with open(metrics_path) as f:
            return {"status": "done", "metrics": json.load(f)}
    result = runner.train(algo, env, env_params, seeds, total_steps, cfg, curve_every=curve_every,
                          checkpoint_every=checkpoint_every,
                          checkpoint_path=os.path.join(run_dir, CHECKPOINT), progress=progress,
                          max_chunks=max_chunks, on_chunk=lambda r: write_curves(run_dir, r))
    if not result.finished:
        return {"status": "partial", "steps_done": result.steps_done}
    write_curves(run_dir, result)
    save_policies(run_dir, result, env)
    metrics = evaluate_result(result, env, env_params, episodes=eval_episodes, seed_offset=seed_offset)
    runner.atomic_write_json(metrics_path, metrics)
    return {"status": "trained", "steps_done": result.steps_done, "metrics": metrics}


def save_policies(run_dir: str, result: runner.TrainResult, env) -> None:
    os.makedirs(os.path.join(run_dir, POLICIES), exist_ok=True)
    pp = result.policy_params()
    for i, s in enumerate(result.seeds):
        params = jax.tree.map(lambda x, i=i: np.asarray(x[i]), pp)
        save_policy(policy_path(run_dir, s), Policy(result.algo, result.config, EnvSpec.of(env), params))


def policy_path(run_dir: str, seed: int) -> str:
    return os.path.join(run_dir, POLICIES, f"seed_{int(seed)}.npz")


def evaluate_result(result: runner.TrainResult, env, env_params, *, episodes: int = 40,
                    seed_offset: int = 9_999) -> dict:
    stats = runner.evaluate(result.algo, result.config, env, result.policy_params(), env_params,
                            result.seeds, episodes=episodes, seed_offset=seed_offset)
    summary = runner.summarize_evaluation(stats, result.seeds)
    return {"algo": result.algo, "steps": result.steps_done, "episodes_per_seed": episodes,
            "eval_seed_offset": seed_offset, **summary}


def load_result(run_dir: str, env, env_params) -> runner.TrainResult:
    """The finished training state of a run (ValueError if incomplete or not a run)."""
    conf = read_config(run_dir)
    ckpt = os.path.join(run_dir, CHECKPOINT)
    if not os.path.exists(ckpt):
        raise ValueError(f"{run_dir}: no checkpoint yet; run `piezonav train` with --out {run_dir} to start it")
    cfg = runner.make_config(conf["algo"], conf["agent_config"])
    algo_mod = runner.get_algorithm(conf["algo"])
    sched = runner.make_schedule(algo_mod, cfg, conf["total_steps"], conf["curve_every"],
                                 conf["checkpoint_every"])
    params_b = runner.broadcast_env_params(env_params, len(conf["seeds"]))
    template = jax.eval_shape(lambda p: runner.init_state(conf["algo"], cfg, env, p, conf["seeds"]), params_b)
    state, curves, meta = runner.load_checkpoint(ckpt, template)
    res = runner.TrainResult(conf["algo"], cfg, conf["seeds"], state, int(meta["windows_done"]), sched, curves)
    if not res.finished:
        raise ValueError(f"{run_dir}: training incomplete ({res.steps_done:,}/{sched.total_steps:,} steps); "
                         f"run the same `piezonav train` command again to resume")
    return res


def evaluate_run(run_dir: str, env, env_params, *, episodes: int = 40, seed_offset: int = 9_999) -> dict:
    """Re-evaluate a finished run's policies and (re)write metrics.json."""
    res = load_result(run_dir, env, env_params)
    metrics = evaluate_result(res, env, env_params, episodes=episodes, seed_offset=seed_offset)
    runner.atomic_write_json(os.path.join(run_dir, METRICS), metrics)
    return metrics


def read_json(path: str) -> Any:
    with open(path) as f:
        return json.load(f)
