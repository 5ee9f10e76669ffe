"""The paper's experiment matrix as data: cells, the runs they need, and the batches that train together.

A **cell** is one entry of a paper table or figure (e.g. "robustness / noise 5 %"): an algorithm, agent
and env overrides, seeds, training steps. A **run** is one seed of one such configuration; cells that
ask for the same configuration share runs (the main SAC runs serve the main comparison, the ablation's
``full`` mode, Table 10's energy-aware row and the robustness ``clean`` condition). A **batch** is every
run with the same algorithm, agent config and step count: they share one compiled program and train
together under ``vmap`` (their env params — reward mode, harvest bonus, noise, wind, obstacle count — are
traced leaves, one per run).

Reward settings: the paper's "energy-aware" SAC is reward mode ``full`` without the harvest bonus; "+
harvest bonus" switches it on; the ablation modes run without the bonus.

Agent settings: the paper's Table 9 hyperparameters, except that SAC and DQN learn from 5-step targets
(:data:`AGENT_BASE`). With the paper's one-step targets neither learns this env in 200k steps (a 50 ms
action moves the return by ≈ 0.2 against Q-values of ±100): SAC 0–5 % and DQN 0–10 % success per seed
(``benchmarks/bench_agents.py --one-step``), where 5-step targets give 87.5–100 % (the full-scale main
cells). PPO's GAE(λ = 0.95) is multi-step already.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field

from piezonav.harvest.validation import require_choice

PAPER_SEEDS = (42, 123, 456, 789, 1011)
ALGOS = ("sac", "ppo", "dqn")
SCALES = ("full", "quick")


@dataclass(frozen=True)
class Cell:
    """One entry of the matrix. ``env`` and ``agent`` are override dicts (env params / agent config)."""

    experiment: str
    label: str
    algo: str
    seeds: tuple[int, ...]
    steps: int
    env: dict = field(default_factory=dict)
    agent: dict = field(default_factory=dict)   # on top of AGENT_BASE[algo]

    def __post_init__(self):
        object.__setattr__(self, "agent", {**AGENT_BASE[self.algo], **self.agent})

    @property
    def name(self) -> str:
        return f"{self.experiment}/{self.label}"

    def run_keys(self) -> list[str]:
        return [run_key(self.algo, self.agent, self.env, self.steps, s) for s in self.seeds]

    def batch_key(self) -> str:
        return batch_key(self.algo, self.agent, self.steps)


def _digest(obj) -> str:
    return hashlib.sha1(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:12]


def batch_key(algo: str, agent: dict, steps: int) -> str:
    return f"{algo}-{steps}-{_digest({'agent': agent})}"


ENERGY = {"reward_mode": "full", "harvest_bonus": 0.0}
# The env settings the matrix varies, at their defaults; a run's identity uses all of them, so
# "8 obstacles" and "no override" are the same run.
ENV_DEFAULTS = {**ENERGY, "noise_std": 0.0, "wind_std": 0.0, "num_obstacles": 8}


def canonical_env(env: dict) -> dict:
    unknown = set(env) - set(ENV_DEFAULTS)
    if unknown:
        raise ValueError(f"env overrides must be among {', '.join(ENV_DEFAULTS)}; got {sorted(unknown)}")
    return {**ENV_DEFAULTS, **env}


def run_key(algo: str, agent: dict, env: dict, steps: int, seed: int) -> str:
    return f"{batch_key(algo, agent, steps)}-{_digest({'env': canonical_env(env)})}-s{seed}"


@dataclass(frozen=True)
class Scale:
    """Steps and seeds of one matrix size (the paper's, or a reduced one with the same code paths)."""

    main_steps: int
    side_steps: int
    seeds: tuple[int, ...]
    side_seeds: tuple[int, ...]
    learning_rates: tuple[float, ...]
    batch_sizes: tuple[int, ...]
    buffer_sizes: tuple[int, ...]
    obstacle_counts: tuple[int, ...]
    eval_episodes: int


SCALE = {
    "full": Scale(200_000, 50_000, PAPER_SEEDS, PAPER_SEEDS[:3], (1e-4, 3e-4, 1e-3), (32, 64, 128),
                  (10_000, 40_000, 100_000), (4, 8, 12, 16), 40),
    "quick": Scale(20_000, 10_000, PAPER_SEEDS[:2], PAPER_SEEDS[:2], (3e-4, 1e-3), (64,), (40_000,),
                   (4, 16), 10),
}


#: Agent overrides every cell starts from (one-step targets do not learn this env; see the module docstring).
AGENT_BASE = {"sac": {"n_step": 5}, "dqn": {"n_step": 5}, "ppo": {}}


def _agent_override(algo: str, name: str, value) -> dict | None:
    """Agent-config override for a hyperparameter value, or None if it does not apply to ``algo``."""
    if name == "lr":
        return {"lr": value}
    if name == "batch_size":
        return {"batch_size": value} if algo != "ppo" else {"num_minibatches": 2048 // value}
    if name == "buffer_size":
        return {"buffer_size": value} if algo != "ppo" else None
    raise ValueError(f"unknown hyperparameter {name!r}")


def experiment_matrix(scale: str = "full") -> list[Cell]:
    """Every cell of the paper's Sections 4–5 at ``scale`` (``full``: the paper's; ``quick``: reduced)."""
    require_choice("scale", scale, SCALES)
    s = SCALE[scale]
    cells: list[Cell] = []
    # Main comparison (Tables 11–13, Figure 1) and the harvest-bonus SAC row of Tables 10 and 13.
    for algo in ALGOS:
        cells.append(Cell("main", algo, algo, s.seeds, s.main_steps, dict(ENERGY)))
    cells.append(Cell("main", "sac_harvest", "sac", s.seeds, s.main_steps, {"reward_mode": "full", "harvest_bonus": 1.0}))
    # Reward ablation (Figure 2).
    for mode in ("full", "no_energy", "no_bat_scale", "standard"):
        cells.append(Cell("ablation", mode, "sac", s.seeds, s.main_steps, {"reward_mode": mode, "harvest_bonus": 0.0}))
    # Harvest-aware comparison (Table 10).
    cells.append(Cell("harvest", "standard", "sac", s.seeds, s.main_steps, {"reward_mode": "standard", "harvest_bonus": 0.0}))
    cells.append(Cell("harvest", "energy_no_bonus", "sac", s.seeds, s.main_steps, dict(ENERGY)))
    cells.append(Cell("harvest", "energy_bonus", "sac", s.seeds, s.main_steps, {"reward_mode": "full", "harvest_bonus": 1.0}))
    # Robustness (Figure 3b), SAC, side seeds.
    for label, noise, wind in (("clean", 0.0, 0.0), ("noise_5", 0.05, 0.0), ("noise_10", 0.10, 0.0),
                               ("wind_0.5", 0.0, 0.5), ("noise_5_wind_0.3", 0.05, 0.3)):
        env = dict(ENERGY)
        if noise:
            env["noise_std"] = noise
        if wind:
            env["wind_std"] = wind
        cells.append(Cell("robustness", label, "sac", s.side_seeds, s.main_steps, env))
    # Hyperparameter sensitivity (Figure 4): all algorithms, side seeds and steps.
    defaults = {"lr": 3e-4, "batch_size": 64, "buffer_size": 40_000}
    for algo in ALGOS:
        for name, values in (("lr", s.learning_rates), ("batch_size", s.batch_sizes), ("buffer_size", s.buffer_sizes)):
            for v in values:
                agent = {} if v == defaults[name] else _agent_override(algo, name, v)
                if agent is None:
                    continue
                cells.append(Cell("hyperparameters", f"{algo}/{name}={v:g}", algo, s.side_seeds, s.side_steps,
                                  dict(ENERGY), agent))
    # Obstacle density (Figure 5): all algorithms, side seeds and steps.
    for algo in ALGOS:
        for n in s.obstacle_counts:
            cells.append(Cell("density", f"{algo}/{n}", algo, s.side_seeds, s.side_steps, {**ENERGY, "num_obstacles": n}))
    return cells


@dataclass(frozen=True)
class Run:
    key: str
    algo: str
    agent: dict
    env: dict
    steps: int
    seed: int


@dataclass(frozen=True)
class Batch:
    """Runs that share one compiled program (same algorithm, agent config and steps)."""

    key: str
    algo: str
    agent: dict
    steps: int
    runs: tuple[Run, ...]


def plan_batches(cells: list[Cell]) -> list[Batch]:
    """Deduplicate the cells' runs and group them into batches, in a deterministic order."""
    runs: dict[str, Run] = {}
    for c in cells:
        for seed, key in zip(c.seeds, c.run_keys(), strict=True):
            runs.setdefault(key, Run(key, c.algo, c.agent, canonical_env(c.env), c.steps, seed))
    groups: dict[str, list[Run]] = {}
    for r in runs.values():
        groups.setdefault(batch_key(r.algo, r.agent, r.steps), []).append(r)
    batches = [Batch(k, rs[0].algo, rs[0].agent, rs[0].steps, tuple(sorted(rs, key=lambda r: r.key)))
               for k, rs in groups.items()]
    return sorted(batches, key=lambda b: (-b.steps * len(b.runs), b.key))
