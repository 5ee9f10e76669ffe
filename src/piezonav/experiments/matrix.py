"""The paper's experiment matrix as data: cells, the runs they need, and the batches that train together.

A **cell** is one entry of a paper table or figure (e.g. "robustness / noise 5 %"): an algorithm, agent
and env overrides, seeds, training steps. A **run** is one seed of one such configuration; cells that
ask for the same configuration share runs (the main SAC runs serve the main comparison, the ablation's
``full`` mode, Table 10's energy-aware row and the robustness ``clean`` condition). A run is identified by
its *complete* agent config, env settings, steps and seed, so an override equal to the default is the
same run as no override. It is the config as requested, ``matmul_dtype = "auto"`` unresolved, so that the
plan is the same on every machine (the precision a run trained with is recorded in its ``run.json``). A
**batch** is every run with the same algorithm, *static* agent config (array shapes, program structure;
:func:`piezonav.agents.registry.static_config`) and step count: they share one compiled program and train
together under ``vmap``, with their env params (reward mode, harvest bonus, noise, wind, obstacle count) and
traced agent settings (learning rate, n-step, …) as per-run values. So e.g. the learning-rate sweep of
Figure 4 trains inside the main SAC batch.

Reward settings: the paper's "energy-aware" SAC is reward mode ``full`` without the harvest bonus; "+
harvest bonus" switches it on; the ablation modes run without the bonus.

Agent settings: every cell starts from the agents' ``default`` preset (the configuration measured best on
this env, ``benchmarks/studies/study_agents.py``) or, with ``agent_preset="paper"``, from the paper's Table 9.

Dynamics: every cell flies the paper's point mass unless the matrix is asked for the quadrotor too
(``experiment_matrix(..., dynamics="quadrotor")``, ``piezonav reproduce --dynamics quadrotor``): then the
main comparison, the reward ablation and Table 10 are repeated on :mod:`piezonav.nav.quadrotor` as cells
``quadrotor-main/…``, ``quadrotor-ablation/…``, ``quadrotor-harvest/…`` (same seeds; the budgets of
:attr:`Scale.quadrotor_steps`, where the quadrotor has learned), so the
report sets both side by side; and SAC flies a robustness pair of its own, ``quadrotor-robustness/nominal``
(the main runs) and ``…/randomised`` (domain randomisation and gusts, :data:`QUADROTOR_RANDOMISED`). The
dynamics is static (it changes the compiled program), so it is part of a batch's identity as well as a run's.

Budgets: the paper runs Figures 4–5 (hyperparameters, obstacle density) at 50k steps, where no algorithm
has learned this env yet; the full matrix runs them at 200k steps (3 seeds, as the paper) and also
evaluates every run's policy at the paper's 50k steps (:attr:`Scale.paper_budget_steps`, a snapshot of the
same run, which is exactly what a 50k-step run would end with), so both budgets are reported. The
quick matrix gives SAC and DQN the budget where their defaults have learned, PPO SAC's (:data:`SCALE`).

Sequential design (issue 35): at full scale the harvest-bonus cells (``harvest/energy_no_bonus`` and
``harvest/energy_bonus``, and their ``quadrotor-`` twins) are a pilot; when the matrix has trained, ``reproduce``
reads the finished pilot runs, runs the power analysis on their spread and adds the seeds it asks for as stage-2
cells ``harvest/energy_no_bonus+`` / ``harvest/energy_bonus+`` (fixed seeds 2000, 2001, …, capped at
:data:`STAGE2_MAX_SEEDS` a side), recorded in the manifest's ``stage2`` section and resumed like any run
(:mod:`piezonav.experiments.sequential`). The quick scale stops at the pilot (``stage2_max_seeds = 0``).

Algorithms: every registered algorithm (:func:`algorithms`) has its main-comparison cell and its Figure 4–5
cells; one a scale sets no budget for trains its measured default (:meth:`Scale.steps`). The reward ablation,
Table 10 and robustness are the paper's SAC experiments.
"""

from __future__ import annotations

import functools
import hashlib
import json
from dataclasses import dataclass, field

from piezonav.data import paper_algorithms, paper_seeds
from piezonav.validation import require_choice

