"""Soft Actor-Critic (Haarnoja et al. 2018), paper §3.4.3, CleanRL ``sac_continuous_action.py`` shape.

One env per seed, one gradient update per env step after a warm-up of uniformly random actions.

* Actor: MLP → (mean, log σ), log σ clipped to [log_std_min, log_std_max]; action a = tanh(mean + σ·ε),
  trained through the reparameterisation trick, with the exact tanh log-density correction
  log π(a) = log N(u) − Σ log(1 − tanh²u) (see :mod:`piezonav.agents.networks`).
* Twin critics Q₁, Q₂ (stacked parameters, vmapped), Polyak-averaged targets (τ).
* Target: y = r + γ·(1 − terminated)·(min Q̄(s′, a′) − α·log π(a′|s′)), a′ ~ π(·|s′), where s′ is
  ``info["final_obs"]`` at an episode end: truncation (time limit) bootstraps, termination does not.
* α fixed (paper: 0.2) or tuned towards the target entropy −|A| (``autotune_alpha``, Haarnoja et al.
  2018b), starting from ``alpha``.
* ``n_step`` (paper: 1): r is the discounted sum of up to n rewards from the buffer (cut at the
  episode's end) and γ becomes γ^m for the m rewards summed; the entropy terms of the intermediate
  steps are left out, as is usual for n-step SAC.

Observations are used as the env gives them (the nav env normalises its own); rewards are multiplied by
``reward_scale`` before they enter the buffer.

Static and traced settings: the fields under "static" fix array shapes or the program's structure; the
others are *traced*, stored per run in the training state (``state.hp``, learning rates in the optimiser
states through ``optax.inject_hyperparams``), so runs that differ only in them train in one compiled
program (:mod:`piezonav.agents.runner`).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import optax

from piezonav.agents.common import (
    check_common,
    check_update_every,
    episode_log,
    make_optimizer,
    traced_values,
    tree_select,
    update_due,
)
from piezonav.agents.networks import MATMUL_DTYPES, MLP, open_uniform, squashed_gaussian, standard_normal
from piezonav.agents.offpolicy import step_into_replay, updates_start
from piezonav.agents.replay import ReplayBuffer, Transition, replay_init, replay_sample_nstep_at
from piezonav.pytrees import pytree_dataclass
from piezonav.validation import check

#: What the algorithm is called, which action space it acts in and how its actor's output becomes the
#: deterministic action (:class:`piezonav.agents.registry.Algorithm`).
LABEL = "SAC"
DISCRETE = False
ACTOR_HEAD = "tanh_first_half"     # the actor outputs (mean, log σ); the action is tanh(mean)


def sweep_override(name: str, value) -> dict | None:
    """The config override for value ``value`` of the experiment matrix's sweep ``name``: ``lr``, ``batch_size`` and
    ``buffer_size`` are fields of the config."""
    return {name: value}


@dataclass(frozen=True)
class SACConfig:
    """Field defaults are the paper's Table 9 (``--preset paper``); :data:`PRESETS` holds the others."""

    # static
    hidden: tuple[int, ...] = (128, 128)
    buffer_size: int = 40_000
    batch_size: int = 64
    warmup_steps: int = 1_500         # uniformly random actions, no updates, until this many transitions
    max_grad_norm: float = 0.0        # 0 = no clipping
    update_every: int = 1              # env steps per gradient update (SB3's train_freq; paper: every step)
    max_n_step: int = 10              # transitions the n-step sampler reads (n_step ≤ max_n_step)
    matmul_dtype: str = "float32"     # or "bfloat16", "bfloat16_all" (mixed precision, piezonav.agents.networks)
    # traced
    lr: float = 3e-4                  # actor and critic Adam
    gamma: float = 0.99
    tau: float = 0.005                # Polyak coefficient for the target critics
    alpha: float = 0.2                # entropy temperature (initial value if autotuned)
    autotune_alpha: bool = False
    alpha_lr: float = 3e-4
    log_std_min: float = -5.0
    log_std_max: float = 2.0
    reward_scale: float = 1.0
    n_step: int = 1                   # paper: one-step targets

    def __post_init__(self):
        check_common(self)
        check(0.0 < self.tau <= 1.0, "tau", self.tau, "(0, 1]")
        check(self.buffer_size >= self.batch_size > 0, "buffer_size/batch_size",
              (self.buffer_size, self.batch_size), "buffer_size >= batch_size > 0")
        check(isinstance(self.warmup_steps, int) and self.warmup_steps >= 0, "warmup_steps", self.warmup_steps,
              "integer >= 0")
        check(self.alpha > 0, "alpha", self.alpha, "> 0")
        check(self.alpha_lr > 0, "alpha_lr", self.alpha_lr, "> 0")
        check(isinstance(self.autotune_alpha, bool), "autotune_alpha", self.autotune_alpha, "true or false")
        check(self.log_std_min < self.log_std_max, "log_std_min", self.log_std_min, "< log_std_max")
        check_update_every(self)
        check(self.max_grad_norm >= 0, "max_grad_norm", self.max_grad_norm, ">= 0")
        check(isinstance(self.max_n_step, int) and 1 <= self.max_n_step <= 64, "max_n_step", self.max_n_step,
              "integer in [1, 64]")
        check(isinstance(self.n_step, int) and 1 <= self.n_step <= self.max_n_step, "n_step", self.n_step,
              f"integer in [1, max_n_step = {self.max_n_step}]")
        check(self.matmul_dtype in (*MATMUL_DTYPES, "auto"), "matmul_dtype", self.matmul_dtype,
              ", ".join((*MATMUL_DTYPES, "auto")))


