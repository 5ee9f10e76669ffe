"""Run directories: config, checkpoint, learning curves, policies and metrics of one multi-seed training run.

Layout (every file written atomically, temp file + rename)::

    runs/NAME/
      config.json          format tag, algo, preset, agent config, env spec, seeds, steps, intervals
      checkpoint.npz       full batched training state after the last finished chunk (resume point)
      curves.json          per-seed learning curves: env_steps, episode_return, success, battery_used_pct, …
      progress.csv         the same curves as one row per (seed, curve point), with the wall time
      tb/seed_S/           TensorBoard event files (with the ``tensorboard`` extra installed)
      policies/seed_S.npz  the trained actor of seed S (:func:`piezonav.agents.policy.load_policy`)
      metrics.json         evaluation: per-seed and across-seed statistics (40 episodes, seed + 9999)

``progress.csv`` columns (:data:`PROGRESS_COLUMNS`): ``seed``; ``env_steps`` (per seed, at the end of the
curve window); ``episodes`` (episodes finished in the window); ``success``, ``episode_return``,
``battery_used_pct``, ``harvested_energy_j``, ``climb_fraction`` and ``episode_length`` (means over those
episodes; empty where none finished or the env does not report it — the reference tasks report only
return, success and length); ``wall_time_s`` (training wall time since the run started, at the end of the
chunk that produced the point, resumed sessions added).

Running the same training again resumes from ``checkpoint.npz`` and skips a finished run; a directory
that is not a run (no or foreign ``config.json``), or whose config differs from the request, is refused
with a ``ValueError`` that says what is wrong.

``config.json`` holds the agent config a run trains with: ``matmul_dtype = "auto"`` resolved to this machine's
pick (:mod:`piezonav.agents.precision`) when the run starts, and to the recorded precision when it resumes, so a
checkpoint continues in the precision it was trained in even on a machine whose ``auto`` picks another.
"""

from __future__ import annotations

import csv
import io
import math
import os
import time
from collections.abc import Callable, Sequence

import jax
import numpy as np

from piezonav.agents import runner
from piezonav.agents.batch import TrainResult, broadcast_env_params, make_schedule
from piezonav.agents.checkpoint import load_checkpoint
from piezonav.agents.common import config_from_dict
from piezonav.agents.evaluation import evaluate, summarize_evaluation
from piezonav.agents.policy import EnvSpec, Policy, save_policy
from piezonav.agents.precision import resolve_config
from piezonav.agents.registry import config_to_dict, get_algorithm, make_config
from piezonav.episodes import EVAL_SEED_OFFSET
from piezonav.files import atomic_write_json, atomic_write_text, jsonable, read_json

RUN_FORMAT = "piezonav-agents-run/2"
CONFIG, CHECKPOINT, CURVES, PROGRESS, METRICS, POLICIES, TENSORBOARD = (
    "config.json", "checkpoint.npz", "curves.json", "progress.csv", "metrics.json", "policies", "tb")
CURVE_STATS = ("success", "episode_return", "battery_used_pct", "harvested_energy_j", "climb_fraction", "steps")
#: progress.csv columns; the episode statistic ``steps`` (mean episode length) is written as ``episode_length``.
PROGRESS_COLUMNS = ("seed", "env_steps", "episodes", *[("episode_length" if k == "steps" else k) for k in CURVE_STATS],
                    "wall_time_s")


def run_config(algo: str, preset: str, cfg, env_spec: dict, seeds: Sequence[int], total_steps: int,
               curve_every: int, checkpoint_every: int) -> dict:
    return {"format": RUN_FORMAT, "algo": algo, "preset": preset, "agent_config": config_to_dict(cfg),
            "env": env_spec, "seeds": [int(s) for s in seeds], "total_steps": int(total_steps),
            "curve_every": int(curve_every), "checkpoint_every": int(checkpoint_every)}


def read_config(run_dir: str) -> dict:
    """The run's config.json; ValueError if ``run_dir`` is not a piezonav agents run."""
    path = os.path.join(run_dir, CONFIG)
    if not os.path.isdir(run_dir):
        raise ValueError(f"{run_dir}: no such run directory")
    if not os.path.exists(path):
        raise ValueError(f"{run_dir}: not a piezonav run directory (no {CONFIG})")
    conf = read_json(path, "run config")
    if not isinstance(conf, dict) or conf.get("format") != RUN_FORMAT:
        raise ValueError(f"{path}: not a piezonav agents run config (format "
                         f"{conf.get('format') if isinstance(conf, dict) else None!r}, expected {RUN_FORMAT!r})")
    return conf


