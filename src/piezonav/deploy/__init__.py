"""The flight link (paper §6.5): a trained policy on a MAVLink vehicle.

- :mod:`~piezonav.deploy.fly` — ``piezonav fly``: the offboard runtime (PX4 OFFBOARD, ArduPilot GUIDED) from the
  ground and back, as the phases of :mod:`~piezonav.deploy.phases` (one transition table), that builds the env's
  observation from telemetry (:mod:`~piezonav.deploy.telemetry`) and streams the policy's acceleration set-points
  (:mod:`~piezonav.deploy.frames`), with the failsafes and the envelope of :mod:`~piezonav.deploy.safety`.
- :mod:`~piezonav.deploy.sitl` — ``piezonav sitl``: a MAVLink vehicle around the nav dynamics
  (:mod:`~piezonav.deploy.vehicle`) for the loopback test.
- :mod:`~piezonav.deploy.flight_policy`, :mod:`~piezonav.deploy.link` — the policy from a run directory, the
  MAVLink connection.
"""
