"""``piezonav fly``: a trained policy flying a MAVLink vehicle from the ground and back, in offboard mode at 20 Hz.

The flight is a sequence of phases (:mod:`piezonav.deploy.phases`, one transition table):

* **connect** — the autopilot's heartbeat (it fixes the source, :mod:`~piezonav.deploy.telemetry`).
* **preflight** — MAV_CMD_SET_MESSAGE_INTERVAL for each stream, each checked for its COMMAND_ACK and resent
  (a refusal or no answer is logged, not fatal: the autopilot may stream at its own rate — what guards the flight
  is that every part of the observation must then arrive, and stay fresh); every part heard; the vehicle disarmed
  and on the ground.
* **arm** — PX4: set-points streamed first (a hold on the ground for ``prestream_s``; PX4 refuses OFFBOARD without
  a ≥ 2 Hz stream), then MAV_CMD_COMPONENT_ARM_DISARM, the stream kept up until a heartbeat says armed (PX4's comes
  at 1 Hz).
* **offboard** — MAV_CMD_DO_SET_MODE OFFBOARD (ArduPilot: GUIDED).
* **takeoff** — to the episode's start altitude. PX4: by set-points in OFFBOARD (velocity set-points
  K·(target − position), at most :data:`TAKEOFF_SPEED_MPS`): one mode from the ground to the landing, so that any
  mode change the vehicle reports is the pilot's, and no AUTO.TAKEOFF → OFFBOARD hand-over; ArduPilot:
  MAV_CMD_NAV_TAKEOFF in GUIDED (ArduPilot ignores acceleration targets while landed).
* **mission** — each cycle the observation from the newest telemetry (:meth:`DroneNavEnv.observation`), the
  policy's action, the checks of :mod:`piezonav.deploy.safety` (the envelope one stopping distance ahead), and the
  action's acceleration as a SET_POSITION_TARGET_LOCAL_NED (``MAV_FRAME_LOCAL_NED``, :data:`frames.MASK_ACCEL`).
  A cycle starts when a new LOCAL_POSITION_NED arrives, at the latest 1.5 periods after the last. It ends at the
  goal (the env's goal radius) or after ``seconds``.
* **hold** — after a failsafe: position set-points (velocity 0) where the vehicle was, for ``hold_s``.
* **land** — MAV_CMD_NAV_LAND (heading kept, in place), until EXTENDED_SYS_STATE says ON_GROUND or it disarms.
* **disarm** — the vehicle's own disarm awaited (PX4 ``COM_DISARM_LAND``, 2 s), else MAV_CMD_COMPONENT_ARM_DISARM 0;
  confirmed by a heartbeat.

**Frames.** The env frame is ENU with its origin at the arena's centre; LOCAL_POSITION_NED is relative to the
EKF's local origin (home, on the ground). ``origin``: home's position in the env frame — by default (the CLI) the
floor point below the episode's start (:func:`piezonav.deploy.vehicle.world_home`), where ``piezonav sitl`` puts
the vehicle; the take-off altitude is that episode's start (:func:`world_start`).

**Every exit lands or says why not.** Ctrl-C or an exception in any phase after arming is a ``failsafe`` event
(hold, land, disarm); a lost heartbeat is ``lost`` (the autopilot's own failsafe takes over; not landed by us); the
vehicle leaving OFFBOARD not by our command is ``pilot`` (we stop commanding at once and do not land).
"""

from __future__ import annotations

import csv
import functools
import math
import os
import time
from dataclasses import dataclass, field

import jax
import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from piezonav.deploy import frames, phases
from piezonav.deploy.flight_policy import FlightPolicy
from piezonav.deploy.link import Clock, Impairment, Link, time_boot_ms
from piezonav.deploy.safety import Envelope, Limits, action_failure, telemetry_failure
from piezonav.deploy.telemetry import Telemetry
from piezonav.episodes import eval_episode_keys
from piezonav.validation import require_int_range, require_range

#: The streams the runtime asks for and their rates [Hz] (position, attitude and ranges at the loop's rate).
REQUESTED_HZ = {mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 20.0, mavlink.MAVLINK_MSG_ID_ATTITUDE: 20.0,
                mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR: 20.0, mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 2.0,
                mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0}
