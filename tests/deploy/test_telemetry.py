"""Only the autopilot is heard: the first heartbeat of a flight controller fixes the source (system, component);
every other sender on the network (a ground station, a camera, a gimbal, another vehicle) is ignored and counted."""

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from piezonav.deploy.telemetry import Telemetry

ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def _from(system: int, component: int):
    """An encoder whose messages carry ``system``:``component`` as their source (packed as on the wire)."""
    enc = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)

    def packed(msg):
        msg.pack(enc)
        return msg

    return enc, packed


def _heartbeat(system, component, mav_type, autopilot, base_mode, custom_mode=0):
    enc, packed = _from(system, component)
    return packed(enc.heartbeat_encode(mav_type, autopilot, base_mode, custom_mode, mavlink.MAV_STATE_ACTIVE))


def _position(system, component, x=1.0):
    enc, packed = _from(system, component)
    return packed(enc.local_position_ned_encode(1000, x, 2.0, -3.0, 0.0, 0.0, 0.0))


def _autopilot(system=1, component=1, base_mode=ARMED):
    return _heartbeat(system, component, mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base_mode, 6 << 16)


def test_a_camera_or_gimbal_heartbeat_does_not_change_what_the_vehicle_is_believed_to_do():
    tm = Telemetry()
    assert tm.update(_autopilot(), 0.0) and tm.armed and tm.offboard
    camera = _heartbeat(1, mavlink.MAV_COMP_ID_CAMERA, mavlink.MAV_TYPE_CAMERA, mavlink.MAV_AUTOPILOT_INVALID, 0)
    gimbal = _heartbeat(1, mavlink.MAV_COMP_ID_GIMBAL, mavlink.MAV_TYPE_GIMBAL, mavlink.MAV_AUTOPILOT_INVALID, 0)
    assert not tm.update(camera, 1.0) and not tm.update(gimbal, 1.1)
    assert tm.armed and tm.offboard and tm.heartbeat_t == 0.0
    assert tm.ignored[(1, mavlink.MAV_COMP_ID_CAMERA, "HEARTBEAT")] == 1
    assert "2 messages not from the autopilot" in tm.ignored_summary()


def test_nothing_is_taken_before_an_autopilot_is_heard_and_never_from_a_ground_station():
    tm = Telemetry()
    gcs = _heartbeat(255, 190, mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0)
    assert not tm.update(gcs, 0.0) and not tm.update(_position(1, 1), 0.1)
    assert tm.source is None and tm.pos_enu is None and tm.heartbeat_t is None
    # a ground station that claims an autopilot type is still not a vehicle
    assert not tm.update(_heartbeat(255, 190, mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_PX4, ARMED), 0.2)
    assert tm.update(_autopilot(), 0.3) and tm.source == (1, 1)
    assert tm.update(_position(1, 1), 0.4) and tm.pos_enu is not None
    # what the autopilot sent before its heartbeat was dropped, but it is not "not from the autopilot"
    assert set(tm.ignored) == {(255, 190, "HEARTBEAT")} and tm.ignored[(255, 190, "HEARTBEAT")] == 2


def test_another_system_or_component_is_ignored_after_the_source_is_fixed():
    tm = Telemetry()
    tm.update(_autopilot(), 0.0)
    assert not tm.update(_autopilot(system=2, base_mode=0), 0.5)          # another vehicle, disarmed
    assert not tm.update(_position(1, 2, x=99.0), 0.6)                    # same system, another component
    assert tm.armed and tm.source == (1, 1) and tm.pos_enu is None


@pytest.mark.parametrize("target", [2, 3])
def test_target_system_picks_that_systems_autopilot(target):
    tm = Telemetry(target_system=target)
    assert not tm.update(_autopilot(system=1), 0.0)
    assert tm.update(_autopilot(system=target, component=7), 0.1) is True and tm.source == (target, 7)
    assert tm.update(_position(target, 7), 0.2) and not tm.update(_position(1, 1), 0.3)


# ── ranges, harvest ──

def _range(cm, max_cm=400, min_cm=4, quality=0, sensor_id=0):
    enc, packed = _from(1, 1)
    return packed(enc.distance_sensor_encode(0, min_cm, max_cm, cm, 0, sensor_id, mavlink.MAV_SENSOR_ROTATION_NONE, 255,
                                             signal_quality=quality))


def _heard(sensor_range_m=4.0) -> Telemetry:
    tm = Telemetry(sensor_range_m=sensor_range_m)
    tm.update(_autopilot(), 0.0)
    return tm


def test_ranges_are_fractions_of_the_policys_sensor_range_not_the_messages_max():
    tm = _heard(sensor_range_m=4.0)
    tm.update(_range(200, max_cm=800), 0.1)
    assert tm.ranges[0] == pytest.approx(0.5)                     # 2 m of a 4 m sensor (not 200/800)
    tm.update(_range(600, max_cm=800), 0.2)
    assert tm.ranges[0] == 1.0                                    # beyond the policy's range: capped, as the env
    tm = _heard(sensor_range_m=8.0)
    tm.update(_range(200, max_cm=800), 0.1)
    assert tm.ranges[0] == pytest.approx(0.25)


def test_no_reading_is_not_free_space_it_keeps_the_last_and_goes_stale():
    tm = _heard()
    tm.update(_range(100), 0.1)
    for msg in (_range(65535), _range(300, quality=1)):           # UINT16_MAX; signal_quality 1 "invalid signal"
        assert tm.update(msg, 0.5)
        assert tm.ranges[0] == pytest.approx(0.25) and tm.range_t[0] == 0.1


def test_out_of_range_readings_follow_the_sensors_limits():
    tm = _heard()
    tm.update(_range(2), 0.1)                                     # below min_distance 4 cm: an obstacle at it
    assert tm.ranges[0] == pytest.approx(0.04 / 4.0)
    tm.update(_range(401, max_cm=300), 0.2)                       # above max_distance: free to max_distance
    assert tm.ranges[0] == pytest.approx(3.0 / 4.0)


def test_harvest_from_generator_status_and_nan_is_not_a_reading():
    tm = _heard()
    enc, packed = _from(1, 1)
    assert tm.harvest_w is None and "HARV_PWR or GENERATOR_STATUS" in tm.missing()
    tm.update(packed(enc.generator_status_encode(0, 0, 0.0, 0.0, 0.25, 0.0, 0, 0.0, 0, 0, 0)), 1.0)
    assert tm.harvest_w == 0.25 and tm.harvest_t == 1.0
    tm.update(packed(enc.generator_status_encode(0, 0, 0.0, 0.0, float("nan"), 0.0, 0, 0.0, 0, 0, 0)), 2.0)
    assert tm.harvest_w == 0.25 and tm.harvest_t == 1.0


def test_positions_are_placed_in_the_env_frame_by_the_origin():
    tm = Telemetry(origin_enu=np.array([1.0, -2.0, -5.0]))
    tm.update(_autopilot(), 0.0)
    tm.update(_position(1, 1, x=1.0), 0.1)                        # NED (1, 2, −3): 1 m N, 2 m E, 3 m up
    np.testing.assert_allclose(tm.pos_enu, [1.0 + 2.0, -2.0 + 1.0, -5.0 + 3.0])
