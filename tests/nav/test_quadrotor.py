"""Quadrotor rigid body, mixer and cascaded controller: equilibria, exact limits, tracking, energy, and
gym-pybullet-drones' published CF2X constants."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from piezonav.nav import quadrotor as qd

P = qd.f450_params()
DT = 0.05
STEP = jax.jit(lambda s, a: qd.agent_step(s, a, jnp.zeros(3), DT, P))


def fly(accel, steps, p=P, state=None):
    step = STEP if p is P else jax.jit(lambda s, a: qd.agent_step(s, a, jnp.zeros(3), DT, p))
    s = qd.rest_state(jnp.zeros(3), p) if state is None else state
    out = []
    for _ in range(steps):
        s, e, w = step(s, jnp.asarray(accel, jnp.float32))
        out.append((s, float(e), np.asarray(w)))
    return out


def test_hover_is_an_equilibrium_at_the_rpm_that_carries_the_mass():
    w_h = float(qd.hover_omega(P))
    assert w_h == pytest.approx(math.sqrt(P.mass_kg * qd.G / (4 * P.kf_n_per_rad2)), rel=1e-6)
    traj = fly([0.0, 0.0, 0.0], 40)
    s, _, w = traj[-1]
    assert float(jnp.abs(s.pos).max()) < 1e-4 and float(jnp.abs(s.vel).max()) < 1e-4
    np.testing.assert_allclose(w, w_h, rtol=1e-5)
    # the paper's hover speed is 5,200 RPM: our rotor constants put it 5 % lower
    assert 0.93 < w_h * qd.RPM_PER_RAD_S / 5200.0 < 0.97


def test_free_fall_with_motors_off_is_exactly_the_semi_implicit_euler_parabola():
    p = qd.f450_params(omega_min_rad_s=0.0, drag_n_per_mps=0.0, motor_tau_s=1e-6)
    s = qd.QuadState(jnp.zeros(3), jnp.zeros(3), jnp.array([1.0, 0, 0, 0]), jnp.zeros(3), jnp.zeros(4))
    dt, n = 1 / 240, 240
    for _ in range(n):
        s = qd.physics_step(s, jnp.zeros(4), jnp.zeros(3), dt, p)
    assert float(s.vel[2]) == pytest.approx(-qd.G * n * dt, rel=1e-5)
    assert float(s.pos[2]) == pytest.approx(-qd.G * dt**2 * n * (n + 1) / 2, rel=1e-5)   # → −½gt² as dt → 0
    assert float(s.pos[2]) == pytest.approx(-0.5 * qd.G, rel=0.01)


def test_mixer_balances_yaw_and_a_spin_pair_trade_yaws_without_roll_pitch_or_thrust():
    m = np.asarray(qd.mixer(P), float)                 # float32 entries; the sums below in float64
    w2 = np.full(4, float(qd.hover_omega(P)) ** 2)
    wrench = m @ w2
    tol = 1e-6 * wrench[0]
    assert abs(wrench[1]) < tol and abs(wrench[2]) < tol and abs(wrench[3]) < tol
    d = 0.05 * w2[0] * np.asarray(P.spins)            # ccw pair up, cw pair down, Σω² unchanged
    dw = m @ (w2 + d) - wrench
    assert abs(dw[0]) < tol and abs(dw[1]) < tol and abs(dw[2]) < tol and abs(dw[3]) > 100 * tol
    assert dw[3] < 0                                   # ccw rotors faster: the body turns clockwise
    # the inverse mixer gives back the speeds of a feasible wrench
    np.testing.assert_allclose(np.asarray(qd.motor_commands(jnp.asarray(wrench), P)) ** 2, w2, rtol=1e-5)


def test_saturation_keeps_thrust_and_tilt_and_scales_yaw_into_range():
    w = np.asarray(qd.motor_commands(jnp.array([4 * P.kf_n_per_rad2 * P.omega_max_rad_s**2 * 2, 0.0, 0.0, 0.0]), P))
    np.testing.assert_allclose(w, float(P.omega_max_rad_s), rtol=1e-6)
    traj = fly([0.0, 0.0, 30.0], 30)                   # far beyond the thrust: full throttle, straight up
    s, _, w = traj[-1]
    np.testing.assert_allclose(w, float(P.omega_max_rad_s), rtol=1e-3)
    a_max = 4 * float(P.kf_n_per_rad2) * float(P.omega_max_rad_s) ** 2 / float(P.mass_kg) - qd.G
    a = (float(traj[-1][0].vel[2]) - float(traj[-2][0].vel[2])) / DT
    assert a == pytest.approx(a_max - float(P.drag_n_per_mps) * float(s.vel[2]) / float(P.mass_kg), rel=0.02)
    # a yaw torque that would take the clockwise rotors below idle: thrust kept, the yaw torque scaled to the
    # share s that brings them exactly to idle, s = (ω_h² − ω_min²) / (0.99·ω_h²)
    w_h2, lo2 = float(qd.hover_omega(P)) ** 2, float(P.omega_min_rad_s) ** 2
    yaw_only = np.asarray(qd.mixer(P)) @ (w_h2 + 0.99 * w_h2 * np.asarray(P.spins))
    cmd = np.asarray(qd.motor_commands(jnp.asarray(yaw_only, jnp.float32), P))
    got = np.asarray(qd.mixer(P)) @ cmd**2
    share = (w_h2 - lo2) / (0.99 * w_h2)
    assert got[0] == pytest.approx(yaw_only[0], rel=1e-5)
    assert got[3] == pytest.approx(share * yaw_only[3], rel=1e-4) and abs(got[1]) < 1e-6 * got[0]
    np.testing.assert_allclose(cmd[np.asarray(P.spins) < 0], float(P.omega_min_rad_s), rtol=1e-5)


def test_a_yaw_torque_beyond_the_top_of_the_range_is_scaled_so_thrust_is_kept():
    """Thrust at 90 % of the rotors' ω_max² each and a yaw torque of k_m·ω_max² (the mixer's inverse spreads it
    as ±0.25·ω_max² on every rotor, taking the clockwise pair to 115 %): the share s = (1 − 0.9)/0.25 = 0.4 of it
    is given, the clockwise pair exactly at ω_max and the other at 0.8·ω_max², thrust unchanged."""
    hi2 = float(P.omega_max_rad_s) ** 2
    spins = np.asarray(P.spins)
    m = np.asarray(qd.mixer(P), float)
    asked = m @ (0.9 * hi2 + 0.5 * hi2 * (spins < 0))               # clockwise rotors up: +τ_z
    asked[0] = m[0] @ np.full(4, 0.9 * hi2)                         # thrust of the base alone
    cmd = np.asarray(qd.motor_commands(jnp.asarray(asked, jnp.float32), P), float)
    got = m @ cmd**2
    assert got[0] == pytest.approx(asked[0], rel=1e-5) and got[3] == pytest.approx(0.4 * asked[3], rel=1e-3)
    np.testing.assert_allclose(cmd[spins < 0], float(P.omega_max_rad_s), rtol=1e-6)
    np.testing.assert_allclose(cmd[spins > 0] ** 2, 0.8 * hi2, rtol=1e-5)


def test_yaw_that_would_push_an_out_of_range_rotor_further_out_is_not_given():
    """Thrust and roll/pitch alone take rotor 1 below idle; a yaw request that lowers rotor 1 further gets
    share 0 (never a negative share, i.e. the opposite yaw): the speeds are those of the request without yaw."""
    h = float(qd.hover_omega(P)) ** 2
    m = np.asarray(qd.mixer(P), float)
    base = np.array([h, -0.2 * h, h, 2.2 * h])                      # Σ s_i ω_i² = 0: no yaw of its own
    wrench = m @ base
    wrench[3] = -0.05 * abs(m[3, 0]) * h                             # lowers the clockwise rotor 1
    with_yaw = np.asarray(qd.motor_commands(jnp.asarray(wrench, jnp.float32), P))
    no_yaw = np.asarray(qd.motor_commands(jnp.asarray(np.r_[wrench[:3], 0.0], jnp.float32), P))
    np.testing.assert_allclose(with_yaw, no_yaw, rtol=1e-6)
    assert np.all(np.isfinite(with_yaw)) and with_yaw.min() == pytest.approx(float(P.omega_min_rad_s), rel=1e-6)


def test_controller_tracks_a_lateral_acceleration_step_within_its_bandwidth():
    traj = fly([1.0, 0.0, 0.0], 30)
    vx = np.array([float(s.vel[0]) for s, _, _ in traj])
    acc = np.diff(np.r_[0.0, vx]) / DT
    assert np.all(np.abs(acc[8:] - 1.0) < 0.04)        # settled within 0.4 s (8 agent steps), ±4 %
    assert acc[1] < 0.5                                # ... not instantly: tilting takes time
    assert max(abs(float(s.pos[2])) for s, _, _ in traj) < 0.01 and max(abs(float(s.pos[1])) for s, _, _ in traj) < 1e-3
    # per-motor speeds differ while it tilts, and are equal again once the tilt is held
    spread = [float(np.ptp(w)) for _, _, w in traj]
    assert max(spread[:4]) > 10.0 and spread[-1] < 1.0           # rad/s: ≈ 200 RPM apart while tilting


def test_energy_drawn_is_the_integral_of_the_electrical_power():
    traj = fly([0.0, 0.0, 0.0], 20)
    p_hover = 4 * float(P.km_nm_per_rad2) * float(qd.hover_omega(P)) ** 3 / float(P.drive_efficiency) + float(P.avionics_w)
    assert sum(e for _, e, _ in traj) == pytest.approx(p_hover * 20 * DT, rel=1e-4)
    assert p_hover == pytest.approx(157.6, abs=0.5)                 # docstring's hover figure
    assert 10 < 111_888 / p_hover / 60 < 15                         # F450 hover endurance, minutes


def test_cf2x_with_gym_pybullet_drones_constants():
    """gym-pybullet-drones: HOVER_RPM = √(m·g / (4·KF)) with KF = 3.16e-10 N/RPM², m = 0.027 kg."""
    p = qd.cf2x_params()
    assert float(qd.hover_omega(p)) * qd.RPM_PER_RAD_S == pytest.approx(math.sqrt(0.027 * qd.G / (4 * 3.16e-10)), rel=1e-5)
    # open-loop thrust step: every rotor 10 % above hover → a = g·(1.1² − 1), as their f = KF·rpm² gives
    s = qd.rest_state(jnp.zeros(3), p)
    w = jnp.full(4, 1.1 * qd.hover_omega(p))
    s = s.replace(omega=w)
    dt = 1 / 240
    for _ in range(24):
        s = qd.physics_step(s, w, jnp.zeros(3), dt, p)
    assert float(s.vel[2]) / (24 * dt) == pytest.approx(qd.G * (1.1**2 - 1), rel=1e-4)


def test_vmaps_over_envs_and_params():
    n = 8
    states = jax.tree.map(lambda x: jnp.broadcast_to(x, (n, *x.shape)), qd.rest_state(jnp.zeros(3), P))
    masses = jnp.linspace(1.2, 1.6, n)
    params = jax.vmap(lambda m: P.replace(mass_kg=m))(masses)
    out, e, w = jax.vmap(lambda s, p: qd.agent_step(s, jnp.zeros(3), jnp.zeros(3), DT, p))(states, params)
    hover = np.sqrt(np.asarray(masses) * qd.G / (4 * float(P.kf_n_per_rad2)))
    np.testing.assert_allclose(np.asarray(w)[:, 0], hover, rtol=0.05)


@pytest.mark.parametrize("field, value, match", [
    ("mass_kg", -1.0, "quadrotor.mass_kg must be > 0"), ("omega_min_rad_s", 2000.0, "RPM limits inverted"),
    ("inertia_kg_m2", [1e-3, 0.0, 1e-3], "quadrotor.inertia_kg_m2"), ("drive_efficiency", 1.5, "drive_efficiency"),
    ("mass_kg", 10.0, "cannot carry"),
])
def test_bad_airframes_name_the_field(field, value, match):
    with pytest.raises(ValueError, match=match):
        qd.check_params(qd.f450_params(**{field: value}))
