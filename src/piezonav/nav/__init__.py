"""Energy-aware quadcopter navigation: functional JAX env, Gymnasium wrapper, A*+PID baseline.

- :mod:`piezonav.nav.env` — ``DroneNavEnv`` (gymnax-style pure ``reset``/``step``), ``EnvParams``,
  ``make_params``.
- :mod:`piezonav.nav.gym_env` — the Gymnasium wrapper, registered here as ``"piezonav/DroneNav-v0"``.
- :mod:`piezonav.nav.astar_pid` — the classical baseline: A* on an inflated occupancy grid + PID tracking.
"""

from __future__ import annotations

import gymnasium as _gym

from piezonav.nav.env import (
    DISC_ACTIONS,
    REWARD_MODES,
    DroneNavEnv,
    EnvParams,
    EnvState,
    default_params,
    make_params,
    stack_params,
)

ENV_ID = "piezonav/DroneNav-v0"

if ENV_ID not in _gym.registry:
    _gym.register(id=ENV_ID, entry_point="piezonav.nav.gym_env:DroneNavGymEnv")

__all__ = [
    "DISC_ACTIONS",
    "ENV_ID",
    "REWARD_MODES",
    "DroneNavEnv",
    "EnvParams",
    "EnvState",
    "default_params",
    "make_params",
    "stack_params",
]
