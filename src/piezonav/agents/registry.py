"""The algorithms by name, what each must provide (:class:`Algorithm`), and their configs: the presets
(``default``: measured best on this env; ``paper``: Table 9), overrides, and the split of a config into the static
part that identifies a compiled program and the settings traced per run.

Everything that differs between algorithms is a member of the protocol — its display name, its action space,
its actor's output head, how the experiment matrix's sweeps map onto its config — so no caller switches on an
algorithm's name: a new algorithm is one module and one entry of :data:`ALGORITHMS`."""

from __future__ import annotations

import dataclasses
from typing import Any, Protocol

from piezonav.agents import dqn, ppo, sac
from piezonav.agents.common import config_from_dict
from piezonav.agents.precision import resolve_config


class Algorithm(Protocol):
    """What an algorithm module (:mod:`~piezonav.agents.sac`, :mod:`~piezonav.agents.ppo`,
    :mod:`~piezonav.agents.dqn`) provides to the training driver, evaluation, the policy export, the CLI, the
    experiment matrix and the report. ``cfg`` is its ``Config``; ``hp`` and ``lrs`` the traced settings and learning
    rates of one run; every function but ``sweep_override`` is pure and jit/vmap-able; ``sweep_override(name, value)``
    is the config override for value ``value`` of the experiment matrix's sweep ``name`` (Figure 4: ``lr``,
    ``batch_size``, ``buffer_size``), None where that sweep does not apply."""

    LABEL: str                            # display name in reports, help and plots ("SAC")
    DISCRETE: bool                        # its env's action space: True = discrete actions (env ``discrete=True``)
    ACTOR_HEAD: str                       # actor output → deterministic action, for the ONNX export
                                          # (:data:`piezonav.agents.policy.ONNX_HEADS`)
    Config: type                          # frozen dataclass of every hyperparameter, the paper's defaults
    PRESETS: dict[str, dict[str, Any]]    # "default" and "paper": overrides of Config
    DYNAMICS_DEFAULTS: dict[str, dict[str, Any]]  # per vehicle (env ``dynamics``): overrides of the default preset
    DEFAULT_STEPS: dict[str, int]         # per vehicle: env steps per run of the default preset when none are given
    STATIC_FIELDS: tuple[str, ...]        # the Config fields that shape the program; the rest are traced per run
    AUTO_MATMUL_DTYPES: tuple[str, ...]   # the precisions matmul_dtype = "auto" may choose from

    def steps_per_iteration(self, cfg) -> int: ...
    def hyperparams(self, cfg) -> dict: ...
    def learning_rates(self, cfg) -> dict: ...
    def init(self, cfg, env, key, env_params, hp: dict, lrs: dict) -> Any: ...
    def iteration(self, cfg, env, state, env_params, t) -> tuple[Any, dict]: ...
    def policy_params(self, state) -> Any: ...
    def actor_network(self, cfg, env) -> Any: ...
    def deterministic_action(self, cfg, env, params, obs) -> Any: ...
    def sweep_override(self, name: str, value) -> dict | None: ...


#: What :class:`Algorithm` asks of a module, by name (checked by the tests on every registered algorithm).
ALGORITHM_MEMBERS = ("LABEL", "DISCRETE", "ACTOR_HEAD", "Config", "PRESETS", "DYNAMICS_DEFAULTS", "DEFAULT_STEPS",
                     "STATIC_FIELDS", "AUTO_MATMUL_DTYPES", "steps_per_iteration", "hyperparams", "learning_rates", "init",
                     "iteration", "policy_params", "actor_network", "deterministic_action", "sweep_override")
#: The algorithms by name, in the order every listing uses (reports, the matrix, the CLI): the paper's.
ALGORITHMS = {"sac": sac, "ppo": ppo, "dqn": dqn}


PRESET_NAMES = ("default", "paper")


def get_algorithm(name: str):
    """The module of algorithm ``name`` (a one-line ``ValueError`` naming the registered ones otherwise)."""
    if name not in ALGORITHMS:
        raise ValueError(f"algo = {name!r} is invalid; allowed: {', '.join(ALGORITHMS)}")
    return ALGORITHMS[name]


def dynamics_defaults(algo: str, dynamics: str = "point-mass", preset: str = "default") -> dict:
    """What the ``default`` preset changes on vehicle ``dynamics`` (measured there; nothing for ``paper``)."""
    return dict(get_algorithm(algo).DYNAMICS_DEFAULTS.get(dynamics, {})) if preset == "default" else {}


#: The paper's training budget (Table 9), every algorithm: what the ``paper`` preset trains.
PAPER_STEPS = 200_000


def default_steps(algo: str, dynamics: str = "point-mass", preset: str = "default") -> int:
    """Env steps per run when none are given: the paper's 200k for ``paper``; for ``default`` the algorithm's
    measured budget on vehicle ``dynamics``."""
    return get_algorithm(algo).DEFAULT_STEPS.get(dynamics, PAPER_STEPS) if preset == "default" else PAPER_STEPS


def make_config(algo: str, overrides: dict | None = None, preset: str = "default", dynamics: str = "point-mass",
                resolve: bool = True):
    """The algorithm's config: the named preset (``default``: measured best; ``paper``: Table 9), the default
    preset's changes for the vehicle ``dynamics`` (:func:`dynamics_defaults`), then ``overrides``.

    ``resolve``: replace ``matmul_dtype = "auto"`` by this machine's pick (:func:`~piezonav.agents.precision.
    resolve_config`), the config to train with here; False keeps the request, what identifies a run on any machine
    (the experiment matrix's run keys) and what a run trained elsewhere or resumed resolves for itself.
    """
    if preset not in PRESET_NAMES:
        raise ValueError(f"preset = {preset!r} is invalid; allowed: {', '.join(PRESET_NAMES)}")
    mod = get_algorithm(algo)
    fields = {**mod.PRESETS[preset], **dynamics_defaults(algo, dynamics, preset), **dict(overrides or {})}
    cfg = config_from_dict(mod.Config, fields)
    return resolve_config(cfg, mod.AUTO_MATMUL_DTYPES) if resolve else cfg


def config_to_dict(cfg) -> dict:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(cfg).items()}


def static_config(algo_mod, cfg):
    """``cfg`` with every traced field at its class default: what identifies the compiled program."""
    defaults = algo_mod.Config()
    return dataclasses.replace(cfg, **{f.name: getattr(defaults, f.name) for f in dataclasses.fields(cfg)
                                       if f.name not in algo_mod.STATIC_FIELDS})


def per_run_configs(algo_mod, config, num_runs: int) -> list:
    """One config per run (``config`` may be one shared config or a list; None: the ``default`` preset); all
    must share one program."""
    default = config_from_dict(algo_mod.Config, algo_mod.PRESETS["default"]) if config is None else config
    cfgs = list(config) if isinstance(config, list | tuple) else [default] * num_runs
    cfgs = [resolve_config(c, algo_mod.AUTO_MATMUL_DTYPES) for c in cfgs]
    if len(cfgs) != num_runs:
        raise ValueError(f"got {len(cfgs)} agent configs for {num_runs} seeds")
    first = static_config(algo_mod, cfgs[0])
    for c in cfgs[1:]:
        if static_config(algo_mod, c) != first:
            diff = [f for f in algo_mod.STATIC_FIELDS if getattr(c, f) != getattr(cfgs[0], f)]
            raise ValueError(f"agent configs differ in static field(s) {', '.join(diff)}: such runs cannot "
                             "train in one program; train them separately")
    return cfgs
