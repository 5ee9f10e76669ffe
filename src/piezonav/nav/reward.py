"""The paper's reward (Table 8) and its ablations, as one pure function of the step's outcome."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from piezonav.nav.params import EnvParams


def reward_flags(params: EnvParams) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(energy_on, battery_scale_on, harvest_on) as floats for ``params.reward.reward_mode``."""
    m = params.reward.reward_mode
    energy_on = ((m == 0) | (m == 2)).astype(jnp.float32)
    bat_scale_on = ((m == 0) | (m == 1)).astype(jnp.float32)
    harvest_on = params.reward.harvest_bonus * (m != 3).astype(jnp.float32)
    return energy_on, bat_scale_on, harvest_on



def step_reward(params: EnvParams, d_prev: jax.Array, d: jax.Array, drain_pct: jax.Array, power_mw: jax.Array,
                battery_pct: jax.Array, success: jax.Array, crash: jax.Array, out_of_bounds: jax.Array,
                depleted: jax.Array) -> jax.Array:
    """Table 8's reward of one step: step cost, progress (goal distance ``d_prev`` → ``d``, m), energy (the net
    battery drain ``drain_pct``, before clipping), harvest bonus (``power_mw``), the goal bonus scaled by the
    battery after the step, and the crash / out-of-bounds and depletion penalties; terms on or off by
    ``params.reward.reward_mode`` and ``params.reward.harvest_bonus`` (:func:`reward_flags`)."""
    energy_on, bat_scale_on, harvest_on = reward_flags(params)
    return (
        params.reward.w_step
        + params.reward.w_progress_per_m * (d_prev - d)
        + energy_on * params.reward.w_energy_per_pct * drain_pct
        + harvest_on * params.reward.w_harvest_per_mw * power_mw
        + success * params.reward.goal_bonus * (1.0 + bat_scale_on * params.reward.goal_battery_scale * battery_pct / 100.0)
        + (crash | out_of_bounds) * params.reward.crash_penalty
        + depleted * params.reward.depletion_penalty
    )