PAPER_SEEDS = paper_seeds()
SCALES = ("full", "quick")
AGENT_PRESETS = ("default", "paper")
#: ``point-mass``: the paper's matrix; ``quadrotor``: that matrix plus its main, ablation and Table 10 cells
#: on the quadrotor.
MATRIX_DYNAMICS = ("point-mass", "quadrotor")
#: The experiments repeated on the quadrotor (cell ``quadrotor-EXPERIMENT/label``); it also has a robustness
#: pair of its own (``quadrotor-robustness/nominal`` and ``…/randomised``, no point-mass twin).
QUADROTOR_EXPERIMENTS = ("main", "ablation", "harvest", "body-sensors")
QUADROTOR_ROBUSTNESS = "robustness"
QUADROTOR_PREFIX = "quadrotor-"
#: ``paper``: the paper's sensor layout only; ``body``: the main comparison again on the body-fixed layout a real
#: frame carries (:mod:`piezonav.nav.sensors`), cells ``body-sensors/ALGO`` (and ``quadrotor-body-sensors/ALGO``
#: with the quadrotor), beside the paper layout's ``main/ALGO``.
MATRIX_SENSORS = ("paper", "body")
BODY_SENSORS = "body-sensors"


def algorithms() -> tuple[str, ...]:
    """The algorithms of the matrix: every registered one (:data:`piezonav.agents.registry.ALGORITHMS`), in registry
    order — the paper's SAC, PPO and DQN, then any added. Each has a main-comparison cell and Figure 4–5 cells."""
    from piezonav.agents.registry import ALGORITHMS

    return tuple(ALGORITHMS)


def agent_config(algo: str, agent: dict, preset: str, dynamics: str = "point-mass"):
    """The complete agent config of a cell (the preset with its changes for the cell's vehicle, then its overrides),
    as requested: ``matmul_dtype = "auto"`` stays ``"auto"``, so the run and batch keys, and the manifest, are the
    same on every machine; the machine that trains a batch resolves it (:func:`piezonav.experiments.execution.run_batch`)."""
    from piezonav.agents.registry import make_config

    return make_config(algo, agent, preset=preset, dynamics=dynamics, resolve=False)


@dataclass(frozen=True)
class Cell:
    """One entry of the matrix. ``env`` and ``agent`` are override dicts (env params / agent config)."""

    experiment: str
    label: str
    algo: str
    seeds: tuple[int, ...]
    steps: int
    env: dict = field(default_factory=dict)
    agent: dict = field(default_factory=dict)   # on top of the preset
    preset: str = "default"

    @property
    def name(self) -> str:
        return f"{self.experiment}/{self.label}"

    def config_dict(self) -> dict:
        from piezonav.agents.registry import config_to_dict

        return config_to_dict(agent_config(self.algo, self.agent, self.preset, self.env.get("dynamics", "point-mass")))

    def run_keys(self) -> list[str]:
        conf = self.config_dict()
        return [run_key(self.algo, conf, self.env, self.steps, s) for s in self.seeds]


def _digest(obj) -> str:
    return hashlib.sha1(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:12]


def batch_key(algo: str, config: dict, steps: int, dynamics: str = "point-mass", sensors: str = "paper") -> str:
    """Identity of the compiled program: algorithm, static agent config, steps, and the env's dynamics and sensor
    layout."""
    from piezonav.agents.common import config_from_dict
    from piezonav.agents.registry import config_to_dict, get_algorithm, static_config

    mod = get_algorithm(algo)
    static = config_to_dict(static_config(mod, config_from_dict(mod.Config, config)))
    return (f"{algo}-{steps}-{_digest(static)}" + ("" if dynamics == "point-mass" else f"-{dynamics}")
            + ("" if sensors == "paper" else f"-{sensors}-sensors"))


ENERGY = {"reward_mode": "full", "harvest_bonus": 0.0}
# The env settings the matrix varies, at their defaults; a run's identity uses all of them, so
# "8 obstacles" and "no override" are the same run.
ENV_DEFAULTS = {**ENERGY, "noise_std": 0.0, "wind_std": 0.0, "num_obstacles": 8, "dynamics": "point-mass"}


