"""A custom reward term on the navigation env, without editing ``piezonav.nav``.

Shows: a subclass of :class:`piezonav.nav.env.DroneNavEnv` whose ``step_env`` adds a clearance penalty — ``-w`` per
step, scaled by how far inside ``margin_m`` of an obstacle (or wall) the nearest of the 8 proximity rays is — to the
paper's reward (Table 8, :func:`piezonav.nav.reward.step_reward`), and books it in the episode return. ``step`` (with
auto-reset) and every agent go through ``step_env``, so ``rundir.train_run(out, "sac", env, params, seeds, steps)``
trains on the new reward as it is. Here a scripted policy (toward the goal, damped) flies 300 steps, jitted, and the
two parts of the reward are printed.

Run: ``python examples/custom_reward.py`` — about 15 s (one JAX compile).
"""

from __future__ import annotations

from dataclasses import replace

import jax
import jax.numpy as jnp

from piezonav.nav.env import DroneNavEnv


class ClearanceRewardEnv(DroneNavEnv):
    """The paper's env with ``-weight · max(0, 1 - d_min / margin_m)`` added to every step's reward."""

    def __init__(self, weight: float = 0.5, margin_m: float = 1.0, **kwargs):
        super().__init__(**kwargs)
        self.weight, self.margin_m = weight, margin_m

    def _key(self) -> tuple:          # jit caches on the env: two weights are two envs
        return (*super()._key(), self.weight, self.margin_m)

    def step_env(self, key, state, action, params):
        obs, new, reward, terminated, truncated, info = super().step_env(key, state, action, params)
        nearest = jnp.min(self.sensor_distances_m(new, params))
        term = -self.weight * jnp.maximum(0.0, 1.0 - nearest / self.margin_m)
        new = replace(new, episode_return=new.episode_return + term)
        return obs, new, (reward + term).astype(jnp.float32), terminated, truncated, info | {"clearance_term": term}


def steer(obs: jax.Array) -> jax.Array:
    """Toward the goal (observation 0–2), damped by the velocity (3–5)."""
    return jnp.clip(3.0 * obs[0:3] - 1.0 * obs[3:6], -1.0, 1.0)


def main(steps: int = 300) -> None:
    env = ClearanceRewardEnv(weight=0.5, margin_m=2.0)
    params = env.default_params(num_obstacles=8)

    def one_step(carry, key):
        obs, state = carry
        obs, state, reward, _, _, info = env.step(key, state, steer(obs), params)
        return (obs, state), (reward, info["clearance_term"], info["done"], info["success"])

    @jax.jit
    def rollout(key):
        obs, state = env.reset(key, params)
        _, out = jax.lax.scan(one_step, (obs, state), jax.random.split(key, steps))
        return out

    reward, term, done, success = rollout(jax.random.PRNGKey(0))
    print(f"{steps} steps, {int(done.sum())} episodes ended ({int((done & success).sum())} at the goal)")
    print(f"reward: {float(reward.sum()):.2f} in all = {float((reward - term).sum()):.2f} (the paper's terms) "
          f"{float(term.sum()):+.2f} (clearance, on {int((term < 0).sum())} steps)")


if __name__ == "__main__":
    main()
