"""A DJI F450 quadrotor: 6-DOF rigid body, per-motor speeds, a cascaded controller behind the env's
acceleration set-point, and the electrical power its motors draw.

**Model** (world frame z up, body frame b₃ along the thrust; JAX, pure functions, jit/vmap-able):

* rotor i at angle θ_i in the body plane, arm length L, speed ω_i [rad/s] with first-order lag τ_m toward
  its command c_i (clipped to [ω_min, ω_max]), integrated exactly over a step: ω_i ← c_i + (ω_i − c_i)·e^(−dt/τ_m),
  stable and monotone for any τ_m (an explicit Euler step diverges for τ_m < dt/2); thrust f_i = k_f·ω_i²
  along b₃, drag torque −s_i·k_m·ω_i² about b₃ (s_i = +1 for a counter-clockwise prop seen from above,
  which twists the body clockwise);
* propeller inertia J_p (prop + motor bell about its spin axis): the rotors carry angular momentum
  h_r = J_p·Σ s_i ω_i along b₃ relative to the body, so changing their speeds reacts on the body with
  −J_p·Σ s_i ω̇_i about b₃ and a body rate turns h_r with the gyroscopic torque −ω_b × h_r·b₃;
* m·v̇ = R·(Σf_i)·ẑ − m·g·ẑ − c_d·v;  J·ω̇_b = τ − ω_b × (J·ω_b + h_r·b₃) − J_p·Σ s_i ω̇_i·b₃;
  q̇ = ½·q ⊗ (0, ω_b) (unit quaternion);
* semi-implicit Euler at ``substeps`` × the agent's rate (the default 12 × 20 Hz = 240 Hz, the physics
  rate of gym-pybullet-drones), the rotors first.

**Controller** (the Pixhawk's cascade, §6.5): the agent's acceleration set-point a* (world) → force
F* = m(a* + g·ẑ) + c_d·v → collective thrust T = F*·b₃ and desired b₃* = F*/|F*| (tilt limited, yaw held
at 0) → attitude P loop on the rotation error e_R = ½·vee(R*ᵀR − RᵀR*) → body-rate set-point → rate P loop
→ torque (plus ω × Jω) → the X-mixer's inverse. Saturation keeps thrust and roll/pitch: the yaw torque is
scaled into what the rotors have left, then every motor clipped to its range.

**Power**: shaft power Σ k_m·ω_i³ (aerodynamic torque × speed) over the drive efficiency, plus avionics.

gym-pybullet-drones (Panerati et al. 2021) models the same forces, f_i = KF·rpm_i², torque KM·rpm_i²
with rpm in RPM (its CF2X: KF = 3.16e-10 N/RPM², KM = 7.94e-12 N·m/RPM², m = 0.027 kg, L = 0.0397 m,
J = diag(1.4e-5, 1.4e-5, 2.17e-5) kg·m²), Euler-integrated at 240 Hz; :func:`cf2x_params` is that drone
in our units, and the tests check its hover RPM and a step response against that model.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from piezonav.pytrees import pytree_dataclass, static_field

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
G = 9.80665


@pytree_dataclass
class QuadParams:
    """Airframe, rotor, motor, power and controller parameters (SI). Defaults: :func:`f450_params`."""

    mass_kg: jax.Array
    inertia_kg_m2: jax.Array        # (3,) principal, body axes
    arm_m: jax.Array
    kf_n_per_rad2: jax.Array        # thrust per (rad/s)²
    km_nm_per_rad2: jax.Array       # rotor drag torque per (rad/s)²
    motor_tau_s: jax.Array
    prop_inertia_kg_m2: jax.Array   # J_p of one rotor (prop + motor bell) about its spin axis; 0 = none
    omega_min_rad_s: jax.Array
    omega_max_rad_s: jax.Array
    drag_n_per_mps: jax.Array
    drive_efficiency: jax.Array
    avionics_w: jax.Array
    k_att_per_s: jax.Array          # attitude error → body-rate set-point
    k_rate_per_s: jax.Array         # body-rate error → angular acceleration
    max_tilt_rad: jax.Array
    rotor_angles_rad: jax.Array     # (4,) in the body plane, from body x
    spins: jax.Array                # (4,) +1 counter-clockwise seen from above
    substeps: int = static_field(default=12)


def f450_params(**changes) -> QuadParams:
    """DJI F450 with 2212/920 kV motors and 10 × 4.5 propellers, 3S pack.

    Sources and assumptions:

    * mass 1.4 kg: assumption, a typical F450 take-off mass with a 3S pack, the one the harvesting model's
      3.43 N hover thrust per rotor implies (:class:`piezonav.harvest.inputs.spec.ExcitationSpec`).
    * arm 0.225 m: DJI Flame Wheel F450 manual, 450 mm wheelbase.
    * inertia (8.3e-3, 8.3e-3, 1.63e-2) kg·m²: computed from the f450-frame preset's masses (motors + props
      69 g each at 0.225 m, a 0.44 kg centre box 0.18 × 0.18 × 0.05 m) — an estimate, not a measurement.
    * k_f = 1.29e-5 N/(rad/s)², k_m = 2.09e-7 N·m/(rad/s)²: from static coefficients C_T ≈ 0.10 and
      C_P ≈ 0.04 of a 10-inch slow-flyer propeller (UIUC Propeller Data Site, APC 10 × 4.7 SF, static
      tests; an assumption for the DJI 9450): k_f = C_T·ρ·D⁴/(2π)², k_m = C_P·ρ·D⁵/(2π)³, ρ = 1.225 kg/m³,
      D = 0.254 m. Hover: ω = √(m·g/4k_f) = 515 rad/s = 4,920 RPM, 5 % below the paper's 5,200 RPM.
    * motor time constant 0.05 s: assumption (a 920 kV outrunner with a 10-inch prop, 30–60 ms).
    * propeller inertia 4.6e-5 kg·m² per rotor: an estimate — a 13 g 9450 blade as a slender rod of length
      D, m·D²/12 = 7.0e-5, times 0.6 for its taper towards the tip (assumption), plus the 2212 motor's
      rotating bell, ≈ 20 g at 13.5 mm radius, m·r² = 3.6e-6.
    * speed range 1,000–10,000 RPM: 920 kV × 11.1 V ≈ 10,200 RPM unloaded (upper); idle (lower) assumed.
    * linear drag 0.1 N/(m/s): assumption (a 0.4 m frame at a few m/s).
    * drive efficiency 0.75 (motor × ESC) and avionics 5 W (flight controller, Raspberry Pi 4B, sensors):
      assumptions. Hover then draws ≈ 158 W, 11.8 min on the 111,888 J pack (F450 builds report 10–15 min).
    * controller: attitude 8 /s, rates 40 /s, tilt ≤ 35° — assumption, tuned by hand (no study in
      ``benchmarks/``; ``tests/nav/test_quadrotor.py`` checks it tracks a lateral acceleration step).
    """
    rho, d, c_t, c_p = 1.225, 0.254, 0.10, 0.04
    base = dict(mass_kg=1.4, inertia_kg_m2=jnp.array([8.3e-3, 8.3e-3, 1.63e-2]), arm_m=0.225,
                kf_n_per_rad2=c_t * rho * d**4 / (2 * math.pi) ** 2, km_nm_per_rad2=c_p * rho * d**5 / (2 * math.pi) ** 3,
                motor_tau_s=0.05, prop_inertia_kg_m2=0.6 * 0.013 * d**2 / 12 + 0.020 * 0.0135**2,
                omega_min_rad_s=1000.0 / RPM_PER_RAD_S, omega_max_rad_s=10_000.0 / RPM_PER_RAD_S,
                drag_n_per_mps=0.1, drive_efficiency=0.75, avionics_w=5.0, k_att_per_s=8.0, k_rate_per_s=40.0,
                max_tilt_rad=math.radians(35.0), rotor_angles_rad=jnp.radians(jnp.array([45.0, 135.0, 225.0, 315.0])),
                spins=jnp.array([1.0, -1.0, 1.0, -1.0]))
    base.update(changes)
    return QuadParams(**{k: (v if k == "substeps" else jnp.asarray(v, jnp.float32)) for k, v in base.items()})


def check_params(p: QuadParams) -> None:
    """``ValueError`` naming the field for a physically impossible airframe."""
    import numpy as np

    for name in ("mass_kg", "arm_m", "kf_n_per_rad2", "km_nm_per_rad2", "motor_tau_s", "drive_efficiency",
                 "k_att_per_s", "k_rate_per_s", "omega_max_rad_s"):
        v = float(getattr(p, name))
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"quadrotor.{name} must be > 0, got {v!r}")
    if not float(p.prop_inertia_kg_m2) >= 0:
        raise ValueError(f"quadrotor.prop_inertia_kg_m2 must be >= 0, got {float(p.prop_inertia_kg_m2)!r}")
    if np.any(~(np.asarray(p.inertia_kg_m2) > 0)):
        raise ValueError(f"quadrotor.inertia_kg_m2 must be three values > 0, got {np.asarray(p.inertia_kg_m2).tolist()}")
    lo, hi = float(p.omega_min_rad_s), float(p.omega_max_rad_s)
    if not 0 <= lo < hi:
        raise ValueError(f"quadrotor.omega_min_rad_s ({lo:g}) must be in [0, omega_max_rad_s = {hi:g}) (RPM limits inverted?)")
    if float(p.drive_efficiency) > 1:
        raise ValueError(f"quadrotor.drive_efficiency must be in (0, 1], got {float(p.drive_efficiency)}")
    if not 0 < float(p.max_tilt_rad) < math.pi / 2:
        raise ValueError(f"quadrotor.max_tilt_rad must be in (0, π/2), got {float(p.max_tilt_rad)}")
    if float(hover_omega(p)) >= hi:
        raise ValueError(f"quadrotor: hover needs {float(hover_omega(p)) * RPM_PER_RAD_S:.0f} RPM, above omega_max "
                         f"({hi * RPM_PER_RAD_S:.0f} RPM): the rotors cannot carry mass_kg")


def cf2x_params(**changes) -> QuadParams:
    """gym-pybullet-drones' Crazyflie 2.x (cf2x.urdf) in our units: KF, KM per RPM² → per (rad/s)²; the
    motor time constant 1 ms and propeller inertia 3.45e-8 kg·m² are crazyflow 0.4.0's for the same drone."""
    base = dict(mass_kg=0.027, inertia_kg_m2=jnp.array([1.4e-5, 1.4e-5, 2.17e-5]), arm_m=0.0397,
                kf_n_per_rad2=3.16e-10 * RPM_PER_RAD_S**2, km_nm_per_rad2=7.94e-12 * RPM_PER_RAD_S**2,
                motor_tau_s=1e-3, prop_inertia_kg_m2=3.45e-8, omega_min_rad_s=0.0,
                omega_max_rad_s=21_702.0 / RPM_PER_RAD_S, drag_n_per_mps=0.0)
    base.update(changes)
    return f450_params(**base)


