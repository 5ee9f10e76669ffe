"""Energy-aware quadcopter navigation: functional JAX env, Gymnasium wrapper, A*+PID baseline.

- :mod:`piezonav.nav.env` — ``DroneNavEnv`` (gymnax-style pure ``reset``/``step``), built from
  :mod:`~piezonav.nav.params` (``EnvParams``, ``make_params``), :mod:`~piezonav.nav.dynamics` (the vehicle: point
  mass or quadrotor, one protocol), :mod:`~piezonav.nav.world` (layout, ray casts), :mod:`~piezonav.nav.power`
  (RPM and harvest tables) and :mod:`~piezonav.nav.reward`.
- :mod:`piezonav.nav.gym_env` — the Gymnasium wrapper, registered here as ``"piezonav/DroneNav-v0"`` and,
  with :mod:`piezonav.nav.quadrotor`'s rigid body, ``"piezonav/DroneNavQuad-v0"``.
- :mod:`piezonav.nav.astar_pid` — the classical baseline: A* on an inflated occupancy grid + PID tracking.
"""

from __future__ import annotations

import gymnasium as _gym

from piezonav.nav.env import DISC_ACTIONS, DroneNavEnv, EnvState
from piezonav.nav.gym_env import ENV_ID, QUAD_ENV_ID
from piezonav.nav.params import REWARD_MODES, EnvParams, default_params, make_params, stack_params

if ENV_ID not in _gym.registry:
    _gym.register(id=ENV_ID, entry_point="piezonav.nav.gym_env:DroneNavGymEnv")
if QUAD_ENV_ID not in _gym.registry:
    _gym.register(id=QUAD_ENV_ID, entry_point="piezonav.nav.gym_env:DroneNavGymEnv", kwargs={"dynamics": "quadrotor"})

__all__ = [
    "DISC_ACTIONS",
    "ENV_ID",
    "QUAD_ENV_ID",
    "REWARD_MODES",
    "DroneNavEnv",
    "EnvParams",
    "EnvState",
    "default_params",
    "make_params",
    "stack_params",
]
