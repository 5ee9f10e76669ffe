"""``fly`` from the ground and back as phases (one transition table), against an in-process autopilot that keeps
the vehicle side's contract (:mod:`fake_autopilot`): PX4 and ArduPilot command sequences, and every exit path —
Ctrl-C or an exception in each phase after arming, a lost link, the pilot taking over — lands (and disarms) or
says why not."""

import itertools
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from piezonav.deploy import frames, phases
from piezonav.deploy.flight_policy import FlightPolicy
from piezonav.deploy.fly import MASK_HOLD, MASK_VEL, Flight, FlightError, FlySettings, world_start
from piezonav.deploy.safety import Limits
from piezonav.deploy.vehicle import world_goal, world_home
from piezonav.nav.env import make_env

sys.path.insert(0, str(Path(__file__).parent))
from fake_autopilot import FakeAutopilot  # noqa: E402

ARM, MODE = mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_DO_SET_MODE
LAND, TAKEOFF, INTERVAL = mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
AIRBORNE = ("takeoff", "mission", "hold", "land")


def _steer(obs) -> np.ndarray:
    return np.clip(3.0 * obs[0:3] - 1.0 * obs[3:6], -1.0, 1.0).astype(np.float32)


@pytest.fixture(scope="module")
def world():
    env, params = make_env("point-mass", num_obstacles=0)
    start, origin = world_start(env, params, 0, 0), world_home(env, params, 0, 0)
    return env, params, start, origin, world_goal(env, params, 0, 0)


def _flight(world, fake, act=_steer, goal=None, origin=None, takeoff_z=None, **kw) -> Flight:
    env, params, start, home, world_goal_ = world
    settings = FlySettings(**{"seconds": 25.0, "land_timeout_s": 20.0, **kw})
    policy = FlightPolicy(act, env, params, "scripted", "test")
    return Flight(policy, settings, world_goal_ if goal is None else goal, home if origin is None else origin,
                  start[2] if takeoff_z is None else takeoff_z, link=fake)


def _in_mission(flight, fake, delay_s, fault):
    """Schedule ``fault(fake)`` ``delay_s`` into the mission (whenever the take-off ended)."""
    mission = flight._phase_mission

    def started():
        fake.at(fake.clock.now() + delay_s, fault)
        return mission()

    flight._phase_mission = started
    return flight


def _command_times(fake, command):
    return [i for i, (c, _) in enumerate(fake.commands) if c == command]


# ── from the ground and back ──

def test_px4_streams_then_offboard_then_climbs_by_setpoints_flies_lands_and_disarms(world):
    fake = FakeAutopilot("px4")
    result = _flight(world, fake).run()
    assert result.ok and result.outcome == "goal", result.reason
    assert result.phase_names == ["connect", "preflight", "arm", "offboard", "takeoff", "mission", "land", "disarm"]
    order = [c for c, _ in fake.commands if c != INTERVAL]
    assert order == [ARM, MODE, LAND] and TAKEOFF not in order
    mode_at = next(t for t, m in fake.modes if m == "offboard")
    assert len([t for t, *_ in fake.setpoints if mode_at - 0.5 <= t <= mode_at]) >= 2     # streamed first
    # climbed in OFFBOARD by set-points to the episode's start altitude, from home on the floor
    start, home = world[2], world[3]
    climbed = [row for row in result.rows if row[-2] == "takeoff" and row[-1] == ""]
    assert climbed[0][3] == pytest.approx(home[2], abs=0.05)
    takeoff_end = next(p for p in result.phases if p["phase"] == "takeoff")
    assert takeoff_end["event"] == "ok" and "after" in takeoff_end["reason"]
    first_accel = next(i for i, sp in enumerate(fake.setpoints) if sp[1] == frames.MASK_ACCEL)
    climb = [sp for sp in fake.setpoints[:first_accel] if sp[1] == MASK_VEL]
    assert all(sp[1] in (MASK_HOLD, MASK_VEL) for sp in fake.setpoints[:first_accel]) and climb
    assert max(sp[3][2] for sp in climb) == pytest.approx(1.5)                          # MPC_TKO_SPEED at most
    assert abs(climb[-1][3][2]) < 0.5                                                   # slowing at the top
    row = next(r for r in result.rows if r[-2] == "mission")
    assert abs(row[3] - start[2]) < 0.5                                                 # at the start altitude
    assert not fake.armed and fake.on_ground and result.disarmed


