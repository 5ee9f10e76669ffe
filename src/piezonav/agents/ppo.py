"""Proximal Policy Optimisation (Schulman et al. 2017), paper §3.4.2, PureJaxRL ``ppo.py`` shape.

Per seed, ``num_envs`` envs run ``num_steps`` steps (one rollout = ``num_envs·num_steps`` transitions),
then ``update_epochs`` passes of ``num_minibatches`` minibatches of the clipped surrogate + value loss.

Choices the paper leaves open (documented defaults, all overridable): 4 envs × 512 steps = 2,048
transitions per rollout, 10 epochs, 32 minibatches of 64 (Stable-Baselines3's defaults), value
coefficient 0.5, global-norm gradient clipping 0.5, per-minibatch advantage normalisation, separate
actor and critic MLPs (paper) trained with one Adam.

* Policy: Gaussian with mean tanh(MLP(s)) (paper) and a fixed, state-independent log σ = −0.5 (paper);
  the env receives the sample clipped to [−1, 1], the log-probability is that of the unclipped
  sample. With σ fixed the entropy bonus (coefficient 0.01) is a constant and has no gradient; it is
  kept in the loss for fidelity and becomes active if ``learn_log_std`` is set.
* Exploration noise: u_t = mean(s_t) + σ·ε_t with ε_t per env an AR(1) process of unit variance,
  ε_t = ρ·ε_{t−1} + √(1 − ρ²)·ξ_t, ξ_t ~ N(0, I) (``noise_correlation`` ρ; 0 = white noise, the paper's
  and the usual PPO's). Each action's marginal is still N(mean(s_t), σ²), whose log-probability the
  ratio uses, as in colored-noise PPO (Hollenstein, Martius & Piater, AAAI 2024, arXiv:2312.11091) and
  Stable-Baselines3's gSDE (Raffin, Kober & Stulp, CoRL 2021). ε starts at 0 for a run, so its variance is
  1 − ρ^(2(t+1)) over its first steps, and carries over episode ends and rollouts.
* GAE(λ): δ_t = r_t + γ·(1 − terminated_t)·V(s′_t) − V(s_t), with s′_t = ``info["final_obs"]`` at an
  episode end (a time-limit truncation bootstraps from the true last state), and
  Â_t = δ_t + γλ·(1 − done_t)·Â_{t+1}; returns R_t = Â_t + V(s_t).

Observations as given by the env; rewards multiplied by ``reward_scale`` (default 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import optax

from piezonav.agents.common import check_common, episode_log, make_optimizer, traced_values
from piezonav.agents.networks import MATMUL_DTYPES, MLP, gaussian_log_prob
from piezonav.pytrees import pytree_dataclass
from piezonav.validation import check

#: What the algorithm is called, which action space it acts in and how its actor's output becomes the
#: deterministic action (:class:`piezonav.agents.registry.Algorithm`).
LABEL = "PPO"
DISCRETE = False
ACTOR_HEAD = "tanh"                # the actor outputs the mean before tanh; the action is tanh(mean)


def sweep_override(name: str, value) -> dict | None:
    """The config override for value ``value`` of the experiment matrix's sweep ``name``: ``lr`` is the config's; a
    batch size is the minibatch of the 2,048-transition rollout (``num_minibatches`` = 2048 / ``value``); PPO keeps
    no replay buffer, so the buffer-size sweep does not apply (None)."""
    if name == "batch_size":
        return {"num_minibatches": 2048 // value}
    return None if name == "buffer_size" else {name: value}


@dataclass(frozen=True)
class PPOConfig:
    """Field defaults: the paper's Table 9 where it states a value, else the documented choices above."""

    # static
    hidden: tuple[int, ...] = (128, 128)
    learn_log_std: bool = False
    num_envs: int = 4
    num_steps: int = 512
    update_epochs: int = 10
    num_minibatches: int = 32
    max_grad_norm: float = 0.5     # 0 = no clipping
    normalize_advantages: bool = True
    matmul_dtype: str = "float32"
    # traced
    lr: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_eps: float = 0.2
    log_std: float = -0.5          # fixed (paper); initial value if learn_log_std
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    reward_scale: float = 1.0
    noise_correlation: float = 0.0  # ρ of the AR(1) exploration noise per env step; 0 = white (paper)

    def __post_init__(self):
        check_common(self)
        check(0.0 <= self.gae_lambda <= 1.0, "gae_lambda", self.gae_lambda, "[0, 1]")
        check(0.0 <= self.noise_correlation < 1.0, "noise_correlation", self.noise_correlation, "[0, 1)")
        check(self.clip_eps > 0, "clip_eps", self.clip_eps, "> 0")
        for name in ("num_envs", "num_steps", "update_epochs", "num_minibatches"):
            check(isinstance(getattr(self, name), int) and getattr(self, name) >= 1, name, getattr(self, name),
                  "integer >= 1")
        check((self.num_envs * self.num_steps) % self.num_minibatches == 0, "num_minibatches",
              self.num_minibatches, "a divisor of num_envs*num_steps")
        check(self.max_grad_norm >= 0, "max_grad_norm", self.max_grad_norm, ">= 0")
        check(self.matmul_dtype in (*MATMUL_DTYPES, "auto"), "matmul_dtype", self.matmul_dtype,
              ", ".join((*MATMUL_DTYPES, "auto")))