LOG_COLUMNS = ("vehicle_time_s", "x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps", "ax_sp_mps2", "ay_sp_mps2", "az_sp_mps2",
               "battery_pct", "supercap_v", "harvest_mw", "goal_distance_m", "phase", "event")
#: A position hold with a zero velocity target (bits set = ignored: acceleration, yaw rate): damped, where a bare
#: position target leaves the damping to the autopilot.
MASK_HOLD = frames.MASK_POSITION & ~(mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
                                     | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE)
#: A velocity set-point (position, acceleration and yaw rate ignored): the take-off's climb.
MASK_VEL = (MASK_HOLD | mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
            | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE)
#: Largest climb speed of the take-off [m/s] (PX4's ``MPC_TKO_SPEED`` default, 1.5 m/s) and the gain from height
#: error to climb speed [1/s] (assumption: 1/s, the sitl's position gain; 1.5 m/s from 1.5 m below on).
TAKEOFF_SPEED_MPS, TAKEOFF_GAIN = 1.5, 1.0
#: Take-off height when no start altitude is given [m above home] (PX4's ``MIS_TAKEOFF_ALT`` default, 2.5 m).
DEFAULT_TAKEOFF_M = 2.5
#: The take-off is complete within this height [m] of its target and below this speed [m/s] (the env's goal radius,
#: 0.5 m: the precision the policy is trained to reach; assumption: 0.3 m/s is "still"), or once the climb is over and
#: the vehicle has been still for :data:`TAKEOFF_SETTLE_S` [s] within :data:`TAKEOFF_NEAR_M` [m] (an autopilot's
#: altitude loop may settle off the target: the sitl's velocity integral, 0.5–0.7 m measured; the policy flies on from
#: there). Assumptions.
TAKEOFF_TOL_M, TAKEOFF_TOL_MPS, TAKEOFF_SETTLE_S, TAKEOFF_NEAR_M = 0.5, 0.3, 1.0, 1.0
#: How long the vehicle may take to disarm itself once on the ground [s] before we disarm it (PX4's
#: ``COM_DISARM_LAND`` default 2 s, plus a margin of 1 s).
SELF_DISARM_S = 3.0
#: Resends of a command without its COMMAND_ACK (the first send included; every 0.5 s; assumption).
COMMAND_TRIES = 4


class FlightError(Exception):
    """The flight could not start (no vehicle, incomplete telemetry, a refused command): nothing was flown."""


@dataclass(frozen=True)
class FlySettings:
    """The runtime's settings (simulated seconds: a simulated vehicle may run ``time_scale`` × real time)."""

    connect: str = "udp:127.0.0.1:14540"
    seconds: float = 30.0
    rate_hz: float = 20.0
    prestream_s: float = 1.0
    hold_s: float = 1.0
    land_timeout_s: float = 30.0
    takeoff_timeout_s: float = 15.0      # beyond the ramp's own time (height / TAKEOFF_SPEED_MPS)
    connect_timeout_s: float = 10.0
    time_scale: float = 1.0
    limits: Limits = field(default_factory=Limits)
    log: str | None = None
    target_system: int | None = None     # fly only with this system's autopilot (None: the first one heard)

    def __post_init__(self):
        if self.target_system is not None:
            require_int_range("target_system", self.target_system, 1, 255)
        require_range("seconds", self.seconds, 0.1, 86_400.0)
        require_range("rate_hz", self.rate_hz, 1.0, 100.0)
        for name in ("prestream_s", "hold_s", "land_timeout_s", "takeoff_timeout_s", "connect_timeout_s"):
            require_range(name, getattr(self, name), 0.0, 3_600.0)


