"""The body sensor layout on MAVLink: every ray is a standard DISTANCE_SENSOR orientation that points, in the body
frame, where the env's body ray points; the slots of the two layouts."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink
from scipy.spatial.transform import Rotation

from piezonav.deploy import frames
from piezonav.nav.sensors import BODY_RAYS

#: MAV_SENSOR_ORIENTATION → the rotation it names (MAVLink: Euler angles applied to the body's x axis, FRD).
TURN = {mavlink.MAV_SENSOR_ROTATION_NONE: ("z", 0), mavlink.MAV_SENSOR_ROTATION_YAW_45: ("z", 45),
        mavlink.MAV_SENSOR_ROTATION_YAW_90: ("z", 90), mavlink.MAV_SENSOR_ROTATION_YAW_180: ("z", 180),
        mavlink.MAV_SENSOR_ROTATION_YAW_270: ("z", 270), mavlink.MAV_SENSOR_ROTATION_YAW_315: ("z", 315),
        mavlink.MAV_SENSOR_ROTATION_PITCH_90: ("y", 90), mavlink.MAV_SENSOR_ROTATION_PITCH_270: ("y", 270)}


def test_every_body_ray_is_a_standard_orientation_pointing_along_it_in_the_body_frame():
    assert len(set(frames.BODY_ORIENTATIONS)) == len(BODY_RAYS) == frames.N_SENSORS
    assert mavlink.MAV_SENSOR_ROTATION_CUSTOM not in frames.BODY_ORIENTATIONS
    for i, orient in enumerate(frames.BODY_ORIENTATIONS):
        looks_frd = Rotation.from_euler(*TURN[orient], degrees=True).apply([1.0, 0.0, 0.0])
        np.testing.assert_allclose(looks_frd, frames.FLU_TO_FRD @ BODY_RAYS[i], atol=1e-12)


@pytest.mark.parametrize("layout", ["paper", "body"])
def test_a_slot_and_its_orientation_map_to_each_other(layout):
    for slot in range(frames.N_SENSORS):
        orient = frames.sensor_orientation(slot, layout)
        sensor_id = slot                                         # the SITL numbers its sensors by slot
        assert frames.sensor_slot(orient, sensor_id, layout) == slot


def test_a_steered_ray_has_no_slot_in_the_body_layout_and_a_diagonal_none_in_the_papers():
    assert frames.sensor_slot(mavlink.MAV_SENSOR_ROTATION_CUSTOM, 6, "body") is None
    assert frames.sensor_slot(mavlink.MAV_SENSOR_ROTATION_YAW_45, 7, "paper") is None
    assert frames.sensor_slot(mavlink.MAV_SENSOR_ROTATION_ROLL_180, 0, "body") is None


@pytest.mark.parametrize("layout", ["paper", "body"])
def test_the_sitl_reports_its_layouts_rays_each_in_its_slot(layout):
    from piezonav.deploy.sitl import Sitl, SitlSettings

    sitl = Sitl(SitlSettings(port=14997, sensors=layout, dynamics="quadrotor"))
    try:
        msgs = sitl.distance_sensors(0, frames.body_frd_to_ned(None))
        want_cm = np.clip(np.round(sitl.vehicle.ranges_m() * 100), 4, 400)
        for m in msgs:
            slot = frames.sensor_slot(m.orientation, m.id, layout)
            assert slot == m.id and m.current_distance == want_cm[slot]
        steered = [m.id for m in msgs if m.orientation == mavlink.MAV_SENSOR_ROTATION_CUSTOM]
        assert steered == ([6, 7] if layout == "paper" else [])
    finally:
        sitl.link.close()
