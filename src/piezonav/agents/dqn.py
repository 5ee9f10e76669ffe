"""Deep Q-Network (Mnih et al. 2015), paper §3.4.1, CleanRL ``dqn.py`` shape.

One env per seed, one gradient step per env step after a warm-up (uniform random actions, no updates).

* ε-greedy: ε = max(ε_end, ε_start·decay^n) with n the number of gradient updates done so far
  (paper: 1.0 → 0.05, ×0.9997 per update; ε stays at ε_start through the warm-up).
* Target: y = r + γ·(1 − terminated)·max_a′ Q̄(s′, a′), s′ = ``info["final_obs"]`` at an episode end, so
  a time-limit truncation still bootstraps (the paper's code zeroes it; we do not). With ``n_step`` = n > 1
  (not the paper's; see :mod:`piezonav.agents.sac`) r is the discounted sum of up to n rewards, cut at
  the episode's end, and γ becomes γ^m for the m rewards summed.
* Hard target copy θ̄ ← θ whenever the env-step count is a multiple of ``target_update_every``.
* Loss: mean squared TD error (paper), Adam; optional global-norm gradient clipping.

Observations as given by the env; rewards multiplied by ``reward_scale`` (default 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import optax
from flax import struct

from piezonav.agents.common import check, check_common, episode_log, select_fields
from piezonav.agents.networks import MLP
from piezonav.agents.replay import NStepBatch, ReplayBuffer, Transition, replay_add, replay_init, replay_sample_nstep


@dataclass(frozen=True)
class DQNConfig:
    hidden: tuple[int, ...] = (128, 128)
    lr: float = 3e-4
    gamma: float = 0.99
    buffer_size: int = 40_000
    batch_size: int = 64
    warmup_steps: int = 1_000
    target_update_every: int = 400     # env steps between hard target copies
    eps_start: float = 1.0
    eps_end: float = 0.05
    eps_decay: float = 0.9997          # multiplicative, per gradient update
    reward_scale: float = 1.0
    max_grad_norm: float = 10.0        # 0 = no clipping
    double_q: bool = False             # paper: plain DQN target
    n_step: int = 1                    # paper: one-step targets

    def __post_init__(self):
        check_common(self)
        check(self.buffer_size >= self.batch_size > 0, "buffer_size/batch_size",
              (self.buffer_size, self.batch_size), "buffer_size >= batch_size > 0")
        check(self.warmup_steps >= 0, "warmup_steps", self.warmup_steps, ">= 0")
        check(self.target_update_every >= 1, "target_update_every", self.target_update_every, ">= 1")
        check(0.0 <= self.eps_end <= self.eps_start <= 1.0, "eps_start/eps_end",
              (self.eps_start, self.eps_end), "0 <= eps_end <= eps_start <= 1")
        check(0.0 < self.eps_decay <= 1.0, "eps_decay", self.eps_decay, "(0, 1]")
        check(self.max_grad_norm >= 0, "max_grad_norm", self.max_grad_norm, ">= 0")
        check(isinstance(self.n_step, int) and self.n_step >= 1, "n_step", self.n_step, "integer >= 1")


Config = DQNConfig


@struct.dataclass
class DQNState:
    q_params: dict
    target_params: dict
    opt_state: optax.OptState
    buffer: ReplayBuffer
    env_state: object
    obs: jnp.ndarray
    key: jnp.ndarray
    step: jnp.ndarray        # env steps taken
    n_updates: jnp.ndarray   # gradient updates taken (drives ε)


_LEARNER_FIELDS = ("q_params", "opt_state", "n_updates")


def steps_per_iteration(cfg: DQNConfig) -> int:
    return 1


def actor_network(cfg: DQNConfig, env) -> MLP:
    return MLP(out=env.num_actions, hidden=cfg.hidden, out_scale=1.0)


def _optimizer(cfg: DQNConfig):
    adam = optax.adam(cfg.lr)
    return optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), adam) if cfg.max_grad_norm > 0 else adam


def epsilon(cfg: DQNConfig, n_updates):
    """ε after ``n_updates`` gradient updates."""
    return jnp.maximum(cfg.eps_end, cfg.eps_start * jnp.power(cfg.eps_decay, n_updates))


def deterministic_action(cfg: DQNConfig, env, q_params, obs):
    return jnp.argmax(actor_network(cfg, env).apply(q_params, obs), axis=-1)


def policy_params(state: DQNState):
    return state.q_params


def init(cfg: DQNConfig, env, key, env_params) -> DQNState:
    if not env.discrete:
        raise ValueError("DQN needs a discrete-action env (discrete=True)")
    k_q, k_env, key = jax.random.split(key, 3)
    obs, env_state = env.reset(k_env, env_params)
    q_params = actor_network(cfg, env).init(k_q, obs)
    example = Transition(obs=obs, action=jnp.int32(0), reward=jnp.float32(0), next_obs=obs,
                         terminated=jnp.float32(0), done=jnp.float32(0))
    return DQNState(q_params=q_params, target_params=q_params, opt_state=_optimizer(cfg).init(q_params),
                    buffer=replay_init(example, cfg.buffer_size), env_state=env_state, obs=obs, key=key,
                    step=jnp.int32(0), n_updates=jnp.int32(0))


def td_target(cfg: DQNConfig, q_net, target_params, online_params, b: NStepBatch):
    q_next_t = q_net.apply(target_params, b.next_obs)
    if cfg.double_q:
        a_star = jnp.argmax(q_net.apply(online_params, b.next_obs), axis=-1)
        q_next = jnp.take_along_axis(q_next_t, a_star[:, None], axis=-1)[:, 0]
    else:
        q_next = jnp.max(q_next_t, axis=-1)
    return b.reward + b.discount * (1.0 - b.terminated) * q_next


def update(cfg: DQNConfig, env, s: DQNState, key) -> DQNState:
    q_net = actor_network(cfg, env)
    b = replay_sample_nstep(s.buffer, key, cfg.batch_size, cfg.n_step, cfg.gamma)
    y = jax.lax.stop_gradient(td_target(cfg, q_net, s.target_params, s.q_params, b))

    def loss(p):
        q = jnp.take_along_axis(q_net.apply(p, b.obs), b.action[:, None], axis=-1)[:, 0]
        return jnp.mean((q - y) ** 2)

    grads = jax.grad(loss)(s.q_params)
    upd, opt_state = _optimizer(cfg).update(grads, s.opt_state, s.q_params)
    return s.replace(q_params=optax.apply_updates(s.q_params, upd), opt_state=opt_state,
                     n_updates=s.n_updates + 1)


def iteration(cfg: DQNConfig, env, s: DQNState, env_params):
    """One ε-greedy env step, one update once warm, hard target copy every ``target_update_every``."""
    q_net = actor_network(cfg, env)
    key, k_eps, k_rand, k_env, k_upd = jax.random.split(s.key, 5)
    greedy = jnp.argmax(q_net.apply(s.q_params, s.obs)).astype(jnp.int32)
    rand = jax.random.randint(k_rand, (), 0, env.num_actions, dtype=jnp.int32)
    explore = (jax.random.uniform(k_eps) < epsilon(cfg, s.n_updates)) | (s.step < cfg.warmup_steps)
    action = jnp.where(explore, rand, greedy)

    obs2, env_state, reward, terminated, truncated, info = env.step(k_env, s.env_state, action, env_params)
    real_next = jnp.where(info["done"], info["final_obs"], obs2)
    tr = Transition(obs=s.obs, action=action, reward=jnp.float32(reward) * cfg.reward_scale,
                    next_obs=real_next, terminated=jnp.asarray(terminated, jnp.float32),
                    done=jnp.asarray(info["done"], jnp.float32))
    s = s.replace(buffer=replay_add(s.buffer, tr), env_state=env_state, obs=obs2, key=key, step=s.step + 1)
    ready = s.step >= max(cfg.warmup_steps, cfg.batch_size)
    s = select_fields(ready, update(cfg, env, s, k_upd), s, _LEARNER_FIELDS)
    copy = (s.step % cfg.target_update_every) == 0
    s = s.replace(target_params=jax.tree.map(lambda t, q: jnp.where(copy, q, t), s.target_params, s.q_params))
    return s, episode_log(info)
