"""Rotor dynamics and propeller inertia against their closed forms: the first-order motor response for time
constants from well below to well above the physics step, the CF2X's 1 ms motors flown closed-loop, a yaw step's
body rate from angular momentum and rotor drag, and the precession a spinning rotor set gives a rolling body."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from piezonav.nav import quadrotor as qd

ZERO3 = jnp.zeros(3)
DT = 1 / 240


def _state(p, omega, rates=(0.0, 0.0, 0.0)):
    return qd.QuadState(jnp.zeros(3), jnp.zeros(3), jnp.array([1.0, 0.0, 0.0, 0.0]), jnp.asarray(rates, jnp.float32),
                        jnp.asarray(omega, jnp.float32))


def _rotor_speeds(p, omega0, cmd, n, dt=DT):
    step = jax.jit(lambda s: qd.physics_step(s, jnp.asarray(cmd, jnp.float32), ZERO3, dt, p))
    s, out = _state(p, omega0), []
    for _ in range(n):
        s = step(s)
        out.append(np.asarray(s.omega, float))
    return np.array(out)


@pytest.mark.parametrize("tau", [1e-3, 1e-2, 5e-2])
def test_rotor_speed_is_the_exact_first_order_response_for_any_time_constant(tau):
    """ω(t) = c + (ω₀ − c)·e^(−t/τ) at every step, from rest and from hover under a +10 % step command, for τ
    a quarter of the 240 Hz step (where an explicit Euler update diverges) up to twelve steps; monotone and in
    [ω_min, ω_max] throughout."""
    p = qd.cf2x_params(motor_tau_s=tau)
    hi = float(p.omega_max_rad_s)
    t = DT * np.arange(1, 61)
    for omega0, c in ((0.0, 0.8 * hi), (float(qd.hover_omega(p)), 1.1 * float(qd.hover_omega(p)))):
        w = _rotor_speeds(p, [omega0] * 4, [c] * 4, len(t))
        np.testing.assert_allclose(w, (c + (omega0 - c) * np.exp(-t / tau))[:, None].repeat(4, 1), rtol=2e-6)
        assert np.all(np.diff(w, axis=0) >= 0) and np.all(w >= 0) and np.all(w <= hi * (1 + 1e-6))


def test_a_command_beyond_the_motor_range_is_approached_at_the_limit():
    p = qd.cf2x_params()
    hi = float(p.omega_max_rad_s)
    w = _rotor_speeds(p, [0.0] * 4, [3 * hi] * 4, 40)
    np.testing.assert_allclose(w[-1], hi, rtol=1e-6)
    assert np.all(w <= hi * (1 + 1e-6))


def test_cf2x_with_1_ms_motors_hovers_within_a_millimetre_and_settles_after_an_acceleration_step():
    """gym-pybullet-drones' Crazyflie with crazyflow's 1 ms motors at 240 Hz (τ = dt/4), closed loop through
    the cascade: hover holds altitude within 1 mm for 1 s with the rotors in range, then a 1 m/s² forward
    command settles at tilt atan(a/g) and v_x grows at a."""
    p = qd.cf2x_params()
    step = jax.jit(lambda s, a: qd.agent_step(s, a, ZERO3, 0.05, p)[0])
    s = qd.rest_state(jnp.zeros(3), p)
    for _ in range(20):
        s = step(s, ZERO3)
        assert abs(float(s.pos[2])) < 1e-3
        assert np.all(np.asarray(s.omega) >= 0) and np.all(np.asarray(s.omega) <= float(p.omega_max_rad_s) * (1 + 1e-6))
    a = jnp.array([1.0, 0.0, 0.0])
    tilts, vx = [], []
    for _ in range(40):
        s = step(s, a)
        tilts.append(math.acos(float(qd.rotation(s.quat)[2, 2])))
        vx.append(float(s.vel[0]))
    assert np.mean(tilts[-10:]) == pytest.approx(math.atan(1.0 / qd.G), rel=0.02)
    assert (vx[-1] - vx[-11]) / 0.5 == pytest.approx(1.0, rel=0.02)
    assert abs(float(s.vel[2])) < 0.02     # no altitude loop: the tilt transient leaves a small vertical drift


@pytest.mark.parametrize("prop_inertia", [0.0, 3.45e-8])
def test_a_yaw_step_turns_the_body_by_rotor_reaction_and_drag(prop_inertia):
    """Same-spin rotors (0, 2) step up and the others down by the same amount (no roll, pitch or net thrust
    change at first order). About b₃ the body obeys J_z·ṙ = −k_m·Σ s_i ω_i² − J_p·Σ s_i ω̇_i, so with the rotors'
    exact response ω_i(t) = c_i + (ω_i0 − c_i)·e^(−t/τ):
    r(t) = −[J_p·Σ s_i (ω_i(t) − ω_i0) + k_m·Σ s_i ∫ω_i² dt] / J_z. The reaction term alone is crazyflow's +58 %
    at 0.05 s (with its J_p); without J_p only the drag turns the body."""
    p = qd.cf2x_params(prop_inertia_kg_m2=prop_inertia, motor_tau_s=2e-2)
    w_h, tau, jz = float(qd.hover_omega(p)), float(p.motor_tau_s), float(p.inertia_kg_m2[2])
    spins, km = np.asarray(p.spins, float), float(p.km_nm_per_rad2)
    c = w_h * (1 + 0.05 * spins)
    dt, n = 1e-4, 500
    step = jax.jit(lambda s: qd.physics_step(s, jnp.asarray(c, jnp.float32), ZERO3, dt, p))
    s = _state(p, [w_h] * 4)
    for _ in range(n):
        s = step(s)
    t = n * dt
    d = w_h - c
    w_t = c + d * math.exp(-t / tau)
    integral = c**2 * t + 2 * c * d * tau * (1 - math.exp(-t / tau)) + d**2 * tau / 2 * (1 - math.exp(-2 * t / tau))
    r = -(prop_inertia * spins @ (w_t - w_h) + km * spins @ integral) / jz
    assert float(s.rates[2]) == pytest.approx(r, rel=5e-3)
    assert abs(float(s.rates[0])) < 1e-5 * abs(r) and abs(float(s.rates[1])) < 1e-5 * abs(r)   # float32 rounding


def test_spinning_rotors_make_a_rolling_body_precess_at_h_over_j():
    """Rotors 0, 2 (spin +1) faster than 1, 3 (no thrust moment, no drag torque with k_m = 0): they carry
    h = J_p·Σ s_i ω_i along b₃. With J_x = J_y = a and no yaw rate, the gyroscopic torque −ω × h·b₃ turns the
    body rate: a·ω̇_x = −h·ω_y, a·ω̇_y = h·ω_x, so (ω_x, ω_y) = Ω·(cos λt, sin λt) with λ = h/a."""
    p = qd.f450_params(km_nm_per_rad2=0.0)
    w_a, w_b = 700.0, 500.0
    omega = np.array([w_a, w_b, w_a, w_b])
    h = float(p.prop_inertia_kg_m2) * float(np.asarray(p.spins) @ omega)
    lam = h / float(p.inertia_kg_m2[0])
    dt, n, big = 1e-4, 10_000, 0.5
    run = jax.jit(lambda s: jax.lax.fori_loop(0, n, lambda _, s: qd.physics_step(s, s.omega, ZERO3, dt, p), s))
    s = run(_state(p, omega, rates=(big, 0.0, 0.0)))
    t = n * dt
    wx, wy, wz = np.asarray(s.rates, float)
    assert lam > 1.0 and lam * t > 1.0                                  # a good part of a turn
    assert math.atan2(wy, wx) == pytest.approx(lam * t, rel=2e-3)
    assert math.hypot(wx, wy) == pytest.approx(big, rel=2e-3) and abs(wz) < 1e-6