@dataclass
class FlightResult:
    outcome: str                 # "goal", "time", "failsafe", "lost", "pilot", "vehicle", "refused", "unconfirmed"
    reason: str                  # the first event that was not ``ok`` (or how the mission ended)
    steps: int                   # set-points the policy sent
    flight_s: float              # time from OFFBOARD to the end [s], by the vehicle's clock (its time_boot_ms)
    goal_distance_m: float
    landed: bool
    disarmed: bool = False       # the vehicle confirmed disarmed at the end (by its heartbeat)
    bytes_sent: int = 0
    bytes_received: int = 0
    rows: list = field(default_factory=list)
    sent_wall_s: list = field(default_factory=list)    # wall-clock times of the policy's set-points [s]
    ignored: int = 0             # messages not from the autopilot, left out (:attr:`Telemetry.ignored`)
    phases: list = field(default_factory=list)         # each transition: phase, event, next, reason, vehicle time

    @property
    def reached_goal(self) -> bool:
        return self.outcome == "goal"

    @property
    def ok(self) -> bool:
        return self.outcome in ("goal", "time") and self.landed and self.disarmed

    @property
    def ending(self) -> str:
        """How the flight ended: the reason of the last transition (disarmed, or why not)."""
        return self.phases[-1]["reason"] if self.phases else ""

    @property
    def phase_names(self) -> list[str]:
        """The phases flown, in order."""
        return [p["phase"] for p in self.phases]


