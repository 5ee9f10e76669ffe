"""An in-process autopilot behind ``Flight``'s link interface (no UDP): the vehicle side's contract of issue 34 —
starts landed and disarmed at home, LOCAL_POSITION_NED relative to home, OFFBOARD only with a set-point stream
(≥ 2 in the last 0.5 s) and left when it stops for > 0.5 s, NAV_TAKEOFF (ArduPilot, GUIDED), NAV_LAND then a
disarm 2 s after touchdown — as PX4 or ArduPilot, with faults a test can schedule. Lockstep and deterministic: its
:class:`VirtualClock` moves only when ``Flight`` waits for a message (one 50 ms step at a time), so a flight takes
the CPU time it needs, whatever the machine's load, and no wall-clock sleep."""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from piezonav.deploy import frames
from piezonav.deploy.link import time_boot_ms
from piezonav.deploy.telemetry import HARVEST_NAME, PACK_ID

DT = 0.05
KP, KV, A_MAX = 1.0, 2.0, 2.0
PX4_POSCTL = frames.px4_custom_mode(3, 0)
ARDU_STABILIZE = 0


class VirtualClock:
    """Simulated seconds that pass only when :meth:`advance` says (the :class:`~piezonav.deploy.link.Clock` API)."""

    time_scale = math.inf

    def __init__(self):
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def wall(self, sim_s: float) -> float:
        return 0.0

    def advance(self, t: float) -> None:
        self.t = max(self.t, t)


