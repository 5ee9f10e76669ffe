"""Run the experiment matrix into one results directory, resumably, on a local or a Ray executor.

Layout (every file written atomically: temp file + rename)::

    results/
      manifest.json                 format tag, scale, cells (name → run keys), batches (key → run keys); at full
                                    scale, once the pilot has trained, ``stage2``: the harvest-bonus cells' plan,
                                    its cells (``NAME+``, also under cells) and batches (``KEY-stage2``)
      batches/KEY/batch.json        while it trains: algo, steps, the runs of this attempt, matmul_dtype
      batches/KEY/checkpoint.npz    the batch's full training state while it trains (deleted when done)
      runs/KEY/run.json             algo, agent config (as requested), matmul_dtype (the precision it trained
                                    with), env settings, steps, seed, batch
      runs/KEY/curves.json          learning curve of this run (env_steps, return, success, battery, …)
      runs/KEY/eval.json            per-episode evaluation (40 episodes, env keys from seed + 9999)
      runs/KEY/eval_at_50000.json   the same for the policy after the paper's 50k steps (a snapshot of the run)
      runs/KEY/policy.npz           the trained actor
      astar/SEED.json               A*+PID on the same evaluation episodes
      astar-quadrotor/SEED.json     the same through the quadrotor (``--dynamics quadrotor`` only)

Running again skips finished runs (their ``eval.json`` exists) and resumes a batch from its
checkpoint. A results directory whose manifest is missing, unreadable, of another format or of another
scale is refused with a ``ValueError``, never reused or overwritten.

Precision: the plan, and so the manifest and every key, holds the agent configs as requested, with
``matmul_dtype = "auto"`` unresolved (:mod:`piezonav.experiments.matrix`): the same ``reproduce`` command
plans the same keys on any CPU, and a results directory can move between machines. ``auto`` is resolved when a
batch starts training, by the machine that trains it (under Ray the worker, not the driver), and recorded in
its ``batch.json`` and each run's ``run.json``; a batch resumed from its checkpoint continues in the recorded
precision, whatever the machine that resumes it would pick.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from piezonav.agents.batch import make_schedule
from piezonav.agents.common import config_from_dict
from piezonav.agents.evaluation import evaluate
from piezonav.agents.parallel import default_workers
from piezonav.agents.precision import resolve_config
from piezonav.agents.registry import get_algorithm
from piezonav.experiments.matrix import SCALE, Batch, Cell, experiment_matrix, plan_batches
from piezonav.files import atomic_write_json as _write_json
from piezonav.files import read_json
from piezonav.validation import require_choice

#: The layout's version. Keeping ``"auto"`` unresolved in the keys left it as it was: a directory planned while the
#: keys hashed the resolved precision differs only in its default-preset SAC and DQN keys, so
#: :func:`prepare_results_dir` refuses to resume it (its manifest differs), while it stays readable for a report
#: (its ``run.json`` configs name the precision they trained with) and paper-preset directories keep every key.
MANIFEST_FORMAT = "piezonav-reproduce/2"
EXECUTORS = ("local", "ray")


def manifest_for(scale: str, cells: list[Cell], batches: list[Batch], agent_preset: str = "default",
                 dynamics: str = "point-mass", sensors: str = "paper") -> dict:
    """The manifest of a reproduction; ``sensors`` is recorded only when it is not the paper's (so a directory of
    the paper's matrix keeps the manifest it had before the layouts existed)."""
    s = SCALE[scale]
    return ({"sensors": sensors} if sensors != "paper" else {}) | {
        "format": MANIFEST_FORMAT,
        "scale": scale,
        "agent_preset": agent_preset,
        "dynamics": dynamics,
        "paper_budget_steps": s.paper_budget_steps,
        "reduced": list(s.reduced),
        "cells": {c.name: {"algo": c.algo, "runs": c.run_keys(), "seeds": list(c.seeds), "steps": c.steps,
                           "env": c.env, "agent": c.agent, "config": c.config_dict()} for c in cells},
        "batches": {b.key: [r.key for r in b.runs] for b in batches},
    }


