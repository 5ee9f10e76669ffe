"""A fourth algorithm for the tests, in one file: REINFORCE with a linear-Gaussian policy.

It provides the whole :class:`piezonav.agents.registry.Algorithm` protocol and is registered by the test that uses
it (one entry of ``ALGORITHMS``), which shows that a new algorithm needs nothing else: training, evaluation,
export and the reproduction report find what they need in the module.

* Policy: a ∼ N(tanh(W·s + b), σ²) with a fixed σ (``log_std``), the env receiving the sample clipped to
  [−1, 1]; the deterministic action is tanh(W·s + b).
* Each iteration rolls the one env out for ``num_steps`` steps and takes one Adam step on the REINFORCE loss
  −mean(log π(a_t|s_t)·Â_t), Â the discounted reward-to-go inside the rollout (cut at episode ends, no
  bootstrap), normalised over the rollout.

Small (a linear actor, one env) so that it compiles in seconds; it learns slowly, which the tests do not need.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import optax

from piezonav.agents.common import episode_log, make_optimizer, traced_values
from piezonav.agents.networks import MLP, gaussian_log_prob
from piezonav.pytrees import pytree_dataclass

LABEL = "REINFORCE"
DISCRETE = False
ACTOR_HEAD = "tanh"


def sweep_override(name: str, value) -> dict | None:
    """The learning-rate sweep sets ``lr``; there is no batch or replay buffer to size (None)."""
    return {"lr": value} if name == "lr" else None


@dataclass(frozen=True)
class FixtureConfig:
    # static
    hidden: tuple[int, ...] = ()     # no hidden layer: a linear policy
    num_steps: int = 64              # env steps per rollout (and per update)
    matmul_dtype: str = "float32"
    # traced
    lr: float = 1e-3
    gamma: float = 0.95
    log_std: float = -0.5
    reward_scale: float = 0.01


Config = FixtureConfig
STATIC_FIELDS = ("hidden", "num_steps", "matmul_dtype")
PRESETS = {"paper": {}, "default": {}}
DYNAMICS_DEFAULTS: dict[str, dict] = {}
DEFAULT_STEPS: dict[str, int] = {"point-mass": 256, "quadrotor": 256}
AUTO_MATMUL_DTYPES = ("float32",)


@pytree_dataclass
class FixtureState:
    params: dict
    opt_state: optax.OptState
    hp: dict
    env_state: object
    obs: jnp.ndarray
    key: jnp.ndarray


def steps_per_iteration(cfg) -> int:
    return cfg.num_steps


def hyperparams(cfg) -> dict:
    return traced_values(cfg, STATIC_FIELDS, drop=("lr",))


def learning_rates(cfg) -> dict:
    return {"lr": cfg.lr}


def actor_network(cfg, env) -> MLP:
    return MLP(out=env.action_size, hidden=cfg.hidden, out_scale=0.01, matmul_dtype=cfg.matmul_dtype)


def deterministic_action(cfg, env, params, obs):
    return jnp.tanh(actor_network(cfg, env).apply(params, obs))


def policy_params(state: FixtureState):
    return state.params


def init(cfg, env, key, env_params, hp: dict, lrs: dict) -> FixtureState:
    if env.discrete:
        raise ValueError("the fixture algorithm needs a continuous-action env (discrete=False)")
    k_p, k_env, key = jax.random.split(key, 3)
    obs, env_state = env.reset(k_env, env_params)
    params = actor_network(cfg, env).init(k_p, obs)
    return FixtureState(params=params, opt_state=make_optimizer(lrs["lr"], 0.0).init(params), hp=hp,
                        env_state=env_state, obs=obs, key=key)


def _reward_to_go(rewards, dones, gamma):
    def body(g_next, x):
        r, done = x
        g = r + gamma * (1.0 - done) * g_next
        return g, g

    return jax.lax.scan(body, jnp.float32(0.0), (rewards, dones.astype(jnp.float32)), reverse=True)[1]


def iteration(cfg, env, s: FixtureState, env_params, t):
    """One rollout of ``num_steps`` env steps and one REINFORCE update."""
    hp, log_std = s.hp, s.hp["log_std"]

    def env_step(carry, _):
        env_state, obs, key = carry
        key, k_act, k_env = jax.random.split(key, 3)
        mean = deterministic_action(cfg, env, s.params, obs)
        u = mean + jnp.exp(log_std) * jax.random.normal(k_act, mean.shape)
        obs2, env_state, reward, _, _, info = env.step(k_env, env_state, jnp.clip(u, -1.0, 1.0), env_params)
        out = dict(obs=obs, action=u, reward=jnp.asarray(reward, jnp.float32) * hp["reward_scale"], done=info["done"],
                   log=episode_log(info))
        return (env_state, obs2, key), out

    (env_state, obs, key), traj = jax.lax.scan(env_step, (s.env_state, s.obs, s.key), None, cfg.num_steps)
    g = _reward_to_go(traj["reward"], traj["done"], hp["gamma"])
    adv = (g - g.mean()) / (g.std() + 1e-8)

    def loss_fn(params):
        mean = deterministic_action(cfg, env, params, traj["obs"])
        return -jnp.mean(gaussian_log_prob(traj["action"], mean, log_std) * adv)

    opt = make_optimizer(0.0, 0.0)          # the learning rate comes from the state
    updates, opt_state = opt.update(jax.grad(loss_fn)(s.params), s.opt_state, s.params)
    s = s.replace(params=optax.apply_updates(s.params, updates), opt_state=opt_state, env_state=env_state, obs=obs,
                  key=key)
    return s, jax.tree.map(jnp.sum, traj["log"])
