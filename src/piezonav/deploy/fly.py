"""``piezonav fly``: a trained policy flying a MAVLink vehicle in offboard mode at 20 Hz.

The sequence is PX4's offboard protocol: wait for the vehicle's heartbeat, ask for the telemetry streams
(MAV_CMD_SET_MESSAGE_INTERVAL), wait until every part of the observation has been heard, stream set-points for
``prestream_s`` (PX4 refuses OFFBOARD without a set-point stream of ≥ 2 Hz), arm, switch to OFFBOARD (ArduPilot:
GUIDED), then each cycle: the observation from the newest telemetry (:meth:`DroneNavEnv.observation`, the env's own
normalisation), the policy's action, the checks of :mod:`piezonav.deploy.safety`, and the action's acceleration as a
SET_POSITION_TARGET_LOCAL_NED (``MAV_FRAME_LOCAL_NED``, type mask :data:`frames.MASK_ACCEL`: acceleration and yaw,
the env frame rotated to NED). A cycle starts when a new LOCAL_POSITION_NED arrives, and at the latest 1.5 periods
after the last one (``piezonav sitl`` sends the position last in each step's burst, so a cycle sees the ranges of
the same instant; a real autopilot does not promise that order, and the ranges are then at most a period old).

The flight ends at the goal (within the env's goal radius) or after ``seconds``: MAV_CMD_NAV_LAND, then waiting
for the landing. A failsafe (stale or missing telemetry, lost heartbeat, geofence, low battery, a bad action, the
vehicle disarming or leaving offboard) holds the position for ``hold_s`` (position set-points at the last known
position), then lands; a bad action is never sent.
"""

from __future__ import annotations

import csv
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from piezonav.deploy import frames
from piezonav.deploy.flight_policy import FlightPolicy
from piezonav.deploy.link import Clock, Impairment, Link, time_boot_ms
from piezonav.deploy.safety import Limits, action_failure, telemetry_failure
from piezonav.deploy.telemetry import Telemetry
from piezonav.validation import require_int_range, require_range

#: The streams the runtime asks for and their rates [Hz] (position, attitude and ranges at the loop's rate).
REQUESTED_HZ = {mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 20.0, mavlink.MAVLINK_MSG_ID_ATTITUDE: 20.0,
                mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR: 20.0, mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 2.0,
                mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0}
LOG_COLUMNS = ("vehicle_time_s", "x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps", "ax_sp_mps2", "ay_sp_mps2", "az_sp_mps2",
               "battery_pct", "supercap_v", "harvest_mw", "goal_distance_m", "event")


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
        for name in ("prestream_s", "hold_s", "land_timeout_s", "connect_timeout_s"):
            require_range(name, getattr(self, name), 0.0, 3_600.0)


@dataclass
class FlightResult:
    outcome: str                 # "goal", "time", "failsafe", "vehicle" (it disarmed or crashed)
    reason: str
    steps: int                   # set-points the policy sent
    flight_s: float              # time from OFFBOARD to the end [s], by the vehicle's clock (its time_boot_ms)
    goal_distance_m: float
    landed: bool
    bytes_sent: int = 0
    bytes_received: int = 0
    rows: list = field(default_factory=list)
    sent_wall_s: list = field(default_factory=list)    # wall-clock times of the policy's set-points [s]
    ignored: int = 0             # messages not from the autopilot, left out (:attr:`Telemetry.ignored`)

    @property
    def reached_goal(self) -> bool:
        return self.outcome == "goal"

    @property
    def ok(self) -> bool:
        return self.outcome in ("goal", "time") and self.landed

    @property
    def ending(self) -> str:
        """How the flight ended after its reason: the last landing event of the log (landed, or why not)."""
        events = [r[-1] for r in self.rows if r[-1] and not r[-1].startswith("ignored ")]
        return events[-1] if events else ""


