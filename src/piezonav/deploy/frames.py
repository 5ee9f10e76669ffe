"""The env's frames against MAVLink's: axes, attitude, the sensor layout, the set-point type masks.

The env's world is z-up with x East and y North (ENU); MAVLink's local frame (``MAV_FRAME_LOCAL_NED``) is North,
East, Down. The map is the proper rotation ``(n, e, d) = (y, x, −z)``, its own inverse. Bodies: the env's
quadrotor body frame is x forward, y left, z up (FLU) and holds yaw 0 — body x along East — so MAVLink's
forward-right-down body (FRD) has yaw +π/2 (facing East) in NED. Each proximity ray of the observation is
reported as a DISTANCE_SENSOR with the orientation a real VL53L1X mount has, in the policy's sensor layout
(:mod:`piezonav.nav.sensors`):

=====  ====================  =========================  ==========================================
index  ``body`` ray (FLU)    MAVLink orientation        ``paper`` ray (env, world-fixed)
=====  ====================  =========================  ==========================================
0      forward (+x)          ``MAV_SENSOR_ROTATION_NONE``       +x (E), the same orientation
1      backward (−x)         ``…_YAW_180``                      −x (W)
2      left (+y)             ``…_YAW_270``                      +y (N)
3      right (−y)            ``…_YAW_90``                       −y (S)
4      up (+z)               ``…_PITCH_90``                     +z (up)
5      down (−z)             ``…_PITCH_270``                    −z (down)
6      forward-left          ``…_YAW_315``                      goal ray: ``…_CUSTOM``, sensor id 6, steered
7      forward-right         ``…_YAW_45``                       velocity ray: ``…_CUSTOM``, sensor id 7, steered
=====  ====================  =========================  ==========================================

The ``body`` layout is eight standard orientations, what PX4's and ArduPilot's proximity drivers report. The
``paper`` layout's last two rays steer (their direction rides in the message's quaternion field): a simulated
vehicle can report them, a real one cannot.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink
from scipy.spatial.transform import Rotation

#: ENU ↔ NED (symmetric: its own inverse).
ENU_TO_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
#: Body FLU ↔ FRD.
FLU_TO_FRD = np.diag([1.0, -1.0, -1.0])
#: The heading the env holds, as a NED yaw [rad] (body x along East).
ENV_YAW_NED = math.pi / 2

#: MAVLink orientation of each of the six axis rays (order of :data:`piezonav.nav.sensors.AXIS_RAYS`: the body's
#: faces, and the paper layout's world-fixed rays on a vehicle holding the env's heading).
FIXED_ORIENTATIONS = (mavlink.MAV_SENSOR_ROTATION_NONE, mavlink.MAV_SENSOR_ROTATION_YAW_180,
                      mavlink.MAV_SENSOR_ROTATION_YAW_270, mavlink.MAV_SENSOR_ROTATION_YAW_90,
                      mavlink.MAV_SENSOR_ROTATION_PITCH_90, mavlink.MAV_SENSOR_ROTATION_PITCH_270)
#: Sensor ids of the paper layout's two steered rays (goal direction, velocity direction), reported with the
#: custom orientation.
STEERED_IDS = (6, 7)
#: The body layout's orientations, in the order of :data:`piezonav.nav.sensors.BODY_RAYS`: the faces, then
#: forward-left (yaw −45° in FRD) and forward-right (+45°).
BODY_ORIENTATIONS = (*FIXED_ORIENTATIONS, mavlink.MAV_SENSOR_ROTATION_YAW_315, mavlink.MAV_SENSOR_ROTATION_YAW_45)
N_SENSORS = 8

_IGNORE_POS = (mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
               | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE)
_IGNORE_VEL = (mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
               | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE)
_IGNORE_ACC = (mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
               | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE)
_IGNORE_YAW_RATE = mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
#: SET_POSITION_TARGET_LOCAL_NED type masks (bits set = fields ignored): an acceleration set-point with a yaw (what
#: the policy sends; PX4 offboard and ArduPilot guided take it when position and velocity are ignored), and a
#: position hold.
MASK_ACCEL = _IGNORE_POS | _IGNORE_VEL | _IGNORE_YAW_RATE
MASK_POSITION = _IGNORE_VEL | _IGNORE_ACC | _IGNORE_YAW_RATE


def enu_to_ned(v) -> np.ndarray:
    """A vector (or rows of vectors) from the env's frame to NED; :func:`ned_to_enu` is the same map."""
    return np.asarray(v, float) @ ENU_TO_NED.T


