"""The episode statistics the navigation env reports in ``info`` (valid where ``info["done"]``): one list that
the env, the A*+PID baseline, the agents' logs and evaluation, and the experiment summaries all read.

=========================  ========  ==============================================================
key                        unit      meaning
=========================  ========  ==============================================================
success, crash,            bool      the episode's outcome (mutually exclusive, in this priority:
out_of_bounds, depleted              crash, out_of_bounds, success, depleted)
battery_used_pct           %         initial − final battery
harvested_energy_j         J         Σ harvested power × Δt
climb_fraction             1         share of steps at or above the climb RPM
path_length_m              m         flown path length
steps                      1         episode length
episode_return             1         Σ reward, terminal reward included
energy_used_j              J         quadrotor only: energy drawn from the pack
arm_harvested_energy_j     J, (4,)   quadrotor only: harvest per arm
=========================  ========  ==============================================================

Every step also carries ``done``, ``final_obs`` and ``rpm``, the step's mean motor speed [RPM] (the point
mass's RPM proxy); the quadrotor adds ``motor_rpm`` (4,), each motor's.
"""

from __future__ import annotations

OUTCOMES = ("success", "crash", "out_of_bounds", "depleted")
#: Scalar statistics of every dynamics, in the env's order.
SCALARS = (*OUTCOMES, "battery_used_pct", "harvested_energy_j", "climb_fraction", "path_length_m", "steps",
           "episode_return")
#: What the quadrotor adds: a scalar, then a per-arm vector.
QUADROTOR_SCALARS = ("energy_used_j",)
QUADROTOR_VECTORS = ("arm_harvested_energy_j",)
QUADROTOR = (*QUADROTOR_SCALARS, *QUADROTOR_VECTORS)
#: Per-step (not per-episode) info of every vehicle.
PER_STEP = ("done", "final_obs", "rpm")
