"""The simulated vehicle: it starts on the ground, its offboard step in the air is the env's step, its modes do
what PX4's do (take-off, hold, land and auto-disarm, the offboard stream rule), the floor is a hard stop, and the
supercapacitor's averaged charge keeps its energy balance."""

import math

import jax
import numpy as np
import pytest

from piezonav.deploy.safety import BRAKE_LAG_S, stopping_point
from piezonav.deploy.vehicle import (
    DISARM_LAND_S,
    DISARM_PREFLIGHT_S,
    LAND_SPEED_MPS,
    OFFBOARD_LOSS_S,
    TAKEOFF_ALT_M,
    TAKEOFF_DONE_M,
    TAKEOFF_SPEED_MPS,
    SimVehicle,
    world_goal,
    world_home,
)
from piezonav.episodes import eval_episode_keys, eval_step_key
from piezonav.harvest.circuits.supercap import supercap_charge_pct, supercap_power_w, supercap_step
from piezonav.harvest.inputs.circuit_spec import CircuitSpec
from piezonav.nav.env import make_env


@pytest.fixture(scope="module")
def point_mass():
    return make_env("point-mass", noise_std=0.05, wind_std=0.3)


@pytest.fixture(scope="module")
def empty():
    return make_env("point-mass", num_obstacles=0)


@pytest.fixture(scope="module")
def quadrotor():
    return make_env("quadrotor", num_obstacles=0)


def _fly(v: SimVehicle, t: float, steps: int, setpoint: dict | None = None) -> float:
    """``steps`` ticks of 50 ms from ``t`` (streaming ``setpoint`` when given); the time after them."""
    for _ in range(steps):
        t += 0.05
        if setpoint is not None:
            v.set_target(setpoint, t)
        v.tick(t)
    return t


def _airborne(env, params, seed=3, episode=1) -> tuple[SimVehicle, float]:
    """Armed on the ground, taken off to 2.5 m, then in offboard on a zero-acceleration stream: (vehicle, time)."""
    v = SimVehicle(env, params, seed, episode)
    assert v.arm(True, 0.0) and v.takeoff(TAKEOFF_ALT_M)
    t = _fly(v, 0.0, 200)
    assert v.mode == "hold" and not v.on_ground
    t = _fly(v, t, 2, {"acc": np.zeros(3)})
    assert v.set_mode("offboard", t)
    return v, t


def test_starts_landed_and_disarmed_on_the_floor_below_the_episode_start(point_mass):
    """The episode's world (its goal and start x, y), but on the ground z = −arena_half: home, and resting there."""
    env, params = point_mass
    v = SimVehicle(env, params, 3, 1)
    _, state = env.reset(eval_episode_keys(3, 2)[1], params)
    half = float(params.world.arena_half_m)
    start = np.asarray(state.pos, float)
    assert start[2] > -half + 0.5                    # the env's episode starts in the air …
    np.testing.assert_allclose(v.pos, [start[0], start[1], -half])   # … the vehicle below it, on the floor
    np.testing.assert_array_equal(v.home, v.pos)
    assert v.on_ground and not v.armed and v.mode == "parked"
    assert float(env.sensor_distances_m(v.state, params)[5]) < 1e-6   # the downward ray: the floor it stands on
    np.testing.assert_array_equal(v.goal, world_goal(env, params, 3, 1))
    np.testing.assert_array_equal(world_home(env, params, 3, 1), v.home)     # what fly adds to the local position


def test_offboard_acceleration_is_the_env_step_with_that_action(point_mass):
    """In the air, set-points a·max_accel flown by the vehicle are exactly the env's step under actions a (the
    episode's step keys: noise and wind) from the vehicle's state."""
    env, params = point_mass
    v, t = _airborne(env, params)
    state, key = v.state, eval_episode_keys(3, 2)[1]
    step = jax.jit(env.step_env)                     # compiled, as every caller flies it
    rng = np.random.default_rng(0)
    for _ in range(40):
        a = rng.uniform(-0.5, 0.5, 3).astype(np.float32)
        k = v.t
        t += 0.05
        v.set_target({"acc": a.astype(float) * float(params.common.max_accel_mps2)}, t)
        v.tick(t)
        obs, state, *_ = step(eval_step_key(key, k), state, a, params)
        np.testing.assert_array_equal(v.pos, np.asarray(state.pos, float))
        np.testing.assert_array_equal(v.obs, np.asarray(obs))
    assert not v.on_ground