#: The quadrotor robustness cell's domain randomisation (per-episode multipliers U(1 − f, 1 + f) of mass,
#: inertia, thrust coefficient, motor time constant and drag) and gust peak (m/s², one (1 − cos) gust per
#: episode). Assumptions, kept inside what the action can reject: the cascade has no thrust integrator, so a
#: heavier, weaker vehicle sinks with g·(1 − (1 − f_T)/(1 + f_m)) that the policy's 2 m/s² (``max_accel_mps2``)
#: must cancel — ±5 % mass and thrust leave at most 0.93 m/s² (±20 % / ±10 % left 2.45 m/s², beyond it; study:
#: ``benchmarks/reproduce/reproduce_quadrotor.py``, ``benchmarks/reproduce/README.md``, "Robustness on the
#: quadrotor"); ±20 % inertia and ±30 % motor lag and
#: drag (ESC and airframe variants) change the response, not the trim; gusts up to 1 m/s², half the authority. The
#: keys are env params (:mod:`piezonav.nav.params`); they enter a run's identity only when set to a non-zero value.
QUADROTOR_RANDOMISED = {"dr_mass": 0.05, "dr_inertia": 0.2, "dr_thrust": 0.05, "dr_motor_lag": 0.3, "dr_drag": 0.3,
                        "dr_gust_mps2": 1.0}


#: Settings that enter a run's identity only away from their default (so that adding them kept every earlier key):
#: the quadrotor's randomisation (off) and the sensor layout (the paper's).
SPARSE_DEFAULTS = {**dict.fromkeys(QUADROTOR_RANDOMISED, 0.0), "sensors": "paper"}


def canonical_env(env: dict) -> dict:
    unknown = set(env) - set(ENV_DEFAULTS) - set(SPARSE_DEFAULTS)
    if unknown:
        raise ValueError(f"env overrides must be among {', '.join([*ENV_DEFAULTS, *SPARSE_DEFAULTS])}; "
                         f"got {sorted(unknown)}")
    return {**ENV_DEFAULTS, **{k: v for k, v in env.items() if k in ENV_DEFAULTS or v != SPARSE_DEFAULTS[k]}}


def run_key(algo: str, config: dict, env: dict, steps: int, seed: int) -> str:
    return f"{algo}-{steps}-{_digest({'agent': config, 'env': canonical_env(env)})}-s{seed}"


def same_steps(steps: int) -> dict[str, int]:
    """The same step budget for each of the paper's algorithms (one added since trains its default budget,
    :meth:`Scale.steps`)."""
    return dict.fromkeys(paper_algorithms(), steps)


@dataclass(frozen=True)
class Scale:
    """Steps, seeds and sweeps of one matrix size (the paper's, or a reduced one with the same code paths)."""

    main_steps: dict[str, int]           # per algorithm: main comparison, ablation, Table 10, robustness (:meth:`steps`)
    side_steps: dict[str, int]           # per algorithm: hyperparameter sensitivity and obstacle density
    seeds: tuple[int, ...]
    side_seeds: tuple[int, ...]          # robustness, hyperparameters, density (paper: 3 seeds)
    robustness: tuple[str, ...]          # conditions, see ROBUSTNESS
    ablation_seeds: tuple[int, ...]
    learning_rates: tuple[float, ...]
    batch_sizes: tuple[int, ...]
    buffer_sizes: tuple[int, ...]
    obstacle_counts: tuple[int, ...]
    eval_episodes: int
    paper_budget_steps: int              # the side experiments are also evaluated at this step count
    curve_every: int
    side_algos: tuple[str, ...] | None = None  # algorithms swept in Figures 4–5 (None: all; the others: default values only)
    ablation_modes: tuple[str, ...] = ("full", "no_energy", "no_bat_scale", "standard")   # Figure 2
    reduced: tuple[str, ...] = ()        # what this scale cuts compared to the paper (for the report)
    #: per algorithm, the quadrotor cells; None: each algorithm's measured default budget on the quadrotor
    #: (its ``DEFAULT_STEPS``, :func:`piezonav.agents.registry.default_steps`), what ``piezonav train`` trains
    quadrotor_steps: dict[str, int] | None = None
    standard_seeds: tuple[int, ...] | None = None   # Table 10's standard-reward row (None: seeds)
    checkpoint_every: int = 20_000       # env steps per chunk: a checkpoint, and where runs may move between cores
    #: seeds a side the harvest-bonus cells' sequential design may grow to (0: no stage 2, the pilot only;
    #: :mod:`piezonav.experiments.sequential`)
    stage2_max_seeds: int = 0

    def steps(self, algo: str, cells: str = "main") -> int:
        """Env steps per run of ``algo``'s ``cells`` (``main``, ``side``, ``quadrotor``): this scale's budget for it;
        for an algorithm it sets none (and on the quadrotor without ``quadrotor_steps``) the algorithm's measured
        default budget there (its ``DEFAULT_STEPS``, :func:`piezonav.agents.registry.default_steps`), what
        ``piezonav train`` trains."""
        from piezonav.agents.registry import default_steps

        budgets = {"main": self.main_steps, "side": self.side_steps, "quadrotor": self.quadrotor_steps}[cells]
        if budgets and algo in budgets:
            return budgets[algo]
        return default_steps(algo, "quadrotor" if cells == "quadrotor" else "point-mass")

    def sweeps(self, algo: str) -> bool:
        """Whether Figures 4–5 sweep ``algo`` (else only its default values run)."""
        return self.side_algos is None or algo in self.side_algos