ned_to_enu = enu_to_ned


def sensor_slot(orientation: int, sensor_id: int, layout: str = "paper") -> int | None:
    """Which of the observation's 8 sensor readings a DISTANCE_SENSOR fills in the sensor ``layout`` (None: not
    one of them)."""
    if layout == "body":
        return BODY_ORIENTATIONS.index(orientation) if orientation in BODY_ORIENTATIONS else None
    if orientation == mavlink.MAV_SENSOR_ROTATION_CUSTOM:
        return 6 + STEERED_IDS.index(sensor_id) if sensor_id in STEERED_IDS else None
    return FIXED_ORIENTATIONS.index(orientation) if orientation in FIXED_ORIENTATIONS else None


def sensor_orientation(slot: int, layout: str = "paper") -> int:
    """The MAVLink orientation a vehicle reports the observation's sensor ``slot`` with, in ``layout``."""
    if layout == "body":
        return BODY_ORIENTATIONS[slot]
    return FIXED_ORIENTATIONS[slot] if slot < len(FIXED_ORIENTATIONS) else mavlink.MAV_SENSOR_ROTATION_CUSTOM


def body_frd_to_ned(rotation_flu_to_enu) -> np.ndarray:
    """The body-FRD → NED rotation of an env attitude (body FLU → world ENU; identity for a vehicle without one)."""
    r = np.eye(3) if rotation_flu_to_enu is None else np.asarray(rotation_flu_to_enu, float)
    return ENU_TO_NED @ r @ FLU_TO_FRD


def attitude(r_ned: np.ndarray) -> tuple[tuple[float, float, float], list[float]]:
    """Roll, pitch, yaw [rad] (aerospace Z-Y-X order, MAVLink's ATTITUDE) and the unit quaternion (w, x, y, z;
    ATTITUDE_QUATERNION) of a body-FRD → NED rotation."""
    rot = Rotation.from_matrix(r_ned)
    yaw, pitch, roll = rot.as_euler("ZYX")
    x, y, z, w = rot.as_quat(canonical=True)
    return (float(roll), float(pitch), float(yaw)), [float(w), float(x), float(y), float(z)]


def ray_quaternion(direction_enu, r_body_ned: np.ndarray) -> list[float]:
    """Orientation (w, x, y, z) in the body frame of a sensor looking along the env direction ``direction_enu``:
    the shortest rotation taking the body's x axis onto it (MAVLink's custom sensor orientation)."""
    d = r_body_ned.T @ enu_to_ned(direction_enu)
    d = d / max(np.linalg.norm(d), 1e-12)
    axis = np.cross([1.0, 0.0, 0.0], d)
    s, c = np.linalg.norm(axis), d[0]
    if s < 1e-9:                    # along +x, or straight back (half a turn about z)
        return [1.0, 0.0, 0.0, 0.0] if c > 0 else [0.0, 0.0, 0.0, 1.0]
    half = math.atan2(s, c) / 2
    return [math.cos(half), *(float(x) for x in math.sin(half) * axis / s)]


#: PX4's flight modes as (main mode, sub mode) of its ``custom_mode`` (px4_custom_mode.h): position control,
#: offboard, AUTO.LOITER (hold) and AUTO.LAND. ArduPilot's copter modes are plain numbers: GUIDED 4, LAND 9.
PX4_MODES = {"parked": (3, 0), "offboard": (6, 0), "hold": (4, 3), "land": (4, 6)}
ARDUPILOT_MODES = {"offboard": 4, "land": 9}


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """The HEARTBEAT ``custom_mode`` of a PX4 (main, sub) mode."""
    return (main << 16) | (sub << 24)


def in_offboard(autopilot: int | None, custom_mode: int) -> bool:
    """Whether a HEARTBEAT's ``custom_mode`` is PX4's OFFBOARD (or ArduPilot's GUIDED for an ArduPilot vehicle)."""
    if autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return custom_mode == ARDUPILOT_MODES["offboard"]
    return ((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF) == PX4_MODES["offboard"]
