"""The MAVLink frames (ENU ↔ NED, attitude, sensor layout) and the failsafe checks."""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink
from scipy.spatial.transform import Rotation

from piezonav.deploy import frames
from piezonav.deploy.fly import FlySettings
from piezonav.deploy.link import parse_connect
from piezonav.deploy.safety import (
    BRAKE_LAG_S,
    Envelope,
    Limits,
    action_failure,
    envelope_failure,
    stopping_point,
    telemetry_failure,
)
from piezonav.deploy.telemetry import Telemetry
from piezonav.nav.env import SENSOR_DIRECTIONS


def test_enu_ned_is_a_proper_rotation_and_its_own_inverse():
    m = frames.ENU_TO_NED
    np.testing.assert_allclose(m @ m.T, np.eye(3))
    assert np.linalg.det(m) == pytest.approx(1.0)
    v = np.array([1.5, -2.0, 3.25])
    np.testing.assert_array_equal(frames.ned_to_enu(frames.enu_to_ned(v)), v)
    # East, North, Up → (N, E, D) = (North, East, −Up)
    np.testing.assert_array_equal(frames.enu_to_ned([1.0, 0, 0]), [0, 1.0, 0])
    np.testing.assert_array_equal(frames.enu_to_ned([0, 1.0, 0]), [1.0, 0, 0])
    np.testing.assert_array_equal(frames.enu_to_ned([0, 0, 1.0]), [0, 0, -1.0])


def test_level_vehicle_faces_east_in_ned():
    (roll, pitch, yaw), q = frames.attitude(frames.body_frd_to_ned(None))
    assert (roll, pitch) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert yaw == pytest.approx(math.pi / 2)
    assert q == pytest.approx([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)])


def test_env_yaw_left_turns_ned_yaw_toward_north():
    """A turn of +θ about the env's z (counter-clockwise seen from above) is −θ of NED yaw (clockwise positive)."""
    theta = 0.3
    r = Rotation.from_euler("z", theta).as_matrix()
    (_, _, yaw), _ = frames.attitude(frames.body_frd_to_ned(r))
    assert yaw == pytest.approx(math.pi / 2 - theta)
    # and a nose-up pitch in FLU (rotation −θ about body y, which points left) is a positive MAVLink pitch
    r = Rotation.from_euler("y", -theta).as_matrix()
    (_, pitch, _), _ = frames.attitude(frames.body_frd_to_ned(r))
    assert pitch == pytest.approx(theta)


def test_fixed_sensor_orientations_point_along_their_env_rays():
    """Each MAVLink orientation, applied to the body's x axis of the level vehicle, is the env ray's direction."""
    r_ned = frames.body_frd_to_ned(None)
    turn = {mavlink.MAV_SENSOR_ROTATION_NONE: ("z", 0), mavlink.MAV_SENSOR_ROTATION_YAW_90: ("z", 90),
            mavlink.MAV_SENSOR_ROTATION_YAW_180: ("z", 180), mavlink.MAV_SENSOR_ROTATION_YAW_270: ("z", 270),
            mavlink.MAV_SENSOR_ROTATION_PITCH_90: ("y", 90), mavlink.MAV_SENSOR_ROTATION_PITCH_270: ("y", 270)}
    for i, orient in enumerate(frames.FIXED_ORIENTATIONS):
        rm = Rotation.from_euler(*turn[orient], degrees=True).as_matrix()
        looks_ned = r_ned @ rm @ [1.0, 0.0, 0.0]
        np.testing.assert_allclose(frames.ned_to_enu(looks_ned), SENSOR_DIRECTIONS[i], atol=1e-12)
        assert frames.sensor_slot(orient, i) == i
    assert frames.sensor_slot(mavlink.MAV_SENSOR_ROTATION_CUSTOM, 6) == 6
    assert frames.sensor_slot(mavlink.MAV_SENSOR_ROTATION_CUSTOM, 7) == 7
    assert frames.sensor_slot(mavlink.MAV_SENSOR_ROTATION_CUSTOM, 3) is None
    assert frames.sensor_slot(mavlink.MAV_SENSOR_ROTATION_ROLL_180, 0) is None