Config = SACConfig
STATIC_FIELDS = ("hidden", "buffer_size", "batch_size", "warmup_steps", "max_grad_norm", "update_every",
                 "max_n_step", "matmul_dtype")

#: Named configurations. ``paper``: Table 9 exactly. ``default``: the configuration that learns the navigation
#: env soonest and surely: n-step targets with α tuned towards the target entropy −|A|, lr 1e-3 with 10-step
#: targets, one update every second env step. Studies: ``benchmarks/studies/study_agents.py`` and
#: ``benchmarks/studies/learning_speed.py`` (``benchmarks/studies/README.md``, "Agent settings" and "SAC").
#: ``matmul_dtype = "auto"``: the fastest precision on this CPU (:mod:`piezonav.agents.precision`).
PRESETS = {
    "paper": {},
    "default": {"n_step": 10, "lr": 1e-3, "autotune_alpha": True, "update_every": 2, "matmul_dtype": "auto"},
}
#: Per vehicle, what the default preset changes: nothing (on the quadrotor the default learns: study
#: ``benchmarks/studies/learning_speed.py``, ``benchmarks/studies/README.md``, "SAC on the quadrotor").
DYNAMICS_DEFAULTS: dict[str, dict] = {}
#: Env steps per run the default preset trains when none are given, per vehicle: 200k (the paper's) on both; on the
#: quadrotor, study ``benchmarks/studies/learning_speed.py`` (``benchmarks/studies/README.md``, "SAC on the quadrotor").
DEFAULT_STEPS: dict[str, int] = {"point-mass": 200_000, "quadrotor": 200_000}
#: Precisions ``matmul_dtype = "auto"`` chooses from (:mod:`piezonav.agents.precision`): all three learn as
#: well as float32 (studies: ``benchmarks/studies/study_agents.py``, "Agent settings"; ``benchmarks/peers/bench_agents.py``,
#: ``benchmarks/peers/README.md``, "bf16 weight gradients").
AUTO_MATMUL_DTYPES = ("float32", "bfloat16", "bfloat16_all")


@pytree_dataclass
class SACState:
    actor_params: dict
    critic_params: dict          # two critics stacked on a leading axis
    target_params: dict
    actor_opt: optax.OptState    # holds the learning rate (inject_hyperparams)
    critic_opt: optax.OptState
    log_alpha: jnp.ndarray
    alpha_opt: optax.OptState
    hp: dict                     # the traced settings of this run
    buffer: ReplayBuffer
    env_state: object
    obs: jnp.ndarray
    key: jnp.ndarray


def steps_per_iteration(cfg) -> int:
    return 1


def hyperparams(cfg: SACConfig) -> dict:
    return traced_values(cfg, STATIC_FIELDS, ints=("n_step",), drop=("lr", "alpha_lr"))


def _nets(cfg, env):
    actor = MLP(out=2 * env.action_size, hidden=cfg.hidden, out_scale=0.01, matmul_dtype=cfg.matmul_dtype)
    critic = MLP(out=1, hidden=cfg.hidden, out_scale=1.0, matmul_dtype=cfg.matmul_dtype)
    return actor, critic


def actor_network(cfg, env) -> MLP:
    return _nets(cfg, env)[0]


def actor_dist(hp: dict, actor: MLP, params, obs):
    out = actor.apply(params, obs)
    mean, log_std = jnp.split(out, 2, axis=-1)
    return mean, jnp.clip(log_std, hp["log_std_min"], hp["log_std_max"])


def deterministic_action(cfg, env, actor_params, obs):
    return jnp.tanh(jnp.split(actor_network(cfg, env).apply(actor_params, obs), 2, axis=-1)[0])


def policy_params(state: SACState):
    return state.actor_params


def init(cfg: SACConfig, env, key, env_params, hp: dict, lrs: dict) -> SACState:
    """A fresh state; ``hp`` and ``lrs`` (``lr``, ``alpha_lr``) are this run's traced values."""
    if env.discrete:
        raise ValueError("SAC needs a continuous-action env (discrete=False)")
    actor, critic = _nets(cfg, env)
    k_a, k_c, k_env, key = jax.random.split(key, 4)
    obs, env_state = env.reset(k_env, env_params)
    act0 = jnp.zeros((env.action_size,), jnp.float32)
    actor_params = actor.init(k_a, obs)
    critic_params = jax.vmap(critic.init, in_axes=(0, None))(jax.random.split(k_c, 2), jnp.concatenate([obs, act0]))
    log_alpha = jnp.log(hp["alpha"])
    example = Transition(obs=obs, action=act0, reward=jnp.float32(0), next_obs=obs,
                         terminated=jnp.float32(0), done=jnp.float32(0))
    return SACState(
        actor_params=actor_params, critic_params=critic_params, target_params=critic_params,
        actor_opt=make_optimizer(lrs["lr"], cfg.max_grad_norm).init(actor_params),
        critic_opt=make_optimizer(lrs["lr"], cfg.max_grad_norm).init(critic_params),
        log_alpha=log_alpha, alpha_opt=make_optimizer(lrs["alpha_lr"], 0.0).init(log_alpha), hp=hp,
        buffer=replay_init(example, cfg.buffer_size), env_state=env_state, obs=obs, key=key)


