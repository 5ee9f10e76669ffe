"""What the vehicle last said, and when: the observation's parts decoded from MAVLink telemetry.

=========================  ===========================================  ======================================
message                    field → part                                 units on the wire → here
=========================  ===========================================  ======================================
HEARTBEAT                  ``base_mode`` armed flag, ``custom_mode``    —
LOCAL_POSITION_NED         x y z, vx vy vz                              m, m/s, NED from home → env frame
ATTITUDE                   roll, pitch, yaw                             rad (logged)
DISTANCE_SENSOR            ``current_distance`` by orientation / id     cm → fraction of the sensor's range
BATTERY_STATUS id 0        ``battery_remaining``                        % (the observation's battery)
BATTERY_STATUS id 1        ``voltages[0]``, ``battery_remaining``       mV → V: the supercapacitor
NAMED_VALUE_FLOAT          ``HARV_PWR``                                 W harvested (the observation's power)
GENERATOR_STATUS           ``power_generated`` (NaN: not provided)      W harvested, as HARV_PWR
EXTENDED_SYS_STATE         ``landed_state``                             —
HOME_POSITION              x y z                                        m, NED (recorded)
STATUSTEXT                 ``text``                                     the vehicle's last words
=========================  ===========================================  ======================================

**Positions are the env frame's.** LOCAL_POSITION_NED is relative to the EKF's local origin (PX4: where the
estimator started, home on the ground); ``origin_enu`` is that origin's position in the env frame, added to every
position (the env's x East, y North, z up; origin the arena's centre).

**Ranges are fractions of the policy's sensor range** (``sensor_range_m``, the env's ``sensor_range_m``), not of
the message's ``max_distance``: the policy was trained on readings scaled by its own sensor's range, whatever the
real sensor's limits. The cases of the MAVLink spec (common.xml, DISTANCE_SENSOR and OBSTACLE_DISTANCE, whose
field docs define them: ``max_distance + 1`` "no obstacle", ``UINT16_MAX`` "unknown"):

* ``current_distance`` = ``UINT16_MAX`` or ``signal_quality`` = 1 ("invalid signal"): no reading. The slot keeps
  its last reading and its time, so a sensor that keeps saying nothing goes stale and stops the flight
  (:mod:`piezonav.deploy.safety`) — never read as free space.
* ``current_distance`` > ``max_distance``: nothing within the sensor's reach — free space out to
  ``max_distance`` (1.0 when that covers the policy's range, as the env caps a ray at its range).
* ``current_distance`` < ``min_distance``: too close to measure — an obstacle at ``min_distance`` or nearer, read
  as ``min_distance`` (the reading the vehicle is least safe with that is still true).

**Only the autopilot is heard.** A MAVLink network carries other senders: a ground station, MAVProxy, a camera,
a gimbal, an ADS-B receiver, another vehicle, each relayed by the autopilot with its own system and component id.
Their heartbeats say nothing about the vehicle (a camera's is "disarmed, mode 0"). The source is fixed by the
first heartbeat of an autopilot (``autopilot`` ≠ ``MAV_AUTOPILOT_INVALID``, which every other component sends,
MAVLink common.xml; not a ground station's), of ``target_system`` where given; from then on only messages from
that system *and* component are taken, everything else is counted in :attr:`Telemetry.ignored`.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from piezonav.deploy import frames

#: NAMED_VALUE_FLOAT name of the harvested power [W] (the patches' input into the LTC3588).
HARVEST_NAME = "HARV_PWR"
#: BATTERY_STATUS ids: the flight pack, the harvest supercapacitor.
PACK_ID, SUPERCAP_ID = 0, 1
#: DISTANCE_SENSOR ``current_distance`` meaning "unknown" (UINT16_MAX, MAVLink common.xml) and the
#: ``signal_quality`` meaning "invalid signal" (common.xml: 0 unknown, 1 invalid, 100 perfect).
NO_READING_CM, INVALID_SIGNAL = 65535, 1
#: The env's default ``sensor_range_m`` [m] (a Telemetry built without the policy's).
DEFAULT_SENSOR_RANGE_M = 4.0


def is_autopilot_heartbeat(msg) -> bool:
    """A HEARTBEAT from a flight controller: not ``MAV_AUTOPILOT_INVALID`` (what every other component sends) and
    not a ground station's."""
    return (msg.get_type() == "HEARTBEAT" and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID
            and msg.type != mavlink.MAV_TYPE_GCS)