def _point(name: str, value) -> np.ndarray:
    p = np.asarray(value, float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{name} = {value!r} is invalid; allowed: three finite numbers X,Y,Z in metres")
    return p


def _result_name(result: int | None) -> str:
    return "no COMMAND_ACK" if result is None else mavlink.enums["MAV_RESULT"][result].name


@functools.cache
def _reset(env):
    return jax.jit(env.reset)


def world_start(env, params, seed: int, episode: int) -> np.ndarray:
    """The start [m, env frame] of evaluation ``episode`` of ``seed`` (the world ``piezonav sitl --world`` serves)."""
    require_int_range("episode", episode, 0, 9_999)
    return np.asarray(_reset(env)(eval_episode_keys(seed, episode + 1)[episode], params)[1].pos, float)



class Flight:
    """One flight of ``policy`` toward ``goal`` (env frame, m) over ``link`` (default: a :class:`Link` to
    ``settings.connect``), home at ``origin`` (env frame; default the env frame's origin), taking off to the env
    frame's ``takeoff_z`` [m] (default :data:`DEFAULT_TAKEOFF_M` above home)."""

    def __init__(self, policy: FlightPolicy, settings: FlySettings, goal, origin=None, takeoff_z=None,
                 impairment: Impairment | None = None, link=None):
        self.policy, self.settings = policy, settings
        self.goal = _point("goal", goal)
        self.origin = _point("origin", (0.0, 0.0, 0.0) if origin is None else origin)
        self.takeoff_z = self.origin[2] + DEFAULT_TAKEOFF_M if takeoff_z is None else float(takeoff_z)
        world = policy.params.world
        fence = settings.limits.fence_m or float(world.arena_half_m)
        self.envelope = Envelope(fence, float(policy.params.common.max_accel_mps2), float(self.origin[2]),
                                 settings.limits.floor_clearance_m,
                                 reaction_s=settings.limits.reaction_s(policy.env.dynamics, settings.rate_hz))
        low = self.origin[2] + settings.limits.floor_clearance_m
        if not low <= self.takeoff_z <= fence:
            raise ValueError(f"takeoff_z = {self.takeoff_z:g} is invalid; allowed: [{low:g}, {fence:g}] m (above the "
                             f"ground + clearance, inside the fence)")
        self.clock = link.clock if link is not None else Clock(settings.time_scale)
        self.link = link or Link(settings.connect, self.clock, source_system=245,
                                 source_component=mavlink.MAV_COMP_ID_ONBOARD_COMPUTER, impairment=impairment)
        self.tm = Telemetry(target_system=settings.target_system, origin_enu=self.origin.copy(),
                            sensor_range_m=float(world.sensor_range_m), sensor_layout=policy.env.sensors)
        self.target = (1, 1)
        self.rows: list = []
        self.sent_wall_s: list = []
        self.transitions: list = []
        self.entries: dict = {}
        self.steps = 0
        self.phase = "connect"
        self.outcome, self.reason = None, ""
        self.landed = self.disarmed = False
        self.expect_offboard = False          # we put it in OFFBOARD/GUIDED and have not commanded it out
        self._heartbeat_t = -math.inf
        self._acks: dict = {}
        self.offboard_t = math.inf
        self._vehicle_t = [None, None]        # vehicle clock at OFFBOARD and at the end [s]
        self._setpoint = None                 # the last set-point, repeated while a command or the arming waits
        self._setpoint_t = -math.inf          # when it was sent [s, our clock]

    @property
    def period(self) -> float:
        return 1.0 / self.settings.rate_hz

    @property
    def ardupilot(self) -> bool:
        return self.tm.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA

    # ── the link ──
    def pump(self, timeout_s: float) -> int:
        """Read what has arrived (waiting up to ``timeout_s``); keep our heartbeat going; new positions heard."""
        before = self.tm.position_count
        for msg in self.link.receive(timeout_s):
            if self.tm.update(msg, self.clock.now()) and msg.get_type() == "COMMAND_ACK":
                self._acks[msg.command] = msg.result
        self.target = self.tm.source or self.target
        if self.clock.now() - self._heartbeat_t >= 1.0:
            self._heartbeat_t = self.clock.now()
            self.link.send(self.link.mav.heartbeat_encode(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID,
                                                          0, 0, mavlink.MAV_STATE_ACTIVE))
        return self.tm.position_count - before

    def idle(self, duration_s: float) -> None:
        """Take telemetry for ``duration_s``."""
        end = self.clock.now() + duration_s
        while self.clock.now() < end:
            self.pump(end - self.clock.now())

    def wait_until(self, done, timeout_s: float, stream: bool = False) -> bool:
        """Take telemetry until ``done()`` (True) or ``timeout_s`` has passed (False); with ``stream``, the set-point
        stream kept up meanwhile (:meth:`keep_stream`)."""
        end = self.clock.now() + timeout_s
        while not done():
            if self.clock.now() > end:
                return False
            if stream:
                self.keep_stream()
            self.pump(0.05)
        return True

    def keep_stream(self) -> None:
        """The last set-point again once a period has passed since it was sent: PX4 refuses OFFBOARD, or leaves it,
        when the stream pauses for COM_OF_LOSS_T, and its heartbeat says "armed" up to a second after the ARM ACK."""
        if self._setpoint is not None and self.clock.now() - self._setpoint_t >= self.period:
            self.send_setpoint(*self._setpoint)

    def next_cycle(self, last: float) -> float:
        """Wait for a new LOCAL_POSITION_NED, at most until 1.5 periods after ``last``; the cycle's time."""
        while True:
            got = self.pump(max(last + 1.5 * self.period - self.clock.now(), 0.0))
            if got or self.clock.now() - last >= 1.5 * self.period:
                return self.clock.now()

    def command_result(self, command: int, *params: float) -> int | None:
        """Send a COMMAND_LONG (up to :data:`COMMAND_TRIES` times, every 0.5 s) until its COMMAND_ACK, the set-point
        stream kept up meanwhile (PX4 leaves or refuses OFFBOARD when it pauses); the ACK's result, None if none."""
        self._acks.pop(command, None)
        end, sent = self.clock.now() + 0.5 * COMMAND_TRIES, -math.inf
        p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        while command not in self._acks and self.clock.now() < end:
            self.keep_stream()                    # before the command: OFFBOARD is judged on the stream it finds
            if self.clock.now() - sent >= 0.5:
                self.link.send(self.link.mav.command_long_encode(*self.target, command, 0, *p))
                sent = self.clock.now()
            self.pump(0.02)
        return self._acks.get(command)

    def command(self, command: int, *params: float) -> bool:
        """:meth:`command_result` is MAV_RESULT_ACCEPTED."""
        return self.command_result(command, *params) == mavlink.MAV_RESULT_ACCEPTED

    def send_setpoint(self, mask: int, pos=None, acc=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0)) -> None:
        """A SET_POSITION_TARGET_LOCAL_NED: ``pos`` [m, env frame, sent relative to home], ``vel`` [m/s], ``acc``
        [m/s²] (env frame), the env's heading; ``mask`` says which are meant."""
        pos = self.origin if pos is None else np.asarray(pos, float)
        self._setpoint, self._setpoint_t = (mask, pos, acc, vel), self.clock.now()
        p, v, a = frames.enu_to_ned(pos - self.origin), frames.enu_to_ned(vel), frames.enu_to_ned(acc)
        self.link.send(self.link.mav.set_position_target_local_ned_encode(
            time_boot_ms(self.clock.now()), *self.target, mavlink.MAV_FRAME_LOCAL_NED, mask, *p, *v, *a,
            frames.ENV_YAW_NED, 0.0))

    # ── the policy ──
    def observation(self) -> np.ndarray:
        tm = self.tm
        return self.policy.observe(self.goal, tm.pos_enu, tm.vel_enu, tm.battery_pct, tm.ranges, tm.harvest_w)

    def check(self, floor: bool = True) -> str | None:
        """:func:`telemetry_failure` now, in the envelope (its floor when ``floor``)."""
        return telemetry_failure(self.tm, self.clock.now(), self.settings.limits, self.envelope, floor)

    def decide(self) -> tuple[np.ndarray | None, str | None]:
        """The acceleration set-point [m/s², env frame] for now, or why there is none."""
        why = self.check()
        if why:
            return None, why
        try:
            action = self.policy.act(self.observation())
        except Exception as exc:             # whatever the policy's runtime raises, the vehicle lands
            return None, f"policy failed: {type(exc).__name__}: {exc}"
        env = self.policy.env
        why = action_failure(action, env.discrete, env.num_actions, env.action_size)
        return (None, why) if why else (self.policy.accel_enu(action), None)

    def _policy_answers(self) -> str | None:
        """The policy's first action on the ground (it compiles now, not in the air), or why it gives none."""
        try:
            action = self.policy.act(self.observation())
        except Exception as exc:
            return f"policy failed: {type(exc).__name__}: {exc}"
        env = self.policy.env
        why = action_failure(action, env.discrete, env.num_actions, env.action_size)
        if why is None:
            self.policy.accel_enu(action)
        return why

    def airborne_event(self) -> tuple[str, str] | None:
        """``lost`` (no heartbeat), ``vehicle`` (it disarmed) or ``pilot`` (it left OFFBOARD not by our command)."""
        tm, most = self.tm, self.settings.limits.heartbeat_s
        age = self.clock.now() - tm.heartbeat_t
        if age > most:
            return "lost", (f"heartbeat lost ({age:.2f} s > {most:g} s): the link is gone, the autopilot's own failsafe "
                            f"takes over (PX4 COM_OF_LOSS_T, COM_OBL_RC_ACT; ArduPilot FS_GCS_ENABLE)")
        if tm.heartbeat_t <= self.offboard_t:
            return None
        if not tm.armed:
            return "vehicle", f"the vehicle disarmed by itself ({tm.status_text or 'no reason given'})"
        if self.expect_offboard and not tm.offboard:
            return "pilot", (f"the vehicle left {'GUIDED' if self.ardupilot else 'OFFBOARD'} not by our command "
                             f"(custom_mode {tm.custom_mode}): the pilot has it, we stop commanding")
        return None

    def log(self, acc, event: str = "") -> None:
        tm = self.tm
        p = tm.pos_enu if tm.pos_enu is not None else np.full(3, np.nan)
        v = tm.vel_enu if tm.vel_enu is not None else np.full(3, np.nan)
        a = np.full(3, np.nan) if acc is None else acc
        t = tm.vehicle_time_s if tm.vehicle_time_s is not None else math.nan
        harvest = None if tm.harvest_w is None else round(tm.harvest_w * 1e3, 4)
        self.rows.append([round(t, 4), *np.round(p, 4), *np.round(v, 4), *np.round(a, 4), tm.battery_pct,
                          tm.supercap_v, harvest, round(self.goal_distance(), 4), self.phase, event])

    def goal_distance(self) -> float:
        return math.inf if self.tm.pos_enu is None else float(np.linalg.norm(self.goal - self.tm.pos_enu))

    # ── the phases (each returns its event and why; :mod:`piezonav.deploy.phases` says what follows) ──
    def _phase_connect(self) -> tuple[str, str]:
        s = self.settings
        if not self.wait_until(lambda: self.tm.heartbeat_t is not None, s.connect_timeout_s):
            heard = self.tm.ignored_summary()
            return "refuse", (f"no autopilot heartbeat from {s.connect} within {s.connect_timeout_s:g} s"
                              + (f"; heard only {heard}" if heard else ""))
        name = mavlink.enums["MAV_AUTOPILOT"][self.tm.autopilot].name
        return "ok", f"autopilot {self.tm.source[0]}:{self.tm.source[1]} ({name})"

    def request_streams(self) -> list[str]:
        """SET_MESSAGE_INTERVAL for each of :data:`REQUESTED_HZ`, each until its COMMAND_ACK; the refused ones
        (logged: the flight goes on with what the autopilot streams by itself, the telemetry checks decide)."""
        refused = []
        for msg_id, hz in REQUESTED_HZ.items():
            result = self.command_result(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)
            if result != mavlink.MAV_RESULT_ACCEPTED:
                name = mavlink.mavlink_map[msg_id].msgname
                refused.append(f"{name} {_result_name(result)}")
                self.log(None, f"stream {name} at {hz:g} Hz: {_result_name(result)}; flying on the autopilot's own rate")
        return refused

    def _phase_preflight(self) -> tuple[str, str]:
        s, tm = self.settings, self.tm
        refused = self.request_streams()
        if not self.wait_until(lambda: tm.complete() or tm.sensor_mismatch(), s.connect_timeout_s):
            return "refuse", f"incomplete telemetry within {s.connect_timeout_s:g} s: no {tm.missing()}"
        if tm.sensor_mismatch():
            return "refuse", tm.sensor_mismatch()
        if tm.armed:
            return "refuse", "the vehicle is already armed (someone else flies it)"
        if tm.landed_state not in (mavlink.MAV_LANDED_STATE_ON_GROUND, mavlink.MAV_LANDED_STATE_UNDEFINED):
            state = mavlink.enums["MAV_LANDED_STATE"][tm.landed_state].name
            return "refuse", f"the vehicle is not on the ground ({state}); fly takes off from the ground"
        why = self.check(floor=False) or self._policy_answers()
        if why:
            return "refuse", f"before take-off: {why}"
        env = self.envelope
        v_max = float(self.policy.params.common.v_max_mps)
        return "ok", (f"telemetry complete{'; refused streams: ' + ', '.join(refused) if refused else ''}; envelope: "
                      f"fence {env.fence_m:g} m at the stopping point, braking {env.max_accel_mps2:g} m/s² after "
                      f"{env.reaction_s:.2f} s ({v_max * env.reaction_s + env.stopping_distance(v_max):.2f} m from "
                      f"v_max {v_max:g} m/s), floor {env.floor_z:g} m + {env.clearance_m:g} m")

    def _phase_arm(self) -> tuple[str, str]:
        if not self.ardupilot:                # PX4: the set-point stream first (OFFBOARD needs it)
            ground, end = self.tm.pos_enu.copy(), self.clock.now() + self.settings.prestream_s
            while self.clock.now() < end:
                self.send_setpoint(MASK_HOLD, pos=ground)
                self.idle(self.period)
        result = self.command_result(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            return "refuse", f"the vehicle refused to arm ({_result_name(result)}; {self.tm.status_text or 'no reason'})"
        if not self.wait_until(lambda: self.tm.armed, self.settings.limits.heartbeat_s, stream=not self.ardupilot):
            return "refuse", "arming accepted, but no heartbeat says armed"
        return "ok", "armed"

    def _phase_offboard(self) -> tuple[str, str]:
        if self.ardupilot:
            mode, name = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, frames.ARDUPILOT_MODES["offboard"], 0), "GUIDED"
        else:
            mode, name = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, *frames.PX4_MODES["offboard"]), "OFFBOARD"
        result = self.command_result(mavlink.MAV_CMD_DO_SET_MODE, *mode)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            return "refuse", f"the vehicle refused {name} ({_result_name(result)})"
        self.offboard_t, self.expect_offboard = self.clock.now(), True
        self._vehicle_t[0] = self.tm.vehicle_time_s
        return "ok", name

    def _takeoff_setpoint(self, start: np.ndarray) -> None:
        """PX4: the climb's velocity set-point: K·(target − position) per axis (the start's x, y; the take-off z),
        at most :data:`TAKEOFF_SPEED_MPS` — the autopilot's velocity loop (PI) then settles on the target exactly,
        where a position set-point leaves it whatever offset its own loops keep."""
        target = np.array([start[0], start[1], self.takeoff_z])
        vel = np.clip(TAKEOFF_GAIN * (target - self.tm.pos_enu), -TAKEOFF_SPEED_MPS, TAKEOFF_SPEED_MPS)
        self.send_setpoint(MASK_VEL, vel=vel)

    def _phase_takeoff(self) -> tuple[str, str]:
        start, t0 = self.tm.pos_enu.copy(), self.clock.now()
        height = self.takeoff_z - self.origin[2]
        if self.ardupilot and not self.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 0.0, math.nan, math.nan,
                                               math.nan, height):
            return "failsafe", "the vehicle refused NAV_TAKEOFF"
        climb_s = abs(self.takeoff_z - start[2]) / TAKEOFF_SPEED_MPS
        timeout, last, moving_t = climb_s + self.settings.takeoff_timeout_s, self.clock.now(), self.clock.now()
        while True:
            why = self.check(floor=False)
            event = self.airborne_event() or (("failsafe", why) if why else None)
            if event:
                return event
            tm, off = self.tm, abs(self.tm.pos_enu[2] - self.takeoff_z)
            still = np.linalg.norm(tm.vel_enu) < TAKEOFF_TOL_MPS
            moving_t = moving_t if still else self.clock.now()
            settled = self.clock.now() - t0 > climb_s and self.clock.now() - moving_t >= TAKEOFF_SETTLE_S
            if still and (off < TAKEOFF_TOL_M or (off < TAKEOFF_NEAR_M and settled)):
                return "ok", (f"at z {tm.pos_enu[2]:.2f} m ({tm.pos_enu[2] - self.origin[2]:.2f} m above home; target "
                              f"{height:.2f} m) after {last - t0:.2f} s")
            if self.clock.now() - t0 > timeout:
                return "failsafe", f"take-off not completed within {timeout:.1f} s (z {tm.pos_enu[2]:.2f} m)"
            if not self.ardupilot:
                self._takeoff_setpoint(start)
            self.log(None)
            last = self.next_cycle(last)

    def _phase_mission(self) -> tuple[str, str]:
        t0 = last = self.clock.now()
        while self.clock.now() - t0 < self.settings.seconds:
            last = self.next_cycle(last)
            event = self.airborne_event()
            if event:
                return event
            acc, why = self.decide()
            if why:
                return "failsafe", why
            self.send_setpoint(frames.MASK_ACCEL, acc=acc)
            self.sent_wall_s.append(time.monotonic())
            self.steps += 1
            self.log(acc)
            if self.goal_distance() <= float(self.policy.params.world.goal_radius_m):
                self.outcome = "goal"
                return "ok", f"goal reached ({self.goal_distance():.2f} m)"
        self.outcome = "time"
        return "ok", f"{self.settings.seconds:g} s flown"

    def _phase_hold(self) -> tuple[str, str]:
        pos = self.tm.pos_enu.copy() if self.tm.pos_enu is not None else self.origin
        end = self.clock.now() + self.settings.hold_s
        while self.clock.now() < end:
            event = self.airborne_event()
            if event:
                return event
            self.send_setpoint(MASK_HOLD, pos=pos)
            self.idle(self.period)
        return "ok", f"held {self.settings.hold_s:g} s at {np.round(pos, 2).tolist()} m"

    def _phase_land(self) -> tuple[str, str]:
        self.expect_offboard = False
        # yaw NaN: keep the heading; latitude, longitude NaN: land where it is (MAVLink common.xml, MAV_CMD_NAV_LAND)
        if not self.command(mavlink.MAV_CMD_NAV_LAND, 0.0, 0.0, 0.0, math.nan, math.nan, math.nan, 0.0):
            event = self.airborne_event()
            return event if event and event[0] == "lost" else ("failsafe", "NAV_LAND not acknowledged")
        if self.wait_until(lambda: not self.tm.armed or self.tm.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
                           or self.clock.now() - self.tm.heartbeat_t > self.settings.limits.heartbeat_s,
                           self.settings.land_timeout_s):
            event = self.airborne_event()
            if event and event[0] == "lost":
                return event
            self.landed = True
            return "ok", "landed" + ("" if self.tm.armed else " (disarmed)")
        return "unconfirmed", f"landing not confirmed within {self.settings.land_timeout_s:g} s"

    def _phase_disarm(self) -> tuple[str, str]:
        tm, entered = self.tm, self.tm.heartbeat_t
        if not self.wait_until(lambda: tm.heartbeat_t > entered, self.settings.limits.heartbeat_s):
            return "lost", "no heartbeat to confirm the disarm: the autopilot's own failsafe takes over"
        if tm.armed and self.landed:
            self.wait_until(lambda: not tm.armed, SELF_DISARM_S)
        if tm.armed:
            if tm.landed_state not in (mavlink.MAV_LANDED_STATE_ON_GROUND, mavlink.MAV_LANDED_STATE_UNDEFINED):
                return "unconfirmed", "still armed and not on the ground: not disarmed (it would fall)"
            heard = tm.heartbeat_t
            self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
            self.wait_until(lambda: tm.heartbeat_t > heard and not tm.armed, 2.0)
        if tm.armed:
            return "unconfirmed", "the vehicle is still armed"
        self.disarmed = True
        return "ok", "disarmed (its heartbeat says so)"

    # ── the flight ──
    def _run_phase(self, phase: str) -> tuple[str, str]:
        """One phase: its event; Ctrl-C and any exception are a ``failsafe`` event."""
        self.phase = phase
        self.entries[phase] = self.entries.get(phase, 0) + 1
        if self.entries[phase] > phases.MAX_ENTRIES:
            return "unconfirmed", f"{phase} tried {phases.MAX_ENTRIES} times"
        try:
            return getattr(self, f"_phase_{phase}")()
        except KeyboardInterrupt:
            return "failsafe", f"interrupted by the user (Ctrl-C) in {phase}"
        except Exception as exc:             # the pump, the log, the policy: whatever fails, the table decides
            return "failsafe", f"{type(exc).__name__} in {phase}: {exc}"

    def _transition(self, phase: str, event: str, reason: str) -> str:
        nxt = phases.next_phase(phase, event)
        if event != "ok" and (self.outcome in (None, "goal", "time")
                              or (event in phases.OVERRIDING and self.outcome == "failsafe")):
            self.outcome, self.reason = phases.OUTCOMES[event], reason + (f" (after: {self.reason})" if self.reason else "")
        elif phase == "mission" and event == "ok":
            self.reason = reason
        self.transitions.append({"phase": phase, "event": event, "next": nxt, "reason": reason,
                                 "vehicle_time_s": self.tm.vehicle_time_s})
        try:
            self.log(None, f"{phase} -> {nxt} ({event}): {reason}")
        except Exception:                    # noqa: BLE001 — the transition is recorded; a broken log must not stop it
            pass
        return nxt

    def run(self) -> FlightResult:
        """Every phase from ``connect`` to the end (:data:`phases.TRANSITIONS`); :class:`FlightError` when nothing was
        armed (or what was armed is disarmed again) and the vehicle refused, else the result."""
        phase = "connect"
        while phase != phases.END:
            event, reason = self._run_phase(phase)
            if phase in phases.GROUNDED and event == "failsafe":
                event = "refuse"
            phase = self._transition(self.phase, event, reason)
        self._vehicle_t[1] = self.tm.vehicle_time_s
        if self.outcome == "refused" and ("arm" not in self.entries or self.disarmed):
            raise FlightError(self.reason)
        return self.result()

    def result(self) -> FlightResult:
        t0, t1 = self._vehicle_t
        flight_s = t1 - t0 if t0 is not None and t1 is not None else 0.0
        if self.tm.ignored:
            self.log(None, f"ignored {self.tm.ignored_summary()}")
        return FlightResult(self.outcome or "time", self.reason, self.steps, flight_s, self.goal_distance(),
                            self.landed, self.disarmed, self.link.bytes_sent, self.link.bytes_received, self.rows,
                            self.sent_wall_s, sum(self.tm.ignored.values()), self.transitions)

    def close(self) -> None:
        self.link.close()


def write_log(path: str, rows: list) -> None:
    """The flight log as CSV (written to a temporary name, then renamed: a reader never sees half a file)."""
    tmp = f"{path}.partial"
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(LOG_COLUMNS)
        w.writerows(["" if x is None else x for x in r] for r in rows)
    os.replace(tmp, path)


def fly(policy: FlightPolicy, settings: FlySettings, goal, origin=None, takeoff_z=None,
        impairment: Impairment | None = None, link=None) -> FlightResult:
    """One flight (see :class:`Flight` and the module docstring); the log is written when ``settings.log`` names a
    file, whatever happens."""
    flight = Flight(policy, settings, goal, origin, takeoff_z, impairment, link)
    try:
        result = flight.run()
    finally:
        if settings.log:
            write_log(settings.log, flight.rows)
        flight.close()
    return result