def prepare_results_dir(out: Path, manifest: dict) -> None:
    """Create ``out`` with ``manifest``, or check that an existing one holds the same matrix."""
    path = out / "manifest.json"
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()):
        if not path.exists():
            raise ValueError(f"{out}: not a piezonav results directory (no manifest.json); choose an empty --out")
        try:
            with open(path) as f:
                old = json.load(f)
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: unreadable manifest ({exc}); the directory is not reused") from None
        if not isinstance(old, dict) or old.get("format") != MANIFEST_FORMAT:
            raise ValueError(f"{path}: foreign manifest (format {old.get('format') if isinstance(old, dict) else None!r}, "
                             f"expected {MANIFEST_FORMAT!r})")
        for k, absent in (("scale", None), ("agent_preset", None), ("dynamics", None), ("sensors", "paper")):
            if old.get(k, absent) != manifest.get(k, absent):
                raise ValueError(f"{out}: holds a reproduction with {k} {old.get(k, absent)!r}; requested "
                                 f"{manifest.get(k, absent)!r} (use another --out)")
        if stage1_manifest(old) != json.loads(json.dumps(manifest)):
            raise ValueError(f"{out}: its manifest differs from this version's experiment matrix; use another --out")
        return
    _write_json(path, manifest)


def stage1_manifest(manifest: dict) -> dict:
    """``manifest`` without its stage 2 (the ``stage2`` section and the cells it added,
    :mod:`piezonav.experiments.sequential`): what the matrix alone plans."""
    added = set(manifest.get("stage2", {}).get("cells", ()))
    return {k: v for k, v in manifest.items() if k != "stage2"} | (
        {"cells": {c: v for c, v in manifest["cells"].items() if c not in added}} if "cells" in manifest else {})


def run_is_done(out: Path, key: str) -> bool:
    return (out / "runs" / key / "eval.json").exists()


def _env_and_params(discrete: bool, run_env: dict):
    """The nav env and its params for a run's env settings, with discrete or continuous actions."""
    from piezonav.nav.env import env_from_settings

    return env_from_settings(run_env, discrete)


def _interrupted_attempt(out: Path, batch: Batch) -> dict | None:
    """The ``batch.json`` of an interrupted attempt at ``batch`` (its checkpoint is there), else None."""
    started = out / "batches" / batch.key
    return read_json(started / "batch.json", "batch") if (started / "checkpoint.npz").exists() else None


def _runs_to_train(out: Path, batch: Batch, attempt: dict | None) -> tuple:
    """The runs of ``batch`` to train: those of the interrupted ``attempt`` (its checkpoint holds exactly them),
    else the unfinished ones."""
    if attempt is not None:
        keys = set(attempt["runs"])
        return tuple(r for r in batch.runs if r.key in keys)
    return tuple(r for r in batch.runs if not run_is_done(out, r.key))


def _configs_to_train(mod, runs: tuple, attempt: dict | None) -> list:
    """The runs' agent configs with ``matmul_dtype = "auto"`` resolved: to the precision the interrupted
    ``attempt`` recorded (its checkpoint was trained in it), else to this machine's pick. An attempt without the
    record (started before it was kept) is resolved afresh; the checkpoint's own config check then refuses a
    precision it was not trained in."""
    recorded = attempt.get("matmul_dtype") if attempt is not None else None
    return [resolve_config(config_from_dict(mod.Config, r.agent), mod.AUTO_MATMUL_DTYPES, recorded) for r in runs]


def snapshot_eval_name(steps: int) -> str:
    return f"eval_at_{int(steps)}.json"