def test_on_the_ground_nothing_falls_through(quadrotor):
    """Disarmed it does not move or age; armed in offboard with no climb (or a push down) it rests on the floor —
    the quadrotor too, which would otherwise fall under gravity."""
    env, params = quadrotor
    v = SimVehicle(env, params, 0, 0)
    start = v.pos.copy()
    t = _fly(v, 0.0, 5)
    assert v.t == 0 and v.mode == "parked"
    np.testing.assert_array_equal(v.pos, start)
    assert v.arm(True, t)
    t = _fly(v, t, 3, {"acc": np.array([0.0, 0.0, -3.0])})
    assert v.set_mode("offboard", t)
    t = _fly(v, t, 40, {"acc": np.array([0.0, 0.0, -3.0])})
    np.testing.assert_array_equal(v.pos, start)
    assert v.on_ground and v.armed and v.mode == "offboard"


def test_offboard_needs_a_setpoint_stream(empty):
    """PX4: OFFBOARD only with set-points at > 2 Hz — two within 0.5 s; one, or two a second apart, are refused."""
    env, params = empty
    v = SimVehicle(env, params, 0, 0)
    assert not v.set_mode("offboard", 10.0)          # none
    v.set_target({"acc": np.zeros(3)}, 10.0)
    assert not v.set_mode("offboard", 10.0)          # one
    v.set_target({"acc": np.zeros(3)}, 11.0)
    assert not v.set_mode("offboard", 11.0)          # two, 1 s apart (0.5 Hz)
    v.set_target({"acc": np.zeros(3)}, 11.3)
    assert v.set_mode("offboard", 11.3)
    assert v.mode == "offboard"


def test_offboard_lifts_off_on_a_climbing_setpoint(quadrotor):
    env, params = quadrotor
    v = SimVehicle(env, params, 0, 0)
    assert v.arm(True, 0.0)
    t = _fly(v, 0.0, 2, {"acc": np.array([0.0, 0.0, 1.0])})
    assert v.set_mode("offboard", t)
    t = _fly(v, t, 20, {"acc": np.array([0.0, 0.0, 1.0])})
    assert not v.on_ground and v.height_m > 0.1 and v.vel[2] > 0.2


def test_takeoff_climbs_straight_to_its_altitude_then_holds(quadrotor):
    env, params = quadrotor
    v = SimVehicle(env, params, 0, 0)
    assert not v.takeoff(TAKEOFF_ALT_M)              # disarmed
    assert v.arm(True, 0.0)
    assert not v.takeoff(2.0 * float(params.world.arena_half_m))   # through the ceiling
    assert v.takeoff(TAKEOFF_ALT_M) and v.mode == "takeoff"
    t, xy, climb = 0.0, v.pos[:2].copy(), []
    while v.mode == "takeoff" and t < 20:
        t = _fly(v, t, 1)
        climb.append(v.vel[2])
        assert np.linalg.norm(v.pos[:2] - xy) < 0.05    # vertical
    assert v.mode == "hold" and max(climb) <= TAKEOFF_SPEED_MPS * 1.05 and max(climb) > 0.8 * TAKEOFF_SPEED_MPS
    t = _fly(v, t, 100)
    assert v.height_m == pytest.approx(TAKEOFF_ALT_M, abs=TAKEOFF_DONE_M) and v.armed
    assert not v.arm(False, t) and v.arm(True, t)          # no disarming in the air; arming again is a no-op


