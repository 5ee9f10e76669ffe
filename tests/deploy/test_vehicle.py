"""The simulated vehicle: its offboard step is the env's step, its modes do what an autopilot's do, and the
supercapacitor's averaged charge keeps its energy balance."""

import math

import jax
import numpy as np
import pytest

from piezonav.deploy.vehicle import LAND_SPEED_MPS, OFFBOARD_LOSS_S, SimVehicle, world_goal
from piezonav.episodes import eval_episode_keys, eval_step_key
from piezonav.harvest.circuits.supercap import supercap_charge_pct, supercap_power_w, supercap_step
from piezonav.harvest.inputs.circuit_spec import CircuitSpec
from piezonav.nav.env import make_env


@pytest.fixture(scope="module")
def point_mass():
    return make_env("point-mass", noise_std=0.05, wind_std=0.3)


def _armed(env, params, seed=3, episode=1) -> SimVehicle:
    v = SimVehicle(env, params, seed, episode)
    assert v.arm(True)
    v.set_target({"acc": np.zeros(3)}, 0.0)
    assert v.set_mode("offboard", 0.0)
    return v


def test_offboard_acceleration_is_the_env_step_with_that_action(point_mass):
    """Set-points a·max_accel flown by the vehicle give exactly the env's evaluation episode under actions a
    (same reset and step keys: obstacles, noise and wind)."""
    env, params = point_mass
    v = _armed(env, params)
    key = eval_episode_keys(3, 2)[1]
    _, state = env.reset(key, params)
    step = jax.jit(env.step_env)                     # compiled, as every caller flies it
    rng = np.random.default_rng(0)
    for t in range(40):
        a = rng.uniform(-1, 1, 3).astype(np.float32)
        v.set_target({"acc": a.astype(float) * float(params.common.max_accel_mps2)}, 0.01 * t)
        v.tick(0.01 * t)
        obs, state, *_ = step(eval_step_key(key, t), state, a, params)
        np.testing.assert_array_equal(v.pos, np.asarray(state.pos, float))
        np.testing.assert_array_equal(v.obs, np.asarray(obs))
    np.testing.assert_array_equal(v.goal, world_goal(env, params, 3, 1))


def test_parked_vehicle_does_not_move_or_age(point_mass):
    env, params = point_mass
    v = SimVehicle(env, params, 0, 0)
    start = v.pos.copy()
    for t in range(5):
        v.tick(0.05 * t)
    assert v.t == 0 and v.mode == "parked"
    np.testing.assert_array_equal(v.pos, start)
    assert not v.set_mode("offboard", 10.0)          # no fresh set-point: PX4 refuses OFFBOARD too


def test_offboard_loss_falls_back_to_hold_and_hold_brakes(point_mass):
    env, params = make_env("point-mass")
    v = _armed(env, params, 0, 0)
    v.set_target({"acc": np.array([1.0, 0.0, 0.0])}, 0.0)
    for t in range(10):
        v.tick(0.05 * t)
    assert v.mode == "offboard" and v.vel[0] > 0.3
    late = OFFBOARD_LOSS_S + 0.1
    v.tick(late)
    assert v.mode == "hold" and "lost" in v.event
    held = v.hold_pos.copy()
    for t in range(300):                             # 15 s: critically damped at 1 rad/s settles in ≈ 6 s
        v.tick(late + 0.05 * (t + 1))
    assert np.linalg.norm(v.pos - held) < 0.05 and np.linalg.norm(v.vel) < 0.05


def test_land_descends_at_land_speed_and_disarms_on_the_floor():
    env, params = make_env("point-mass", num_obstacles=0)
    v = _armed(env, params, 0, 0)
    assert v.set_mode("land", 0.0)
    z = []
    for t in range(2000):
        v.tick(0.05 * t)
        z.append(v.pos[2])
        if v.mode == "landed":
            break
    assert v.mode == "landed" and not v.armed
    assert v.pos[2] == pytest.approx(-float(params.world.arena_half_m) + 0.1, abs=0.05)
    assert len(z) > 100                              # several seconds of descent: the speed has settled
    assert -np.diff(z)[-3] / float(params.world.dt_s) == pytest.approx(LAND_SPEED_MPS, rel=0.02)
    assert not v.set_mode("offboard", 1e9) and v.arm(False)


