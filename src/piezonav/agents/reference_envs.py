"""Small JAX ports of two classic-control tasks, implementing the same functional protocol as the
navigation env (:mod:`piezonav.nav.env`), so that the agents can be developed and checked on tasks
with known difficulty.

Protocol (gymnax 1.x style, terminated and truncated kept apart, auto-reset inside ``step``)::

    env.observation_size, env.action_size, env.num_actions, env.discrete
    obs, state = env.reset(key, params)
    obs, state, reward, terminated, truncated, info = env.step(key, state, action, params)

On ``terminated | truncated`` the returned ``obs``/``state`` belong to the next episode;
``info["final_obs"]`` holds the last observation of the finished one, ``info["done"]`` the flag, and
``info["episode_return"]``, ``info["steps"]``, ``info["success"]`` the finished episode's statistics
(valid where ``done``).

=========  =======================================  ==========================================
Env        Pendulum (continuous)                    CartPole (discrete)
=========  =======================================  ==========================================
obs        [cos θ, sin θ, θ̇]  (3)                  [x, ẋ, θ, θ̇]  (4)
action     a ∈ [−1, 1] → torque a·2 N·m  (1)        0 = push left, 1 = push right  (2)
reward     −(θ² + 0.1 θ̇² + 0.001 u²)               +1 per step
terminate  never                                    |x| > 2.4 m or |θ| > 12°
truncate   200 steps                                500 steps
success    pole within 0.3 rad of upright at end     episode reached 500 steps
=========  =======================================  ==========================================
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from piezonav.pytrees import pytree_dataclass, static_field


@pytree_dataclass
class PendulumParams:
    max_speed: float = 8.0
    max_torque: float = 2.0
    dt_s: float = 0.05
    g: float = 10.0
    m: float = 1.0
    length_m: float = 1.0
    max_steps: int = static_field(default=200)


@pytree_dataclass
class PendulumState:
    theta: jnp.ndarray
    theta_dot: jnp.ndarray
    t: jnp.ndarray
    ep_return: jnp.ndarray


class _Stateless:
    """Envs without configuration compare equal by type, so jitted programs built for one are reused."""

    def __hash__(self) -> int:
        return hash(type(self))

    def __eq__(self, other: object) -> bool:
        return type(self) is type(other)


def _angle_normalize(x):
    return ((x + jnp.pi) % (2 * jnp.pi)) - jnp.pi


class Pendulum(_Stateless):
    """Gymnasium ``Pendulum-v1`` dynamics; the action is scaled from [−1, 1] to the torque range."""

    observation_size = 3
    action_size = 1
    num_actions = 0
    discrete = False

    def default_params(self) -> PendulumParams:
        return PendulumParams()

    def _obs(self, s: PendulumState) -> jnp.ndarray:
        return jnp.stack([jnp.cos(s.theta), jnp.sin(s.theta), s.theta_dot]).astype(jnp.float32)

    def reset(self, key, params: PendulumParams):
        hi = jnp.array([jnp.pi, 1.0])
        x = jax.random.uniform(key, (2,), minval=-hi, maxval=hi)
        s = PendulumState(theta=x[0], theta_dot=x[1], t=jnp.int32(0), ep_return=jnp.float32(0.0))
        return self._obs(s), s

    def step(self, key, state: PendulumState, action, params: PendulumParams):
        u = jnp.clip(jnp.reshape(action, ()), -1.0, 1.0) * params.max_torque
        th, thdot = state.theta, state.theta_dot
        cost = _angle_normalize(th) ** 2 + 0.1 * thdot**2 + 0.001 * u**2
        new_thdot = thdot + (3 * params.g / (2 * params.length_m) * jnp.sin(th)
                             + 3.0 / (params.m * params.length_m**2) * u) * params.dt_s
        new_thdot = jnp.clip(new_thdot, -params.max_speed, params.max_speed)
        new_th = th + new_thdot * params.dt_s
        reward = (-cost).astype(jnp.float32)
        t = state.t + 1
        nxt = PendulumState(new_th, new_thdot, t, state.ep_return + reward)
        terminated = jnp.bool_(False)
        truncated = t >= params.max_steps
        success = (jnp.abs(_angle_normalize(new_th)) < 0.3).astype(jnp.float32)
        return _auto_reset(self, key, nxt, reward, terminated, truncated, success, params)


@pytree_dataclass
class CartPoleParams:
    gravity: float = 9.8
    masscart: float = 1.0
    masspole: float = 0.1
    length_m: float = 0.5
    force_mag: float = 10.0
    tau_s: float = 0.02
    x_threshold: float = 2.4
    theta_threshold_rad: float = 12 * 2 * jnp.pi / 360
    max_steps: int = static_field(default=500)


@pytree_dataclass
class CartPoleState:
    x: jnp.ndarray
    x_dot: jnp.ndarray
    theta: jnp.ndarray
    theta_dot: jnp.ndarray
    t: jnp.ndarray
    ep_return: jnp.ndarray


class CartPole(_Stateless):
    """Gymnasium ``CartPole-v1`` dynamics (Euler integration), two discrete actions."""

    observation_size = 4
    action_size = 1
    num_actions = 2
    discrete = True

    def default_params(self) -> CartPoleParams:
        return CartPoleParams()

    def _obs(self, s: CartPoleState) -> jnp.ndarray:
        return jnp.stack([s.x, s.x_dot, s.theta, s.theta_dot]).astype(jnp.float32)

    def reset(self, key, params: CartPoleParams):
        x = jax.random.uniform(key, (4,), minval=-0.05, maxval=0.05)
        s = CartPoleState(x[0], x[1], x[2], x[3], jnp.int32(0), jnp.float32(0.0))
        return self._obs(s), s

    def step(self, key, state: CartPoleState, action, params: CartPoleParams):
        force = jnp.where(jnp.reshape(action, ()) == 1, params.force_mag, -params.force_mag)
        costh, sinth = jnp.cos(state.theta), jnp.sin(state.theta)
        total_mass = params.masspole + params.masscart
        pml = params.masspole * params.length_m
        temp = (force + pml * state.theta_dot**2 * sinth) / total_mass
        thetaacc = (params.gravity * sinth - costh * temp) / (
            params.length_m * (4.0 / 3.0 - params.masspole * costh**2 / total_mass))
        xacc = temp - pml * thetaacc * costh / total_mass
        x = state.x + params.tau_s * state.x_dot
        x_dot = state.x_dot + params.tau_s * xacc
        theta = state.theta + params.tau_s * state.theta_dot
        theta_dot = state.theta_dot + params.tau_s * thetaacc
        t = state.t + 1
        reward = jnp.float32(1.0)
        nxt = CartPoleState(x, x_dot, theta, theta_dot, t, state.ep_return + reward)
        terminated = (jnp.abs(x) > params.x_threshold) | (jnp.abs(theta) > params.theta_threshold_rad)
        truncated = (t >= params.max_steps) & ~terminated
        success = truncated.astype(jnp.float32)
        return _auto_reset(self, key, nxt, reward, terminated, truncated, success, params)


def _auto_reset(env, key, nxt, reward, terminated, truncated, success, params):
    done = terminated | truncated
    final_obs = env._obs(nxt)
    reset_obs, reset_state = env.reset(key, params)
    state = jax.tree.map(lambda r, n: jnp.where(done, r, n), reset_state, nxt)
    obs = jnp.where(done, reset_obs, final_obs)
    info = {
        "done": done,
        "final_obs": final_obs,
        "episode_return": nxt.ep_return,
        "steps": nxt.t.astype(jnp.float32),
        "success": success,
    }
    return obs, state, reward, terminated, truncated, info
