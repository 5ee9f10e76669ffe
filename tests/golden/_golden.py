"""Golden outputs: what the restructuring of issue 19 must not change.

Each golden is produced by one function here (the CLI command or library call a user runs), reduced to a
*fingerprint* — numbers kept, every numeric array summarised by its length, sum, sum of |x|, min, max,
first and last element — so that a fixture stays a few kilobytes and still moves when any element does.
``record.py`` writes the fixtures; ``tests/test_golden.py`` recomputes and compares them.

Tolerances: the harvest model is NumPy/SciPy in float64 (``HARVEST_RTOL``); the env is JAX in float32 over
short rollouts (``ENV_RTOL``). On the machine that recorded them the outputs come out identical
(``PIEZONAV_GOLDEN_RTOL=0`` checks that); on another CPU BLAS and XLA round differently, hence the tolerances.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
HARVEST_RTOL = 1e-7
ENV_RTOL = 1e-4
ATOL = 1e-12
_NUMBER = re.compile(r"[-+−]?\d+(?:[.,]\d+)*(?:[eE][-+]?\d+)?")


def fingerprint(obj):
    """``obj`` (JSON-like) with each list of numbers replaced by a summary dict; everything else kept."""
    if isinstance(obj, dict):
        return {str(k): fingerprint(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)) or isinstance(obj, np.ndarray):
        try:
            num = np.asarray(obj, dtype=float)
        except (TypeError, ValueError):     # strings, dicts, or arrays of different shapes
            return [fingerprint(v) for v in obj]
        if num.size == 0:
            return {"n": 0}
        flat = num.ravel()
        finite = flat[np.isfinite(flat)]
        return {"n": int(flat.size), "shape": list(num.shape), "sum": float(finite.sum()),
                "abs_sum": float(np.abs(finite).sum()), "min": float(finite.min()) if finite.size else None,
                "max": float(finite.max()) if finite.size else None, "first": float(flat[0]), "last": float(flat[-1]),
                "non_finite": int(flat.size - finite.size)}
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    return obj


def differences(actual, expected, rtol: float, path: str = "") -> list[str]:
    """Paths where ``actual`` and ``expected`` fingerprints differ (numbers: beyond ``rtol``·|expected| + ATOL)."""
    if isinstance(expected, dict):
        if not isinstance(actual, dict) or set(actual) != set(expected):
            extra = sorted(set(actual) ^ set(expected)) if isinstance(actual, dict) else type(actual).__name__
            return [f"{path}: keys differ ({extra})"]
        return [d for k in expected for d in differences(actual[k], expected[k], rtol, f"{path}/{k}")]
    if isinstance(expected, list):
        if not isinstance(actual, list) or len(actual) != len(expected):
            return [f"{path}: list differs"]
        return [d for i, (a, e) in enumerate(zip(actual, expected, strict=True)) for d in differences(a, e, rtol, f"{path}[{i}]")]
    if isinstance(expected, bool) or not isinstance(expected, (int, float)):
        return [] if actual == expected else [f"{path}: {actual!r} != {expected!r}"]
    if not isinstance(actual, (int, float)):
        return [f"{path}: {actual!r} is not a number"]
    if math.isnan(expected):
        return [] if math.isnan(actual) else [f"{path}: {actual} != nan"]
    tol = rtol * abs(expected) + ATOL
    return [] if abs(actual - expected) <= tol else [f"{path}: {actual!r} != {expected!r} (rtol {rtol:g})"]


def markdown_differences(actual: str, expected: str) -> list[str]:
    """Lines of two reports that differ in text, or in a number by more than one unit of its last printed digit
    (numbers both within ``ATOL`` of zero, such as energy-balance residuals at round-off, count as equal, as in
    the JSON comparison)."""
    a_lines, e_lines = actual.splitlines(), expected.splitlines()
    if len(a_lines) != len(e_lines):
        return [f"{len(a_lines)} lines != {len(e_lines)} lines"]
    out = []
    for i, (a, e) in enumerate(zip(a_lines, e_lines, strict=True)):
        if _NUMBER.sub("#", a) != _NUMBER.sub("#", e):
            out.append(f"line {i + 1}: {a!r} != {e!r}")
            continue
        for na, ne in zip(_NUMBER.findall(a), _NUMBER.findall(e), strict=True):
            if na != ne and not _within_last_digit(na, ne):
                out.append(f"line {i + 1}: {na} != {ne}")
    return out


def _within_last_digit(a: str, b: str) -> bool:
    def value(s):
        return float(s.replace("−", "-").replace(",", ""))
    if abs(value(a)) <= ATOL and abs(value(b)) <= ATOL:
        return True
    decimals = len(b.split(".")[1].split("e")[0].split("E")[0]) if "." in b else 0
    scale = 10.0 ** int(b.lower().split("e")[1]) if "e" in b.lower() else 1.0
    return abs(value(a) - value(b)) <= 1.000001 * 10.0 ** (-decimals) * scale


def rtol_or(default: float) -> float:
    """``default``, or ``PIEZONAV_GOLDEN_RTOL`` when set (0: identical, for a check on the recording machine)."""
    return float(os.environ.get("PIEZONAV_GOLDEN_RTOL", default))


def load(name: str):
    return json.loads((HERE / f"{name}.json").read_text())


def save(name: str, data) -> None:
    (HERE / f"{name}.json").write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


def cli_json(argv: list[str]):
    """What ``piezonav ARGV --json`` prints, parsed (the command must exit 0)."""
    from piezonav.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(argv)
    assert rc == 0, f"piezonav {' '.join(argv)} exited {rc}"
    return json.loads(buf.getvalue())


# ---- the goldens -------------------------------------------------------------------------------------------

def harvest_report(tmp: Path, frame: bool = False, circuit: bool = False) -> tuple[dict, str]:
    """``piezonav harvest report --sobol-n 16 [--frame] [--circuit]``: the results JSON and the Markdown."""
    out = tmp / "report"
    cli_json(["harvest", "report", "--json", "--out", str(out), "--sobol-n", "16",
              *(["--frame"] if frame else []), *(["--circuit"] if circuit else [])])
    return fingerprint(json.loads((out / "harvest_results.json").read_text())), (out / "harvest_report.md").read_text()


def harvest_commands(tmp: Path) -> dict:
    """``harvest modal|patches|rpm-sweep|circuit --json``, ``harvest frame modal --json`` and ``frame table``."""
    table = tmp / "table.json"
    cli_json(["harvest", "frame", "table", "--json", "--out", str(table), "--points", "5"])
    return fingerprint({
        "modal": cli_json(["harvest", "modal", "--json"]),
        "patches": cli_json(["harvest", "patches", "--json"]),
        "rpm_sweep": cli_json(["harvest", "rpm-sweep", "--json"]),
        "circuit": cli_json(["harvest", "circuit", "--json"]),
        "frame_modal": cli_json(["harvest", "frame", "modal", "--json"]),
        "frame_table": json.loads(table.read_text()),
    })


ROLLOUT_STEPS = 60


def env_rollouts() -> dict:
    """Both dynamics, continuous and discrete actions, with noise and wind: ``ROLLOUT_STEPS`` auto-resetting
    steps from fixed keys and a fixed pseudo-random action sequence; the observations, rewards and info."""
    import jax
    import jax.numpy as jnp

    from piezonav.nav.env import make_env

    out = {}
    for dynamics in ("point-mass", "quadrotor"):
        for discrete in (False, True):
            env, params = make_env(dynamics, discrete=discrete, noise_std=0.05, wind_std=0.5)
            rng = np.random.default_rng(7)
            actions = (rng.integers(0, env.num_actions, ROLLOUT_STEPS) if discrete
                       else rng.uniform(-1, 1, (ROLLOUT_STEPS, env.action_size)).astype(np.float32))
            obs, state = env.reset(jax.random.PRNGKey(3), params)
            step = jax.jit(env.step)
            record = {"reset_obs": np.asarray(obs), "obs": [], "reward": [], "info": {}}
            for t in range(ROLLOUT_STEPS):
                obs, state, reward, term, trunc, info = step(jax.random.PRNGKey(100 + t), state, jnp.asarray(actions[t]),
                                                             params)
                record["obs"].append(np.asarray(obs))
                record["reward"].append(float(reward))
                for k, v in info.items():
                    record["info"].setdefault(k, []).append(np.asarray(v, dtype=float))
            out[f"{dynamics}/{'discrete' if discrete else 'continuous'}"] = fingerprint(record)
    return out


def experiment_plan() -> dict:
    """The quick and full matrices (both dynamics, both agent presets) as the results manifest writes them:
    cells, their env and agent overrides, and the run and batch keys a resumed run must find again (a run key
    is a digest of the whole agent config, env and steps, so the configs themselves are left out)."""
    from piezonav.experiments.matrix import experiment_matrix, plan_batches
    from piezonav.experiments.runner import manifest_for

    out = {}
    for scale in ("quick", "full"):
        for preset in ("default", "paper"):
            for dynamics in ("point-mass", "quadrotor"):
                cells = experiment_matrix(scale, preset, dynamics)
                manifest = json.loads(json.dumps(manifest_for(scale, cells, plan_batches(cells), preset, dynamics),
                                                 default=str))
                for cell in manifest["cells"].values():
                    del cell["config"]
                out[f"{scale}/{preset}/{dynamics}"] = manifest
    return out


TRAIN_TINY = {
    "sac": {"hidden": (16,), "buffer_size": 256, "batch_size": 16, "warmup_steps": 64},
    "dqn": {"hidden": (16,), "buffer_size": 256, "batch_size": 16, "warmup_steps": 64},
    "ppo": {"hidden": (16,), "num_envs": 2, "num_steps": 32, "num_minibatches": 2, "update_epochs": 2},
}


def machine_tag() -> dict:
    """What a trained network's exact bits depend on: JAX and jaxlib versions, the CPU's vector ISA, XLA's flags."""
    import jax
    import jaxlib

    flags = open("/proc/cpuinfo").read() if os.path.exists("/proc/cpuinfo") else ""
    isa = [f for f in ("avx512f", "avx2", "fma", "avx") if re.search(rf"\b{f}\b", flags)]
    return {"jax": jax.__version__, "jaxlib": jaxlib.__version__, "isa": isa, "xla_flags": os.environ.get("XLA_FLAGS", "")}


def tiny_training() -> dict:
    """DQN, PPO and SAC, two seeds × 1,024 steps each on the point-mass env, one process: the trained policy
    parameters and a 4-episode evaluation. Exact only on the machine that recorded it (see :func:`machine_tag`)."""
    import jax

    from piezonav.agents import runner
    from piezonav.agents.evaluation import evaluate
    from piezonav.agents.registry import make_config
    from piezonav.nav.env import make_env

    out = {"machine": machine_tag()}
    for algo, tiny in TRAIN_TINY.items():
        env, params = make_env("point-mass", discrete=algo == "dqn")
        cfg = make_config(algo, tiny)
        res = runner.train(algo, env, params, [42, 123], 1_024, cfg, curve_every=512, checkpoint_every=1_024, workers=1)
        stats = evaluate(algo, res.config, env, res.policy_params(), params, res.seeds, episodes=4)
        out[algo] = fingerprint({"params": [np.asarray(x) for x in jax.tree.leaves(res.policy_params())],
                                 "eval": {k: np.asarray(v) for k, v in stats.items()}})
    return out