@pytree_dataclass
class QuadState:
    pos: jax.Array       # (3,) m
    vel: jax.Array       # (3,) m/s
    quat: jax.Array      # (4,) (w, x, y, z), body → world
    rates: jax.Array     # (3,) rad/s, body
    omega: jax.Array     # (4,) rotor speeds, rad/s


def hover_omega(p: QuadParams) -> jax.Array:
    """Rotor speed [rad/s] at which four rotors carry the mass."""
    return jnp.sqrt(p.mass_kg * G / (4.0 * p.kf_n_per_rad2))


def rest_state(pos: jax.Array, p: QuadParams) -> QuadState:
    """Level, still, rotors at hover speed."""
    z3 = jnp.zeros(3, jnp.float32)
    return QuadState(jnp.asarray(pos, jnp.float32), z3, jnp.array([1.0, 0.0, 0.0, 0.0], jnp.float32), z3,
                     jnp.full(4, hover_omega(p), jnp.float32))


def rotation(q: jax.Array) -> jax.Array:
    """Rotation matrix (body → world) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    return jnp.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                      [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                      [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def mixer(p: QuadParams) -> jax.Array:
    """4×4 map from ω_i² to (thrust [N], τ_x, τ_y, τ_z [N·m]) in the body frame."""
    c, s = jnp.cos(p.rotor_angles_rad), jnp.sin(p.rotor_angles_rad)
    kf, km = p.kf_n_per_rad2, p.km_nm_per_rad2
    return jnp.stack([jnp.full(4, kf), p.arm_m * s * kf, -p.arm_m * c * kf, -p.spins * km])


def motor_commands(wrench: jax.Array, p: QuadParams) -> jax.Array:
    """Rotor speed commands [rad/s] for a desired (T, τ_x, τ_y, τ_z): the mixer's inverse, thrust and
    roll/pitch first. The yaw torque is scaled down to the largest share s ∈ [0, 1] that keeps every rotor in
    range (as PX4's mixer does: yaw has the least authority and matters least for the path), then every rotor
    is clipped (only needed when thrust and roll/pitch alone leave the range)."""
    inv = jnp.linalg.inv(mixer(p))
    lo, hi = p.omega_min_rad_s**2, p.omega_max_rad_s**2
    base = inv @ wrench.at[3].set(0.0)
    yaw = inv[:, 3] * wrench[3]
    room = jnp.where(yaw > 0, hi - base, lo - base)                  # how far each rotor may move that way
    share = jnp.where(jnp.abs(yaw) > 0, room / jnp.where(yaw == 0, 1.0, yaw), jnp.inf)
    s = jnp.clip(jnp.min(share), 0.0, 1.0)
    return jnp.sqrt(jnp.clip(base + s * yaw, lo, hi))


def _vee(m: jax.Array) -> jax.Array:
    return jnp.array([m[2, 1], m[0, 2], m[1, 0]])


def desired_force(vel: jax.Array, accel_cmd: jax.Array, p: QuadParams) -> jax.Array:
    """The world-frame force F* [N] the rotors should give for the set-point: m(a* + g·ẑ) + c_d·v, its vertical
    part at least 0.1·m·g (a multirotor cannot push itself down) and its horizontal part cut to F*_z·tan(tilt_max)."""
    f = p.mass_kg * (accel_cmd + jnp.array([0.0, 0.0, G])) + p.drag_n_per_mps * vel
    f = f.at[2].set(jnp.maximum(f[2], 0.1 * p.mass_kg * G))
    horiz = jnp.linalg.norm(f[:2])
    max_h = f[2] * jnp.tan(p.max_tilt_rad)
    return f.at[:2].multiply(jnp.minimum(1.0, max_h / jnp.maximum(horiz, 1e-9)))


def desired_attitude(force: jax.Array) -> jax.Array:
    """The rotation R* (body → world) whose b₃ points along ``force``, at zero yaw (b₂ ⟂ world x)."""
    b3 = force / jnp.linalg.norm(force)
    b2 = jnp.cross(b3, jnp.array([1.0, 0.0, 0.0]))
    b2 = b2 / jnp.linalg.norm(b2)
    return jnp.stack([jnp.cross(b2, b3), b2, b3], axis=1)


def controller(state: QuadState, accel_cmd: jax.Array, p: QuadParams) -> jax.Array:
    """Rotor speed commands [rad/s] that track the world-frame acceleration set-point ``accel_cmd``."""
    r = rotation(state.quat)
    f = desired_force(state.vel, accel_cmd, p)
    r_des = desired_attitude(f)
    e_r = 0.5 * _vee(r_des.T @ r - r.T @ r_des)
    rates_sp = -p.k_att_per_s * e_r
    j = p.inertia_kg_m2
    torque = j * (p.k_rate_per_s * (rates_sp - state.rates)) + jnp.cross(state.rates, j * state.rates)
    thrust = f @ r[:, 2]
    return motor_commands(jnp.concatenate([thrust[None], torque]), p)


def physics_step(state: QuadState, omega_cmd: jax.Array, wind_force_n: jax.Array, dt: float, p: QuadParams) -> QuadState:
    """One step of ``dt`` [s]: the rotors' exact first-order response, then semi-implicit Euler."""
    cmd = jnp.clip(omega_cmd, p.omega_min_rad_s, p.omega_max_rad_s)
    omega0 = jnp.clip(state.omega, p.omega_min_rad_s, p.omega_max_rad_s)
    omega = cmd + (omega0 - cmd) * jnp.exp(-dt / p.motor_tau_s)
    wrench = mixer(p) @ omega**2
    r = rotation(state.quat)
    acc = (r[:, 2] * wrench[0] - p.drag_n_per_mps * state.vel + wind_force_n) / p.mass_kg - jnp.array([0.0, 0.0, G])
    vel = state.vel + acc * dt
    pos = state.pos + vel * dt
    j = p.inertia_kg_m2
    h_rotors = p.prop_inertia_kg_m2 * (p.spins @ omega)                 # along b₃, relative to the body
    reaction = -p.prop_inertia_kg_m2 * (p.spins @ (omega - omega0)) / dt
    gyro = -h_rotors * jnp.array([state.rates[1], -state.rates[0], 0.0])  # −ω_b × h_r·b₃
    torque = wrench[1:] + gyro + jnp.array([0.0, 0.0, 1.0]) * reaction
    rates = state.rates + (torque - jnp.cross(state.rates, j * state.rates)) / j * dt
    w, x, y, z = state.quat
    wx, wy, wz = rates
    dq = 0.5 * jnp.array([-x * wx - y * wy - z * wz, w * wx + y * wz - z * wy, w * wy + z * wx - x * wz,
                          w * wz + x * wy - y * wx])
    quat = state.quat + dq * dt
    return QuadState(pos, vel, quat / jnp.linalg.norm(quat), rates, omega)


def electrical_power_w(omega: jax.Array, p: QuadParams) -> jax.Array:
    """Battery power [W]: shaft power Σ k_m·ω³ over the drive efficiency, plus avionics."""
    return jnp.sum(p.km_nm_per_rad2 * omega**3) / p.drive_efficiency + p.avionics_w


def randomised(p: QuadParams, scale: jax.Array) -> QuadParams:
    """``p`` with mass, inertia, thrust coefficient, motor lag and drag multiplied by ``scale`` (5,)."""
    return p.replace(mass_kg=p.mass_kg * scale[0], inertia_kg_m2=p.inertia_kg_m2 * scale[1],
                     kf_n_per_rad2=p.kf_n_per_rad2 * scale[2], motor_tau_s=p.motor_tau_s * scale[3],
                     drag_n_per_mps=p.drag_n_per_mps * scale[4])


def agent_step(state: QuadState, accel_cmd: jax.Array, wind_force_n: jax.Array, agent_dt: float, p: QuadParams,
               p_ctrl: QuadParams | None = None):
    """One agent step of ``agent_dt`` [s]: ``p.substeps`` controller + physics steps. Returns the new state,
    the energy drawn [J] (rectangle rule at the physics rate) and the mean rotor speeds [rad/s] (4,).

    ``p_ctrl``: the airframe the controller believes in (default ``p``); with domain randomisation the
    physics flies the perturbed airframe ``p`` while the controller keeps the nominal one."""
    dt = agent_dt / p.substeps
    p_ctrl = p if p_ctrl is None else p_ctrl

    def body(carry, _):
        s, e, w_sum = carry
        s = physics_step(s, controller(s, accel_cmd, p_ctrl), wind_force_n, dt, p)
        return (s, e + electrical_power_w(s.omega, p) * dt, w_sum + s.omega), None

    (state, energy, w_sum), _ = jax.lax.scan(body, (state, jnp.float32(0.0), jnp.zeros(4, jnp.float32)), None,
                                             length=p.substeps)
    return state, energy, w_sum / p.substeps