#: Robustness conditions (Figure 3b): label → (sensor noise std, wind std m/s²).
ROBUSTNESS = {"clean": (0.0, 0.0), "noise_5": (0.05, 0.0), "noise_10": (0.10, 0.0), "wind_0.5": (0.0, 0.5),
              "noise_5_wind_0.3": (0.05, 0.3)}

#: The cap of the harvest-bonus cells' sequential design at full scale: 20 seeds a side (the pilot's 5 and at most
#: 15 more). Assumption, a compute bound: it adds at most 2 × 15 = 30 runs per vehicle (six times the pilot's 10),
#: and with 20 a side Student's t already has 80 % power for a difference of 0.91 pilot standard deviations; an
#: effect the cap cannot detect is left to the TOST and the interval, which the report prints either way.
STAGE2_MAX_SEEDS = 20

#: ``quick`` gives SAC and DQN the budget where every seed of a 5-seed learning-speed study has settled above
#: 80 % success by 75 % of it: SAC 100k, DQN 300k; PPO gets SAC's budget (its default is still taking off there).
#: Study: ``benchmarks/studies/learning_speed.py`` (``benchmarks/studies/README.md``, "SAC", "DQN", "PPO on the
#: point mass"). Every cell of
#: an algorithm trains at that budget, so each algorithm is one compiled program. SAC's cells are cut to the
#: main comparison and the harvest bonus (2 seeds each) and one standard-reward seed (the ablation and Table
#: 10's standard row); the other side cells share those runs. Chunks of 10k steps let the runs of an uneven
#: split move between the cores. Its quadrotor cells (``--dynamics quadrotor``) train 200k steps, where SAC
#: on the quadrotor has taken off ("SAC on the quadrotor"). Timings: ``benchmarks/reproduce/bench_reproduce.py``
#: (``benchmarks/reproduce/README.md``).
SCALE = {
    "full": Scale(same_steps(200_000), same_steps(200_000), PAPER_SEEDS, PAPER_SEEDS[:3], tuple(ROBUSTNESS),
                  PAPER_SEEDS, (1e-4, 3e-4, 1e-3), (32, 64, 128), (10_000, 40_000, 100_000), (4, 8, 12, 16), 40,
                  50_000, 5_000, stage2_max_seeds=STAGE2_MAX_SEEDS),
    "quick": Scale({"sac": 100_000, "ppo": 100_000, "dqn": 300_000}, {"sac": 100_000, "ppo": 100_000, "dqn": 300_000},
                   PAPER_SEEDS[:2], PAPER_SEEDS[:1], ("clean",), PAPER_SEEDS[:1],
                   (1e-3,), (64,), (40_000,), (8,), 20, 50_000, 5_000, side_algos=("sac",),
                   ablation_modes=("full", "standard"), standard_seeds=PAPER_SEEDS[:1], checkpoint_every=10_000,
                   reduced=("100k training steps per run for SAC and PPO, 300k for DQN (paper: 200k; its "
                            "Figures 4–5: 50k, evaluated here from the 50k snapshot)",
                            "2 seeds in the main comparison and the harvest-bonus rows (paper: 5), 1 seed in the "
                            "ablation and Table 10's standard row (paper: 5)",
                            "2 of the 4 reward modes in the ablation (full, standard), the clean condition only in "
                            "the robustness experiment (paper: 5 conditions)",
                            "Figures 4–5 at the default values only (learning rate, batch and buffer size, 8 "
                            "obstacles): no sweep",
                            "20 evaluation episodes per seed (paper: 40)"),
                   quadrotor_steps=same_steps(200_000)),
}


#: The hyperparameters Figure 4 sweeps (their values: :class:`Scale`'s ``learning_rates``, ``batch_sizes``,
#: ``buffer_sizes``).
SWEEPS = ("lr", "batch_size", "buffer_size")


