"""Deep Q-Network (Mnih et al. 2015), paper §3.4.1, CleanRL ``dqn.py`` shape.

One env per seed, one gradient step per env step after a warm-up (uniform random actions, no updates).

* ε-greedy: ε = max(ε_end, ε_start·decay^n) with n the number of gradient updates done so far
  (paper: 1.0 → 0.05, ×0.9997 per update; ε stays at ε_start through the warm-up).
* Target: y = r + γ·(1 − terminated)·max_a′ Q̄(s′, a′), s′ = ``info["final_obs"]`` at an episode end, so
  a time-limit truncation still bootstraps (the paper's code zeroes it; we do not). With ``n_step`` = n
  (paper: 1) r is the discounted sum of up to n rewards, cut at the episode's end, and γ becomes γ^m for
  the m rewards summed. ``double_q`` takes the argmax from the online network (van Hasselt et al. 2016).
* Hard target copy θ̄ ← θ whenever the env-step count is a multiple of ``target_update_every``.
* Loss: mean squared TD error (paper), Adam; optional global-norm gradient clipping.

Observations as given by the env; rewards multiplied by ``reward_scale``. Static and traced settings as
in :mod:`piezonav.agents.sac` (the traced ones live per run in ``state.hp`` and the optimiser state).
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
    updates_before,
)
from piezonav.agents.networks import MATMUL_DTYPES, MLP
from piezonav.agents.offpolicy import step_into_replay, updates_start
from piezonav.agents.replay import NStepBatch, ReplayBuffer, Transition, replay_init, replay_sample_nstep
from piezonav.pytrees import pytree_dataclass
from piezonav.validation import check

#: What the algorithm is called, which action space it acts in and how its actor's output becomes the
#: deterministic action (:class:`piezonav.agents.registry.Algorithm`).
LABEL = "DQN"
DISCRETE = True
ACTOR_HEAD = "argmax"              # the Q-network outputs one value per action; the action is the greedy index


def sweep_override(name: str, value) -> dict | None:
    """The config override for value ``value`` of the experiment matrix's sweep ``name``: ``lr``, ``batch_size`` and
    ``buffer_size`` are fields of the config."""
    return {name: value}


@dataclass(frozen=True)
class DQNConfig:
    """Field defaults are the paper's Table 9 (``--preset paper``); :data:`PRESETS` holds the others."""

    # static
    hidden: tuple[int, ...] = (128, 128)
    buffer_size: int = 40_000
    batch_size: int = 64
    warmup_steps: int = 1_000
    max_grad_norm: float = 10.0        # 0 = no clipping (the paper does not say; 10 is CleanRL's/SB3's)
    double_q: bool = False             # paper: plain DQN target
    update_every: int = 1              # env steps per gradient update (SB3's train_freq; paper: every step)
    max_n_step: int = 10               # transitions the n-step sampler reads (n_step ≤ max_n_step)
    matmul_dtype: str = "float32"
    # traced
    lr: float = 3e-4
    gamma: float = 0.99
    target_update_every: int = 400     # env steps between hard target copies
    eps_start: float = 1.0
    eps_end: float = 0.05
    eps_decay: float = 0.9997          # multiplicative, per gradient update
    reward_scale: float = 1.0
    n_step: int = 1                    # paper: one-step targets

    def __post_init__(self):
        check_common(self)
        check(self.buffer_size >= self.batch_size > 0, "buffer_size/batch_size",
              (self.buffer_size, self.batch_size), "buffer_size >= batch_size > 0")
        check(isinstance(self.warmup_steps, int) and self.warmup_steps >= 0, "warmup_steps", self.warmup_steps,
              "integer >= 0")
        check(isinstance(self.target_update_every, int) and self.target_update_every >= 1, "target_update_every",
              self.target_update_every, "integer >= 1")
        check(0.0 <= self.eps_end <= self.eps_start <= 1.0, "eps_start/eps_end",
              (self.eps_start, self.eps_end), "0 <= eps_end <= eps_start <= 1")
        check(0.0 < self.eps_decay <= 1.0, "eps_decay", self.eps_decay, "(0, 1]")
        check_update_every(self)
        check(self.max_grad_norm >= 0, "max_grad_norm", self.max_grad_norm, ">= 0")
        check(isinstance(self.double_q, bool), "double_q", self.double_q, "true or false")
        check(isinstance(self.max_n_step, int) and 1 <= self.max_n_step <= 64, "max_n_step", self.max_n_step,
              "integer in [1, 64]")
        check(isinstance(self.n_step, int) and 1 <= self.n_step <= self.max_n_step, "n_step", self.n_step,
              f"integer in [1, max_n_step = {self.max_n_step}]")
        check(self.matmul_dtype in (*MATMUL_DTYPES, "auto"), "matmul_dtype", self.matmul_dtype,
              ", ".join((*MATMUL_DTYPES, "auto")))


Config = DQNConfig
STATIC_FIELDS = ("hidden", "buffer_size", "batch_size", "warmup_steps", "max_grad_norm", "double_q",
                 "update_every", "max_n_step", "matmul_dtype")