def _recorded_precision(run_dir: str, candidates: tuple[str, ...]) -> str | None:
    """The precision an existing run in ``run_dir`` trains with, if ``"auto"`` could have picked it (one of
    ``candidates``); None for a new run or another precision (:func:`_prepare` then names the difference)."""
    if not os.path.exists(os.path.join(run_dir, CONFIG)):
        return None
    agent = read_config(run_dir).get("agent_config")
    recorded = agent.get("matmul_dtype") if isinstance(agent, dict) else None
    return recorded if recorded in candidates else None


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
    atomic_write_json(os.path.join(run_dir, CONFIG), conf)


# ── learning curves: curves.json, progress.csv, TensorBoard ─────────────────────────────────────────

class CurveWriter:
    """Writes a run's learning curves after every chunk (curves.json, progress.csv, TensorBoard events)."""

    def __init__(self, run_dir: str):
        self.run_dir = run_dir
        self.t0 = time.perf_counter()
        self.wall_before = 0.0                      # training wall time of earlier sessions
        self.wall: dict[int, float] = {}            # env_steps → wall time, as read back from progress.csv
        path = os.path.join(run_dir, PROGRESS)
        if os.path.exists(path):
            with open(path, newline="") as f:
                for row in csv.DictReader(f):
                    self.wall[int(row["env_steps"])] = float(row["wall_time_s"])
            self.wall_before = max(self.wall.values(), default=0.0)
        self.tb_written = max(self.wall, default=0)
        self._tb = None

    def __call__(self, result: TrainResult) -> None:
        c = result.curves()
        steps = c["env_steps"]
        now = self.wall_before + time.perf_counter() - self.t0
        for s in steps:
            self.wall.setdefault(int(s), now)
        atomic_write_json(os.path.join(self.run_dir, CURVES), {
            "seeds": result.seeds, **c})
        atomic_write_text(os.path.join(self.run_dir, PROGRESS), self._csv(result.seeds, c))
        self._tensorboard(result.seeds, c)

    def close(self) -> None:
        """Close the TensorBoard writers (their event files are complete once this returns)."""
        for w in (self._tb or {}).values():
            w.close()
        self._tb = None

    def _csv(self, seeds, c) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(PROGRESS_COLUMNS)
        for i, seed in enumerate(seeds):
            for j, s in enumerate(c["env_steps"]):
                vals = [c[k][i, j] if k in c else math.nan for k in CURVE_STATS]
                w.writerow([seed, int(s), int(c["episodes"][i, j]), *["" if not np.isfinite(v) else f"{v:.6g}"
                                                                       for v in vals],
                            f"{self.wall[int(s)]:.2f}"])
        return buf.getvalue()

    def _tensorboard(self, seeds, c) -> None:
        try:
            from tensorboardX import SummaryWriter
        except ImportError:
            return
        if self._tb is None:
            self._tb = {s: SummaryWriter(os.path.join(self.run_dir, TENSORBOARD, f"seed_{s}")) for s in seeds}
        for i, seed in enumerate(seeds):
            for j, s in enumerate(c["env_steps"]):
                if s <= self.tb_written:
                    continue
                for k, column in zip(CURVE_STATS, PROGRESS_COLUMNS[3:], strict=False):
                    if k in c and np.isfinite(c[k][i, j]):
                        self._tb[seed].add_scalar(f"train/{column}", float(c[k][i, j]), int(s))
            self._tb[seed].flush()
        self.tb_written = int(c["env_steps"][-1]) if len(c["env_steps"]) else self.tb_written


# ── training, evaluation ────────────────────────────────────────────────────────────────────────────