def test_offboard_loss_falls_back_to_hold_and_hold_brakes(empty):
    env, params = empty
    v, t = _airborne(env, params, 0, 0)
    t = _fly(v, t, 10, {"acc": np.array([1.0, 0.0, 0.0])})
    assert v.mode == "offboard" and v.vel[0] > 0.3
    late = t + OFFBOARD_LOSS_S + 0.05
    v.tick(late)
    assert v.mode == "hold" and "lost" in v.event
    held = v.hold_pos.copy()
    _fly(v, late, 300)                               # 15 s: critically damped at 1 rad/s settles in ≈ 6 s
    assert np.linalg.norm(v.pos - held) < 0.05 and np.linalg.norm(v.vel) < 0.05


@pytest.mark.parametrize("dynamics", ["empty", "quadrotor"])
@pytest.mark.parametrize("feed_forward", [{}, {"vel": np.zeros(3)}], ids=["position", "position+zero-velocity"])
@pytest.mark.parametrize("offset", [(-2.0, 1.0, 1.0), (-7.5, 3.0, 4.5)], ids=["near", "far"])
def test_an_offboard_position_set_point_is_reached_exactly_and_damped(dynamics, feed_forward, offset, request):
    """PX4's cascade: the position error sets the velocity set-point, the PI loop is on the velocity error, so the
    vehicle stops on the set-point (an integral of the velocity itself would settle it short of it, a position-only
    set-point without the velocity loop would oscillate) without overshooting it by more than 5 % — also from
    afar, where the acceleration saturates for seconds (the integral must not wind up meanwhile)."""
    env, params = request.getfixturevalue(dynamics)
    v, t = _airborne(env, params, 0, 0)
    start = v.pos.copy()
    target = start + np.array(offset)
    along = []
    for _ in range(400):                              # 20 s
        t = _fly(v, t, 1, {"pos": target, **feed_forward})
        along.append(np.dot(v.pos - start, target - start) / np.dot(target - start, target - start))
    assert v.mode == "offboard"
    assert np.linalg.norm(v.pos - target) < 0.02 and np.linalg.norm(v.vel) < 0.02
    assert max(along) < 1.05


@pytest.mark.parametrize("dynamics", ["empty", "quadrotor"])
@pytest.mark.parametrize("direction, speed", [((1.0, 0.0, 0.0), 0.5), ((0.0, 1.0, 0.0), 3.0),
                                              ((0.7071, 0.7071, 0.0), 2.0), ((0.0, 0.0, -1.0), 3.0)])
def test_the_hold_stops_within_the_envelope_stopping_point_of_its_brake_lag(dynamics, direction, speed, request):
    """``fly``'s hold — position set-points where the vehicle was, zero velocity — stops it before the stopping point
    the envelope predicts with the vehicle's brake lag (``safety.BRAKE_LAG_S``), on every axis; the quadrotor needs
    its lag (it tilts before it brakes): predicted without it, the hold goes past."""
    env, params = request.getfixturevalue(dynamics)
    a_max, half = float(params.common.max_accel_mps2), float(params.world.arena_half_m)
    d = np.asarray(direction)
    v, t = _airborne(env, params, 0, 0)
    start = np.clip(-0.8 * half * d, -half + 0.5, half - 0.5)
    start[2] = 0.7 * half if d[2] < 0 else 0.0
    t = _fly(v, t, 300, {"pos": start})
    while np.dot(v.vel, d) < min(speed, 1.5 if dynamics == "empty" else speed):   # the point mass's drag: ≤ 1.9 m/s
        t = _fly(v, t, 1, {"acc": d * a_max})
    p0, v0 = v.pos.copy(), v.vel.copy()
    lag = BRAKE_LAG_S[env.dynamics]
    bound = np.abs(stopping_point(p0, v0, a_max, lag) - p0)
    far = np.zeros(3)
    for _ in range(200):
        t = _fly(v, t, 1, {"pos": p0, "vel": np.zeros(3)})
        far = np.maximum(far, (v.pos - p0) * np.sign(v0))
    moving = np.abs(v0) > 0.1
    assert v.mode == "offboard" and np.linalg.norm(v.pos - p0) < 0.05
    assert np.all(far[moving] <= bound[moving] + 1e-3), (far, bound)
    assert np.all(far[~moving] < 0.05)               # the quadrotor dips ≈ 1 cm while it tilts
    if env.dynamics == "quadrotor":
        assert np.any(far[moving] > np.abs(stopping_point(p0, v0, a_max, 0.0) - p0)[moving] + 0.05)


