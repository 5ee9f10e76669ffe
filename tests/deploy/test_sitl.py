"""``piezonav sitl`` on the wire, driven by a plain pymavlink client: it starts on the ground at home, takes off,
refuses OFFBOARD without a set-point stream, lands and disarms itself; lockstep makes a flight independent of the
machine's load; every peer that talks to it hears it."""

import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from piezonav.cli import main
from piezonav.deploy import frames
from piezonav.deploy.link import Clock, Link
from piezonav.deploy.sitl import HOME_LAT_LON_ALT, MODES, Sitl, SitlSettings
from piezonav.deploy.vehicle import TAKEOFF_ALT_M, SimVehicle
from piezonav.nav.env import make_env

sys.path.insert(0, str(Path(__file__).parent))
from udp_ports import port_counter  # noqa: E402

_ports = port_counter(14_760)        # a block per xdist worker (udp_ports)
M = mavlink


@pytest.fixture(scope="module")
def world():
    return make_env("point-mass", num_obstacles=0, wind_std=0.3, noise_std=0.02)


#: The messages a lockstep sitl steps on (:meth:`piezonav.deploy.sitl.Sitl.handle`).
ANSWERS = ("SET_POSITION_TARGET_LOCAL_NED", "COMMAND_LONG", "COMMAND_INT")


class Client:
    """A pymavlink offboard computer (udpin) or ground station (udpout to the sitl's listen port)."""

    def __init__(self, connect: str):
        self.link = Link(connect, Clock(), 245, 190)
        self.seen: list = []                         # everything received
        self._pending: list = []                     # received, not yet waited for
        self.answers = 0                             # set-points and commands sent: the lockstep steps asked for

    def send(self, msg) -> None:
        self.answers += msg.get_type() in ANSWERS
        self.link.send(msg)

    def wait(self, kind: str, pred=lambda m: True, timeout_s: float = 10.0):
        """The next message of ``kind`` that satisfies ``pred`` (everything received is kept in ``seen``)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if not self._pending:
                self._pending = self.link.receive(0.05)
                self.seen += self._pending
            while self._pending:
                msg = self._pending.pop(0)
                if msg.get_type() == kind and pred(msg):
                    return msg
        raise AssertionError(f"no {kind} within {timeout_s} s")

    def command(self, cmd: int, *params: float, as_int: bool = False) -> int:
        """A COMMAND_LONG (or COMMAND_INT, params 5–7 as x, y, z) and its COMMAND_ACK's result."""
        p = [*params, *[0.0] * (7 - len(params))]
        if as_int:
            x, y = (int(v) if np.isfinite(v) else 0 for v in p[4:6])
            self.send(self.link.mav.command_int_encode(1, 1, M.MAV_FRAME_LOCAL_NED, cmd, 0, 0, *p[:4], x, y, p[6]))
        else:
            self.send(self.link.mav.command_long_encode(1, 1, cmd, 0, *p))
        return self.wait("COMMAND_ACK", lambda m: m.command == cmd).result

    def accel(self, a_ned) -> None:
        self.send(self.link.mav.set_position_target_local_ned_encode(0, 1, 1, M.MAV_FRAME_LOCAL_NED, frames.MASK_ACCEL,
                                                                     0, 0, 0, 0, 0, 0, *a_ned, 0, 0))

    def step(self, a_ned=(0.0, 0.0, 0.0)):
        """Lockstep: one set-point, then the position of the step it asked for (its burst's last message; the
        sitl's time is answers × 50 ms, so an older burst still on its way — a command's, sent after its ACK — is
        passed over, whatever the machine's timing)."""
        self.accel(a_ned)
        return self.wait("LOCAL_POSITION_NED", lambda m: m.time_boot_ms >= 50 * self.answers - 1)

    def close(self) -> None:
        self.link.close()


class Vehicle:
    """A sitl in a thread (on a fresh port), with an offboard client listening where it sends."""

    def __init__(self, world, lockstep=True, listen_port=None, time_scale=1.0):
        env, params = world
        self.port = next(_ports)
        self.client = Client(f"udpin:127.0.0.1:{self.port}")
        settings = SitlSettings(port=self.port, lockstep=lockstep, listen_port=listen_port, time_scale=time_scale)
        self.sitl = Sitl(settings, SimVehicle(env, params, 0, 0))
        self.thread = threading.Thread(target=self.sitl.run, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self.client

    def __exit__(self, *exc):
        self.sitl.stop.set()
        self.thread.join(timeout=10)
        self.client.close()


def _mode(hb) -> tuple[int, int]:
    return (hb.custom_mode >> 16) & 0xFF, (hb.custom_mode >> 24) & 0xFF


def _landed(c: Client) -> int:
    assert c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE) == M.MAV_RESULT_ACCEPTED
    return c.wait("EXTENDED_SYS_STATE").landed_state