def _agent_override(algo: str, name: str, value) -> dict | None:
    """Agent-config override for a hyperparameter value (the algorithm's ``sweep_override``), or None if it does not
    apply to ``algo``."""
    from piezonav.agents.registry import get_algorithm

    if name not in SWEEPS:
        raise ValueError(f"unknown hyperparameter {name!r}")
    return get_algorithm(algo).sweep_override(name, value)


def experiment_matrix(scale: str = "full", agent_preset: str = "default", dynamics: str = "point-mass",
                      sensors: str = "paper") -> list[Cell]:
    """Every cell of the paper's Sections 4–5 at ``scale`` (``full``: the paper's; ``quick``: reduced);
    ``dynamics="quadrotor"`` adds the main, ablation and Table 10 cells on the quadrotor; ``sensors="body"`` the
    main comparison on the body-fixed sensor layout (:data:`MATRIX_SENSORS`), on every vehicle of the matrix."""
    require_choice("scale", scale, SCALES)
    require_choice("agent_preset", agent_preset, AGENT_PRESETS)
    require_choice("dynamics", dynamics, MATRIX_DYNAMICS)
    require_choice("sensors", sensors, MATRIX_SENSORS)
    s = SCALE[scale]
    cell = functools.partial(_cell, agent_preset)
    cells = [*_main_cells(s, cell), *_sac_cells(s, cell), *_hyperparameter_cells(s, cell, agent_preset),
             *_density_cells(s, cell)]
    if sensors == "body":
        cells += [cell(BODY_SENSORS, algo, algo, s.seeds, s.steps(algo), {**ENERGY, "sensors": "body"})
                  for algo in algorithms()]
    if dynamics == "quadrotor":
        cells += _quadrotor_cells(s, cell, cells)
    return cells


def _cell(preset: str, experiment: str, label: str, algo: str, seeds, steps: int, env: dict, agent: dict | None = None):
    return Cell(experiment, label, algo, tuple(seeds), steps, dict(env), dict(agent or {}), preset)


def _main_cells(s: Scale, cell) -> list[Cell]:
    """The main comparison (Tables 11–13, Figure 1) and the harvest-bonus SAC row of Tables 10 and 13."""
    cells = [cell("main", algo, algo, s.seeds, s.steps(algo), ENERGY) for algo in algorithms()]
    return cells + [cell("main", "sac_harvest", "sac", s.seeds, s.steps("sac"), {"reward_mode": "full", "harvest_bonus": 1.0})]


def _sac_cells(s: Scale, cell) -> list[Cell]:
    """SAC's experiments: the reward ablation (Figure 2), the harvest-aware comparison (Table 10) and robustness
    (Figure 3b, side seeds)."""
    sac_steps = s.steps("sac")
    cells = [cell("ablation", mode, "sac", s.ablation_seeds, sac_steps, {"reward_mode": mode, "harvest_bonus": 0.0})
             for mode in s.ablation_modes]
    cells.append(cell("harvest", "standard", "sac", s.standard_seeds or s.seeds, sac_steps,
                      {"reward_mode": "standard", "harvest_bonus": 0.0}))
    cells.append(cell("harvest", "energy_no_bonus", "sac", s.seeds, sac_steps, ENERGY))
    cells.append(cell("harvest", "energy_bonus", "sac", s.seeds, sac_steps, {"reward_mode": "full", "harvest_bonus": 1.0}))
    for label in s.robustness:
        noise, wind = ROBUSTNESS[label]
        env = dict(ENERGY)
        if noise:
            env["noise_std"] = noise
        if wind:
            env["wind_std"] = wind
        cells.append(cell("robustness", label, "sac", s.side_seeds, sac_steps, env))
    return cells


def _hyperparameter_cells(s: Scale, cell, agent_preset: str) -> list[Cell]:
    """Hyperparameter sensitivity (Figure 4): side seeds and steps; the algorithms :meth:`Scale.sweeps` leaves out
    only at their default values."""
    cells = []
    for algo in algorithms():
        preset_config = agent_config(algo, {}, agent_preset)
        for name, values in zip(SWEEPS, (s.learning_rates, s.batch_sizes, s.buffer_sizes), strict=True):
            for v in values:
                agent = _agent_override(algo, name, v)
                if agent is None:
                    continue
                if agent_config(algo, agent, agent_preset) != preset_config and not s.sweeps(algo):
                    continue
                cells.append(cell("hyperparameters", f"{algo}/{name}={v:g}", algo, s.side_seeds, s.steps(algo, "side"),
                                  ENERGY, agent))
    return cells