def run_batch(out: str | Path, batch: Batch, eval_episodes: int, curve_every: int,
              progress: Callable[[dict], None] | None = None, checkpoint_every: int = 20_000,
              snapshot_steps: tuple[int, ...] = (), workers: int | None = None) -> str:
    """Train, evaluate and write every unfinished run of ``batch`` (the finished ones are left as they are);
    returns "done" or "skipped".

    ``snapshot_steps``: also evaluate each run's policy at these step counts (``eval_at_STEPS.json``).
    """
    import jax

    from piezonav.agents import runner
    from piezonav.agents.policy import EnvSpec, Policy, save_policy

    out = Path(out)
    attempt = _interrupted_attempt(out, batch)
    todo = _runs_to_train(out, batch, attempt)
    if not todo:
        return "skipped"
    batch = dataclasses.replace(batch, runs=todo)
    mod = get_algorithm(batch.algo)
    env, _ = _env_and_params(mod.DISCRETE, {"dynamics": batch.dynamics, "sensors": batch.sensors})
    params = [_env_and_params(mod.DISCRETE, r.env)[1] for r in batch.runs]
    seeds = [r.seed for r in batch.runs]
    cfgs = _configs_to_train(mod, batch.runs, attempt)
    # a snapshot sits on a curve-window boundary: the requested step count, or the last boundary before it
    # (PPO's windows are whole 2,048-step rollouts: 49,152 for 50,000)
    window = make_schedule(mod, cfgs[0], batch.steps, curve_every, checkpoint_every).window_steps
    snap_at = {s: (s // window) * window for s in snapshot_steps if window <= s < batch.steps}
    snaps = tuple(sorted(set(snap_at.values())))
    ckpt = out / "batches" / batch.key / "checkpoint.npz"
    _write_json(ckpt.parent / "batch.json", {"algo": batch.algo, "steps": batch.steps,
                                              "runs": [r.key for r in batch.runs], "matmul_dtype": cfgs[0].matmul_dtype})
    result = runner.train(batch.algo, env, params, seeds, batch.steps, cfgs, curve_every=curve_every,
                          checkpoint_every=checkpoint_every, checkpoint_path=str(ckpt), progress=progress,
                          workers=default_workers() if workers is None else workers, snapshot_steps=snaps)
    evals = {None: evaluate(batch.algo, result.config, env, result.policy_params(), params, seeds,
                                   episodes=eval_episodes)}
    for s in snaps:
        evals[s] = evaluate(batch.algo, result.config, env, result.snapshots[s], params, seeds,
                                   episodes=eval_episodes)
        evals[s]["policy_steps"] = np.full((len(seeds),), s)
    curves = result.curves()
    policy = result.policy_params()
    for i, r in enumerate(batch.runs):
        d = out / "runs" / r.key
        _write_json(d / "run.json", {"algo": r.algo, "agent": r.agent, "matmul_dtype": cfgs[i].matmul_dtype,
                                     "env": r.env, "steps": r.steps, "seed": r.seed, "batch": batch.key})
        _write_json(d / "curves.json", {k: np.asarray(v)[i] if np.ndim(v) == 2 else v for k, v in curves.items()})
        save_policy(str(d / "policy.npz"), Policy(r.algo, cfgs[i], EnvSpec.of(env),
                                                  jax.tree.map(lambda x, i=i: np.asarray(x[i]), policy)))
        for requested, s in snap_at.items():
            _write_json(d / snapshot_eval_name(requested), {k: np.asarray(v)[i] for k, v in evals[s].items()})
        _write_json(d / "eval.json", {k: np.asarray(v)[i] for k, v in evals[None].items()})   # last: marks done
    shutil.rmtree(ckpt.parent)
    return "done"


def astar_dir(dynamics: str = "point-mass") -> str:
    return "astar" if dynamics == "point-mass" else f"astar-{dynamics}"


def run_astar(out: str | Path, seeds: tuple[int, ...], episodes: int, dynamics: str = "point-mass") -> None:
    """A*+PID on the evaluation episodes of each seed (the agents' env keys, seed + 9999)."""
    from piezonav.experiments.matrix import ENV_DEFAULTS
    from piezonav.nav.astar_pid import evaluate_seed

    out = Path(out)
    env, params = _env_and_params(False, {**ENV_DEFAULTS, "dynamics": dynamics})     # A*+PID: continuous actions
    for seed in seeds:
        path = out / astar_dir(dynamics) / f"{seed}.json"
        if path.exists():
            continue
        res = evaluate_seed(int(seed), episodes, params, env=env)
        keep = {k: v for k, v in res.items() if k not in ("trajectories",)}
        _write_json(path, keep)


def reproduce(out: str | Path, scale: str = "full", executor: str = "local", address: str | None = None,
              log: Callable[[str], None] = print, progress_factory=None, agent_preset: str = "default",
              workers: int | None = None, dynamics: str = "point-mass", sensors: str = "paper") -> dict:
    """Run every unfinished batch of the matrix at ``scale``; returns timing per batch.

    ``workers``: training processes per batch with the local executor (default one per core).
    ``dynamics="quadrotor"``: also the main, ablation and Table 10 cells on the quadrotor (and A*+PID on it).
    ``sensors="body"``: also the main comparison on the body-fixed sensor layout, on each of those vehicles.
    """
    require_choice("executor", executor, EXECUTORS)
    out = Path(out)
    cells = experiment_matrix(scale, agent_preset, dynamics, sensors)
    batches = plan_batches(cells)
    prepare_results_dir(out, manifest_for(scale, cells, batches, agent_preset, dynamics, sensors))
    s = SCALE[scale]
    snaps = (s.paper_budget_steps,)
    def train(bs: list[Batch]) -> dict:
        if executor == "ray":
            return _run_ray(out, bs, s.eval_episodes, s.curve_every, snaps, address, log, s.checkpoint_every)
        return _run_local(out, bs, s, snaps, log, progress_factory, workers)

    timings = train(batches)
    if s.stage2_max_seeds:
        timings |= train(plan_stage2(out, cells, s.stage2_max_seeds))
    for dyn in dict.fromkeys(("point-mass", dynamics)):
        t0 = time.perf_counter()
        run_astar(out, s.seeds, s.eval_episodes, dyn)
        timings[astar_dir(dyn)] = {"status": "done", "seconds": time.perf_counter() - t0}
    return timings


def _run_local(out: Path, batches: list[Batch], s, snaps: tuple[int, ...], log: Callable[[str], None],
               progress_factory, workers: int | None) -> dict:
    """Train ``batches`` one after the other in this process (each with ``workers`` pinned training processes)."""
    timings = {}
    for i, b in enumerate(batches):
        t0 = time.perf_counter()
        name = f"[{i + 1}/{len(batches)}] {b.describe()}"
        prog = progress_factory(name) if progress_factory else None
        status = run_batch(out, b, s.eval_episodes, s.curve_every, prog, checkpoint_every=s.checkpoint_every,
                           snapshot_steps=snaps, workers=workers)
        timings[b.key] = {"status": status, "seconds": time.perf_counter() - t0, "algo": b.algo,
                          "runs": len(b.runs), "steps": b.steps}
        log(f"{name}: {status} in {timings[b.key]['seconds']:.0f} s")
    return timings


#: Suffix of a stage-2 batch's key: its runs share the pilot's compiled program (so its key), not its directory.
STAGE2_BATCH = "-stage2"


def plan_stage2(out: Path, cells: list[Cell], max_seeds: int) -> list[Batch]:
    """Stage 2 of the harvest-bonus cells (:mod:`piezonav.experiments.sequential`) from the finished pilot runs in
    ``out``: its cells are added to the manifest with the plan (``stage2``), or checked against the stage 2 the
    manifest already holds (ValueError if it differs); returns the stage-2 batches (keys ``…-stage2``)."""
    from piezonav.experiments import sequential
    from piezonav.experiments.dynamics_report import paper_harvest_gain
    from piezonav.experiments.summary import seed_metrics

    results = load_results(out)
    per_seed = {c.name: [seed_metrics(r["eval"], r["run"]["seed"])["harvest_per_arm_mj"] for r in cell_runs(results, c.name)]
                for pair in sequential.pilot_cells(cells).values() for c in pair}
    plans = sequential.plan(per_seed, cells, paper_harvest_gain(), max_seeds)
    extra = sequential.stage2_cells(cells, plans)
    batches = [dataclasses.replace(b, key=b.key + STAGE2_BATCH) for b in plan_batches(extra)]
    rec = json.loads(json.dumps(sequential.record(plans, extra) | {"batches": {b.key: [r.key for r in b.runs] for b in batches}}))
    manifest = results["manifest"]
    if "stage2" in manifest and manifest["stage2"] != rec:
        raise ValueError(f"{out}: its manifest's stage 2 differs from the one its pilot runs plan now; use another --out")
    manifest = manifest | {"stage2": rec}
    manifest["cells"] = manifest["cells"] | manifest_for(manifest["scale"], extra, [])["cells"]
    _write_json(out / "manifest.json", manifest)
    return batches


def _run_ray(out: Path, batches: list[Batch], eval_episodes: int, curve_every: int, snaps: tuple[int, ...],
             address: str | None, log: Callable[[str], None], checkpoint_every: int = 20_000) -> dict:
    """One Ray Core task per batch (runs sharing a compiled program); results land in the same directory."""
    try:
        import ray
    except ImportError:  # pragma: no cover - depends on the optional extra
        raise ValueError("executor 'ray' needs the optional extra: pip install 'piezonav[ray]'") from None
    if not ray.is_initialized():
        ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    task = ray.remote(run_batch)
    t0 = time.perf_counter()
    # Ray runs batches in parallel; each task trains in its own process (workers=1), not in pinned sub-workers
    refs = {b.key: task.remote(str(out), b, eval_episodes, curve_every, checkpoint_every=checkpoint_every,
                               snapshot_steps=snaps, workers=1) for b in batches}
    timings = {}
    for key, ref in refs.items():
        timings[key] = {"status": ray.get(ref), "seconds": time.perf_counter() - t0}
        log(f"ray batch {key}: {timings[key]['status']}")
    return timings


def read_manifest(out: str | Path) -> dict:
    """The manifest of a results directory; ValueError (one line) if ``out`` is not one."""
    out = Path(out)
    if not out.is_dir():
        raise ValueError(f"{out}: no such results directory")
    path = out / "manifest.json"
    if not path.exists():
        raise ValueError(f"{out}: not a piezonav results directory (no manifest.json); run `piezonav reproduce "
                         f"--out {out}` first")
    manifest = read_json(path, "manifest")
    if not isinstance(manifest, dict) or manifest.get("format") != MANIFEST_FORMAT:
        fmt = manifest.get("format") if isinstance(manifest, dict) else None
        raise ValueError(f"{path}: foreign manifest (format {fmt!r}, expected {MANIFEST_FORMAT!r})")
    return manifest


def load_results(out: str | Path) -> dict:
    """Manifest, per-run curves and evaluations (final and at the paper's budget), and A*+PID results."""
    out = Path(out)
    manifest = read_manifest(out)
    budget = snapshot_eval_name(manifest["paper_budget_steps"])
    runs = {}
    for key in {k for c in manifest["cells"].values() for k in c["runs"]}:
        d = out / "runs" / key
        if (d / "eval.json").exists():
            runs[key] = {"run": read_json(d / "run.json"), "curves": read_json(d / "curves.json"),
                         "eval": read_json(d / "eval.json"),
                         "eval_paper_budget": read_json(d / budget) if (d / budget).exists() else None}
    astar = {}
    for dyn in dict.fromkeys(("point-mass", manifest.get("dynamics", "point-mass"))):
        d = out / astar_dir(dyn)
        astar[dyn] = {int(p.stem): read_json(p) for p in sorted(d.glob("*.json"))} if d.is_dir() else {}
    missing = sorted({k for c in manifest["cells"].values() for k in c["runs"]} - set(runs))
    return {"manifest": manifest, "runs": runs, "astar": astar["point-mass"], "astar_quadrotor": astar.get("quadrotor", {}),
            "missing": missing}


def cell_runs(results: dict, cell: str) -> list[dict]:
    """The finished runs of one cell, in seed order (ValueError if the cell is unknown)."""
    cells = results["manifest"]["cells"]
    if cell not in cells:
        raise ValueError(f"cell must be one of the matrix's cells; got {cell!r}")
    return [results["runs"][k] for k in cells[cell]["runs"] if k in results["runs"]]
