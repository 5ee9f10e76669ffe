"""``piezonav sitl``: the project's vehicle served as a MAVLink autopilot over UDP (software in the loop).

It behaves as PX4 does toward an offboard computer: it identifies as a PX4 quadrotor (HEARTBEAT at 1 Hz), streams
its telemetry in the real messages, frames and units, takes SET_POSITION_TARGET_LOCAL_NED in ``MAV_FRAME_LOCAL_NED``
and the commands below, and answers each command with COMMAND_ACK. The physics is :class:`SimVehicle`'s.

=============================  =========  ==================================================================
message                        rate [Hz]  content
=============================  =========  ==================================================================
HEARTBEAT                      1          MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, armed flag, PX4 custom mode
LOCAL_POSITION_NED             20         position [m], velocity [m/s], NED, origin at the arena's centre
ATTITUDE, ATTITUDE_QUATERNION  20         body FRD → NED (yaw +π/2: the env's body x points East)
DISTANCE_SENSOR × 8            20         the env's 8 rays [cm], VL53L1X: 4 cm – 400 cm (:mod:`frames`)
BATTERY_STATUS id 0            2          the flight pack: remaining %, voltage (3S, linear 9.9–12.6 V)
BATTERY_STATUS id 1            2          the harvest supercapacitor: voltage [mV], charge % of ½·C·V_out²
NAMED_VALUE_FLOAT ``HARV_PWR`` 20         the patches' harvested power [W]
EXTENDED_SYS_STATE             1          landed state
STATUSTEXT                     on events  crash, leaving the arena, empty battery, offboard lost, landed
=============================  =========  ==================================================================

Commands: MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_DO_SET_MODE (PX4 OFFBOARD, AUTO.LOITER, AUTO.LAND),
MAV_CMD_NAV_LAND, MAV_CMD_SET_MESSAGE_INTERVAL (any of the streams above); others are answered UNSUPPORTED.
The rates are PX4's order for an onboard link (its ``mavlink`` module streams LOCAL_POSITION_NED and ATTITUDE at
30–50 Hz, BATTERY_STATUS at 0.5–1 Hz); here the sensors report once per env step.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from piezonav.deploy import frames
from piezonav.deploy.link import Clock, Impairment, Link, time_boot_ms
from piezonav.deploy.telemetry import HARVEST_NAME, PACK_ID, SUPERCAP_ID
from piezonav.deploy.vehicle import SimVehicle
from piezonav.harvest.circuits.supercap import supercap_charge_pct
from piezonav.nav.env import SENSOR_DIRECTIONS, make_env

#: VL53L1X range limits [cm] (ST datasheet: 4 cm to 4 m in long-distance mode).
RANGE_MIN_CM, RANGE_MAX_CM = 4, 400
#: 3S LiPo terminal voltage at 0 % and 100 % [V] (3.3–4.2 V per cell; assumption: linear in between).
PACK_EMPTY_V, PACK_FULL_V = 9.9, 12.6
#: Default stream periods [s] by message id (the table above).
STREAMS = {mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.05,
           mavlink.MAVLINK_MSG_ID_ATTITUDE: 0.05, mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 0.05,
           mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR: 0.05, mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
           mavlink.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: 0.05, mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0}


@dataclass(frozen=True)
class SitlSettings:
    """Where to send, which vehicle and world, how fast, and how bad the network is."""

    host: str = "127.0.0.1"
    port: int = 14540
    dynamics: str = "point-mass"
    seed: int = 0
    episode: int = 0
    time_scale: float = 1.0
    seconds: float | None = None
    impairment: Impairment = Impairment()

    def __post_init__(self):
        if not (isinstance(self.port, int) and 1 <= self.port <= 65535):
            raise ValueError(f"port = {self.port!r} is invalid; allowed: integer in [1, 65535]")
        if self.seconds is not None and not self.seconds > 0:
            raise ValueError(f"seconds = {self.seconds!r} is invalid; allowed: > 0")


class Sitl:
    """A :class:`SimVehicle` on a MAVLink link: :meth:`run` until ``stop`` is set or ``seconds`` have passed."""

    def __init__(self, settings: SitlSettings, vehicle: SimVehicle | None = None):
        self.settings = settings
        if vehicle is None:
            env, params = make_env(settings.dynamics)
            vehicle = SimVehicle(env, params, settings.seed, settings.episode)
        self.vehicle = vehicle
        self.clock = Clock(settings.time_scale)
        self.link = Link(f"udpout:{settings.host}:{settings.port}", self.clock, source_system=1, source_component=1,
                         impairment=settings.impairment, seed=settings.seed)
        self.periods = dict(STREAMS)
        self.last_sent = dict.fromkeys(STREAMS, -np.inf)
        self.stop = threading.Event()
        self._event_sent = ""
        self._state_sent = (False, "parked")

    def run(self) -> None:
        dt = float(self.vehicle.params.world.dt_s)
        next_tick = self.clock.now()
        try:
            while not self.stop.is_set():
                now = self.clock.now()
                if self.settings.seconds is not None and now >= self.settings.seconds:
                    return
                for msg in self.link.receive(min(max(next_tick - now, 0.0), dt)):
                    self.handle(msg, self.clock.now())
                now = self.clock.now()
                if now >= next_tick:                     # the step's own time, not when the loop got to it: the
                    self.vehicle.tick(next_tick)         # streams' periods count steps, whatever the loop's jitter
                    self.publish(next_tick)
                    next_tick += dt
                    if next_tick < now - 5 * dt:        # fell behind (a slow machine): do not catch up in a burst
                        next_tick = now + dt
        finally:
            self.link.close()

    # ── incoming ──
    def handle(self, msg, now: float) -> None:
        kind = msg.get_type()
        if kind == "SET_POSITION_TARGET_LOCAL_NED" and msg.coordinate_frame == mavlink.MAV_FRAME_LOCAL_NED:
            self.vehicle.set_target(_setpoint(msg), now)
        elif kind == "COMMAND_LONG":
            self._ack(msg.command, self._command(msg, now), msg)

    def _command(self, msg, now: float) -> int:
        v = self.vehicle
        if msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            ok = v.arm(msg.param1 > 0.5)
        elif msg.command == mavlink.MAV_CMD_DO_SET_MODE:
            mode = next((k for k, m in frames.PX4_MODES.items() if m == (int(msg.param2), int(msg.param3))), None)
            if mode is None or mode == "parked":
                return mavlink.MAV_RESULT_UNSUPPORTED
            ok = v.set_mode(mode, now)
        elif msg.command == mavlink.MAV_CMD_NAV_LAND:
            ok = v.set_mode("land", now)
        elif msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id, interval_us = int(msg.param1), msg.param2
            if msg_id not in STREAMS:
                return mavlink.MAV_RESULT_UNSUPPORTED
            self.periods[msg_id] = STREAMS[msg_id] if interval_us == 0 else (np.inf if interval_us < 0 else interval_us / 1e6)
            ok = True
        else:
            return mavlink.MAV_RESULT_UNSUPPORTED
        return mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_DENIED

    def _ack(self, command: int, result: int, msg) -> None:
        self.link.send(self.link.mav.command_ack_encode(command, result, 0, 0, msg.get_srcSystem(),
                                                        msg.get_srcComponent()))

    # ── outgoing ──
    def _due(self, msg_id: int, now: float) -> bool:
        if now - self.last_sent[msg_id] >= self.periods[msg_id] - 1e-6:
            self.last_sent[msg_id] = now
            return True
        return False

    def publish(self, now: float) -> None:
        """Every stream whose period has come (the position last: it closes a step's burst), a heartbeat also when
        the armed state or the mode changed, and the vehicle's news as STATUSTEXT."""
        v, mav, ms = self.vehicle, self.link.mav, time_boot_ms(now)
        send = self.link.send
        if self._due(mavlink.MAVLINK_MSG_ID_HEARTBEAT, now) or (v.armed, v.mode) != self._state_sent:
            self.last_sent[mavlink.MAVLINK_MSG_ID_HEARTBEAT] = now
            self._state_sent = (v.armed, v.mode)
            send(self.heartbeat())
        if self._due(mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, now):
            send(mav.extended_sys_state_encode(mavlink.MAV_VTOL_STATE_UNDEFINED, self.landed_state()))
        if v.event and v.event != self._event_sent:
            severity = mavlink.MAV_SEVERITY_CRITICAL if v.mode == "crashed" else mavlink.MAV_SEVERITY_WARNING
            send(mav.statustext_encode(severity, v.event.encode()[:50]))
            self._event_sent = v.event
        if self._due(mavlink.MAVLINK_MSG_ID_BATTERY_STATUS, now):
            send(self.pack_status())
            send(self.supercap_status())
        if self._due(mavlink.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT, now):
            send(mav.named_value_float_encode(ms, HARVEST_NAME.encode(), v.harvest_w))
        r_ned = frames.body_frd_to_ned(v.rotation)
        (roll, pitch, yaw), quat = frames.attitude(r_ned)
        rates = frames.FLU_TO_FRD @ v.rates
        if self._due(mavlink.MAVLINK_MSG_ID_ATTITUDE, now):
            send(mav.attitude_encode(ms, roll, pitch, yaw, *rates))
        if self._due(mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, now):
            send(mav.attitude_quaternion_encode(ms, *quat, *rates))
        if self._due(mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR, now):
            for msg in self.distance_sensors(ms, r_ned):
                send(msg)
        if self._due(mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, now):
            p, u = frames.enu_to_ned(v.pos), frames.enu_to_ned(v.vel)
            send(mav.local_position_ned_encode(ms, *p, *u))
        self.link.flush()

    def heartbeat(self):
        v = self.vehicle
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if v.armed else 0)
        main, sub = frames.PX4_MODES.get(v.mode, frames.PX4_MODES["land"])
        status = {"crashed": mavlink.MAV_STATE_EMERGENCY}.get(
            v.mode, mavlink.MAV_STATE_ACTIVE if v.armed else mavlink.MAV_STATE_STANDBY)
        return self.link.mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base,
                                              frames.px4_custom_mode(main, sub), status)

    def landed_state(self) -> int:
        mode = self.vehicle.mode
        if mode == "land":
            return mavlink.MAV_LANDED_STATE_LANDING
        return mavlink.MAV_LANDED_STATE_ON_GROUND if mode in ("landed", "crashed") else mavlink.MAV_LANDED_STATE_IN_AIR

    def distance_sensors(self, ms: int, r_ned: np.ndarray) -> list:
        v = self.vehicle
        dirs = np.asarray(v.env.sensor_directions(v.state), float)
        out = []
        for i, dist_m in enumerate(v.ranges_m()):
            cm = int(np.clip(round(dist_m * 100), RANGE_MIN_CM, RANGE_MAX_CM))
            if i < len(SENSOR_DIRECTIONS):
                orient, quat = frames.FIXED_ORIENTATIONS[i], (0.0, 0.0, 0.0, 0.0)
            else:
                orient, quat = mavlink.MAV_SENSOR_ROTATION_CUSTOM, frames.ray_quaternion(dirs[i], r_ned)
            out.append(self.link.mav.distance_sensor_encode(ms, RANGE_MIN_CM, RANGE_MAX_CM, cm,
                                                            mavlink.MAV_DISTANCE_SENSOR_LASER, i, orient, 255,
                                                            quaternion=quat))
        return out

    def pack_status(self):
        v, unknown = self.vehicle, [65535] * 10
        volts = PACK_EMPTY_V + (PACK_FULL_V - PACK_EMPTY_V) * v.battery_pct / 100.0
        return self.link.mav.battery_status_encode(PACK_ID, mavlink.MAV_BATTERY_FUNCTION_ALL,
                                                   mavlink.MAV_BATTERY_TYPE_LIPO, 32767, [int(volts * 1e3)] + unknown[1:],
                                                   -1, -1, -1, int(round(v.battery_pct)))

    def supercap_status(self):
        v, unknown = self.vehicle, [65535] * 10
        charge = supercap_charge_pct(v.supercap_v, v.circuit)
        return self.link.mav.battery_status_encode(SUPERCAP_ID, mavlink.MAV_BATTERY_FUNCTION_AVIONICS,
                                                   mavlink.MAV_BATTERY_TYPE_UNKNOWN, 32767,
                                                   [int(v.supercap_v * 1e3)] + unknown[1:], -1, -1, -1, int(charge))


def _setpoint(msg) -> dict:
    """A SET_POSITION_TARGET_LOCAL_NED (NED) as the vehicle's set-point (env frame): the parts the type mask gives."""
    out, mask = {}, msg.type_mask
    for name, bits, values in (("pos", 0b111, (msg.x, msg.y, msg.z)), ("vel", 0b111000, (msg.vx, msg.vy, msg.vz)),
                               ("acc", 0b111000000, (msg.afx, msg.afy, msg.afz))):
        if not mask & bits and np.all(np.isfinite(values)):
            out[name] = frames.ned_to_enu(values)
    return out