def test_px4_heard_armed_only_in_its_1_hz_heartbeat_still_enters_offboard(world):
    """PX4 reports "armed" in its next 1 Hz heartbeat, not at once: the set-point stream must go on while ``fly`` waits
    for it, or PX4 finds no stream when OFFBOARD is asked for and refuses it."""
    fake = FakeAutopilot("px4", prompt_heartbeat=False)
    result = _flight(world, fake, seconds=2.0).run()
    assert result.ok, result.reason
    assert result.phase_names[:5] == ["connect", "preflight", "arm", "offboard", "takeoff"]
    offboard_at = next(t for t, m in fake.modes if m == "offboard")
    gaps = np.diff([t for t, *_ in fake.setpoints if t <= offboard_at])
    assert gaps.max() <= 0.1 + 1e-9                    # never more than two 20 Hz periods without a set-point


def test_ardupilot_takes_off_with_nav_takeoff_in_guided_then_flies(world):
    fake = FakeAutopilot("ardupilot")
    result = _flight(world, fake).run()
    assert result.ok, result.reason
    order = [(c, p) for c, p in fake.commands if c != INTERVAL]
    assert [c for c, _ in order] == [ARM, MODE, TAKEOFF, LAND]
    assert order[1][1][1] == frames.ARDUPILOT_MODES["offboard"]                    # GUIDED before NAV_TAKEOFF
    start, home = world[2], world[3]
    assert order[2][1][6] == pytest.approx(start[2] - home[2])                    # metres above home
    assert not [sp for sp in fake.setpoints if sp[1] == frames.MASK_ACCEL and sp[0] < 0.5 + fake.modes[0][0]]
    assert fake.modes[:2] == [(fake.modes[0][0], "guided"), (fake.modes[1][0], "takeoff")]
    assert not fake.armed and result.disarmed


def test_a_vehicle_that_does_not_disarm_itself_is_disarmed_once_on_the_ground(world):
    fake = FakeAutopilot("px4", auto_disarm=False)
    result = _flight(world, fake).run()
    assert result.ok and not fake.armed
    disarms = [p for c, p in fake.commands if c == ARM and p[0] == 0.0]
    assert disarms and _command_times(fake, ARM)[-1] > _command_times(fake, LAND)[-1]


def test_a_vehicle_in_the_air_or_armed_is_not_flown(world):
    fake = FakeAutopilot("px4", pos=(0.0, 0.0, 2.0))
    with pytest.raises(FlightError, match="not on the ground"):
        _flight(world, fake).run()
    assert not _command_times(fake, ARM)


def test_offboard_refused_disarms_again_and_says_so(world):
    fake = FakeAutopilot("px4", refuse=(MODE,))
    with pytest.raises(FlightError, match="refused OFFBOARD"):
        _flight(world, fake).run()
    assert [p[0] for c, p in fake.commands if c == ARM] == [1.0, 0.0] and not fake.armed


# ── every exit path ──

def _interrupt_in(flight, phase, exc=KeyboardInterrupt, after=3):
    """Make ``flight.pump`` raise ``exc`` once, on its ``after``-th call in ``phase``."""
    pump, calls = flight.pump, itertools.count()

    def pumping(timeout_s):
        if flight.phase == phase and next(calls) == after:
            raise exc("injected")
        return pump(timeout_s)

    flight.pump = pumping


def _nan_after(n):
    calls = itertools.count()
    return lambda obs: np.full(3, np.nan, np.float32) if next(calls) > n else _steer(obs)