def test_crash_disarms_and_says_why():
    env, params = make_env("point-mass")
    v = _armed(env, params, 0, 0)
    centre = np.asarray(v.state.obstacles)[:, 0]
    direction = (centre - v.pos) / np.linalg.norm(centre - v.pos)
    v.set_target({"acc": direction * 2.0}, 0.0)
    for _ in range(400):
        v.tick(0.0)
        if v.mode == "crashed":
            break
    assert v.mode == "crashed" and not v.armed and v.event in ("crashed into an obstacle", "left the arena")
    assert not v.arm(True)


def test_quadrotor_vehicle_reports_its_attitude():
    env, params = make_env("quadrotor", num_obstacles=0)
    v = _armed(env, params, 0, 0)
    v.set_target({"acc": np.array([2.0, 0.0, 0.0])}, 0.0)
    for _ in range(6):
        v.tick(0.0)
    r = v.rotation
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-5)
    assert (r @ [0, 0, 1.0])[0] > 0.05               # thrust tilted toward +x to accelerate along +x
    assert v.rates[1] != 0.0                         # pitched: a body rate about y was seen


# ── the supercapacitor ──

def test_supercap_energy_follows_the_net_power():
    spec = CircuitSpec(kind="ltc3588")
    v, dt, p_in = 0.0, 0.05, 2e-3
    energy = 0.0
    for _ in range(2000):
        energy += supercap_power_w(v, p_in, spec) * dt
        v = supercap_step(v, p_in, dt, spec)
    assert 0.5 * spec.supercap_f * v * v == pytest.approx(energy, rel=1e-9)
    v_in = 0.5 * (spec.uvlo_rising_v + spec.uvlo_falling_v)
    # 100 s at 2 mW: η·(P − I_q·V_in)·t, the leakage (≈ 0.2 µW at 0.6 V) below 1e-3 of it
    assert energy == pytest.approx(spec.buck_efficiency * (p_in - spec.quiescent_active_a * v_in) * 100.0, rel=1e-3)


def test_supercap_regulates_and_leaks():
    spec = CircuitSpec(kind="ltc3588")
    assert supercap_step(spec.output_v, 1.0, 10.0, spec) == spec.output_v       # held at V_out
    assert supercap_charge_pct(spec.output_v, spec) == pytest.approx(100.0)
    # no input: E decays at V²/R_leak → V(t) = V₀·exp(−t/(R·C))
    v, r_leak = 3.0, spec.output_v / spec.supercap_leakage_a
    t = 3600.0
    for _ in range(360):
        v = supercap_step(v, 0.0, 10.0, spec)
    assert v == pytest.approx(3.0 * math.exp(-t / (r_leak * spec.supercap_f)), rel=1e-6)
    assert supercap_step(0.0, 0.0, 1.0, spec) == 0.0                             # never below empty


@pytest.mark.parametrize("v, p, dt", [(math.nan, 0.0, 1.0), (0.0, math.inf, 1.0), (0.0, 0.0, 0.0)])
def test_supercap_refuses_bad_input(v, p, dt):
    with pytest.raises(ValueError, match="supercap_step"):
        supercap_step(v, p, dt, CircuitSpec(kind="ltc3588"))


def test_vehicle_charges_the_supercap_from_the_harvest(point_mass):
    env, params = point_mass
    v = _armed(env, params)
    for t in range(20):
        v.tick(0.05 * t)
    assert 0.0 < v.supercap_v < 0.1 and v.harvest_w > 0
    assert jax.numpy.isfinite(v.battery_pct)