@pytest.mark.parametrize("direction", [[0.3, -0.5, 0.8], [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
def test_steered_ray_quaternion_turns_body_x_onto_the_ray(direction):
    r_ned = frames.body_frd_to_ned(Rotation.from_euler("xyz", [0.1, -0.2, 0.4]).as_matrix())
    w, x, y, z = frames.ray_quaternion(direction, r_ned)
    body_dir = Rotation.from_quat([x, y, z, w]).apply([1.0, 0.0, 0.0])
    want = np.asarray(direction) / np.linalg.norm(direction)
    np.testing.assert_allclose(frames.ned_to_enu(r_ned @ body_dir), want, atol=1e-9)


def test_setpoint_masks_ignore_what_they_do_not_set():
    assert frames.MASK_ACCEL & 0b111111 == 0b111111 and not frames.MASK_ACCEL & 0b111000000
    assert not frames.MASK_ACCEL & mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE       # the yaw is given
    assert not frames.MASK_POSITION & 0b111 and frames.MASK_POSITION & 0b111111000 == 0b111111000


def test_px4_modes_round_trip_through_custom_mode():
    for name, (main, sub) in frames.PX4_MODES.items():
        assert frames.in_offboard(mavlink.MAV_AUTOPILOT_PX4, frames.px4_custom_mode(main, sub)) == (name == "offboard")
    assert frames.px4_custom_mode(6) == 6 << 16
    assert frames.in_offboard(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 4)


# ── failsafes ──

def _healthy(now=10.0) -> Telemetry:
    tm = Telemetry(armed=True, heartbeat_t=now, pos_enu=np.array([1.0, 2.0, 0.5]), vel_enu=np.zeros(3), position_t=now,
                   battery_pct=80.0, battery_t=now, harvest_w=1e-3, harvest_t=now)
    tm.ranges[:] = 0.5
    tm.range_t[:] = now
    return tm


def test_healthy_telemetry_passes():
    assert telemetry_failure(_healthy(), 10.2, Limits(), 5.0) is None


@pytest.mark.parametrize("spoil, words", [
    (lambda tm: setattr(tm, "heartbeat_t", 6.0), "heartbeat lost"),
    (lambda tm: setattr(tm, "heartbeat_t", None), "heartbeat lost"),
    (lambda tm: setattr(tm, "position_t", 9.0), "LOCAL_POSITION_NED lost"),
    (lambda tm: tm.range_t.__setitem__(5, 9.0), "DISTANCE_SENSOR 5 lost"),
    (lambda tm: tm.range_t.__setitem__(2, np.nan), "DISTANCE_SENSOR 2 lost"),
    (lambda tm: setattr(tm, "battery_t", 5.0), "BATTERY_STATUS lost"),
    (lambda tm: tm.pos_enu.__setitem__(1, np.nan), "not finite"),
    (lambda tm: setattr(tm, "harvest_w", np.inf), "not finite"),
    (lambda tm: tm.pos_enu.__setitem__(0, -5.3), "geofence"),
    (lambda tm: setattr(tm, "harvest_t", 6.0), "harvest power (HARV_PWR / GENERATOR_STATUS) lost"),
    (lambda tm: setattr(tm, "harvest_t", None), "harvest power (HARV_PWR / GENERATOR_STATUS) lost"),
    (lambda tm: setattr(tm, "battery_pct", 9.0), "battery low"),
])
def test_each_failure_is_named(spoil, words):
    tm = _healthy()
    spoil(tm)
    why = telemetry_failure(tm, 10.2, Limits(), 5.0)
    assert why is not None and words in why and "\n" not in why


def test_staleness_threshold_is_the_limit():
    tm = _healthy(now=10.0)
    assert telemetry_failure(tm, 10.49, Limits(stale_s=0.5), 5.0) is None
    assert "lost" in telemetry_failure(tm, 10.51, Limits(stale_s=0.5), 5.0)


@pytest.mark.parametrize("action, discrete, words", [
    ([np.nan, 0.0, 0.0], False, "not finite"), ([0.0, np.inf, 0.0], False, "not finite"),
    ([1.2, 0.0, 0.0], False, "outside"), ([0.0, 0.0], False, "shape"),
    (27, True, "out of range"), (-1, True, "out of range"), (np.nan, True, "not an action index"), (2.5, True, "not an action"),
])
def test_bad_actions_are_refused(action, discrete, words):
    why = action_failure(np.asarray(action), discrete, 27, 3)
    assert why is not None and words in why


def test_good_actions_pass():
    assert action_failure(np.array([1.0, -1.0, 0.3], np.float32), False, 27, 3) is None
    assert action_failure(np.int64(26), True, 27, 3) is None


@pytest.mark.parametrize("field, value", [("stale_s", 0.0), ("min_battery_pct", 120.0), ("fence_m", -1.0),
                                          ("heartbeat_s", float("nan"))])
def test_bad_limits_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        Limits(**{field: value})


@pytest.mark.parametrize("text, want", [("udp:127.0.0.1:14540", ("udp:127.0.0.1:14540", 115200)),
                                        ("udpout:10.0.0.2:14550", ("udpout:10.0.0.2:14550", 115200)),
                                        ("/dev/serial0,921600", ("/dev/serial0", 921600))])
def test_connection_strings(text, want):
    assert parse_connect(text) == want


@pytest.mark.parametrize("text", ["", "bogus", "udp:127.0.0.1", "udp:host:99999", "udp::14540", "/dev/ttyS0", "com3,57600"])
def test_bad_connection_strings_name_the_field(text):
    with pytest.raises(ValueError, match="connect"):
        parse_connect(text)


# ── the envelope one stopping distance ahead ──

def test_stopping_point_is_v_squared_over_two_a_per_axis():
    # 3 m/s at 2 m/s²: 2.25 m on (9 / 4); −1 m/s: 0.25 m back; at rest: where it is; plus v·τ of reaction
    np.testing.assert_allclose(stopping_point([0.0, 1.0, 2.0], [3.0, -1.0, 0.0], 2.0), [2.25, 0.75, 2.0])
    np.testing.assert_allclose(stopping_point([0.0, 0.0, 0.0], [3.0, 0.0, 0.0], 2.0, reaction_s=0.1), [2.55, 0.0, 0.0])


def test_the_reaction_time_is_two_loop_periods_and_the_vehicle_brake_lag():
    assert Limits().reaction_s("point-mass", 20.0) == pytest.approx(0.1 + BRAKE_LAG_S["point-mass"])
    assert Limits().reaction_s("quadrotor", 10.0) == pytest.approx(0.2 + BRAKE_LAG_S["quadrotor"])
    assert Limits(brake_lag_s=0.7).reaction_s("quadrotor", 20.0) == pytest.approx(0.8)    # a measured airframe's
    assert Limits(brake_lag_s=0.7).reaction_s("blimp", 20.0) == pytest.approx(0.8)
    with pytest.raises(ValueError, match="dynamics"):
        Limits().reaction_s("blimp", 20.0)
    with pytest.raises(ValueError, match="brake_lag_s"):
        Limits(brake_lag_s=-0.1)


@pytest.mark.parametrize("dynamics", ["point-mass", "quadrotor"])
def test_the_env_trains_inside_the_envelope_fly_flies(dynamics):
    """``stop_in_arena`` (``piezonav train --envelope``) judges the same stopping point as ``fly``: the env's
    reaction time is ``fly``'s at 20 Hz for that vehicle, and the two formulas agree."""
    from piezonav.nav.env import make_env
    from piezonav.nav.world import stopping_point as env_stopping_point

    _, params = make_env(dynamics, stop_in_arena=1)
    reaction = Limits().reaction_s(dynamics, FlySettings().rate_hz)
    assert float(params.common.stop_reaction_s) == pytest.approx(reaction, rel=1e-6)
    assert float(params.world.floor_clearance_m) == pytest.approx(Limits().floor_clearance_m, rel=1e-6)
    pos, vel = np.array([1.0, -2.0, 0.5]), np.array([2.5, -1.0, -3.0])
    np.testing.assert_allclose(env_stopping_point(pos, vel, 2.0, reaction), stopping_point(pos, vel, 2.0, reaction),
                               rtol=1e-6)


@pytest.mark.parametrize("fence", [2.75, 4.0, 5.0, 8.0])
def test_a_breach_is_predicted_one_stopping_distance_ahead(fence):
    env = Envelope(fence, 2.0)
    v = 3.0                                          # stopping distance 2.25 m
    assert envelope_failure([fence - 2.3, 0.0, 0.0], [v, 0.0, 0.0], env) is None
    why = envelope_failure([fence - 2.2, 0.0, 0.0], [v, 0.0, 0.0], env)
    assert why is not None and "geofence breach predicted" in why
    # at rest anywhere inside, and moving away from the fence, is fine; −y and the ceiling the same
    assert envelope_failure([fence - 0.01, 0.0, 0.0], [0.0, 0.0, 0.0], env) is None
    assert envelope_failure([fence - 0.5, 0.0, 0.0], [-v, 0.0, 0.0], env) is None
    assert envelope_failure([0.0, -(fence - 2.2), 0.0], [0.0, -v, 0.0], env) is not None
    assert envelope_failure([0.0, 0.0, fence - 2.2], [0.0, 0.0, v], env) is not None


def test_the_floor_is_ground_plus_clearance_of_the_stopping_point_and_off_when_asked():
    env = Envelope(5.0, 2.0, floor_z=-5.0, clearance_m=0.3)
    assert envelope_failure([0.0, 0.0, -4.6], [0.0, 0.0, 0.0], env) is None
    why = envelope_failure([0.0, 0.0, -4.0], [0.0, 0.0, -2.0], env)          # stops at −5.0: below −4.7
    assert why is not None and "floor breach predicted" in why
    assert envelope_failure([0.0, 0.0, -4.0], [0.0, 0.0, -2.0], env, floor=False) is None
    assert envelope_failure([0.0, 0.0, -5.0], [0.0, 0.0, 0.0], env, floor=False) is None   # take-off, landing