@pytest.mark.parametrize("phase", ["arm", "offboard", "takeoff", "mission", "hold", "land"])
@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError])
def test_ctrl_c_or_an_exception_after_arming_lands_and_disarms(world, phase, exc):
    fake = FakeAutopilot("px4")
    flight = _flight(world, fake, act=_nan_after(30) if phase == "hold" else _steer)
    _interrupt_in(flight, phase, exc, after=0 if phase == "offboard" else 3)
    result = flight.run()
    hit = [p for p in result.phases if p["phase"] == phase and p["event"] == "failsafe" and
           ("Ctrl-C" in p["reason"] if exc is KeyboardInterrupt else "RuntimeError in" in p["reason"])]
    assert hit, result.phases
    after = result.phase_names[result.phases.index(hit[0]) + 1:]
    if phase in AIRBORNE:
        assert "land" in after and result.landed
    assert after[-1] == "disarm" and result.disarmed and not fake.armed and fake.on_ground
    assert not result.ok


def test_an_exception_in_the_log_lands(world):
    fake = FakeAutopilot("px4")
    flight = _flight(world, fake)
    log, calls = flight.log, itertools.count()

    def broken(acc, event=""):
        if flight.phase == "mission" and next(calls) == 10:
            raise OSError("disk full")
        log(acc, event)

    flight.log = broken
    result = flight.run()
    assert result.outcome == "failsafe" and "OSError in mission: disk full" in result.reason
    assert result.phase_names[-3:] == ["hold", "land", "disarm"] and result.disarmed and not fake.armed


def test_a_lost_link_says_the_autopilot_takes_over_and_is_not_ok(world):
    fake = FakeAutopilot("px4")
    result = _in_mission(_flight(world, fake), fake, 2.0, lambda f: setattr(f, "dead", True)).run()
    assert result.outcome == "lost" and not result.ok and not result.landed
    assert "autopilot's own failsafe takes over" in result.reason
    assert result.phases[-1]["event"] == "lost" and result.phases[-1]["next"] == phases.END


def test_the_pilot_taking_over_stops_commanding_and_does_not_land(world):
    fake = FakeAutopilot("px4")
    result = _in_mission(_flight(world, fake), fake, 2.0, lambda f: f.set_mode("posctl")).run()
    assert result.outcome == "pilot" and not result.ok and "pilot has it" in result.reason
    assert not _command_times(fake, LAND) and fake.armed                   # not landed by us: the pilot flies it
    seen = next(t for t, m in fake.modes if m == "posctl")
    assert not [sp for sp in fake.setpoints if sp[0] > seen + 0.2]         # nothing commanded after it was heard


# ── the envelope ──

@pytest.mark.parametrize("fence", [1.5, 2.5, 3.5, 4.5])
def test_the_hold_starts_one_stopping_distance_before_the_fence(world, fence):
    """Full +x from x = 0: the hold starts where the stopping point reaches the fence, and the vehicle stops
    inside it (a fence at the position itself would stop it up to v²/(2a) outside)."""
    fake = FakeAutopilot("px4")
    result = _flight(world, fake, act=lambda obs: np.array([1.0, 0.0, 0.0], np.float32), goal=(4.9, 4.9, 4.9),
                     origin=(0.0, 0.0, -5.0), takeoff_z=0.0, limits=Limits(fence_m=fence)).run()
    assert result.outcome == "failsafe" and "geofence breach predicted" in result.reason
    x = [r[1] for r in result.rows if isinstance(r[1], float)]
    assert max(x) <= fence + 0.1, (max(x), fence)                # 0.1 m: 2/3 of a 50 ms step at 3 m/s
    at_hold = [r for r in result.rows if r[-2] == "mission" and r[-1] == ""][-1]
    assert at_hold[4] > 1.0                                      # it was moving: the prediction, not the position
    assert result.disarmed


def test_the_ceiling_and_the_floor_hold_before_they_are_crossed(world):
    for push, words in (((0.0, 0.0, 1.0), "geofence breach"), ((0.0, 0.0, -1.0), "floor breach")):
        fake = FakeAutopilot("px4")
        result = _flight(world, fake, act=lambda obs, p=push: np.array(p, np.float32), goal=(4.9, 4.9, 4.9),
                         origin=(0.0, 0.0, -5.0), takeoff_z=0.0, limits=Limits(fence_m=3.0)).run()
        assert words in result.reason
        z = [r[3] for r in result.rows if r[-2] in ("mission", "hold")]
        assert max(z) <= 3.0 + 0.1 and min(z) >= -5.0 + 0.3 - 0.1
        assert result.landed and result.disarmed


