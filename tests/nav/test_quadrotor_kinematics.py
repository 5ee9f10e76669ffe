"""The quadrotor's rigid-body physics against independent references: the X-frame torques Σ rᵢ × fᵢ by hand,
torque-free precession of an axisymmetric body, quaternion kinematics against SciPy's rotations, and the
controller's tilt and thrust limits. The closed loop alone cannot tell a sign error in the mixer (the controller
inverts the same mixer the plant uses), so these tests look at each piece from outside."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from piezonav.nav import quadrotor as qd

P = qd.f450_params()
ZERO3 = jnp.zeros(3)


def _state(quat=(1.0, 0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0), omega=None, p=P):
    omega = jnp.full(4, qd.hover_omega(p)) if omega is None else jnp.asarray(omega, jnp.float32)
    return qd.QuadState(jnp.zeros(3), jnp.zeros(3), jnp.asarray(quat, jnp.float32), jnp.asarray(rates, jnp.float32), omega)


def test_mixer_is_the_sum_of_rotor_forces_times_lever_arms_and_rotor_drag():
    """Rotor i at (L cos θᵢ, L sin θᵢ, 0) pushes kf·ωᵢ² along b₃: torque rᵢ × fᵢ; a counter-clockwise prop
    (spin +1, seen from above) twists the body clockwise, −km·ωᵢ² about b₃."""
    m = np.asarray(qd.mixer(P), float)
    kf, km, arm = float(P.kf_n_per_rad2), float(P.km_nm_per_rad2), float(P.arm_m)
    angles, spins = np.asarray(P.rotor_angles_rad, float), np.asarray(P.spins, float)
    w2 = np.array([300.0, 420.0, 510.0, 610.0]) ** 2
    pos = arm * np.stack([np.cos(angles), np.sin(angles), np.zeros(4)], 1)
    forces = kf * w2[:, None] * np.array([0.0, 0.0, 1.0])
    torque = np.cross(pos, forces).sum(0) + np.array([0.0, 0.0, -km * np.sum(spins * w2)])
    np.testing.assert_allclose(m @ w2, np.concatenate([[kf * w2.sum()], torque]), rtol=1e-6)
    # By hand for one differential-thrust case: rotors 0 and 1 (45°, 135°: the left side, +y) up by δ → a
    # positive roll torque 2·δ·kf·L·sin 45° about +x, no pitch, a yaw torque that cancels (spins +1, −1).
    delta = 1.0e4
    d = m @ np.array([delta, delta, 0.0, 0.0])
    assert d[1] == pytest.approx(2 * delta * kf * arm * math.sin(math.pi / 4), rel=1e-6)
    assert abs(d[2]) < 1e-6 * d[1] and abs(d[3]) < 1e-6 * d[1]
    # Front rotors (0 and 3, +x) up → nose up: a negative torque about +y (z-up, x forward, y left).
    d = m @ np.array([delta, 0.0, 0.0, delta])
    assert d[2] == pytest.approx(-2 * delta * kf * arm * math.cos(math.pi / 4), rel=1e-6) and abs(d[1]) < 1e-6 * abs(d[2])


def test_a_forward_acceleration_speeds_up_the_rear_rotors_and_pitches_the_nose_down():
    """+x acceleration needs b₃ tilted toward +x, a positive rotation about +y: the controller's first
    command raises the rear rotors (135°, 225°) above the front ones (45°, 315°)."""
    cmd = np.asarray(qd.controller(_state(), jnp.array([3.0, 0.0, 0.0]), P))
    assert min(cmd[1], cmd[2]) > max(cmd[0], cmd[3])
    s = _state()
    step = jax.jit(lambda s: qd.agent_step(s, jnp.array([3.0, 0.0, 0.0]), ZERO3, 0.05, P)[0])
    for _ in range(6):
        s = step(s)
    pitch = Rotation.from_quat(np.roll(np.asarray(s.quat, float), -1)).as_euler("xyz")[1]
    assert pitch > 0.1 and float(s.vel[0]) > 0


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_constant_body_rate_about_a_principal_axis_turns_by_rate_times_time(axis):
    """No torque and ω along a principal axis (ω × Jω = 0): ω stays constant and R(t) = R₀·exp(t[ω]ₓ). From
    a general attitude, so every term of q̇ = ½ q ⊗ (0, ω) takes part."""
    q0_xyzw = Rotation.from_euler("xyz", [0.4, -0.7, 1.1]).as_quat()
    rates = np.zeros(3)
    rates[axis] = 2.0
    dt, n = 1e-4, 5000
    p = P.replace(motor_tau_s=jnp.float32(1.0))                      # equal rotors: no torque at all
    s = _state(quat=np.roll(q0_xyzw, 1), rates=rates, p=p)
    run = jax.jit(lambda s: jax.lax.fori_loop(0, n, lambda _, s: qd.physics_step(s, s.omega, ZERO3, dt, p), s))
    s = run(s)
    np.testing.assert_allclose(np.asarray(s.rates), rates, atol=1e-5)
    expected = (Rotation.from_quat(q0_xyzw) * Rotation.from_rotvec(rates * n * dt)).as_matrix()
    np.testing.assert_allclose(np.asarray(qd.rotation(s.quat)), expected, atol=2e-3)


def test_torque_free_axisymmetric_body_precesses_at_the_euler_rate():
    """J = diag(a, a, c), no torque: Euler's equations give ω_z constant and (ω_x, ω_y) turning at
    λ = (c − a)/a·ω_z, counter-clockwise for λ > 0 (ω̇_x = −λω_y, ω̇_y = λω_x), |ω| and ½ωᵀJω conserved."""
    j = np.array([1.0e-2, 1.0e-2, 2.5e-2])
    p = P.replace(inertia_kg_m2=jnp.asarray(j, jnp.float32), motor_tau_s=jnp.float32(1.0))
    w0 = np.array([1.5, 0.0, 4.0])
    lam = (j[2] - j[0]) / j[0] * w0[2]
    dt, n = 1e-4, 3000
    s = _state(rates=w0, p=p)
    run = jax.jit(lambda s: jax.lax.fori_loop(0, n, lambda _, s: qd.physics_step(s, s.omega, ZERO3, dt, p), s))
    w = np.asarray(run(s).rates, float)
    t = n * dt
    np.testing.assert_allclose(w, [w0[0] * math.cos(lam * t), w0[0] * math.sin(lam * t), w0[2]], atol=1e-2 * w0[0])
    assert 0.5 * w @ (j * w) == pytest.approx(0.5 * w0 @ (j * w0), rel=1e-3)


def test_the_rate_loop_cancels_the_gyroscopic_torque():
    """With the rotors at their commands, Euler's equation J·ω̇ = τ − ω × Jω gives the rate loop's target
    ω̇ = k_rate·(ω_sp − ω) exactly: the controller adds ω × Jω. Level and asked for nothing, ω_sp = 0."""
    rates = np.array([0.6, -0.4, 0.05])                    # a small yaw rate: yaw torque is the first to saturate
    cmd = qd.controller(_state(rates=rates), jnp.zeros(3), P)
    torque = np.asarray(qd.mixer(P) @ cmd**2, float)[1:]
    j = np.asarray(P.inertia_kg_m2, float)
    rate_dot = (torque - np.cross(rates, j * rates)) / j
    np.testing.assert_allclose(rate_dot, -float(P.k_rate_per_s) * rates, rtol=2e-3)


def test_rotation_matrix_is_orthonormal_and_equals_the_axis_angle_form():
    for q_xyzw in Rotation.random(8, random_state=3).as_quat():
        r = np.asarray(qd.rotation(jnp.asarray(np.roll(q_xyzw, 1), jnp.float32)), float)
        np.testing.assert_allclose(r, Rotation.from_quat(q_xyzw).as_matrix(), atol=1e-6)
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-6)
        assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-6)


def _settle(accel, seconds=3.0):
    step = jax.jit(lambda s: qd.agent_step(s, jnp.asarray(accel, jnp.float32), ZERO3, 0.05, P)[0])
    s = _state()
    tilts = []
    for _ in range(int(seconds / 0.05)):
        s = step(s)
        tilts.append(math.degrees(math.acos(float(qd.rotation(s.quat)[2, 2]))))
    return s, np.array(tilts)


def test_a_lateral_command_beyond_the_tilt_limit_tilts_to_the_limit_and_no_further():
    """|F*_xy| is cut to F*_z·tan(tilt_max): asked for 5 g sideways the vehicle settles at 35° ± 1°."""
    s, tilts = _settle([5 * qd.G, 0.0, 0.0])
    limit = math.degrees(float(P.max_tilt_rad))
    assert abs(tilts[-20:].mean() - limit) < 1.0 and tilts.max() < limit + 3.0
    assert float(s.vel[0]) > 0


def test_a_downward_command_beyond_gravity_keeps_the_vehicle_upright():
    """F*_z is floored at 0.1·m·g (a multirotor cannot pull itself down): asked for −3 g it stays level
    and falls with at most g·(1 − 0.1)."""
    thrust = (qd.mixer(P) @ qd.controller(_state(), jnp.array([0.0, 0.0, -3 * qd.G]), P) ** 2)[0]
    assert float(thrust) == pytest.approx(0.1 * float(P.mass_kg) * qd.G, rel=1e-4)
    s, tilts = _settle([0.0, 0.0, -3 * qd.G], seconds=1.0)
    assert tilts.max() < 1.0
    t = 1.0
    assert -0.5 * qd.G * t**2 < float(s.pos[2]) < -0.3 * qd.G * t**2


def test_physics_step_keeps_rotor_speeds_in_range_whatever_it_is_given():
    lo, hi = float(P.omega_min_rad_s), float(P.omega_max_rad_s)
    for omega, cmd in (([2 * hi] * 4, [hi] * 4), ([0.0] * 4, [lo] * 4), ([500.0] * 4, [10 * hi, -hi, 0.0, 500.0])):
        for tau in (0.05, 1e-3):
            s = qd.physics_step(_state(omega=omega), jnp.asarray(cmd, jnp.float32), ZERO3, 1 / 240,
                                P.replace(motor_tau_s=jnp.float32(tau)))
            w = np.asarray(s.omega)
            assert np.all(w >= lo * (1 - 1e-6)) and np.all(w <= hi * (1 + 1e-6)), (omega, cmd, tau, w)


def test_f450_constants_follow_their_sources():
    """k_f = C_T·ρ·D⁴/(2π)², k_m = C_P·ρ·D⁵/(2π)³ (UIUC static coefficients, ρ = 1.225 kg/m³, D = 10 in); the
    inertia from the f450-frame preset's masses (four 69 g motor + prop at 0.225 m on the diagonals, a 0.44 kg
    0.18 × 0.18 × 0.05 m centre box); hover 4,920 RPM, ≈ 158 W and ≈ 11.8 min on the 111,888 J pack."""
    rho, d = 1.225, 0.254
    assert float(P.kf_n_per_rad2) == pytest.approx(0.10 * rho * d**4 / (2 * math.pi) ** 2, rel=1e-6)
    assert float(P.km_nm_per_rad2) == pytest.approx(0.04 * rho * d**5 / (2 * math.pi) ** 3, rel=1e-6)
    m_rotor, arm, m_box, (a, b, c) = 0.069, 0.225, 0.44, (0.18, 0.18, 0.05)
    j_xy = 4 * m_rotor * (arm * math.sin(math.pi / 4)) ** 2 + m_box * (b**2 + c**2) / 12
    j_z = 4 * m_rotor * arm**2 + m_box * (a**2 + b**2) / 12
    np.testing.assert_allclose(np.asarray(P.inertia_kg_m2), [j_xy, j_xy, j_z], rtol=0.01)
    assert float(P.arm_m) == pytest.approx(0.225) and float(P.mass_kg) * qd.G / 4 == pytest.approx(3.43, rel=2e-3)
    hover = float(qd.hover_omega(P))
    assert hover * qd.RPM_PER_RAD_S == pytest.approx(4920, abs=10)
    power = float(qd.electrical_power_w(jnp.full(4, hover), P))
    assert power == pytest.approx(158, abs=1) and 111_888 / power / 60 == pytest.approx(11.8, abs=0.1)
    assert float(P.omega_min_rad_s) * qd.RPM_PER_RAD_S == pytest.approx(1000, rel=1e-6)
    assert float(P.omega_max_rad_s) * qd.RPM_PER_RAD_S == pytest.approx(10_000, rel=1e-6)
    assert float(P.motor_tau_s) == pytest.approx(0.05) and float(P.drag_n_per_mps) == pytest.approx(0.1)


def test_cf2x_constants_are_gym_pybullet_drones_urdf_in_si_units():
    """cf2x.urdf: m 0.027 kg, L 0.0397 m, J diag(1.4e-5, 1.4e-5, 2.17e-5) kg·m², KF 3.16e-10 N/RPM², KM 7.94e-12
    N·m/RPM², max 21,702 RPM; per (rad/s)² the coefficients are × (60/2π)²."""
    p = qd.cf2x_params()
    per_rad2 = (60 / (2 * math.pi)) ** 2
    assert float(p.mass_kg) == pytest.approx(0.027) and float(p.arm_m) == pytest.approx(0.0397)
    np.testing.assert_allclose(np.asarray(p.inertia_kg_m2), [1.4e-5, 1.4e-5, 2.17e-5], rtol=1e-6)
    assert float(p.kf_n_per_rad2) == pytest.approx(3.16e-10 * per_rad2, rel=1e-6)
    assert float(p.km_nm_per_rad2) == pytest.approx(7.94e-12 * per_rad2, rel=1e-6)
    assert float(p.omega_max_rad_s) * qd.RPM_PER_RAD_S == pytest.approx(21_702, rel=1e-6)
    assert float(p.omega_min_rad_s) == 0.0 and float(p.drag_n_per_mps) == 0.0
    assert float(p.motor_tau_s) == pytest.approx(1e-3)
    qd.check_params(p)                                  # a stopped rotor (ω_min = 0) is a valid limit


def test_rest_state_is_level_still_float32_at_hover():
    s = qd.rest_state(jnp.array([1.0, -2.0, 3.0]), P)
    for leaf in (s.pos, s.vel, s.quat, s.rates, s.omega):
        assert leaf.dtype == jnp.float32
    np.testing.assert_array_equal(np.asarray(s.quat), [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(np.asarray(s.omega), float(qd.hover_omega(P)), rtol=1e-6)
    assert not np.any(np.asarray(s.vel)) and not np.any(np.asarray(s.rates))


def test_randomised_scales_exactly_the_five_documented_fields():
    scale = jnp.array([1.1, 0.9, 1.2, 0.8, 1.3], jnp.float32)
    r = qd.randomised(P, scale)
    for field, k in (("mass_kg", 0), ("inertia_kg_m2", 1), ("kf_n_per_rad2", 2), ("motor_tau_s", 3), ("drag_n_per_mps", 4)):
        np.testing.assert_allclose(np.asarray(getattr(r, field)), np.asarray(getattr(P, field)) * float(scale[k]), rtol=1e-6)
    for field in ("arm_m", "km_nm_per_rad2", "omega_max_rad_s", "k_att_per_s", "max_tilt_rad"):
        np.testing.assert_array_equal(np.asarray(getattr(r, field)), np.asarray(getattr(P, field)))


@pytest.mark.parametrize("change, ok", [
    ({"omega_min_rad_s": 0.0}, True), ({"drive_efficiency": 1.0}, True), ({"max_tilt_rad": 1.2}, True),
    ({"max_tilt_rad": 0.0}, False), ({"max_tilt_rad": math.pi / 2}, False), ({"drive_efficiency": 1.01}, False),
    ({"omega_min_rad_s": 500.0, "omega_max_rad_s": 500.0}, False), ({"arm_m": 0.0}, False),
])
def test_check_params_boundaries(change, ok):
    p = qd.f450_params(**change)
    if ok:
        qd.check_params(p)
    else:
        with pytest.raises(ValueError, match="quadrotor"):
            qd.check_params(p)


def test_an_airframe_too_heavy_to_hover_names_the_rpm_it_needs():
    p = qd.f450_params(mass_kg=6.0)
    need = float(qd.hover_omega(p)) * qd.RPM_PER_RAD_S
    with pytest.raises(ValueError, match=rf"hover needs {need:.0f} RPM, above omega_max \(10000 RPM\)"):
        qd.check_params(p)


def test_a_sideways_command_rolls_the_vehicle_toward_it():
    """+y acceleration needs b₃ tilted toward +y, a negative rotation about +x (z-up, y left): the roll
    error of the attitude loop has to come from the (3, 2) entry of the rotation error."""
    step = jax.jit(lambda s: qd.agent_step(s, jnp.array([0.0, 3.0, 0.0]), ZERO3, 0.05, P)[0])
    s = _state()
    for _ in range(6):
        s = step(s)
    roll, pitch, yaw = Rotation.from_quat(np.roll(np.asarray(s.quat, float), -1)).as_euler("xyz")
    assert roll < -0.1 and abs(pitch) < 1e-3 and abs(yaw) < 1e-3 and float(s.vel[1]) > 0


def test_the_controller_cancels_drag_at_cruise():
    """Asked for zero acceleration at 2 m/s the controller adds c_d·v to the force and holds the speed."""
    s = _state().replace(vel=jnp.array([2.0, 0.0, 0.0], jnp.float32))
    step = jax.jit(lambda s: qd.agent_step(s, jnp.zeros(3), ZERO3, 0.05, P)[0])
    for _ in range(20):
        s = step(s)
    assert float(s.vel[0]) == pytest.approx(2.0, abs=0.03)


def test_a_controller_that_believes_a_lighter_airframe_lets_the_heavier_one_sink():
    """``p_ctrl``: the physics flies ``p`` while the controller uses ``p_ctrl``; 10 % more mass than the
    controller knows makes the vehicle sink (no integral action), the right mass hovers."""
    heavy = P.replace(mass_kg=P.mass_kg * 1.1)

    def z_after(p_ctrl):
        s = qd.rest_state(jnp.zeros(3), heavy)
        step = jax.jit(lambda s: qd.agent_step(s, jnp.zeros(3), ZERO3, 0.05, heavy, p_ctrl)[0])
        for _ in range(20):
            s = step(s)
        return float(s.pos[2])

    assert abs(z_after(heavy)) < 1e-3 and z_after(P) < -0.2


@pytest.mark.parametrize("yaw0, seconds", [(0.01, 1.0), (0.3, 1.0)])
def test_the_attitude_loop_turns_the_nose_back_to_zero_yaw(yaw0, seconds):
    """Yaw is held at zero: the yaw error (the (2, 1) entry of the rotation error) turns the vehicle back,
    level all the while. From 0.3 rad the loop asks for more yaw torque than the rotors can give at hover; the
    mixer scales it into their range (it used to drop it, and the nose stayed at 0.3 rad)."""
    q0 = Rotation.from_euler("z", yaw0).as_quat()
    s = _state(quat=np.roll(q0, 1))
    step = jax.jit(lambda s: qd.agent_step(s, jnp.zeros(3), ZERO3, 0.05, P)[0])
    for _ in range(round(seconds / 0.05)):
        s = step(s)
    roll, pitch, yaw = Rotation.from_quat(np.roll(np.asarray(s.quat, float), -1)).as_euler("xyz")
    assert abs(yaw) < 0.3 * yaw0 and abs(roll) < 1e-3 and abs(pitch) < 1e-3
    # no altitude loop behind an acceleration set-point: the rotors' unequal lag during the turn leaves a
    # small sink rate (thrust ∝ ω², and the pairs move by ±Δω², not ±Δω)
    assert abs(float(s.vel[2])) < 0.15


def test_desired_force_floors_the_vertical_part_and_cuts_the_horizontal_part_only_beyond_the_tilt_limit():
    """F* = m(a* + g·ẑ) + c_d·v; F*_z ≥ 0.1·m·g; |F*_xy| ≤ F*_z·tan(tilt_max), and passed unchanged below it
    (also when F*_z sits on its floor and |F*_xy| < 1 N)."""
    p, m = P, float(P.mass_kg)
    vel = jnp.array([0.4, -0.2, 0.1])
    f = np.asarray(qd.desired_force(vel, jnp.array([0.5, 0.3, 0.2]), p), float)
    np.testing.assert_allclose(f, m * np.array([0.5, 0.3, 0.2 + qd.G]) + float(p.drag_n_per_mps) * np.asarray(vel),
                               rtol=1e-6)
    f = np.asarray(qd.desired_force(jnp.zeros(3), jnp.array([0.3, 0.0, -3 * qd.G]), p), float)
    np.testing.assert_allclose(f, [m * 0.3, 0.0, 0.1 * m * qd.G], rtol=1e-6)          # 0.42 N < 0.96 N: unscaled
    f = np.asarray(qd.desired_force(jnp.zeros(3), jnp.array([3 * qd.G, 4 * qd.G, 0.0]), p), float)
    assert f[2] == pytest.approx(m * qd.G, rel=1e-6)
    assert math.hypot(f[0], f[1]) == pytest.approx(m * qd.G * math.tan(float(p.max_tilt_rad)), rel=1e-6)
    assert f[1] / f[0] == pytest.approx(4 / 3, rel=1e-6)                                # direction kept


def test_desired_attitude_is_a_rotation_with_its_thrust_axis_along_the_force_at_zero_yaw():
    rng = np.random.default_rng(5)
    for _ in range(8):
        f = rng.normal(size=3) * [3.0, 3.0, 1.0] + [0.0, 0.0, 14.0]
        r = np.asarray(qd.desired_attitude(jnp.asarray(f, jnp.float32)), float)
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-6)
        assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-6)
        np.testing.assert_allclose(r[:, 2], f / np.linalg.norm(f), atol=1e-6)
        assert abs(r[0, 1]) < 1e-6 and r[0, 0] > 0                  # b₂ ⟂ world x, b₁ forward: zero yaw


def test_a_wind_force_accelerates_the_body_by_force_over_mass_in_its_direction():
    """Rotors held at hover and level: Σf = m·g cancels gravity, so a wind force F gives v̇ = F/m exactly (no
    drag at rest, first step)."""
    p = P.replace(drag_n_per_mps=jnp.float32(0.0))
    wind = jnp.array([0.7, -0.4, 0.2])
    dt = 1 / 240
    s = qd.physics_step(_state(p=p), jnp.full(4, qd.hover_omega(p)), wind, dt, p)
    np.testing.assert_allclose(np.asarray(s.vel) / dt, np.asarray(wind) / float(p.mass_kg), rtol=1e-3, atol=1e-4)