class Flight:
    """One flight of ``policy`` toward ``goal`` (env frame, m) over ``link``."""

    def __init__(self, policy: FlightPolicy, settings: FlySettings, goal, impairment: Impairment | None = None):
        self.policy, self.settings = policy, settings
        self.goal = np.asarray(goal, float)
        if self.goal.shape != (3,) or not np.all(np.isfinite(self.goal)):
            raise ValueError(f"goal = {goal!r} is invalid; allowed: three finite numbers X,Y,Z in metres")
        self.clock = Clock(settings.time_scale)
        self.link = Link(settings.connect, self.clock, source_system=245,
                         source_component=mavlink.MAV_COMP_ID_ONBOARD_COMPUTER, impairment=impairment)
        self.tm = Telemetry(target_system=settings.target_system)
        self.target = (1, 1)
        self.fence_m = settings.limits.fence_m or float(policy.params.world.arena_half_m)
        self.rows: list = []
        self.sent_wall_s: list = []
        self.steps = 0
        self._heartbeat_t = -math.inf
        self._acks: dict = {}
        self.offboard_t = math.inf
        self._setpoint = None                # the last set-point, repeated while a command waits for its ACK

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

    def wait_for(self, what: str, done, timeout_s: float) -> None:
        end = self.clock.now() + timeout_s
        while not done():
            if self.clock.now() > end:
                raise FlightError(f"{what} within {timeout_s:g} s")
            self.pump(0.05)

    def command(self, command: int, *params: float, timeout_s: float = 2.0) -> bool:
        """Send a COMMAND_LONG (resent every 0.5 s) and wait for its ACK, the set-point stream kept up meanwhile (PX4
        leaves or refuses OFFBOARD when it pauses); True if accepted."""
        self._acks.pop(command, None)
        end, sent, streamed = self.clock.now() + timeout_s, -math.inf, self.clock.now()
        p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        while command not in self._acks and self.clock.now() < end:
            if self.clock.now() - sent >= 0.5:
                self.link.send(self.link.mav.command_long_encode(*self.target, command, 0, *p))
                sent = self.clock.now()
            if self._setpoint is not None and self.clock.now() - streamed >= 1.0 / self.settings.rate_hz:
                self.send_setpoint(*self._setpoint)
                streamed = self.clock.now()
            self.pump(0.02)
        return self._acks.get(command) == mavlink.MAV_RESULT_ACCEPTED

    def send_setpoint(self, mask: int, pos=(0.0, 0.0, 0.0), acc=(0.0, 0.0, 0.0)) -> None:
        self._setpoint = (mask, pos, acc)
        p, a = frames.enu_to_ned(pos), frames.enu_to_ned(acc)
        self.link.send(self.link.mav.set_position_target_local_ned_encode(
            time_boot_ms(self.clock.now()), *self.target, mavlink.MAV_FRAME_LOCAL_NED, mask, *p, 0.0, 0.0, 0.0, *a,
            frames.ENV_YAW_NED, 0.0))

    # ── the policy ──
    def observation(self) -> np.ndarray:
        tm = self.tm
        return self.policy.observe(self.goal, tm.pos_enu, tm.vel_enu, tm.battery_pct, tm.ranges, tm.harvest_w)

    def decide(self) -> tuple[np.ndarray | None, str | None]:
        """The acceleration set-point [m/s², env frame] for now, or why there is none."""
        why = telemetry_failure(self.tm, self.clock.now(), self.settings.limits, self.fence_m)
        if why:
            return None, why
        try:
            action = self.policy.act(self.observation())
        except Exception as exc:             # whatever the policy's runtime raises, the vehicle lands
            return None, f"policy failed: {type(exc).__name__}: {exc}"
        env = self.policy.env
        why = action_failure(action, env.discrete, env.num_actions, env.action_size)
        return (None, why) if why else (self.policy.accel_enu(action), None)

    def log(self, acc, event: str = "") -> None:
        tm = self.tm
        p = tm.pos_enu if tm.pos_enu is not None else np.full(3, np.nan)
        v = tm.vel_enu if tm.vel_enu is not None else np.full(3, np.nan)
        a = np.full(3, np.nan) if acc is None else acc
        t = tm.vehicle_time_s if tm.vehicle_time_s is not None else math.nan
        self.rows.append([round(t, 4), *np.round(p, 4), *np.round(v, 4), *np.round(a, 4), tm.battery_pct,
                          tm.supercap_v, round(tm.harvest_w * 1e3, 4), round(self.goal_distance(), 4), event])

    def goal_distance(self) -> float:
        return math.inf if self.tm.pos_enu is None else float(np.linalg.norm(self.goal - self.tm.pos_enu))

    # ── the flight ──
    def start(self) -> None:
        """Heartbeat, streams, complete telemetry, set-point stream, arm, OFFBOARD — or :class:`FlightError`."""
        s = self.settings
        try:
            self.wait_for(f"no autopilot heartbeat from {s.connect}", lambda: self.tm.heartbeat_t is not None,
                          s.connect_timeout_s)
        except FlightError as exc:
            heard = self.tm.ignored_summary()
            raise FlightError(f"{exc}" + (f"; heard only {heard}" if heard else "")) from None
        for msg_id, hz in REQUESTED_HZ.items():
            self.link.send(self.link.mav.command_long_encode(*self.target, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                             msg_id, 1e6 / hz, 0, 0, 0, 0, 0))
        try:
            self.wait_for("incomplete telemetry", self.tm.complete, s.connect_timeout_s)
        except FlightError as exc:
            raise FlightError(f"{exc}: no {self.tm.missing()}") from None
        end = self.clock.now() + s.prestream_s
        while self.clock.now() < end:
            acc, why = self.decide()
            if why:
                raise FlightError(f"before take-off: {why}")
            self.send_setpoint(frames.MASK_ACCEL, acc=acc)
            self.idle(1.0 / s.rate_hz)
        if not self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0):
            raise FlightError("the vehicle refused to arm")
        if self.tm.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
            mode = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, frames.ARDUPILOT_MODES["offboard"], 0)
        else:
            mode = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, *frames.PX4_MODES["offboard"])
        acc, _ = self.decide()
        self.send_setpoint(frames.MASK_ACCEL, acc=acc if acc is not None else (0.0, 0.0, 0.0))
        if not self.command(mavlink.MAV_CMD_DO_SET_MODE, *mode):
            raise FlightError("the vehicle refused OFFBOARD")
        self.offboard_t = self.clock.now()

    def run(self) -> FlightResult:
        """Fly until the goal, the time limit or a failsafe, then land; never raises after take-off."""
        s, period = self.settings, 1.0 / self.settings.rate_hz
        self.start()
        t0, outcome, reason = self.clock.now(), "time", f"{s.seconds:g} s flown"
        vehicle_t0 = self.tm.vehicle_time_s
        try:
            outcome, reason = self._loop(t0, period) or (outcome, reason)
        except KeyboardInterrupt:
            outcome, reason = "failsafe", "interrupted by the user"
        flight_s = self.tm.vehicle_time_s - vehicle_t0
        self.log(None, reason)
        if outcome == "failsafe":
            self.hold()
        landed = outcome != "vehicle" and self.land()
        if self.tm.ignored:
            self.log(None, f"ignored {self.tm.ignored_summary()}")
        return FlightResult(outcome, reason, self.steps, flight_s, self.goal_distance(), landed,
                            self.link.bytes_sent, self.link.bytes_received, self.rows, self.sent_wall_s,
                            sum(self.tm.ignored.values()))

    def _loop(self, t0: float, period: float) -> tuple[str, str] | None:
        """The policy's cycles until the time limit (None) or an outcome ``(outcome, reason)``."""
        last = self.clock.now()
        while self.clock.now() - t0 < self.settings.seconds:
            got = self.pump(max(last + 1.5 * period - self.clock.now(), 0.0))
            if not got and self.clock.now() - last < 1.5 * period:
                continue
            last = self.clock.now()
            if self.tm.heartbeat_t > self.offboard_t and not (self.tm.armed and self.tm.offboard):
                return "vehicle", f"the vehicle left offboard ({self.tm.status_text or 'no reason given'})"
            acc, why = self.decide()
            if why:
                return "failsafe", why
            self.send_setpoint(frames.MASK_ACCEL, acc=acc)
            self.sent_wall_s.append(time.monotonic())
            self.steps += 1
            self.log(acc)
            if self.goal_distance() <= float(self.policy.params.world.goal_radius_m):
                return "goal", f"goal reached ({self.goal_distance():.2f} m)"
        return None

    def hold(self) -> None:
        """Position set-points at the last known position for ``hold_s``."""
        pos = self.tm.pos_enu if self.tm.pos_enu is not None else np.zeros(3)
        end = self.clock.now() + self.settings.hold_s
        while self.clock.now() < end:
            self.send_setpoint(frames.MASK_POSITION, pos=pos)
            self.idle(1.0 / self.settings.rate_hz)

    def land(self) -> bool:
        """MAV_CMD_NAV_LAND and wait until the vehicle is on the ground or disarmed; False if it never says so."""
        # yaw NaN: keep the heading; latitude, longitude NaN: land where it is (MAVLink common.xml, MAV_CMD_NAV_LAND)
        if not self.command(mavlink.MAV_CMD_NAV_LAND, 0.0, 0.0, 0.0, math.nan, math.nan, math.nan, 0.0):
            self.log(None, "land not acknowledged")
            return False
        end = self.clock.now() + self.settings.land_timeout_s
        while self.clock.now() < end:
            self.pump(0.1)
            if not self.tm.armed or self.tm.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND:
                self.log(None, "landed")
                return True
        self.log(None, "landing not confirmed")
        return False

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


def fly(policy: FlightPolicy, settings: FlySettings, goal, impairment: Impairment | None = None) -> FlightResult:
    """One flight (see the module docstring); the log is written when ``settings.log`` names a file."""
    flight = Flight(policy, settings, goal, impairment)
    try:
        result = flight.run()
    finally:
        if settings.log:
            write_log(settings.log, flight.rows)
        flight.close()
    return result