def test_the_default_fence_does_not_refuse_the_envs_own_starts(world):
    env, params = world[:2]
    starts = np.array([world_start(env, params, 0, e) for e in range(6)])
    half, margin = float(params.world.arena_half_m), float(params.world.spawn_margin_m)
    assert np.abs(starts).max() <= half - margin + 1e-6
    from piezonav.deploy.safety import Envelope, envelope_failure
    env_ = Envelope(half, float(params.common.max_accel_mps2), -half, Limits().floor_clearance_m)
    assert all(envelope_failure(s, np.zeros(3), env_) is None for s in starts)


# ── telemetry checks ──

def test_harvest_from_generator_status_flies_and_none_is_refused(world):
    assert _flight(world, FakeAutopilot("px4", harvest="generator")).run().ok
    with pytest.raises(FlightError, match="no HARV_PWR or GENERATOR_STATUS"):
        _flight(world, FakeAutopilot("px4", harvest=None), connect_timeout_s=1.0).run()


def test_harvest_that_stops_is_stale_like_the_rest(world):
    fake = FakeAutopilot("px4")
    result = _in_mission(_flight(world, fake, limits=Limits(harvest_stale_s=1.0)), fake, 1.0,
                         lambda f: setattr(f, "harvest", None)).run()
    assert result.outcome == "failsafe" and "harvest power" in result.reason and "lost" in result.reason
    assert result.disarmed


def test_a_range_sensor_with_no_reading_goes_stale_not_free(world):
    fake = FakeAutopilot("px4")
    result = _in_mission(_flight(world, fake), fake, 1.0, lambda f: setattr(f, "ranges_cm", lambda step: 65535)).run()
    assert result.outcome == "failsafe" and "DISTANCE_SENSOR" in result.reason and result.disarmed


def test_refused_stream_requests_are_logged_and_the_flight_goes_on(world):
    fake = FakeAutopilot("px4", refuse=(INTERVAL,))
    result = _flight(world, fake).run()
    assert result.ok and "refused streams: LOCAL_POSITION_NED MAV_RESULT_DENIED" in result.phases[1]["reason"]
    assert sum(1 for r in result.rows if r[-1].startswith("stream ")) == 5


def test_unanswered_stream_requests_are_resent(world):
    from piezonav.deploy.fly import COMMAND_TRIES, REQUESTED_HZ
    fake = FakeAutopilot("px4", no_ack=(INTERVAL,))
    result = _flight(world, fake).run()
    assert len(_command_times(fake, INTERVAL)) == COMMAND_TRIES * len(REQUESTED_HZ)
    assert "no COMMAND_ACK" in result.phases[1]["reason"] and result.ok


# ── the table ──

def test_every_failure_after_arming_leads_to_land_or_disarm_except_lost_and_pilot():
    for phase in phases.PHASES[phases.PHASES.index("arm"):]:
        row = phases.TRANSITIONS[phase]
        assert set(row) <= set(phases.EVENTS)
        for event, nxt in row.items():
            if event in ("lost", "pilot") or (phase == "disarm" and event != "failsafe") or event == "unconfirmed":
                continue
            if event != "ok":
                assert nxt in ("hold", "land", "disarm"), (phase, event, nxt)
    with pytest.raises(ValueError, match="allowed"):
        phases.next_phase("mission", "refuse")


def test_each_transition_is_one_log_row(world):
    result = _flight(world, FakeAutopilot("px4")).run()
    logged = [r[-1] for r in result.rows if " -> " in r[-1]]
    assert len(logged) == len(result.phases)
    assert all(f"{p['phase']} -> {p['next']} ({p['event']})" in row for p, row in zip(result.phases, logged, strict=True))
    assert not math.isnan(result.flight_s) and result.flight_s > 5