class FakeAutopilot:
    """The link ``Flight`` talks to. ``autopilot``: ``"px4"`` or ``"ardupilot"``; ``harvest``: ``"named"``
    (HARV_PWR), ``"generator"`` (GENERATOR_STATUS) or None; ``refuse``: commands answered DENIED; ``no_ack``: commands
    never answered; ``ranges_cm``: what the 8 DISTANCE_SENSORs say (a function of the step); ``sensors``: their
    layout's orientations (``paper`` or ``body``, :func:`piezonav.deploy.frames.sensor_orientation`);
    ``prompt_heartbeat``: a HEARTBEAT as soon as the armed state or the mode changes (False: only the 1 Hz one, as PX4
    streams it, so "armed" is heard up to a second after the ARM ACK)."""

    def __init__(self, autopilot="px4", harvest="named", refuse=(), no_ack=(), ranges_cm=None,
                 auto_disarm=True, pos=(0.0, 0.0, 0.0), sensors="paper", prompt_heartbeat=True):
        self.clock = VirtualClock()
        self.ardupilot = autopilot == "ardupilot"
        self.enc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.mav = mavlink.MAVLink(None, srcSystem=245, srcComponent=191)
        self.harvest, self.refuse, self.no_ack = harvest, set(refuse), set(no_ack)
        self.ranges_cm = ranges_cm or (lambda step: 400)
        self.auto_disarm = auto_disarm
        self.sensors = sensors
        self.prompt_heartbeat = prompt_heartbeat
        self.pos, self.vel = np.array(pos, float), np.zeros(3)
        self.armed, self.mode = False, ("stabilize" if self.ardupilot else "posctl")
        self.touchdown_t = None
        self.takeoff_z = None
        self.setpoint, self.setpoint_times = None, []
        self.step_t, self.steps = 0.0, 0
        self.commands: list = []        # (command, params) as received
        self.setpoints: list = []       # (t, mask, pos, vel, acc) env-frame (ENU) relative to home
        self.modes: list = []           # (t, mode) each change
        self.schedule: list = []        # (t, fn(self)) faults
        self.dead = False
        self.bytes_sent = self.bytes_received = 0
        self._out: list = []
        self._last_state = None

    # ── the link interface ──
    def send(self, msg) -> None:
        if self.dead:
            return
        kind = msg.get_type()
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            self._setpoint(msg)
        elif kind == "COMMAND_LONG":
            params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
            self.commands.append((msg.command, params))
            if msg.command not in self.no_ack:
                self._emit(self.enc.command_ack_encode(msg.command, self._command(msg.command, params), 0, 0, 245, 191))

    def receive(self, timeout_s: float) -> list:
        """The next step's messages if it comes within ``timeout_s`` (the clock moves to it), else none (the clock
        moves by ``timeout_s``)."""
        deadline = self.clock.now() + max(timeout_s, 1e-6)      # a real clock always moves on
        if self.dead:
            self._out = []
        if self._out:
            out, self._out = self._out, []
            return out
        if self.step_t > deadline:
            self.clock.advance(deadline)
            return []
        self.clock.advance(self.step_t)
        self._tick()
        self.step_t += DT
        out, self._out = self._out, []
        return [] if self.dead else out

    def flush(self) -> None:
        pass

    def close(self) -> None:
        pass

    # ── helpers for tests ──
    def at(self, t: float, fn) -> None:
        """Run ``fn(self)`` once the vehicle's clock reaches ``t`` [s]."""
        self.schedule.append((t, fn))

    def set_mode(self, mode: str) -> None:
        if mode != self.mode:
            self.mode = mode
            self.modes.append((self.step_t, mode))

    @property
    def on_ground(self) -> bool:
        return self.pos[2] <= 1e-3 and self.vel[2] <= 1e-3

    # ── the vehicle ──
    def _emit(self, msg) -> None:
        msg.pack(self.enc)
        self.bytes_sent += len(msg.get_msgbuf())
        self._out.append(msg)

    def _setpoint(self, msg) -> None:
        m = msg.type_mask
        part = {}
        for name, bits, vals in (("pos", 0b111, (msg.x, msg.y, msg.z)), ("vel", 0b111000, (msg.vx, msg.vy, msg.vz)),
                                 ("acc", 0b111000000, (msg.afx, msg.afy, msg.afz))):
            if not m & bits:
                part[name] = frames.ned_to_enu(vals)
        self.setpoint = part
        self.setpoint_times.append(self.step_t)
        self.setpoints.append((self.step_t, m, part.get("pos"), part.get("vel"), part.get("acc")))

    def _command(self, cmd: int, p) -> int:
        ok, no = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED
        if cmd in self.refuse:
            return no
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] > 0.5:
                self.armed = True
            elif self.on_ground:
                self.armed = False
            else:
                return no
            return ok
        if cmd == mavlink.MAV_CMD_DO_SET_MODE:
            return self._set_mode_command(p)
        if cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            if not (self.ardupilot and self.armed and self.mode == "guided"):
                return no
            self.takeoff_z = p[6] if math.isfinite(p[6]) else 2.5
            self.set_mode("takeoff")
            return ok
        if cmd == mavlink.MAV_CMD_NAV_LAND:
            self.set_mode("land")
            return ok
        if cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            return ok
        return mavlink.MAV_RESULT_UNSUPPORTED

    def _set_mode_command(self, p) -> int:
        if self.ardupilot:
            if int(p[1]) != frames.ARDUPILOT_MODES["offboard"]:
                return mavlink.MAV_RESULT_UNSUPPORTED
            self.set_mode("guided")
            return mavlink.MAV_RESULT_ACCEPTED
        if (int(p[1]), int(p[2])) != frames.PX4_MODES["offboard"]:
            return mavlink.MAV_RESULT_UNSUPPORTED
        recent = [t for t in self.setpoint_times if self.step_t - t <= 0.5]
        if len(recent) < 2:
            return mavlink.MAV_RESULT_DENIED
        self.set_mode("offboard")
        return mavlink.MAV_RESULT_ACCEPTED

    def _accel(self) -> np.ndarray:
        if self.mode == "land":
            return KV * (np.array([0.0, 0.0, -0.7]) - self.vel)
        if self.mode == "takeoff":
            z_err = self.takeoff_z - self.pos[2]
            if abs(z_err) < 0.05:
                self.setpoint = {"pos": self.pos.copy(), "vel": np.zeros(3)}
                self.set_mode("guided")
            return KV * (np.array([0.0, 0.0, np.clip(z_err, -1.5, 1.5)]) - self.vel)
        if self.mode in ("offboard", "guided") and self.setpoint:
            sp = self.setpoint
            if self.ardupilot and self.on_ground and "pos" not in sp:
                return np.zeros(3)                    # ArduPilot ignores acceleration targets while landed
            a = np.array(sp.get("acc", np.zeros(3)), float)
            if "vel" in sp:
                a += KV * (sp["vel"] - self.vel)
            if "pos" in sp:
                a += KP * (sp["pos"] - self.pos)
            return a
        return KV * (0.0 - self.vel)                   # hold / position control: brake

    def _physics(self) -> None:
        if self.mode == "offboard" and (not self.setpoint_times or self.step_t - self.setpoint_times[-1] > 0.5):
            self.set_mode("hold")                      # PX4: offboard lost
        if not self.armed:
            return
        a = np.clip(self._accel(), -A_MAX, A_MAX)
        self.vel = self.vel + a * DT
        self.pos = self.pos + self.vel * DT
        if self.pos[2] <= 0.0:
            self.pos[2], self.vel = 0.0, np.zeros(3)
        if self.on_ground and self.mode == "land":
            self.touchdown_t = self.step_t if self.touchdown_t is None else self.touchdown_t
            if self.auto_disarm and self.step_t - self.touchdown_t >= 2.0:
                self.armed = False

    def landed_state(self) -> int:
        if self.on_ground and (not self.armed or self.mode in ("land", "posctl", "stabilize", "offboard", "guided")):
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        return mavlink.MAV_LANDED_STATE_LANDING if self.mode == "land" else mavlink.MAV_LANDED_STATE_IN_AIR

    def _tick(self) -> None:
        for item in [s for s in self.schedule if s[0] <= self.step_t]:
            self.schedule.remove(item)
            item[1](self)
        self._physics()
        self.steps += 1
        self._telemetry()

    def _custom_mode(self) -> int:
        if self.ardupilot:
            return {"guided": 4, "takeoff": 4, "land": 9}.get(self.mode, ARDU_STABILIZE)
        main, sub = frames.PX4_MODES.get(self.mode, (3, 0))
        return frames.px4_custom_mode(main, sub)

    def _telemetry(self) -> None:
        e, ms, n = self.enc, time_boot_ms(self.step_t), self.steps
        state = (self.armed, self.mode, self.landed_state())
        if n % 20 == 1 or (self.prompt_heartbeat and state != self._last_state):
            self._last_state = state
            base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
            ap = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA if self.ardupilot else mavlink.MAV_AUTOPILOT_PX4
            self._emit(e.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, ap, base, self._custom_mode(),
                                          mavlink.MAV_STATE_ACTIVE))
            self._emit(e.extended_sys_state_encode(0, self.landed_state()))
        if n % 10 == 1:
            self._emit(e.battery_status_encode(PACK_ID, 0, 0, 32767, [12000] + [65535] * 9, -1, -1, -1, 90))
        if self.harvest == "named":
            self._emit(e.named_value_float_encode(ms, HARVEST_NAME.encode(), 0.01))
        elif self.harvest == "generator":
            self._emit(e.generator_status_encode(0, 0, 0.0, 0.0, 0.02, 0.0, 0, 0.0, 0, 0, 0))
        for i in range(8):
            orient = frames.sensor_orientation(i, self.sensors)
            self._emit(e.distance_sensor_encode(ms, 4, 400, int(self.ranges_cm(n)), 0, i, orient, 255,
                                                quaternion=[1.0, 0.0, 0.0, 0.0]))
        p, v = frames.enu_to_ned(self.pos), frames.enu_to_ned(self.vel)
        self._emit(e.local_position_ned_encode(ms, *p, *v))