Config = PPOConfig
STATIC_FIELDS = ("hidden", "learn_log_std", "num_envs", "num_steps", "update_epochs", "num_minibatches",
                 "max_grad_norm", "normalize_advantages", "matmul_dtype")

#: ``paper``: Table 9 where it states a value. ``default``: GAE λ 0.9 and exploration noise correlated over
#: ρ = 0.9 per step (a correlation time of 0.47 s): with white noise a policy can stall short of the goal, since
#: a fresh draw every 50 ms moves a vehicle with inertia (and on the quadrotor, the cascade behind the
#: set-point) little. Study: ``benchmarks/studies/learning_speed.py`` (``benchmarks/studies/README.md``, "PPO on
#: the point mass" and "PPO on the quadrotor").
PRESETS = {
    "paper": {},
    "default": {"gae_lambda": 0.9, "noise_correlation": 0.9},
}
#: Per vehicle, what the default preset changes besides. The quadrotor: rewards scaled by 0.1 (the value targets
#: of ±200 goal / −100 crash returns come down to the order of the advantages) and lr 1e-3. Study:
#: ``benchmarks/studies/learning_speed.py`` (``benchmarks/studies/README.md``, "PPO on the quadrotor").
DYNAMICS_DEFAULTS: dict[str, dict] = {"quadrotor": {"reward_scale": 0.1, "lr": 1e-3}}
#: Env steps per run the default preset trains when none are given, per vehicle: the paper's 200k on the point
#: mass; on the quadrotor 144 rollouts of 2,048 (294,912 ≤ 300k). Study: ``benchmarks/studies/learning_speed.py``
#: (``benchmarks/studies/README.md``, "PPO on the quadrotor").
DEFAULT_STEPS: dict[str, int] = {"point-mass": 200_000, "quadrotor": 294_912}
#: PPO was only ever measured in float32, so ``matmul_dtype = "auto"`` means float32.
AUTO_MATMUL_DTYPES = ("float32",)


@pytree_dataclass
class PPOState:
    params: dict              # {"actor": ..., "critic": ..., "log_std": (action_size,)}
    opt_state: optax.OptState # holds the learning rate (inject_hyperparams)
    hp: dict                  # the traced settings of this run
    env_state: object         # batched over num_envs
    obs: jnp.ndarray          # (num_envs, obs_size)
    key: jnp.ndarray
    noise: jnp.ndarray        # (num_envs, action_size): the AR(1) exploration noise ε of the last step