def _density_cells(s: Scale, cell) -> list[Cell]:
    """Obstacle density (Figure 5): side seeds and steps; outside :meth:`Scale.sweeps` only the default 8 obstacles."""
    return [cell("density", f"{algo}/{n}", algo, s.side_seeds, s.steps(algo, "side"), {**ENERGY, "num_obstacles": n})
            for algo in algorithms() for n in s.obstacle_counts
            if n == ENV_DEFAULTS["num_obstacles"] or s.sweeps(algo)]


def _quadrotor_cells(s: Scale, cell, point_mass: list[Cell]) -> list[Cell]:
    """The main, ablation and Table 10 cells again on the quadrotor, and SAC's quadrotor robustness pair."""
    cells = [Cell(QUADROTOR_PREFIX + c.experiment, c.label, c.algo, c.seeds, s.steps(c.algo, "quadrotor"),
                  {**c.env, "dynamics": "quadrotor"}, c.agent, c.preset)
             for c in point_mass if c.experiment in QUADROTOR_EXPERIMENTS]
    for label, dr in (("nominal", {}), ("randomised", QUADROTOR_RANDOMISED)):
        cells.append(cell(QUADROTOR_PREFIX + QUADROTOR_ROBUSTNESS, label, "sac", s.seeds, s.steps("sac", "quadrotor"),
                          {**ENERGY, "dynamics": "quadrotor", **dr}))
    return cells


def point_mass_twin(cell_name: str) -> str | None:
    """The point-mass cell a quadrotor cell repeats (``quadrotor-main/sac`` → ``main/sac``; None for the
    quadrotor's own robustness pair)."""
    if not cell_name.startswith(QUADROTOR_PREFIX):
        raise ValueError(f"cell = {cell_name!r} is not a quadrotor cell (no {QUADROTOR_PREFIX!r} prefix)")
    twin = cell_name[len(QUADROTOR_PREFIX):]
    return None if twin.startswith(QUADROTOR_ROBUSTNESS + "/") else twin


@dataclass(frozen=True)
class Run:
    key: str
    algo: str
    agent: dict          # the complete agent config
    env: dict
    steps: int
    seed: int


@dataclass(frozen=True)
class Batch:
    """Runs that share one compiled program (same algorithm, static agent config and steps)."""

    key: str
    algo: str
    steps: int
    runs: tuple[Run, ...]

    @property
    def dynamics(self) -> str:
        return self.runs[0].env["dynamics"]

    @property
    def sensors(self) -> str:
        return self.runs[0].env.get("sensors", "paper")

    def describe(self) -> str:
        labels = sorted({json.dumps(_traced_part(r), sort_keys=True) for r in self.runs})
        on = ("" if self.dynamics == "point-mass" else f" on the {self.dynamics}") + (
            "" if self.sensors == "paper" else f", {self.sensors} sensors")
        configs = f"{len(labels)} agent config" + ("s" if len(labels) > 1 else "")
        return f"{self.algo} × {len(self.runs)} runs × {self.steps:,} steps{on} ({configs})"


def _traced_part(run: Run) -> dict:
    from piezonav.agents.registry import get_algorithm

    static = get_algorithm(run.algo).STATIC_FIELDS
    return {k: v for k, v in run.agent.items() if k not in static}


def plan_batches(cells: list[Cell]) -> list[Batch]:
    """Deduplicate the cells' runs and group them into batches, in a deterministic order."""
    runs: dict[str, Run] = {}
    for c in cells:
        conf = c.config_dict()
        for seed, key in zip(c.seeds, c.run_keys(), strict=True):
            runs.setdefault(key, Run(key, c.algo, conf, canonical_env(c.env), c.steps, seed))
    groups: dict[str, list[Run]] = {}
    for r in runs.values():
        groups.setdefault(batch_key(r.algo, r.agent, r.steps, r.env["dynamics"], r.env.get("sensors", "paper")),
                          []).append(r)
    batches = [Batch(k, rs[0].algo, rs[0].steps, tuple(sorted(rs, key=lambda r: r.key))) for k, rs in groups.items()]
    return sorted(batches, key=lambda b: (-b.steps * len(b.runs), b.key))