def train_run(run_dir: str, algo: str, env, env_params, seeds: Sequence[int], total_steps: int, config=None,
              *, preset: str = "default", env_spec: dict | None = None, curve_every: int = 5_000,
              checkpoint_every: int = 20_000, eval_episodes: int = 40, seed_offset: int = EVAL_SEED_OFFSET,
              progress: Callable | None = None, max_chunks: int | None = None, workers: int = 1) -> dict:
    """Train (or resume, or skip if done) into ``run_dir``; returns ``{"status", "steps_done", "metrics"}``.

    ``config`` defaults to the preset's; ``matmul_dtype = "auto"`` in it is resolved here, to the run's
    recorded precision when it resumes (module docstring). ``env_spec`` is recorded in config.json so that the
    env can be rebuilt (CLI: name + params).
    """
    candidates = get_algorithm(algo).AUTO_MATMUL_DTYPES
    cfg = config if config is not None else make_config(algo, preset=preset, resolve=False)
    cfg = resolve_config(cfg, candidates, _recorded_precision(run_dir, candidates))
    conf = run_config(algo, preset, cfg, env_spec or {}, seeds, total_steps, curve_every, checkpoint_every)
    _prepare(run_dir, conf)
    metrics_path = os.path.join(run_dir, METRICS)
    if os.path.exists(metrics_path):
        return {"status": "done", "metrics": read_json(metrics_path, "metrics file")}
    writer = CurveWriter(run_dir)
    try:
        result = runner.train(algo, env, env_params, seeds, total_steps, cfg, curve_every=curve_every,
                              checkpoint_every=checkpoint_every,
                              checkpoint_path=os.path.join(run_dir, CHECKPOINT), progress=progress,
                              max_chunks=max_chunks, on_chunk=writer, workers=workers)
    finally:
        writer.close()
    if not result.finished:
        return {"status": "partial", "steps_done": result.steps_done}
    save_policies(run_dir, result, env)
    metrics = evaluate_result(result, env, env_params, episodes=eval_episodes, seed_offset=seed_offset)
    atomic_write_json(metrics_path, metrics)
    return {"status": "trained", "steps_done": result.steps_done, "metrics": metrics}


def save_policies(run_dir: str, result: TrainResult, env) -> None:
    os.makedirs(os.path.join(run_dir, POLICIES), exist_ok=True)
    pp = result.policy_params()
    for i, s in enumerate(result.seeds):
        params = jax.tree.map(lambda x, i=i: np.asarray(x[i]), pp)
        save_policy(policy_path(run_dir, s), Policy(result.algo, result.configs[i], EnvSpec.of(env), params))


def policy_path(run_dir: str, seed: int) -> str:
    return os.path.join(run_dir, POLICIES, f"seed_{int(seed)}.npz")


def run_seed(conf: dict, seed: int | None) -> int:
    """``seed`` if it is one of the seeds of the run whose config is ``conf`` (None: its first seed); else a
    one-line ``ValueError`` naming them."""
    seeds = list(conf["seeds"])
    if seed is None:
        return seeds[0]
    if seed not in seeds:
        raise ValueError(f"--seed = {seed} is invalid; allowed: one of the run's seeds {seeds}")
    return seed


def evaluate_result(result: TrainResult, env, env_params, *, episodes: int = 40,
                    seed_offset: int = EVAL_SEED_OFFSET) -> dict:
    stats = evaluate(result.algo, result.config, env, result.policy_params(), env_params,
                            result.seeds, episodes=episodes, seed_offset=seed_offset)
    summary = summarize_evaluation(stats, result.seeds)
    return {"algo": result.algo, "steps": result.steps_done, "episodes_per_seed": episodes,
            "eval_seed_offset": seed_offset, **summary}


def load_result(run_dir: str, env, env_params) -> TrainResult:
    """The finished training state of a run (ValueError if incomplete or not a run)."""
    conf = read_config(run_dir)
    ckpt = os.path.join(run_dir, CHECKPOINT)
    if not os.path.exists(ckpt):
        raise ValueError(f"{run_dir}: no checkpoint yet; run `piezonav train` with --out {run_dir} to start it")
    algo_mod = get_algorithm(conf["algo"])
    cfg = config_from_dict(algo_mod.Config, conf["agent_config"])
    sched = make_schedule(algo_mod, cfg, conf["total_steps"], conf["curve_every"], conf["checkpoint_every"])
    seeds = conf["seeds"]
    cfgs = [cfg] * len(seeds)
    params_b = broadcast_env_params(env_params, len(seeds))
    template = jax.eval_shape(lambda p: runner.init_state(conf["algo"], cfgs, env, p, seeds), params_b)
    state, curves, meta = load_checkpoint(ckpt, template)
    res = TrainResult(conf["algo"], cfgs, seeds, state, int(meta["windows_done"]), sched, curves)
    if not res.finished:
        raise ValueError(f"{run_dir}: training incomplete ({res.steps_done:,}/{sched.total_steps:,} steps); "
                         f"run the same `piezonav train` command again to resume")
    return res


def evaluate_run(run_dir: str, env, env_params, *, episodes: int = 40, seed_offset: int = EVAL_SEED_OFFSET) -> dict:
    """Re-evaluate a finished run's policies and (re)write metrics.json."""
    res = load_result(run_dir, env, env_params)
    metrics = evaluate_result(res, env, env_params, episodes=episodes, seed_offset=seed_offset)
    atomic_write_json(os.path.join(run_dir, METRICS), metrics)
    return metrics