def steps_per_iteration(cfg) -> int:
    return cfg.num_envs * cfg.num_steps


def hyperparams(cfg: PPOConfig) -> dict:
    return traced_values(cfg, STATIC_FIELDS, drop=("lr",))


def learning_rates(cfg: PPOConfig) -> dict:
    return {"lr": cfg.lr}


def actor_network(cfg, env) -> MLP:
    return MLP(out=env.action_size, hidden=cfg.hidden, out_scale=0.01, matmul_dtype=cfg.matmul_dtype)


def _critic(cfg) -> MLP:
    return MLP(out=1, hidden=cfg.hidden, out_scale=1.0, matmul_dtype=cfg.matmul_dtype)


def _optimizer(lr, cfg):
    return make_optimizer(lr, cfg.max_grad_norm, eps=1e-5)


def _mean(cfg, env, actor_params, obs):
    return jnp.tanh(actor_network(cfg, env).apply(actor_params, obs))


def deterministic_action(cfg: PPOConfig, env, actor_params, obs):
    return jnp.clip(_mean(cfg, env, actor_params, obs), -1.0, 1.0)


def policy_params(state: PPOState):
    return state.params["actor"]


def correlated_noise(previous, white, rho):
    """One step of the unit-variance AR(1) exploration noise: ρ·ε_{t−1} + √(1 − ρ²)·ξ_t (ρ = 0: ξ_t exactly)."""
    return rho * previous + jnp.sqrt(1.0 - rho * rho) * white


def gae(rewards, values, next_values, terminated, dones, gamma: float, lam: float):
    """Generalised advantage estimates and returns for time-major arrays ``(T, ...)``.

    ``next_values[t]`` is V of the state that followed step t (the finished episode's last state
    where ``dones[t]``); ``terminated`` zeroes the bootstrap, ``dones`` cuts the λ-recursion.
    """
    terminated = jnp.asarray(terminated, jnp.float32)
    dones = jnp.asarray(dones, jnp.float32)
    deltas = rewards + gamma * (1.0 - terminated) * next_values - values

    def body(adv_next, x):
        delta, done = x
        adv = delta + gamma * lam * (1.0 - done) * adv_next
        return adv, adv

    _, adv = jax.lax.scan(body, jnp.zeros_like(deltas[0]), (deltas, dones), reverse=True)
    return adv, adv + values


def init(cfg: PPOConfig, env, key, env_params, hp: dict, lrs: dict) -> PPOState:
    if env.discrete:
        raise ValueError("PPO here is the continuous-action variant; use discrete=False")
    k_a, k_c, k_env, key = jax.random.split(key, 4)
    obs, env_state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(k_env, cfg.num_envs),
                                                            env_params)
    params = {"actor": actor_network(cfg, env).init(k_a, obs[0]),
              "critic": _critic(cfg).init(k_c, obs[0]),
              "log_std": jnp.full((env.action_size,), hp["log_std"], jnp.float32)}
    return PPOState(params=params, opt_state=_optimizer(lrs["lr"], cfg).init(params), hp=hp, env_state=env_state,
                    obs=obs, key=key, noise=jnp.zeros((cfg.num_envs, env.action_size), jnp.float32))


def _log_std(cfg, params):
    return params["log_std"] if cfg.learn_log_std else jax.lax.stop_gradient(params["log_std"])