def test_on_the_ground_at_home(world):
    """Landed, disarmed, LOCAL_POSITION_NED zero (home is the origin), HOME_POSITION on request: x = y = z = 0 and
    the documented reference point."""
    with Vehicle(world) as c:
        hb = c.wait("HEARTBEAT")
        assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert _landed(c) == M.MAV_LANDED_STATE_ON_GROUND
        assert c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION) == M.MAV_RESULT_ACCEPTED
        home = c.wait("HOME_POSITION")
        assert (home.x, home.y, home.z) == (0.0, 0.0, 0.0)
        assert home.latitude == round(HOME_LAT_LON_ALT[0] * 1e7) and home.altitude == round(HOME_LAT_LON_ALT[2] * 1e3)
        pos = c.step()
        assert max(abs(pos.x), abs(pos.y), abs(pos.z), abs(pos.vz)) < 1e-6
        assert c.command(M.MAV_CMD_GET_HOME_POSITION) == M.MAV_RESULT_ACCEPTED
        c.wait("HOME_POSITION")


def _take_off(c: Client, as_int: bool, altitude_m: float = float("nan")) -> list:
    """Arm, NAV_TAKEOFF (altitude NaN: the default), fly lockstep until in the air: the landed states seen."""
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert c.command(M.MAV_CMD_NAV_TAKEOFF, *[float("nan")] * 6, altitude_m, as_int=as_int) == M.MAV_RESULT_ACCEPTED
    states = []
    for _ in range(400):
        c.step()
        states += [m.landed_state for m in c.seen if m.get_type() == "EXTENDED_SYS_STATE"][-1:]
        c.seen.clear()
        if states and states[-1] == M.MAV_LANDED_STATE_IN_AIR:
            return states
    raise AssertionError(f"not in the air: {states}")


