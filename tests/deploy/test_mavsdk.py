"""``piezonav sitl`` flown by a third-party client, MAVSDK (its native C++ library through the ``mavsdk`` Python
binding, no ``mavsdk_server``): it finds the vehicle, sees it on the ground with a home position, arms, takes off,
flies OFFBOARD acceleration and position set-points, lands, and the vehicle disarms itself — all through MAVSDK's own parsing of
PX4's messages (HEARTBEAT modes, EXTENDED_SYS_STATE, HOME_POSITION, LOCAL_POSITION_NED, COMMAND_ACK)."""

import sys
import threading
import time
from pathlib import Path

import pytest

from piezonav.deploy.sitl import HOME_LAT_LON_ALT, Sitl, SitlSettings
from piezonav.deploy.vehicle import SimVehicle
from piezonav.nav.env import make_env

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.offboard import AccelerationNed, Offboard, PositionNedYaw  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from udp_ports import port_counter  # noqa: E402

_ports = port_counter(14_790)        # a block per xdist worker (udp_ports)


def _until(what: str, check, timeout_s: float = 30.0, period_s: float = 0.05):
    """Poll ``check()`` until it is truthy (its value), or fail naming ``what``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        time.sleep(period_s)
    raise AssertionError(f"MAVSDK never saw: {what}")


@pytest.mark.slow
def test_mavsdk_arms_takes_off_flies_offboard_lands_and_sees_the_vehicle_disarm():
    port = next(_ports)
    env, params = make_env("quadrotor", num_obstacles=0)                # the rigid body a real client would fly
    sitl = Sitl(SitlSettings(port=port, time_scale=2.0), SimVehicle(env, params, 0, 0))
    drone = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.COMPANION_COMPUTER))
    assert drone.add_any_connection(f"udpin://127.0.0.1:{port}") == mavsdk.ConnectionResult.SUCCESS
    thread = threading.Thread(target=sitl.run, daemon=True)
    thread.start()
    try:
        system = drone.first_autopilot(10.0)
        assert system is not None, "no autopilot discovered"
        _fly(system)
    finally:
        sitl.stop.set()
        thread.join(timeout=10)
        drone.destroy()


def _fly(system) -> None:
    telemetry, action, offboard = Telemetry(system), Action(system), Offboard(system)
    _until("landed state ON_GROUND", lambda: telemetry.landed_state() == LandedState.ON_GROUND)
    home = _until("a home position", lambda: (h := telemetry.home()) and h.latitude_deg == h.latitude_deg and h)
    assert home.latitude_deg == pytest.approx(HOME_LAT_LON_ALT[0], abs=1e-6)
    assert not telemetry.armed()
    action.arm()
    _until("armed", telemetry.armed)
    action.takeoff()
    _until("flight mode TAKEOFF", lambda: telemetry.flight_mode() == FlightMode.TAKEOFF, 10.0)
    _until("landed state IN_AIR", lambda: telemetry.landed_state() == LandedState.IN_AIR)
    down0 = telemetry.position_velocity_ned().position.down_m
    assert down0 < -2.0                              # 2.5 m above home (NED: up is −down)
    offboard.set_acceleration_ned(AccelerationNed(0.0, 0.0, -1.0))     # climb; MAVSDK streams it at 20 Hz
    time.sleep(0.5)                                  # PX4's rule: a set-point stream (> 2 Hz) before OFFBOARD
    offboard.start()
    _until("flight mode OFFBOARD", lambda: telemetry.flight_mode() == FlightMode.OFFBOARD, 5.0)
    _until("climbing 0.3 m", lambda: telemetry.position_velocity_ned().position.down_m < down0 - 0.3, 10.0)
    here = telemetry.position_velocity_ned().position
    target = (here.north_m + 1.0, here.east_m - 1.0, down0)           # a position set-point: 1 m N, 1 m W, back down
    offboard.set_position_ned(PositionNedYaw(*target, 90.0))
    _until("at the position set-point (5 cm)", lambda: _near(telemetry.position_velocity_ned(), target, 0.05), 15.0)
    offboard.set_acceleration_ned(AccelerationNed(0.0, 0.0, 0.0))
    action.land()
    _until("landed state LANDING", lambda: telemetry.landed_state() == LandedState.LANDING, 5.0)
    _until("landed state ON_GROUND", lambda: telemetry.landed_state() == LandedState.ON_GROUND, 40.0)
    _until("disarmed by the vehicle", lambda: not telemetry.armed(), 10.0)
    assert abs(telemetry.position_velocity_ned().position.down_m) < 0.05     # on the ground at home


def _near(pos_vel, target: tuple[float, float, float], tol_m: float) -> bool:
    """The NED position within ``tol_m`` of ``target`` on each axis, and still (< 0.1 m/s)."""
    p, v = pos_vel.position, pos_vel.velocity
    return (all(abs(a - b) < tol_m for a, b in zip((p.north_m, p.east_m, p.down_m), target, strict=True))
            and max(abs(v.north_m_s), abs(v.east_m_s), abs(v.down_m_s)) < 0.1)