@dataclass
class Telemetry:
    """The latest value of each part and its arrival time [simulated s]; None until first heard. ``target_system``:
    take only that system's autopilot (None: the first autopilot heard); ``source`` its (system, component) once
    heard; ``ignored``: (system, component, message type) → messages not taken (see the module docstring)."""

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
    harvest_w: float | None = None
    harvest_t: float | None = None
    landed_state: int = mavlink.MAV_LANDED_STATE_UNDEFINED
    status_text: str = ""
    target_system: int | None = None
    source: tuple[int, int] | None = None
    ignored: Counter = field(default_factory=Counter)
    origin_enu: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sensor_range_m: float = DEFAULT_SENSOR_RANGE_M
    home_ned: np.ndarray | None = None
    sensor_layout: str = "paper"       # the policy's (:mod:`piezonav.nav.sensors`): which orientation fills which slot
    foreign_sensors: Counter = field(default_factory=Counter)   # (orientation, id) → readings with no slot in it

    def accepts(self, msg) -> bool:
        """``msg`` is the autopilot's (its first heartbeat fixes :attr:`source`); anything else is counted in
        :attr:`ignored` (the autopilot's own messages before its first heartbeat are dropped, not counted)."""
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if self.source is None and is_autopilot_heartbeat(msg) and self.target_system in (None, src[0]):
            self.source = src
            for early in [k for k in self.ignored if k[:2] == src]:      # its own messages before its heartbeat
                del self.ignored[early]
        if src == self.source:
            return True
        self.ignored[(*src, msg.get_type())] += 1
        return False

    def ignored_summary(self) -> str:
        """``"3 messages not from the autopilot (250:154 HEARTBEAT ×2, …)"``, or "" when none were."""
        if not self.ignored:
            return ""
        parts = ", ".join(f"{s}:{c} {kind} ×{n}" for (s, c, kind), n in self.ignored.most_common(4))
        more = ", …" if len(self.ignored) > 4 else ""
        return f"{sum(self.ignored.values())} messages not from the autopilot ({parts}{more})"

    def update(self, msg, now: float) -> bool:
        """Take one message received at ``now`` if it is the autopilot's (:meth:`accepts`); True if taken."""
        if not self.accepts(msg):
            return False
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            self.custom_mode, self.autopilot, self.heartbeat_t = msg.custom_mode, msg.autopilot, now
        elif kind == "LOCAL_POSITION_NED":
            self.pos_enu = np.asarray(self.origin_enu, float) + frames.ned_to_enu([msg.x, msg.y, msg.z])
            self.vel_enu = frames.ned_to_enu([msg.vx, msg.vy, msg.vz])
            self.position_t, self.vehicle_time_s = now, msg.time_boot_ms / 1e3
            self.position_count += 1
        elif kind == "ATTITUDE":
            self.attitude_rad = (msg.roll, msg.pitch, msg.yaw)
        elif kind == "DISTANCE_SENSOR":
            self._range(msg, now)
        elif kind == "BATTERY_STATUS":
            if msg.id == PACK_ID and msg.battery_remaining >= 0:
                self.battery_pct, self.battery_t = float(msg.battery_remaining), now
            elif msg.id == SUPERCAP_ID:
                self.supercap_v = msg.voltages[0] / 1e3
        elif kind == "NAMED_VALUE_FLOAT":
            if msg.name.rstrip("\x00") == HARVEST_NAME:
                self.harvest_w, self.harvest_t = float(msg.value), now
        elif kind == "GENERATOR_STATUS":
            if np.isfinite(msg.power_generated):            # NaN: "field not provided" (common.xml)
                self.harvest_w, self.harvest_t = float(msg.power_generated), now
        elif kind == "HOME_POSITION":
            self.home_ned = np.array([msg.x, msg.y, msg.z], float)
        elif kind == "EXTENDED_SYS_STATE":
            self.landed_state = msg.landed_state
        elif kind == "STATUSTEXT":
            self.status_text = msg.text.rstrip("\x00")
        return True

    def _range(self, msg, now: float) -> None:
        """One DISTANCE_SENSOR into its slot as a fraction of :attr:`sensor_range_m` (the module docstring's cases)."""
        slot = frames.sensor_slot(msg.orientation, msg.id, self.sensor_layout)
        if slot is None:
            self.foreign_sensors[(msg.orientation, msg.id)] += 1
            return
        if msg.current_distance == NO_READING_CM or msg.signal_quality == INVALID_SIGNAL:
            return
        cm = min(max(msg.current_distance, msg.min_distance), msg.max_distance)
        self.ranges[slot] = min(cm / 100.0 / self.sensor_range_m, 1.0)
        self.range_t[slot] = now

    @property
    def offboard(self) -> bool:
        """The last heartbeat's mode is OFFBOARD (ArduPilot: GUIDED)."""
        return frames.in_offboard(self.autopilot, self.custom_mode)

    def complete(self) -> bool:
        """Position, all eight ranges, the battery and the harvested power heard at least once."""
        return (self.pos_enu is not None and bool(np.all(np.isfinite(self.ranges))) and self.battery_pct is not None
                and self.harvest_w is not None)

    def sensor_mismatch(self, rounds: int = 5) -> str:
        """Why the vehicle's range sensors are not the policy's layout, or "": sensors with no slot in
        :attr:`sensor_layout` reported ``rounds`` times while a slot of it has never been filled (a vehicle serving
        another layout; extra sensors beside a complete ring are ignored)."""
        if all(np.isfinite(self.ranges)) or not any(n >= rounds for n in self.foreign_sensors.values()):
            return ""
        heard = ", ".join(f"{_orientation_name(o)} id {i}" for o, i in sorted(self.foreign_sensors))
        return (f"the vehicle's range sensors are not the policy's {self.sensor_layout!r} layout: it reports {heard}, "
                f"which that layout has no slot for, and never {self.missing_sensors()} (train with `--sensors` of "
                "the vehicle's layout, or serve the policy's: `piezonav sitl --sensors`)")

    def missing_sensors(self) -> str:
        """The layout's slots never filled, with their orientations."""
        return ", ".join(f"{i} ({_orientation_name(frames.sensor_orientation(i, self.sensor_layout))})"
                         for i in np.flatnonzero(~np.isfinite(self.ranges)))

    def missing(self) -> str:
        """The parts not heard yet, for a message."""
        gone = [] if self.pos_enu is not None else ["LOCAL_POSITION_NED"]
        gone += [f"DISTANCE_SENSOR {self.missing_sensors()}"] if not np.all(np.isfinite(self.ranges)) else []
        gone += [] if self.battery_pct is not None else ["BATTERY_STATUS"]
        gone += [] if self.harvest_w is not None else [f"{HARVEST_NAME} or GENERATOR_STATUS"]
        return ", ".join(gone) or "nothing"


def _orientation_name(orientation: int) -> str:
    """``YAW_45`` for MAV_SENSOR_ROTATION_YAW_45 (the enum's name without its prefix)."""
    entry = mavlink.enums["MAV_SENSOR_ORIENTATION"].get(orientation)
    return entry.name.removeprefix("MAV_SENSOR_ROTATION_") if entry else str(orientation)
