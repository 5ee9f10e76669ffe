"""Soft Actor-Critic (Haarnoja et al. 2018), paper §3.4.3, CleanRL ``sac_continuous_action.py`` shape.

One env per seed, one gradient update per env step after a warm-up of uniformly random actions.

* Actor: MLP → (mean, log σ), log σ clipped to [log_std_min, log_std_max]; action a = tanh(mean + σ·ε),
  trained through the reparameterisation trick, with the exact tanh log-density correction
  log π(a) = log N(u) − Σ log(1 − tanh²u) (see :mod:`piezonav.agents.networks`).
* Twin critics Q₁, Q₂ (stacked parameters, vmapped), Polyak-averaged targets (τ).
* Target: y = r + γ·(1 − terminated)·(min Q̄(s′, a′) − α·log π(a′|s′)), a′ ~ π(·|s′), where s′ is
  ``info["final_obs"]`` at an episode end: truncation (time limit) bootstraps, termination does not.
* α fixed (paper: 0.2) or tuned towards the target entropy −|A| (``autotune_alpha``).
* ``n_step`` (default 1, the paper's): with n > 1, r is the discounted sum of up to n rewards from the
  buffer (cut at the episode's end) and γ becomes γ^m for the m rewards summed; the entropy terms of
  the intermediate steps are left out, as is usual for n-step SAC. On the nav env a single 50 ms action
  changes the return by ≈ 0.2 against Q-values of ±100, and one-step targets barely learn in 200k steps;
  the README's "The agents" section gives the measured effect.

Observations are used as the env gives them (the nav env normalises its own); rewards are multiplied
by ``reward_scale`` (default 1, i.e. untouched) before they enter the buffer.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import optax
from flax import struct

from piezonav.agents.common import check, check_common, episode_log, select_fields
from piezonav.agents.networks import MLP, squashed_gaussian_sample
from piezonav.agents.replay import ReplayBuffer, Transition, replay_add, replay_init, replay_sample_nstep


@dataclass(frozen=True)
class SACConfig:
    hidden: tuple[int, ...] = (128, 128)
    lr: float = 3e-4                  # actor and critic Adam
    gamma: float = 0.99
    tau: float = 0.005                # Polyak coefficient for the target critics
    buffer_size: int = 40_000
    batch_size: int = 64
    warmup_steps: int = 1_500         # uniformly random actions, no updates, until this many transitions
    alpha: float = 0.2                # entropy temperature (initial value if autotuned)
    autotune_alpha: bool = False
    alpha_lr: float = 3e-4
    log_std_min: float = -5.0
    log_std_max: float = 2.0
    reward_scale: float = 1.0
    max_grad_norm: float = 0.0        # 0 = no clipping
    n_step: int = 1                   # paper: one-step targets

    def __post_init__(self):
        check_common(self)
        check(0.0 < self.tau <= 1.0, "tau", self.tau, "(0, 1]")
        check(self.buffer_size >= self.batch_size > 0, "buffer_size/batch_size",
              (self.buffer_size, self.batch_size), "buffer_size >= batch_size > 0")
        check(self.warmup_steps >= 0, "warmup_steps", self.warmup_steps, ">= 0")
        check(self.alpha > 0, "alpha", self.alpha, "> 0")
        check(self.log_std_min < self.log_std_max, "log_std_min", self.log_std_min, "< log_std_max")
        check(self.max_grad_norm >= 0, "max_grad_norm", self.max_grad_norm, ">= 0")
        check(isinstance(self.n_step, int) and self.n_step >= 1, "n_step", self.n_step, "integer >= 1")


Config = SACConfig


@struct.dataclass
class SACState:
    actor_params: dict
    critic_params: dict          # two critics stacked on a leading axis
    target_params: dict
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    log_alpha: jnp.ndarray
    alpha_opt: optax.OptState
    buffer: ReplayBuffer
    env_state: object
    obs: jnp.ndarray
    key: jnp.ndarray
    step: jnp.ndarray            # env steps taken


_LEARNER_FIELDS = ("actor_params", "critic_params", "target_params", "actor_opt", "critic_opt",
                "log_alpha", "alpha_opt")


def steps_per_iteration(cfg: SACConfig) -> int:
    return 1


def _nets(cfg: SACConfig, env):
    actor = MLP(out=2 * env.action_size, hidden=cfg.hidden, out_scale=0.01)
    critic = MLP(out=1, hidden=cfg.hidden, out_scale=1.0)
    return actor, critic


def _optimizer(lr: float, max_grad_norm: float):
    adam = optax.adam(lr)
    return optax.chain(optax.clip_by_global_norm(max_grad_norm), adam) if max_grad_norm > 0 else adam


def actor_network(cfg: SACConfig, env) -> MLP:
    return _nets(cfg, env)[0]


def actor_dist(cfg: SACConfig, actor: MLP, params, obs):
    out = actor.apply(params, obs)
    mean, log_std = jnp.split(out, 2, axis=-1)
    return mean, jnp.clip(log_std, cfg.log_std_min, cfg.log_std_max)


def deterministic_action(cfg: SACConfig, env, actor_params, obs):
    mean, _ = actor_dist(cfg, actor_network(cfg, env), actor_params, obs)
    return jnp.tanh(mean)


def policy_params(state: SACState):
    return state.actor_params


def init(cfg: SACConfig, env, key, env_params) -> SACState:
    if env.discrete:
        raise ValueError("SAC needs a continuous-action env (discrete=False)")
    actor, critic = _nets(cfg, env)
    k_a, k_c1, k_c2, k_env, key = jax.random.split(key, 5)
    obs, env_state = env.reset(k_env, env_params)
    act0 = jnp.zeros((env.action_size,), jnp.float32)
    actor_params = actor.init(k_a, obs)
    critic_params = jax.tree.map(lambda a, b: jnp.stack([a, b]),
                                 critic.init(k_c1, jnp.concatenate([obs, act0])),
                                 critic.init(k_c2, jnp.concatenate([obs, act0])))
    log_alpha = jnp.log(jnp.float32(cfg.alpha))
    example = Transition(obs=obs, action=act0, reward=jnp.float32(0), next_obs=obs,
                         terminated=jnp.float32(0), done=jnp.float32(0))
    return SACState(
        actor_params=actor_params, critic_params=critic_params, target_params=critic_params,
        actor_opt=_optimizer(cfg.lr, cfg.max_grad_norm).init(actor_params),
        critic_opt=_optimizer(cfg.lr, cfg.max_grad_norm).init(critic_params),
        log_alpha=log_alpha, alpha_opt=optax.adam(cfg.alpha_lr).init(log_alpha),
        buffer=replay_init(example, cfg.buffer_size), env_state=env_state, obs=obs, key=key,
        step=jnp.int32(0))


def _twin_q(critic: MLP, params, obs, action):
    x = jnp.concatenate([obs, action], axis=-1)
    return jax.vmap(critic.apply, in_axes=(0, None))(params, x)[..., 0]   # (2, batch)


def update(cfg: SACConfig, env, s: SACState, key) -> SACState:
    """One critic + actor (+ α) gradient step and a Polyak target update on a sampled batch."""
    actor, critic = _nets(cfg, env)
    opt = _optimizer(cfg.lr, cfg.max_grad_norm)
    k_batch, k_next, k_pi = jax.random.split(key, 3)
    b = replay_sample_nstep(s.buffer, k_batch, cfg.batch_size, cfg.n_step, cfg.gamma)
    alpha = jnp.exp(s.log_alpha)

    mean2, log_std2 = actor_dist(cfg, actor, s.actor_params, b.next_obs)
    a2, logp2 = squashed_gaussian_sample(k_next, mean2, log_std2)
    q_next = jnp.min(_twin_q(critic, s.target_params, b.next_obs, a2), axis=0) - alpha * logp2
    y = jax.lax.stop_gradient(b.reward + b.discount * (1.0 - b.terminated) * q_next)

    def critic_loss(cp):
        q = _twin_q(critic, cp, b.obs, b.action)
        return jnp.sum(jnp.mean((q - y) ** 2, axis=1))

    c_grads = jax.grad(critic_loss)(s.critic_params)
    c_upd, critic_opt = opt.update(c_grads, s.critic_opt, s.critic_params)
    critic_params = optax.apply_updates(s.critic_params, c_upd)

    def actor_loss(ap):
        mean, log_std = actor_dist(cfg, actor, ap, b.obs)
        a, logp = squashed_gaussian_sample(k_pi, mean, log_std)
        q = jnp.min(_twin_q(critic, critic_params, b.obs, a), axis=0)
        return jnp.mean(alpha * logp - q), logp

    a_grads, logp = jax.grad(actor_loss, has_aux=True)(s.actor_params)
    a_upd, actor_opt = opt.update(a_grads, s.actor_opt, s.actor_params)
    actor_params = optax.apply_updates(s.actor_params, a_upd)

    log_alpha, alpha_opt = s.log_alpha, s.alpha_opt
    if cfg.autotune_alpha:
        target_entropy = -float(env.action_size)
        ent = jax.lax.stop_gradient(logp + target_entropy)
        g = jax.grad(lambda la: -jnp.mean(la * ent))(s.log_alpha)
        upd, alpha_opt = optax.adam(cfg.alpha_lr).update(g, s.alpha_opt, s.log_alpha)
        log_alpha = optax.apply_updates(s.log_alpha, upd)

    target_params = optax.incremental_update(critic_params, s.target_params, cfg.tau)
    return s.replace(actor_params=actor_params, critic_params=critic_params, target_params=target_params,
                     actor_opt=actor_opt, critic_opt=critic_opt, log_alpha=log_alpha, alpha_opt=alpha_opt)


def iteration(cfg: SACConfig, env, s: SACState, env_params):
    """One env step (random during warm-up, else a policy sample) then one update once warm."""
    actor = actor_network(cfg, env)
    key, k_rand, k_pi, k_env, k_upd = jax.random.split(s.key, 5)
    mean, log_std = actor_dist(cfg, actor, s.actor_params, s.obs)
    a_pi, _ = squashed_gaussian_sample(k_pi, mean, log_std)
    a_rand = jax.random.uniform(k_rand, (env.action_size,), minval=-1.0, maxval=1.0)
    action = jnp.where(s.step < cfg.warmup_steps, a_rand, a_pi)

    obs2, env_state, reward, terminated, truncated, info = env.step(k_env, s.env_state, action, env_params)
    real_next = jnp.where(info["done"], info["final_obs"], obs2)
    tr = Transition(obs=s.obs, action=action, reward=jnp.float32(reward) * cfg.reward_scale,
                    next_obs=real_next, terminated=jnp.asarray(terminated, jnp.float32),
                    done=jnp.asarray(info["done"], jnp.float32))
    s = s.replace(buffer=replay_add(s.buffer, tr), env_state=env_state, obs=obs2, key=key, step=s.step + 1)
    ready = s.step >= max(cfg.warmup_steps, cfg.batch_size)
    s = select_fields(ready, update(cfg, env, s, k_upd), s, _LEARNER_FIELDS)
    return s, episode_log(info)
