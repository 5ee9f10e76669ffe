"""Golden outputs: what a restructuring must not change, compared at tolerances each quantity's conditioning justifies.

Each golden is produced by one function here (the CLI command or library call a user runs), reduced to a
*fingerprint* — numbers kept, every numeric array summarised by its length, sum, sum of |x|, min, max,
first and last element — so that a fixture stays a few kilobytes and still moves when any element does.
``record.py`` writes the fixtures; ``tests/test_golden.py`` recomputes and compares them.

Tolerances (:data:`RULES`): every number is compared by the first rule whose pattern its path matches. A rule
says what the quantity *is*: an eigenvalue, a linear response, a fraction, a difference of nearly equal
numbers (compared by an absolute bound that follows from the tolerance of the values it is the difference
of), a residual at round-off (checked to be small, never equal), a time-domain optimum (as exact as its
sampling). Each tolerance sits between two measured columns of ``benchmarks/goldens/conditioning.py``
(``benchmarks/goldens/README.md``): how far the quantity moves when every harvest input is perturbed by a
relative 1e-12 (what another BLAS kernel, thread count or instruction set does) and how far it moves when the
arm's Young's modulus is 1 % higher (a physics change it must catch). ``tests/test_golden.py`` checks both
ends: the goldens hold with the inputs at round-off and fail on the 1 % change.

On the machine that recorded them the outputs come out identical (``PIEZONAV_GOLDEN_RTOL=0`` compares every
number exactly, a check for that machine only).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
ATOL = 1e-12
_NUMBER = re.compile(r"[-+−]?\d+(?:[.,]\d+)*(?:[eE][-+]?\d+)?")


@dataclass(frozen=True)
class Tol:
    """How one kind of quantity is compared: ``rel`` |a − e| ≤ value·|e| (for an array's sum: ·Σ|e|); ``abs``
    |a − e| ≤ value (for an array's sum and Σ|·|: ·n); ``small`` |a| ≤ value (a residual: its value is round-off,
    only its size is physics); ``exact`` a == e (counts, shapes, labels)."""

    kind: str
    value: float = 0.0


#: Natural frequencies [Hz]: round-off moves them ≤ 2e-11 (the paper arm), ≤ 3e-9 (the convergence study's
#: finest meshes), ≤ 1.4e-9 (the paper frame, whose 1e-12-perturbed arm angles split its clusters of repeated
#: modes) and ≤ 9.4e-8 (the f450 frame's lowest modes, between LAPACK drivers and subset sizes; their round-off
#: bound ε·(f_max/f)²/2 is 3.1e-7, benchmarks/goldens/frame_clusters.py); a 1 % Young's modulus moves them 5e-3.
EIGEN = Tol("rel", 1e-6)
#: Linear frequency-domain responses (power, voltage, displacement, force, load, energy): round-off moves them
#: ≤ 2.4e-7 (a patch near a strain node, whose voltage is a difference of modal contributions); 1 % E ≥ 8.6e-3.
RESPONSE = Tol("rel", 1e-5)
#: Percent differences of two frequencies (FE vs closed form, convergence): Δ(100·(a/b − 1)) ≤ 100·2·EIGEN
#: (round-off moves them ≤ 3.4e-7 points; they are ratios of discretisations, so a change of E hardly does).
FREQ_ERROR_PCT = Tol("abs", 200 * EIGEN.value)
#: Percent changes of a response (one-at-a-time sensitivity): Δ ≤ 100·2·RESPONSE·(1 + change), changes ≤ 100 %.
RESPONSE_CHANGE_PCT = Tol("abs", 400 * RESPONSE.value)
#: Fractions in [0, 1] (energy shares, Sobol indices): absolute. A share that is 0 in exact arithmetic comes
#: out at 1e-25–1e-21; Sobol estimates are products of responses, so they move as RESPONSE does (on values ≤ 1).
FRACTION = Tol("abs", 1e-6)
#: Energy-balance defects: a relative residual at round-off (≤ 6e-16 measured), checked small, not equal.
BALANCE = Tol("small", 1e-10)
#: Time-domain optima (rectifier, SSHI, LTC3588 chain): 20 samples per period and a bounded search to 0.5 % of
#: the storage voltage resolve them to ~0.4 % (round-off moves them ≤ 4.1e-3); a 1 % E moves the powers ≥ 3.5e-2.
TIME_DOMAIN = Tol("rel", 1.5e-2)
#: Missions flown through the LTC3588 chain (fixed-step time domain, no search): round-off moves them ≤ 8.2e-6
#: (the input capacitor's voltage curve); a 1 % E moves them ≥ 2.4e-2.
MISSION_TIME_DOMAIN = Tol("rel", 1e-3)
EXACT = Tol("exact")
#: The env is JAX in float32 over 60-step rollouts: XLA's instruction set changes its rounding (≈ 1e-7 per step).
ENV = Tol("rel", 1e-4)

_COUNTS = (r"/(n|non_finite|shape(\[\d+\])?|mode|modes|n_modes|n_elements|n_elements_per_arm|n_arms|arms|"
           r"n_evaluations|multiplicity)$", EXACT)
#: Per golden: (regular expression searched in a number's path, Tol); the first match wins, the last is the default.
RULES: dict[str, list[tuple[str, Tol]]] = {
    "harvest": [
        _COUNTS,
        (r"energy_balance_error", BALANCE),
        (r"error_pct", FREQ_ERROR_PCT),
        (r"change_pct", RESPONSE_CHANGE_PCT),
        (r"energy_share|/sobol/rows\[\d+\]/S", FRACTION),
        (r"/(circuit/rows|deployment/conditions)\[\d+\]/(dc|dc_ideal|sshi|ltc3588)_(power_w|storage_v|over_ac)",
         TIME_DOMAIN),
        (r"/deployment/missions\[\d+\]/", MISSION_TIME_DOMAIN),
        (r"_hz\b|natural_freqs", EIGEN),
        (r"", RESPONSE),
    ],
    "env": [_COUNTS, (r"", ENV)],
    "exact": [(r"", EXACT)],
}


def rule_for(rules: list[tuple[str, Tol]], path: str) -> Tol:
    """The first rule of ``rules`` whose pattern is found in ``path`` (``PIEZONAV_GOLDEN_RTOL`` overrides every
    comparison with one relative tolerance, 0 for identical)."""
    if "PIEZONAV_GOLDEN_RTOL" in os.environ:
        return Tol("rel", float(os.environ["PIEZONAV_GOLDEN_RTOL"]))
    return next(tol for pattern, tol in rules if re.search(pattern, path))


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


def differences(actual, expected, rules: list[tuple[str, Tol]], path: str = "") -> list[str]:
    """Paths where the fingerprints ``actual`` and ``expected`` differ, each number compared by its rule."""
    if isinstance(expected, dict):
        if not isinstance(actual, dict) or set(actual) != set(expected):
            extra = sorted(set(actual) ^ set(expected)) if isinstance(actual, dict) else type(actual).__name__
            return [f"{path}: keys differ ({extra})"]
        summary = expected if {"n", "abs_sum"} <= set(expected) else None
        return [d for k in expected for d in (_number_differs(actual[k], expected[k], rules, f"{path}/{k}", summary)
                                              if summary else differences(actual[k], expected[k], rules, f"{path}/{k}"))]
    if isinstance(expected, list):
        if not isinstance(actual, list) or len(actual) != len(expected):
            return [f"{path}: list differs"]
        pairs = enumerate(zip(actual, expected, strict=True))
        return [d for i, (a, e) in pairs for d in differences(a, e, rules, f"{path}[{i}]")]
    return _number_differs(actual, expected, rules, path)


def _number_differs(actual, expected, rules, path: str, summary: dict | None = None) -> list[str]:
    """[] if ``actual`` matches ``expected`` under the rule for ``path``; else one line saying how not. In an
    array's ``summary`` a sum is compared against Σ|e| (a signed sum may cancel) and absolute bounds grow with n."""
    if isinstance(expected, list):
        return differences(actual, expected, rules, path)
    if isinstance(expected, bool) or not isinstance(expected, (int, float)) or expected is None:
        return [] if actual == expected else [f"{path}: {actual!r} != {expected!r}"]
    if not isinstance(actual, (int, float)) or isinstance(actual, bool):
        return [f"{path}: {actual!r} is not a number"]
    if math.isnan(expected) or math.isnan(actual):
        return [] if math.isnan(actual) and math.isnan(expected) else [f"{path}: {actual} != {expected}"]
    tol = rule_for(rules, path)
    key = path.rsplit("/", 1)[-1]
    n = summary["n"] if summary and key in ("sum", "abs_sum") else 1
    if tol.kind == "exact":
        ok = actual == expected
    elif tol.kind == "small":
        ok = abs(actual) <= tol.value * n
    elif tol.kind == "abs":
        ok = abs(actual - expected) <= tol.value * n
    else:
        scale = summary["abs_sum"] if summary and key == "sum" else expected
        ok = abs(actual - expected) <= tol.value * abs(scale) + (ATOL if tol.value else 0.0)
    return [] if ok else [f"{path}: {actual!r} != {expected!r} ({tol.kind} {tol.value:g})"]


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


def env_rollouts(**overrides) -> dict:
    """Both dynamics, continuous and discrete actions, with noise and wind: ``ROLLOUT_STEPS`` auto-resetting
    steps from fixed keys and a fixed pseudo-random action sequence; the observations, rewards and info.
    ``overrides``: env params changed from the golden's (a physics change the golden must catch)."""
    import jax
    import jax.numpy as jnp

    from piezonav.nav.env import make_env

    out = {}
    for dynamics in ("point-mass", "quadrotor"):
        for discrete in (False, True):
            env, params = make_env(dynamics, discrete=discrete, **{"noise_std": 0.05, "wind_std": 0.5, **overrides})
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
    from piezonav.experiments.execution import manifest_for
    from piezonav.experiments.matrix import experiment_matrix, plan_batches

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
