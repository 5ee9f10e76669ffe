"""Motor speed and harvested power inside the step, from the tables in :class:`~piezonav.nav.params.EnvParams`."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from piezonav.nav.params import EnvParams


def accel_to_rpm(accel_norm: jax.Array, params: EnvParams) -> jax.Array:
    """Motor RPM proxy from the commanded acceleration norm (m/s²), paper §4.1."""
    frac = jnp.clip(accel_norm / params.battery.full_throttle_accel_mps2, 0.0, 1.0)
    return params.battery.rpm_hover + frac * (params.battery.rpm_max - params.battery.rpm_hover)


def harvested_power_w(rpm: jax.Array, params: EnvParams) -> jax.Array:
    """Harvested power (W) of all instrumented arms at ``rpm``: linear interpolation in the params' table.

    The table's RPM grid is uniform (``make_params`` guarantees it), so the interpolation is a sum of hat
    functions — the same numbers as ``jnp.interp`` (clamped at the ends) without its slow searchsorted.
    """
    r = params.battery.harvest_rpm
    h = (r[-1] - r[0]) / (r.shape[-1] - 1)
    x = jnp.clip(rpm, r[0], r[-1])
    w = jnp.maximum(0.0, 1.0 - jnp.abs(x - r) / h)
    return params.battery.harvest_arms * jnp.sum(w * params.battery.harvest_power_w)


def arm_power_w(motor_rpm: jax.Array, params: EnvParams) -> jax.Array:
    """Harvested power (W) of each arm's patch, (4,): Σ_j P_ij(rpm_j) through ``params.battery.harvest_frame_w`` (by
    default the one-arm table at that arm's own motor speed), on the first ``harvest_arms`` arms."""
    r = params.battery.harvest_rpm
    h = (r[-1] - r[0]) / (r.shape[-1] - 1)
    x = jnp.clip(motor_rpm, r[0], r[-1])
    u = (x - r[0]) / h
    k = jnp.clip(jnp.floor(u).astype(jnp.int32), 0, r.shape[-1] - 2)
    f = u - k
    j = jnp.arange(4)
    pij = params.battery.harvest_frame_w[:, j, k] * (1.0 - f) + params.battery.harvest_frame_w[:, j, k + 1] * f   # (patch, motor)
    return jnp.sum(pij, axis=1) * (jnp.arange(4) < params.battery.harvest_arms)