def learning_rates(cfg: SACConfig) -> dict:
    return {"lr": cfg.lr, "alpha_lr": cfg.alpha_lr}


def _twin_q(critic: MLP, params, obs, action):
    x = jnp.concatenate([obs, action], axis=-1)
    return jax.vmap(critic.apply, in_axes=(0, None))(params, x)[..., 0]   # (2, batch)


def update(cfg, env, s: SACState, key) -> SACState:
    """One critic + actor (+ α) gradient step and a Polyak target update on a sampled batch."""
    actor, critic = _nets(cfg, env)
    hp = s.hp
    opt = make_optimizer(0.0, cfg.max_grad_norm)       # the learning rates come from the states
    n, n_act = cfg.batch_size, env.action_size
    u = open_uniform(key, (n + 2 * n * n_act,))               # batch positions and noise in one draw
    b = replay_sample_nstep_at(s.buffer, 0.5 * (u[:n] + 1.0), cfg.max_n_step, hp["gamma"], hp["n_step"])
    alpha = jnp.exp(s.log_alpha)
    noise_next, noise_pi = standard_normal(u[n:]).reshape(2, n, n_act)

    mean2, log_std2 = actor_dist(hp, actor, s.actor_params, b.next_obs)
    a2, logp2 = squashed_gaussian(mean2, log_std2, noise_next)
    q_next = jnp.min(_twin_q(critic, s.target_params, b.next_obs, a2), axis=0) - alpha * logp2
    y = jax.lax.stop_gradient(b.reward + b.discount * (1.0 - b.terminated) * q_next)

    def critic_loss(cp):
        q = _twin_q(critic, cp, b.obs, b.action)
        return jnp.sum(jnp.mean((q - y) ** 2, axis=1))

    c_grads = jax.grad(critic_loss)(s.critic_params)
    c_upd, critic_opt = opt.update(c_grads, s.critic_opt, s.critic_params)
    critic_params = optax.apply_updates(s.critic_params, c_upd)

    def actor_loss(ap):
        mean, log_std = actor_dist(hp, actor, ap, b.obs)
        a, logp = squashed_gaussian(mean, log_std, noise_pi)
        q = jnp.min(_twin_q(critic, critic_params, b.obs, a), axis=0)
        return jnp.mean(alpha * logp - q), logp

    a_grads, logp = jax.grad(actor_loss, has_aux=True)(s.actor_params)
    a_upd, actor_opt = opt.update(a_grads, s.actor_opt, s.actor_params)
    actor_params = optax.apply_updates(s.actor_params, a_upd)

    target_entropy = -float(env.action_size)
    ent = jax.lax.stop_gradient(logp + target_entropy)
    g = jax.grad(lambda la: -jnp.mean(la * ent))(s.log_alpha)
    upd, alpha_opt = make_optimizer(0.0, 0.0).update(g, s.alpha_opt, s.log_alpha)
    tuned = hp["autotune_alpha"] > 0
    log_alpha = jnp.where(tuned, optax.apply_updates(s.log_alpha, upd), s.log_alpha)
    alpha_opt = tree_select(tuned, alpha_opt, s.alpha_opt)

    target_params = optax.incremental_update(critic_params, s.target_params, hp["tau"])
    return s.replace(actor_params=actor_params, critic_params=critic_params, target_params=target_params,
                     actor_opt=actor_opt, critic_opt=critic_opt, log_alpha=log_alpha, alpha_opt=alpha_opt)


def iteration(cfg, env, s: SACState, env_params, t):
    """Env step ``t`` (random during warm-up, else a policy sample), then once warm one update every ``update_every`` steps.

    ``t`` is the batch's step count, the same for every run, so the warm-up test is an unbatched
    ``lax.cond``: no update is computed (and no learner state copied) before it.
    """
    actor = actor_network(cfg, env)
    key, k_act, k_env, k_upd = jax.random.split(s.key, 4)
    u = open_uniform(k_act, (2, env.action_size))             # policy noise and the warm-up action, one draw
    mean, log_std = actor_dist(s.hp, actor, s.actor_params, s.obs)
    a_pi, _ = squashed_gaussian(mean, log_std, standard_normal(u[0]))
    action = jnp.where(t < cfg.warmup_steps, u[1], a_pi)

    s, info = step_into_replay(env, env_params, s, action, k_env)
    s = s.replace(key=key)
    s = jax.lax.cond(update_due(cfg, t, updates_start(cfg)), lambda st: update(cfg, env, st, k_upd),
                     lambda st: st, s)
    return s, episode_log(info)