def test_takeoff_offboard_climb_land_and_auto_disarm(world):
    """The PX4 sequence a client flies: OFFBOARD refused without a stream; arm, take off (AUTO.TAKEOFF, landed state
    TAKEOFF) to 2.5 m; OFFBOARD on a stream; a climbing acceleration raises it; NAV_LAND descends (LANDING), touches
    down (ON_GROUND) and the vehicle disarms itself, saying so."""
    with Vehicle(world) as c:
        c.wait("HEARTBEAT")
        assert c.command(M.MAV_CMD_DO_SET_MODE, 1, *MODES["offboard"]) == M.MAV_RESULT_TEMPORARILY_REJECTED
        states = _take_off(c, as_int=True)
        assert M.MAV_LANDED_STATE_TAKEOFF in states
        hb = c.wait("HEARTBEAT")
        assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and _mode(hb) == MODES["hold"]
        z0 = c.step().z
        assert z0 == pytest.approx(-TAKEOFF_ALT_M, abs=0.15)
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_DENIED      # not in the air
        c.step()
        assert c.command(M.MAV_CMD_DO_SET_MODE, 1, *MODES["offboard"]) == M.MAV_RESULT_ACCEPTED
        for _ in range(20):
            z = c.step((0.0, 0.0, -1.0)).z
        assert z < z0 - 0.1                          # NED: up is −z
        assert c.command(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
        assert _landed(c) == M.MAV_LANDED_STATE_LANDING
        for _ in range(600):
            c.step()
            if any(m.get_type() == "HEARTBEAT" and not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED for m in c.seen):
                break
        texts = [m.text for m in c.seen if m.get_type() == "STATUSTEXT"]
        assert "landed: disarmed" in texts, texts
        assert _landed(c) == M.MAV_LANDED_STATE_ON_GROUND
        assert abs(c.step().z) < 1e-6                # back at home's height


def test_a_lockstep_vehicle_lands_by_itself_when_nothing_answers(world):
    """PX4 lands alone: after NAV_LAND an offboard computer sends nothing, so a lockstep sitl steps by itself
    (one step per step's wall time) down to the ground and disarms; it stepped once per answer before."""
    with Vehicle(world) as c:
        c.wait("HEARTBEAT")
        _take_off(c, as_int=False)
        steps = c.step().time_boot_ms // 50
        assert steps == c.answers                    # in the air: one step per answer, none by itself
        assert c.command(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
        c.wait("STATUSTEXT", lambda m: m.text == "landed: disarmed", timeout_s=30.0)    # no answer sent
        assert _landed(c) == M.MAV_LANDED_STATE_ON_GROUND
        # 2.5 m at 0.7 m/s and the 2 s before the disarm: ≥ 5.5 s of steps the client never asked for
        last = [m for m in c.seen if m.get_type() == "LOCAL_POSITION_NED"][-1]
        assert last.time_boot_ms // 50 - c.answers >= 5.5 / 0.05 and abs(last.z) < 1e-6


def test_status_messages_agree_with_the_battery_and_the_harvest(world):
    with Vehicle(world) as c:
        c.wait("HEARTBEAT")
        _take_off(c, as_int=False)
        c.seen.clear()
        for _ in range(45):                          # > 2 s: every stream has been sent
            c.step()
        last = {m.get_type(): m for m in c.seen}
        bat = [m for m in c.seen if m.get_type() == "BATTERY_STATUS" and m.id == 0][-1]
        sys_status, gen = last["SYS_STATUS"], last["GENERATOR_STATUS"]
        assert sys_status.battery_remaining == bat.battery_remaining and sys_status.voltage_battery == bat.voltages[0]
        assert sys_status.onboard_control_sensors_present & M.MAV_SYS_STATUS_SENSOR_PROXIMITY
        assert sys_status.onboard_control_sensors_health == sys_status.onboard_control_sensors_present
        harvest = [m.value for m in c.seen if m.get_type() == "NAMED_VALUE_FLOAT"]
        assert gen.power_generated > 0 and gen.power_generated == pytest.approx(harvest[-1], rel=0.2)


def _scripted_flight(world, load: bool) -> np.ndarray:
    """Arm, take off, then 60 lockstep steps of a fixed acceleration pattern; with ``load``, the client sleeps a
    random 0–30 ms before each answer while another process keeps a core busy."""
    rng = np.random.default_rng(1)
    burner = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if load else None
    try:
        with Vehicle(world) as c:
            c.wait("HEARTBEAT")
            _take_off(c, as_int=False, altitude_m=1.0)
            c.step()
            assert c.command(M.MAV_CMD_DO_SET_MODE, 1, *MODES["offboard"]) == M.MAV_RESULT_ACCEPTED
            track = []
            for k in range(60):
                if load:
                    time.sleep(rng.uniform(0.0, 0.03))
                p = c.step((np.sin(k / 5.0), np.cos(k / 7.0), -0.2))
                track.append((p.time_boot_ms, p.x, p.y, p.z, p.vx, p.vy, p.vz))
            return np.array(track)
    finally:
        if burner is not None:
            burner.kill()
            burner.wait()


def test_lockstep_flights_are_identical_under_load(world):
    quiet = _scripted_flight(world, load=False)
    busy = _scripted_flight(world, load=True)
    assert np.ptp(quiet[:, 1]) > 0.1                 # it flew
    np.testing.assert_array_equal(quiet, busy)
    assert np.all(np.diff(quiet[:, 0]) == 50)        # one 50 ms step per answer, whatever the wall time took


def test_a_ground_station_beside_the_offboard_computer_hears_and_commands(world):
    """Two peers: the offboard computer where the sitl sends, and a ground station that sent to its listen port;
    both get the streams and the ground station's command is answered to it."""
    listen = next(_ports)
    with Vehicle(world, lockstep=False, listen_port=listen, time_scale=2.0) as offboard:
        gcs = Client(f"udpout:127.0.0.1:{listen}")
        try:
            gcs.send(gcs.link.mav.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0))
            assert gcs.wait("HEARTBEAT").autopilot == M.MAV_AUTOPILOT_PX4
            gcs.wait("LOCAL_POSITION_NED")
            assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
            assert offboard.wait("HEARTBEAT", lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
            offboard.wait("LOCAL_POSITION_NED")
        finally:
            gcs.close()


@pytest.mark.parametrize("field, value", [("listen_port", 0), ("port", 70_000)])
def test_bad_ports_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        SitlSettings(**{field: value})


def test_bad_sitl_cli_input_is_one_line_exit_2(capsys):
    """A port out of range, one already taken, and lockstep with an impaired network: one line naming it, exit 2."""
    taken = next(_ports)
    blocker = Client(f"udpin:0.0.0.0:{taken}")
    try:
        for argv, word in ((["sitl", "--listen-port", "0"], "listen_port"),
                           (["sitl", "--listen-port", str(taken)], "listen_port"),
                           (["sitl", "--lockstep", "--latency-ms", "20"], "lockstep")):
            code = main(argv)
            err = capsys.readouterr().err.strip()
            assert code == 2 and word in err and "\n" not in err and "Traceback" not in err, (argv, err)
    finally:
        blocker.close()