def test_offboard_is_kept_while_the_stream_runs_at_2_5_hz(empty):
    env, params = empty
    v, t = _airborne(env, params, 0, 0)
    for _ in range(10):                              # a set-point every 0.4 s: never 0.5 s without one
        v.set_target({"acc": np.zeros(3)}, t)
        t = _fly(v, t, 8)
    assert v.mode == "offboard"


def test_land_descends_at_land_speed_touches_the_floor_then_disarms_itself(empty):
    env, params = empty
    v, t = _airborne(env, params, 0, 0)
    assert v.set_mode("land", t)
    z = []
    while not v.on_ground and len(z) < 2000:
        t = _fly(v, t, 1)
        z.append(v.pos[2])
    assert v.on_ground and v.armed and v.event == "landed"
    assert v.pos[2] == -float(params.world.arena_half_m)
    assert len(z) > 50                               # seconds of descent: the speed has settled
    assert -np.diff(z)[-3] / float(params.world.dt_s) == pytest.approx(LAND_SPEED_MPS, rel=0.02)
    landed_at = t
    while v.armed and t < landed_at + 5:
        t = _fly(v, t, 1)
    assert not v.armed and "disarmed" in v.event     # by itself, after PX4's COM_DISARM_LAND
    assert t - landed_at == pytest.approx(DISARM_LAND_S, abs=0.06)
    assert v.arm(True, t)                            # on the ground again: may arm


def test_armed_without_take_off_disarms_after_the_preflight_timeout(empty):
    env, params = empty
    v = SimVehicle(env, params, 0, 0)
    assert v.arm(True, 0.0)
    t = _fly(v, 0.0, int(DISARM_PREFLIGHT_S / 0.05) - 2)
    assert v.armed
    _fly(v, t, 3)
    assert not v.armed and v.event == "disarmed: no take-off"


def test_a_fast_impact_on_the_floor_is_a_crash(empty):
    env, params = empty
    v, t = _airborne(env, params, 0, 0)
    _fly(v, t, 100, {"acc": np.array([0.0, 0.0, -3.0])})
    assert v.mode == "crashed" and not v.armed and v.event.startswith("hit the ground at")
    assert v.pos[2] == -float(params.world.arena_half_m)    # on the floor, not under it


def test_crash_disarms_and_says_why():
    env, params = make_env("point-mass")
    v, t = _airborne(env, params, 0, 0)
    centre = np.asarray(v.state.obstacles)[:, 0]
    direction = (centre - v.pos) / np.linalg.norm(centre - v.pos)
    for _ in range(400):
        t = _fly(v, t, 1, {"acc": direction * 2.0})
        if v.mode == "crashed":
            break
    assert v.mode == "crashed" and not v.armed
    assert v.event in ("crashed into an obstacle", "left the arena") or v.event.startswith("hit the ground")
    assert not v.arm(True)


def test_quadrotor_vehicle_reports_its_attitude(quadrotor):
    env, params = quadrotor
    v, t = _airborne(env, params, 0, 0)
    _fly(v, t, 6, {"acc": np.array([2.0, 0.0, 0.0])})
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
    v = SimVehicle(env, params, 3, 1)
    _fly(v, 0.0, 20)
    assert v.supercap_v == 0.0 and v.harvest_w == 0.0   # parked on the ground: motors stopped, nothing harvested
    v, t = _airborne(env, params)
    assert 0.0 < v.supercap_v < 0.5 and v.harvest_w > 0
    assert jax.numpy.isfinite(v.battery_pct)