#: ``paper``: Table 9 exactly. ``default``: 10-step targets, the best DQN of the agent-settings study
#: (``benchmarks/studies/study_agents.py``; figures in ``benchmarks/studies/README.md``, "Agent settings").
PRESETS = {
    "paper": {},
    "default": {"n_step": 10, "matmul_dtype": "auto"},
}
#: Per vehicle, what the default preset changes: nothing (on the quadrotor the default learns: study
#: ``benchmarks/studies/learning_speed.py``, ``benchmarks/studies/README.md``, "DQN and PPO on the quadrotor").
DYNAMICS_DEFAULTS: dict[str, dict] = {}
#: Env steps per run the default preset trains when none are given, per vehicle: the paper's 200k on the point
#: mass; 300k on the quadrotor (study ``benchmarks/studies/learning_speed.py``, ``benchmarks/studies/README.md``,
#: "DQN and PPO on the quadrotor").
DEFAULT_STEPS: dict[str, int] = {"point-mass": 200_000, "quadrotor": 300_000}
#: Precisions ``matmul_dtype = "auto"`` chooses from (:mod:`piezonav.agents.precision`): those DQN learns with as
#: well as float32, so not ``bfloat16_all`` (studies: ``benchmarks/studies/study_agents.py``, "Agent settings";
#: ``benchmarks/peers/bench_agents.py``, ``benchmarks/peers/README.md``, "bf16 weight gradients").
AUTO_MATMUL_DTYPES = ("float32", "bfloat16")


@pytree_dataclass
class DQNState:
    q_params: dict
    target_params: dict
    opt_state: optax.OptState    # holds the learning rate (inject_hyperparams)
    hp: dict                     # the traced settings of this run
    buffer: ReplayBuffer
    env_state: object
    obs: jnp.ndarray
    key: jnp.ndarray


def steps_per_iteration(cfg) -> int:
    return 1


def hyperparams(cfg: DQNConfig) -> dict:
    return traced_values(cfg, STATIC_FIELDS, ints=("n_step", "target_update_every"), drop=("lr",))


def learning_rates(cfg: DQNConfig) -> dict:
    return {"lr": cfg.lr}


def actor_network(cfg, env) -> MLP:
    return MLP(out=env.num_actions, hidden=cfg.hidden, out_scale=1.0, matmul_dtype=cfg.matmul_dtype)


def epsilon(hp: dict, n_updates):
    """ε after ``n_updates`` gradient updates."""
    return jnp.maximum(hp["eps_end"], hp["eps_start"] * jnp.power(hp["eps_decay"], n_updates))


def deterministic_action(cfg, env, q_params, obs):
    return jnp.argmax(actor_network(cfg, env).apply(q_params, obs), axis=-1)


def policy_params(state: DQNState):
    return state.q_params


def init(cfg: DQNConfig, env, key, env_params, hp: dict, lrs: dict) -> DQNState:
    if not env.discrete:
        raise ValueError("DQN needs a discrete-action env (discrete=True)")
    k_q, k_env, key = jax.random.split(key, 3)
    obs, env_state = env.reset(k_env, env_params)
    q_params = actor_network(cfg, env).init(k_q, obs)
    example = Transition(obs=obs, action=jnp.int32(0), reward=jnp.float32(0), next_obs=obs,
                         terminated=jnp.float32(0), done=jnp.float32(0))
    return DQNState(q_params=q_params, target_params=q_params,
                    opt_state=make_optimizer(lrs["lr"], cfg.max_grad_norm).init(q_params), hp=hp,
                    buffer=replay_init(example, cfg.buffer_size), env_state=env_state, obs=obs, key=key)


def td_target(cfg, q_net, target_params, online_params, b: NStepBatch):
    q_next_t = q_net.apply(target_params, b.next_obs)
    if cfg.double_q:
        a_star = jnp.argmax(q_net.apply(online_params, b.next_obs), axis=-1)
        q_next = jnp.take_along_axis(q_next_t, a_star[:, None], axis=-1)[:, 0]
    else:
        q_next = jnp.max(q_next_t, axis=-1)
    return b.reward + b.discount * (1.0 - b.terminated) * q_next


def update(cfg, env, s: DQNState, key) -> DQNState:
    q_net = actor_network(cfg, env)
    b = replay_sample_nstep(s.buffer, key, cfg.batch_size, cfg.max_n_step, s.hp["gamma"], s.hp["n_step"])
    y = jax.lax.stop_gradient(td_target(cfg, q_net, s.target_params, s.q_params, b))

    def loss(p):
        q = jnp.take_along_axis(q_net.apply(p, b.obs), b.action[:, None], axis=-1)[:, 0]
        return jnp.mean((q - y) ** 2)

    grads = jax.grad(loss)(s.q_params)
    upd, opt_state = make_optimizer(0.0, cfg.max_grad_norm).update(grads, s.opt_state, s.q_params)
    return s.replace(q_params=optax.apply_updates(s.q_params, upd), opt_state=opt_state)


def iteration(cfg, env, s: DQNState, env_params, t):
    """ε-greedy env step ``t``; once warm one update every ``update_every`` steps; a hard target copy every
    ``target_update_every`` steps.

    ``t`` is the batch's step count (the same for every run): the warm-up test is an unbatched ``lax.cond``.
    """
    q_net = actor_network(cfg, env)
    key, k_eps, k_rand, k_env, k_upd = jax.random.split(s.key, 5)
    greedy = jnp.argmax(q_net.apply(s.q_params, s.obs)).astype(jnp.int32)
    rand = jax.random.randint(k_rand, (), 0, env.num_actions, dtype=jnp.int32)
    n_updates = updates_before(cfg, t, updates_start(cfg))
    explore = (jax.random.uniform(k_eps) < epsilon(s.hp, n_updates)) | (t < cfg.warmup_steps)
    action = jnp.where(explore, rand, greedy)

    s, info = step_into_replay(env, env_params, s, action, k_env)
    s = s.replace(key=key)
    s = jax.lax.cond(update_due(cfg, t, updates_start(cfg)), lambda st: update(cfg, env, st, k_upd), lambda st: st, s)
    copy = ((t + 1) % s.hp["target_update_every"]) == 0
    s = s.replace(target_params=tree_select(copy, s.q_params, s.target_params))
    return s, episode_log(info)
