"""Motor speed and harvested power inside the step, from the tables in :class:`~piezonav.nav.params.EnvParams`:
the point mass's RPM proxy and one-arm table (``params.point_mass``), the quadrotor's frame table
(``params.quadrotor``), both on the shared speed grid ``params.common.harvest_rpm``."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from piezonav.nav.params import EnvParams


def accel_to_rpm(accel_norm: jax.Array, params: EnvParams) -> jax.Array:
    """The point mass's motor RPM proxy from the commanded acceleration norm (m/s²), paper §4.1:
    ``rpm_hover + min(‖a‖/full_throttle_accel_mps2, 1)·(rpm_max − rpm_hover)``."""
    pm = params.point_mass
    frac = jnp.clip(accel_norm / pm.full_throttle_accel_mps2, 0.0, 1.0)
    return pm.rpm_hover + frac * (pm.rpm_max - pm.rpm_hover)


def harvested_power_w(rpm: jax.Array, params: EnvParams) -> jax.Array:
    """The point mass's harvest (W) of all instrumented arms at ``rpm``: ``harvest_arms`` × the one-arm table
    ``harvest_power_w``, linearly interpolated.

    The table's RPM grid is uniform (``make_params`` guarantees it), so the interpolation is a sum of hat
    functions — the same numbers as ``jnp.interp`` (clamped at the ends) without its slow searchsorted.
    """
    r = params.common.harvest_rpm
    h = (r[-1] - r[0]) / (r.shape[-1] - 1)
    x = jnp.clip(rpm, r[0], r[-1])
    w = jnp.maximum(0.0, 1.0 - jnp.abs(x - r) / h)
    return params.common.harvest_arms * jnp.sum(w * params.point_mass.harvest_power_w)


def arm_power_w(motor_rpm: jax.Array, params: EnvParams) -> jax.Array:
    """The quadrotor's harvest (W) of each arm's patch, (4,), from the motor speeds ``motor_rpm`` (4,) [RPM]:
    Σ_j P_ij(rpm_j) through ``params.quadrotor.harvest_frame_w`` (by default the one-arm table at that arm's own
    motor speed), on the first ``harvest_arms`` arms."""
    r = params.common.harvest_rpm
    h = (r[-1] - r[0]) / (r.shape[-1] - 1)
    x = jnp.clip(motor_rpm, r[0], r[-1])
    u = (x - r[0]) / h
    k = jnp.clip(jnp.floor(u).astype(jnp.int32), 0, r.shape[-1] - 2)
    f = u - k
    j = jnp.arange(4)
    frame = params.quadrotor.harvest_frame_w
    pij = frame[:, j, k] * (1.0 - f) + frame[:, j, k + 1] * f   # (patch, motor)
    return jnp.sum(pij, axis=1) * (jnp.arange(4) < params.common.harvest_arms)
