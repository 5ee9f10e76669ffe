"""``piezonav sitl``: the project's vehicle served as a MAVLink autopilot over UDP (software in the loop).

It behaves as PX4 does toward an offboard computer and a ground station: it identifies as a PX4 quadrotor
(HEARTBEAT at 1 Hz), streams its telemetry in the real messages, frames and units, takes
SET_POSITION_TARGET_LOCAL_NED in ``MAV_FRAME_LOCAL_NED`` and the commands below, and answers each command with
COMMAND_ACK. The physics and the flight modes are :class:`SimVehicle`'s.

**Frames, ground and home** (the contract ``fly`` relies on): the env frame is ENU with its origin at the arena's
centre, the arena ±``arena_half_m`` (5 m) per axis, the ground its floor z = −arena_half_m. The vehicle starts
landed and disarmed on the floor below the episode's start; that point is **home**, and LOCAL_POSITION_NED is
relative to it (PX4's EKF local origin: z = 0 on the ground, −h at height h) — not the arena's centre: a client adds
``home`` (HOME_POSITION x, y, z = 0; the env frame's home is ``SimVehicle.home``) to place it in the arena.

===============================  =========  ==============================================================
message                          rate [Hz]  content
===============================  =========  ==============================================================
HEARTBEAT                        1          MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, armed flag, PX4 custom mode
LOCAL_POSITION_NED               20         position [m] relative to home, velocity [m/s], NED
HOME_POSITION                    0.5        local x, y, z = 0 (home); lat/lon/alt: :data:`HOME_LAT_LON_ALT`
ATTITUDE, ATTITUDE_QUATERNION    20         body FRD → NED (yaw +π/2: the env's body x points East)
DISTANCE_SENSOR × 8              20         the env's 8 rays [cm] in the ``sensors`` layout, VL53L1X: 4–400 cm
                                            (orientations: :mod:`frames`)
BATTERY_STATUS id 0              2          the flight pack: remaining %, voltage (3S, linear 9.9–12.6 V)
BATTERY_STATUS id 1              2          the harvest supercapacitor: voltage [mV], charge % of ½·C·V_out²
NAMED_VALUE_FLOAT ``HARV_PWR``   20         the patches' harvested power [W]
GENERATOR_STATUS                 2          ``power_generated``: the same harvested power [W]; the rest unknown
SYS_STATUS                       1          sensors present/enabled/healthy, pack voltage [mV] and remaining %
EXTENDED_SYS_STATE               1          ``landed_state``: ON_GROUND, TAKEOFF, IN_AIR, LANDING
STATUSTEXT                       on events  crash, leaving the arena, empty battery, offboard lost, landed, disarmed
AUTOPILOT_VERSION                on request capabilities (MAVLink 2, COMMAND_INT, local-NED set-points)
===============================  =========  ==============================================================

Commands (COMMAND_LONG, or COMMAND_INT — MAVLink's form for the commands with a position, NAV_TAKEOFF and NAV_LAND,
which PX4 takes for every command — its x, y, z read as param5–7):
MAV_CMD_COMPONENT_ARM_DISARM (on the ground only), MAV_CMD_DO_SET_MODE (PX4 OFFBOARD — only while a set-point
stream runs, else TEMPORARILY_REJECTED —, AUTO.TAKEOFF, AUTO.LOITER, AUTO.LAND), MAV_CMD_NAV_TAKEOFF (param7: the
altitude, here metres above home — PX4 reads it AMSL —, NaN: PX4's ``MIS_TAKEOFF_ALT`` 2.5 m), MAV_CMD_NAV_LAND,
MAV_CMD_SET_MESSAGE_INTERVAL (any of the streams above), MAV_CMD_REQUEST_MESSAGE (any of them, HOME_POSITION,
AUTOPILOT_VERSION) and MAV_CMD_GET_HOME_POSITION; others are answered UNSUPPORTED. The rates are PX4's order for
an onboard link (its ``mavlink`` module streams LOCAL_POSITION_NED and ATTITUDE at 30–50 Hz, BATTERY_STATUS at
0.5–1 Hz, HOME_POSITION at 0.5 Hz at most); here the sensors report once per env step.

Peers: it sends to ``host:port`` (the offboard computer) and to every peer that has sent to it (a ground station
beside it), from one socket (``listen_port``, PX4 SITL's 14580 from the command line).

Time: by default simulated time runs ``time_scale`` × the wall clock. With ``lockstep`` it advances one env step
per answer from a peer — each set-point or command received is one step, in the order received — so a flight is
the same whatever the load on the machine (the Gazebo ↔ PX4 lockstep idea, here between the vehicle and its
offboard computer); waiting for an answer, it repeats the step's messages once a wall second. A landing is the
autopilot's alone (nothing answers it), so it steps by itself, one step per ``dt`` of wall time, until disarmed.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from piezonav.deploy import frames
from piezonav.deploy.link import Clock, Impairment, Link, StepClock, time_boot_ms
from piezonav.deploy.telemetry import HARVEST_NAME, PACK_ID, SUPERCAP_ID
from piezonav.deploy.vehicle import TAKEOFF_ALT_M, SimVehicle
from piezonav.harvest.circuits.supercap import supercap_charge_pct
from piezonav.nav.env import make_env

#: VL53L1X range limits [cm] (ST datasheet: 4 cm to 4 m in long-distance mode).
RANGE_MIN_CM, RANGE_MAX_CM = 4, 400
#: 3S LiPo terminal voltage at 0 % and 100 % [V] (3.3–4.2 V per cell; assumption: linear in between).
PACK_EMPTY_V, PACK_FULL_V = 9.9, 12.6
#: Home's global position: latitude, longitude [deg], altitude AMSL [m] — PX4 SITL's default home (its
#: ``PX4_HOME_LAT/LON/ALT``, Zürich Irchel park). Assumption: the arena has no geodetic place; this one is PX4's.
HOME_LAT_LON_ALT = (47.397742, 8.545594, 488.0)
#: PX4's flight modes as (main, sub) of ``custom_mode`` (px4_custom_mode.h): :data:`frames.PX4_MODES` and
#: AUTO.TAKEOFF (main 4 AUTO, sub 2 TAKEOFF).
MODES = {**frames.PX4_MODES, "takeoff": (4, 2)}
MSG = mavlink
#: Default stream periods [s] by message id (the table above), in the order each step sends them: the position last.
STREAMS = {MSG.MAVLINK_MSG_ID_HEARTBEAT: 1.0, MSG.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
           MSG.MAVLINK_MSG_ID_HOME_POSITION: 2.0, MSG.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
           MSG.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5, MSG.MAVLINK_MSG_ID_GENERATOR_STATUS: 0.5,
           MSG.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: 0.05, MSG.MAVLINK_MSG_ID_ATTITUDE: 0.05,
           MSG.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 0.05, MSG.MAVLINK_MSG_ID_DISTANCE_SENSOR: 0.05,
           MSG.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.05}
#: SYS_STATUS sensor bits of what the vehicle has: gyro, accelerometer (its attitude), the proximity ring, the
#: battery monitor and the controllers that fly it (all present, enabled and healthy).
SENSORS = (MSG.MAV_SYS_STATUS_SENSOR_3D_GYRO | MSG.MAV_SYS_STATUS_SENSOR_3D_ACCEL | MSG.MAV_SYS_STATUS_SENSOR_PROXIMITY
           | MSG.MAV_SYS_STATUS_SENSOR_BATTERY | MSG.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
           | MSG.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION | MSG.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
           | MSG.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | MSG.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
#: AUTOPILOT_VERSION capabilities: MAVLink 2, COMMAND_INT, SET_POSITION_TARGET_LOCAL_NED.
CAPABILITIES = (MSG.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | MSG.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | MSG.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED)
@dataclass(frozen=True)
class SitlSettings:
    """Where to send, which vehicle and world, how fast (or in lockstep), and how bad the network is."""

    host: str = "127.0.0.1"
    port: int = 14540
    dynamics: str = "point-mass"
    seed: int = 0
    episode: int = 0
    time_scale: float = 1.0
    seconds: float | None = None
    impairment: Impairment = Impairment()
    lockstep: bool = False
    listen_port: int | None = None
    sensors: str = "paper"        # the proximity sensors' layout (:mod:`piezonav.nav.sensors`): the policy's

    def __post_init__(self):
        for name in ("port", "listen_port"):
            value = getattr(self, name)
            if (name == "port" or value is not None) and not (isinstance(value, int) and 1 <= value <= 65535):
                raise ValueError(f"{name} = {value!r} is invalid; allowed: integer in [1, 65535]")
        if self.seconds is not None and not self.seconds > 0:
            raise ValueError(f"seconds = {self.seconds!r} is invalid; allowed: > 0")
        if self.lockstep and self.impairment.active:
            raise ValueError("lockstep = True with an impaired network is invalid; allowed: latency, jitter and loss 0 "
                             "in lockstep (a lost or held-back answer would stall it)")


class Sitl:
    """A :class:`SimVehicle` on a MAVLink link: :meth:`run` until ``stop`` is set or ``seconds`` have passed."""

    def __init__(self, settings: SitlSettings, vehicle: SimVehicle | None = None):
        self.settings = settings
        self.clock = StepClock() if settings.lockstep else Clock(settings.time_scale)
        self.link = Link(f"udpout:{settings.host}:{settings.port}", self.clock, source_system=1, source_component=1,
                         impairment=settings.impairment, seed=settings.seed, peers=True,
                         listen_port=settings.listen_port)
        if vehicle is None:
            env, params = make_env(settings.dynamics, sensors=settings.sensors)
            vehicle = SimVehicle(env, params, settings.seed, settings.episode)
        self.vehicle = vehicle
        self.periods = dict(STREAMS)
        self.last_sent = dict.fromkeys(STREAMS, -np.inf)
        self.stop = threading.Event()
        self.steps = 0                                   # lockstep: env-step periods advanced
        self._event_sent = ""
        self._replies: list = []                         # sent after a command's ACK
        self._state_sent = (False, "parked")

    def run(self) -> None:
        """Serve until stopped: free-running on the clock, or in lockstep."""
        try:
            self._run_lockstep() if self.settings.lockstep else self._run_free()
        finally:
            self.link.close()

    def _run_free(self) -> None:
        dt = float(self.vehicle.params.world.dt_s)
        next_tick = self.clock.now()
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

    def _run_lockstep(self) -> None:
        """One env step per answer (a set-point or a command), in the order received; simulated time is steps × dt.
        Landing (AUTO.LAND, armed) is the autopilot's own: nobody answers it (an offboard computer sends nothing
        while PX4 lands), so with no answer for one step's wall time it steps by itself until it has disarmed."""
        dt = float(self.vehicle.params.world.dt_s)
        self.publish(0.0)
        beat = stepped = time.monotonic()
        while not self.stop.is_set():
            if self.settings.seconds is not None and self.clock.t >= self.settings.seconds:
                return
            wait = max(stepped + dt - time.monotonic(), 0.0) if self._lands() else 0.05
            steps = sum(self.handle(msg, self.clock.t) for msg in self.link.receive(wait))   # every message handled
            if steps:
                stepped = time.monotonic()
            elif self._lands() and time.monotonic() >= stepped + dt:       # its own step, on schedule, no bursts
                steps, stepped = 1, max(stepped + dt, time.monotonic() - dt)
            for _ in range(steps):
                self.steps += 1
                self.clock.t = self.steps * dt
                self.vehicle.tick(self.clock.t)
                self.publish(self.clock.t)
                beat = time.monotonic()
            if time.monotonic() - beat > 1.0:        # nobody answers: still be discoverable, with the whole state
                self.repeat_state(self.clock.t)      # (a client that waits for telemetry before it answers)
                beat = time.monotonic()

    def _lands(self) -> bool:
        """Landing on its own: AUTO.LAND and still armed (it disarms itself on the ground)."""
        return self.vehicle.mode == "land" and self.vehicle.armed

    # ── incoming ──
    def handle(self, msg, now: float) -> bool:
        """Take one message; True when it was an answer (a set-point or a command: a lockstep step)."""
        kind = msg.get_type()
        if kind == "SET_POSITION_TARGET_LOCAL_NED" and msg.coordinate_frame == mavlink.MAV_FRAME_LOCAL_NED:
            self.vehicle.set_target(_setpoint(msg, self.vehicle.home), now)
            return True
        if kind == "COMMAND_LONG":
            params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        elif kind == "COMMAND_INT":                  # every command, as PX4 takes them: x, y, z as param5–7
            params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
        else:
            return False
        self._ack(msg.command, self._command(msg.command, params, now), msg)
        for reply in self._replies:                  # a requested message follows its ACK (MAVLink's order)
            self.link.send(reply)
        self._replies = []
        return True

    def _command(self, command: int, p: tuple, now: float) -> int:
        v, ok = self.vehicle, True
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            ok = v.arm(p[0] > 0.5, now)
        elif command == mavlink.MAV_CMD_DO_SET_MODE:
            mode = next((k for k, m in MODES.items() if m == (int(p[1]), int(p[2]))), None)
            if mode is None or mode == "parked":
                return mavlink.MAV_RESULT_UNSUPPORTED
            if mode == "offboard" and not v.streaming(now):
                return mavlink.MAV_RESULT_TEMPORARILY_REJECTED     # PX4: no offboard signal yet
            ok = v.set_mode(mode, now)
        elif command == mavlink.MAV_CMD_NAV_TAKEOFF:
            ok = v.takeoff(TAKEOFF_ALT_M if math.isnan(p[6]) else float(p[6]))
        elif command == mavlink.MAV_CMD_NAV_LAND:
            ok = v.set_mode("land", now)
        elif command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._set_interval(int(p[0]), p[1])
        elif command in (mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_GET_HOME_POSITION):
            msg_id = int(p[0]) if command == mavlink.MAV_CMD_REQUEST_MESSAGE else mavlink.MAVLINK_MSG_ID_HOME_POSITION
            return self._send_now(msg_id, now)
        else:
            return mavlink.MAV_RESULT_UNSUPPORTED
        return mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_DENIED

    def _set_interval(self, msg_id: int, interval_us: float) -> int:
        if msg_id not in STREAMS:
            return mavlink.MAV_RESULT_UNSUPPORTED
        self.periods[msg_id] = STREAMS[msg_id] if interval_us == 0 else (np.inf if interval_us < 0 else interval_us / 1e6)
        return mavlink.MAV_RESULT_ACCEPTED

    def _send_now(self, msg_id: int, now: float) -> int:
        """MAV_CMD_REQUEST_MESSAGE: the message once, now (a stream's, or AUTOPILOT_VERSION)."""
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self._replies = [self.autopilot_version()]
        elif msg_id in STREAMS:
            self._replies = self.messages(msg_id, now)
        else:
            return mavlink.MAV_RESULT_UNSUPPORTED
        return mavlink.MAV_RESULT_ACCEPTED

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
        v = self.vehicle
        if (v.armed, v.mode) != self._state_sent:
            self.last_sent[mavlink.MAVLINK_MSG_ID_HEARTBEAT] = -np.inf
        if v.event and v.event != self._event_sent:
            severity = mavlink.MAV_SEVERITY_CRITICAL if v.mode == "crashed" else mavlink.MAV_SEVERITY_WARNING
            self.link.send(self.link.mav.statustext_encode(severity, v.event.encode()[:50]))
            self._event_sent = v.event
        for msg_id in STREAMS:
            if self._due(msg_id, now):
                for msg in self.messages(msg_id, now):
                    self.link.send(msg)
        self.link.flush()

    def repeat_state(self, now: float) -> None:
        """Every stream's message once more, at ``now`` (lockstep, while nobody answers): the step's state again."""
        for msg_id in STREAMS:
            for msg in self.messages(msg_id, now):
                self.link.send(msg)
        self.link.flush()

    def messages(self, msg_id: int, now: float) -> list:
        """The messages of one stream at ``now`` (DISTANCE_SENSOR: eight; BATTERY_STATUS: two)."""
        v, mav, ms = self.vehicle, self.link.mav, time_boot_ms(now)
        if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            self._state_sent = (v.armed, v.mode)
            return [self.heartbeat()]
        if msg_id == mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            return [mav.local_position_ned_encode(ms, *frames.enu_to_ned(v.pos - v.home), *frames.enu_to_ned(v.vel))]
        if msg_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
            return [self.home_position(now)]
        if msg_id == mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            return [mav.extended_sys_state_encode(mavlink.MAV_VTOL_STATE_UNDEFINED, self.landed_state())]
        if msg_id == mavlink.MAVLINK_MSG_ID_BATTERY_STATUS:
            return [self.pack_status(), self.supercap_status()]
        if msg_id == mavlink.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT:
            return [mav.named_value_float_encode(ms, HARVEST_NAME.encode(), v.harvest_w)]
        if msg_id == mavlink.MAVLINK_MSG_ID_GENERATOR_STATUS:
            nan = math.nan
            return [mav.generator_status_encode(0, 65535, nan, nan, v.harvest_w, v.supercap_v, 32767, nan, 32767,
                                                0, -1)]
        if msg_id == mavlink.MAVLINK_MSG_ID_SYS_STATUS:
            return [self.sys_status()]
        r_ned = frames.body_frd_to_ned(v.rotation)
        (roll, pitch, yaw), quat = frames.attitude(r_ned)
        rates = frames.FLU_TO_FRD @ v.rates
        if msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE:
            return [mav.attitude_encode(ms, roll, pitch, yaw, *rates)]
        if msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
            return [mav.attitude_quaternion_encode(ms, *quat, *rates)]
        return self.distance_sensors(ms, r_ned)

    def heartbeat(self):
        v = self.vehicle
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if v.armed else 0)
        main, sub = MODES.get(v.mode, MODES["land"])
        status = {"crashed": mavlink.MAV_STATE_EMERGENCY}.get(
            v.mode, mavlink.MAV_STATE_ACTIVE if v.armed else mavlink.MAV_STATE_STANDBY)
        return self.link.mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base,
                                              frames.px4_custom_mode(main, sub), status)

    def landed_state(self) -> int:
        """PX4's land detector: on the ground, taking off, landing, or in the air."""
        v = self.vehicle
        if v.on_ground or v.mode == "crashed":
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        return {"takeoff": mavlink.MAV_LANDED_STATE_TAKEOFF, "land": mavlink.MAV_LANDED_STATE_LANDING}.get(
            v.mode, mavlink.MAV_LANDED_STATE_IN_AIR)

    def home_position(self, now: float):
        """HOME_POSITION: the local origin (x, y, z = 0) and :data:`HOME_LAT_LON_ALT`; level, no approach."""
        lat, lon, alt = HOME_LAT_LON_ALT
        return self.link.mav.home_position_encode(int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1e3)),
                                                  0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
                                                  int(now * 1e6))

    def sys_status(self):
        """SYS_STATUS: the sensors it has (all healthy), the pack's voltage [mV] and remaining %."""
        v = self.vehicle
        volts = PACK_EMPTY_V + (PACK_FULL_V - PACK_EMPTY_V) * v.battery_pct / 100.0
        return self.link.mav.sys_status_encode(SENSORS, SENSORS, SENSORS, 0, int(volts * 1e3), -1,
                                               int(round(v.battery_pct)), 0, 0, 0, 0, 0, 0)

    def autopilot_version(self):
        """AUTOPILOT_VERSION: :data:`CAPABILITIES`; versions unknown (0), uid 1."""
        return self.link.mav.autopilot_version_encode(CAPABILITIES, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 1)

    def distance_sensors(self, ms: int, r_ned: np.ndarray) -> list:
        v = self.vehicle
        dirs = np.asarray(v.env.sensor_directions(v.state), float)
        out = []
        for i, dist_m in enumerate(v.ranges_m()):
            cm = int(np.clip(round(dist_m * 100), RANGE_MIN_CM, RANGE_MAX_CM))
            orient = frames.sensor_orientation(i, v.env.sensors)
            steered = orient == mavlink.MAV_SENSOR_ROTATION_CUSTOM      # the paper layout's goal and velocity rays
            quat = frames.ray_quaternion(dirs[i], r_ned) if steered else (0.0, 0.0, 0.0, 0.0)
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


def _setpoint(msg, home_enu: np.ndarray) -> dict:
    """A SET_POSITION_TARGET_LOCAL_NED (NED, position relative to home) as the vehicle's set-point (env frame): the
    parts the type mask gives."""
    out, mask = {}, msg.type_mask
    for name, bits, values in (("pos", 0b111, (msg.x, msg.y, msg.z)), ("vel", 0b111000, (msg.vx, msg.vy, msg.vz)),
                               ("acc", 0b111000000, (msg.afx, msg.afy, msg.afz))):
        if not mask & bits and np.all(np.isfinite(values)):
            out[name] = frames.ned_to_enu(values) + (home_enu if name == "pos" else 0.0)
    return out
