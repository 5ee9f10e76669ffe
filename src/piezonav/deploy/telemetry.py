"""What the vehicle last said, and when: the observation's parts decoded from MAVLink telemetry.

=========================  ===========================================  ======================================
message                    field → part                                 units on the wire → here
=========================  ===========================================  ======================================
HEARTBEAT                  ``base_mode`` armed flag, ``custom_mode``    —
LOCAL_POSITION_NED         x y z, vx vy vz                              m, m/s, NED → env frame (ENU)
ATTITUDE                   roll, pitch, yaw                             rad (logged)
DISTANCE_SENSOR            ``current_distance`` by orientation / id     cm → m, fraction of ``max_distance``
BATTERY_STATUS id 0        ``battery_remaining``                        % (the observation's battery)
BATTERY_STATUS id 1        ``voltages[0]``, ``battery_remaining``       mV → V: the supercapacitor
NAMED_VALUE_FLOAT          ``HARV_PWR``                                 W harvested (the observation's power)
EXTENDED_SYS_STATE         ``landed_state``                             —
STATUSTEXT                 ``text``                                     the vehicle's last words
=========================  ===========================================  ======================================

A reading at or beyond ``max_distance`` is "nothing in range" (1.0), as the env's sensor capped at its range.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from piezonav.deploy import frames

#: NAMED_VALUE_FLOAT name of the harvested power [W] (the patches' input into the LTC3588).
HARVEST_NAME = "HARV_PWR"
#: BATTERY_STATUS ids: the flight pack, the harvest supercapacitor.
PACK_ID, SUPERCAP_ID = 0, 1


@dataclass
class Telemetry:
    """The latest value of each part and its arrival time [simulated s]; None until first heard."""

    armed: bool = False
    custom_mode: int = 0
    autopilot: int | None = None
    heartbeat_t: float | None = None
    pos_enu: np.ndarray | None = None
    vel_enu: np.ndarray | None = None
    position_t: float | None = None
    position_count: int = 0
    vehicle_time_s: float | None = None
    attitude_rad: tuple | None = None
    ranges: np.ndarray = field(default_factory=lambda: np.full(frames.N_SENSORS, np.nan))
    range_t: np.ndarray = field(default_factory=lambda: np.full(frames.N_SENSORS, np.nan))
    battery_pct: float | None = None
    battery_t: float | None = None
    supercap_v: float | None = None
    harvest_w: float = 0.0
    harvest_t: float | None = None
    landed_state: int = mavlink.MAV_LANDED_STATE_UNDEFINED
    status_text: str = ""

    def update(self, msg, now: float) -> None:
        """Take one message received at ``now``."""
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            if msg.type in (mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER):
                return
            self.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            self.custom_mode, self.autopilot, self.heartbeat_t = msg.custom_mode, msg.autopilot, now
        elif kind == "LOCAL_POSITION_NED":
            self.pos_enu = frames.ned_to_enu([msg.x, msg.y, msg.z])
            self.vel_enu = frames.ned_to_enu([msg.vx, msg.vy, msg.vz])
            self.position_t, self.vehicle_time_s = now, msg.time_boot_ms / 1e3
            self.position_count += 1
        elif kind == "ATTITUDE":
            self.attitude_rad = (msg.roll, msg.pitch, msg.yaw)
        elif kind == "DISTANCE_SENSOR":
            slot = frames.sensor_slot(msg.orientation, msg.id)
            if slot is not None and msg.max_distance > 0:
                self.ranges[slot] = min(msg.current_distance, msg.max_distance) / msg.max_distance
                self.range_t[slot] = now
        elif kind == "BATTERY_STATUS":
            if msg.id == PACK_ID and msg.battery_remaining >= 0:
                self.battery_pct, self.battery_t = float(msg.battery_remaining), now
            elif msg.id == SUPERCAP_ID:
                self.supercap_v = msg.voltages[0] / 1e3
        elif kind == "NAMED_VALUE_FLOAT":
            if msg.name.rstrip("\x00") == HARVEST_NAME:
                self.harvest_w, self.harvest_t = float(msg.value), now
        elif kind == "EXTENDED_SYS_STATE":
            self.landed_state = msg.landed_state
        elif kind == "STATUSTEXT":
            self.status_text = msg.text.rstrip("\x00")

    @property
    def offboard(self) -> bool:
        """The last heartbeat's mode is OFFBOARD (ArduPilot: GUIDED)."""
        return frames.in_offboard(self.autopilot, self.custom_mode)

    def complete(self) -> bool:
        """Position, all eight ranges and the battery heard at least once."""
        return self.pos_enu is not None and bool(np.all(np.isfinite(self.ranges))) and self.battery_pct is not None

    def missing(self) -> str:
        """The parts not heard yet, for a message."""
        gone = [] if self.pos_enu is not None else ["LOCAL_POSITION_NED"]
        gone += [f"DISTANCE_SENSOR {i}" for i in np.flatnonzero(~np.isfinite(self.ranges))]
        return ", ".join(gone + ([] if self.battery_pct is not None else ["BATTERY_STATUS"])) or "nothing"