def rollout(cfg, env, s: PPOState, env_params):
    """``num_steps`` steps of the ``num_envs`` envs with the current policy: the state after them and the
    time-major trajectory (obs, unclipped action, its log-probability, scaled reward, terminated, done, the
    true next obs, episode log)."""
    hp = s.hp
    log_std = s.params["log_std"]

    def env_step(carry, _):
        env_state, obs, key, noise = carry
        key, k_act, k_env = jax.random.split(key, 3)
        mean = _mean(cfg, env, s.params["actor"], obs)
        noise = correlated_noise(noise, jax.random.normal(k_act, mean.shape), hp["noise_correlation"])
        u = mean + jnp.exp(log_std) * noise
        logp = gaussian_log_prob(u, mean, log_std)
        obs2, env_state, reward, terminated, truncated, info = jax.vmap(
            env.step, in_axes=(0, 0, 0, None))(jax.random.split(k_env, cfg.num_envs), env_state,
                                               jnp.clip(u, -1.0, 1.0), env_params)
        real_next = jnp.where(info["done"][:, None], info["final_obs"], obs2)
        out = dict(obs=obs, action=u, logp=logp, reward=jnp.asarray(reward, jnp.float32) * hp["reward_scale"],
                   terminated=terminated, done=info["done"], next_obs=real_next, log=episode_log(info))
        return (env_state, obs2, key, noise), out

    (env_state, obs, key, noise), traj = jax.lax.scan(env_step, (s.env_state, s.obs, s.key, s.noise), None,
                                                      cfg.num_steps)
    return s.replace(env_state=env_state, obs=obs, key=key, noise=noise), traj


def iteration(cfg, env, s: PPOState, env_params, t):
    """One rollout of ``num_envs × num_steps`` transitions (from env step ``t``) and the PPO update."""
    critic = _critic(cfg)
    hp = s.hp
    s, traj = rollout(cfg, env, s, env_params)
    values = critic.apply(s.params["critic"], traj["obs"])[..., 0]
    next_values = critic.apply(s.params["critic"], traj["next_obs"])[..., 0]
    adv, returns = gae(traj["reward"], values, next_values, traj["terminated"], traj["done"],
                       hp["gamma"], hp["gae_lambda"])

    n = cfg.num_envs * cfg.num_steps
    batch = jax.tree.map(lambda x: x.reshape((n, *x.shape[2:])),
                         dict(obs=traj["obs"], action=traj["action"], logp=traj["logp"], adv=adv,
                              returns=returns))
    opt = _optimizer(0.0, cfg)         # the learning rate comes from the state

    def loss_fn(params, mb):
        mean = _mean(cfg, env, params["actor"], mb["obs"])
        ls = _log_std(cfg, params)
        logp = gaussian_log_prob(mb["action"], mean, ls)
        ratio = jnp.exp(logp - mb["logp"])
        a = mb["adv"]
        if cfg.normalize_advantages:
            a = (a - a.mean()) / (a.std() + 1e-8)
        pg = -jnp.mean(jnp.minimum(ratio * a, jnp.clip(ratio, 1 - hp["clip_eps"], 1 + hp["clip_eps"]) * a))
        v = critic.apply(params["critic"], mb["obs"])[..., 0]
        vf = 0.5 * jnp.mean((v - mb["returns"]) ** 2)
        entropy = jnp.sum(ls + 0.5 * (1.0 + jnp.log(2 * jnp.pi)))
        return pg + hp["vf_coef"] * vf - hp["ent_coef"] * entropy

    def epoch(carry, _):
        params, opt_state, key = carry
        key, k_perm = jax.random.split(key)
        perm = jax.random.permutation(k_perm, n)
        mbs = jax.tree.map(lambda x: x[perm].reshape((cfg.num_minibatches, -1, *x.shape[1:])), batch)

        def minibatch(c, mb):
            p, o = c
            g = jax.grad(loss_fn)(p, mb)
            upd, o = opt.update(g, o, p)
            return (optax.apply_updates(p, upd), o), None

        (params, opt_state), _ = jax.lax.scan(minibatch, (params, opt_state), mbs)
        return (params, opt_state, key), None

    (params, opt_state, key), _ = jax.lax.scan(epoch, (s.params, s.opt_state, s.key), None, cfg.update_epochs)
    log = jax.tree.map(jnp.sum, traj["log"])
    return s.replace(params=params, opt_state=opt_state, key=key), log
