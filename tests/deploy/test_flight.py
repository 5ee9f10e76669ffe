"""``fly`` ↔ ``sitl`` over the loopback: the protocol carries the episode the env flies in process, and every
failure ends in a hold and a landing (or a clear refusal), never a traceback or a bad set-point on the link."""

import itertools
import sys
import threading
import time
from pathlib import Path

import jax
import numpy as np
import pytest

from piezonav.deploy import frames
from piezonav.deploy.flight_policy import FlightPolicy
from piezonav.deploy.fly import MASK_HOLD, FlightError, FlySettings, fly, world_start
from piezonav.deploy.link import Impairment
from piezonav.deploy.safety import Limits
from piezonav.deploy.sitl import Sitl, SitlSettings
from piezonav.deploy.vehicle import world_goal, world_home
from piezonav.episodes import eval_episode_keys, eval_step_key
from piezonav.nav.env import make_env

sys.path.insert(0, str(Path(__file__).parent))
from udp_ports import port_counter  # noqa: E402

TIME_SCALE = 4.0
_ports = port_counter(14_700)        # a block per xdist worker (udp_ports)


def _steer(obs) -> np.ndarray:
    """A scripted policy: toward the goal, damped (the protocol's test needs a policy, not a learned one)."""
    return np.clip(3.0 * obs[0:3] - 1.0 * obs[3:6], -1.0, 1.0).astype(np.float32)


def _steer_gently(obs) -> np.ndarray:
    """:func:`_steer` with twice the damping: slow enough near the walls to stay inside ``fly``'s envelope on the
    quadrotor too (its 0.5 s reaction; ``_steer`` arrives at episode 0's goal too fast to stop inside the arena)."""
    return np.clip(3.0 * obs[0:3] - 2.0 * obs[3:6], -1.0, 1.0).astype(np.float32)


@pytest.fixture(scope="module")
def world():
    env, params = make_env("point-mass", num_obstacles=0)
    return env, params


def _in_process(env, params, act, seed, episode):
    """The episode flown in process, as ``piezonav evaluate`` flies it: (success, steps, final position)."""
    key = eval_episode_keys(seed, episode + 1)[episode]
    obs, state = env.reset(key, params)
    step = jax.jit(env.step_env)
    for t in range(int(params.world.max_steps)):
        obs, state, _, _, _, info = step(eval_step_key(key, t), state, act(np.asarray(obs)), params)
        if bool(info["done"]):
            return bool(info["success"]), t + 1, np.asarray(state.pos)
    return False, int(params.world.max_steps), np.asarray(state.pos)


class _Vehicle:
    """A sitl in a thread on a fresh port."""

    def __init__(self, seed=0, episode=0, dynamics="point-mass", impairment=None, num_obstacles=0, time_scale=TIME_SCALE,
                 lockstep=False):
        self.port, self.time_scale = next(_ports), time_scale
        settings = SitlSettings(port=self.port, dynamics=dynamics, seed=seed, episode=episode, time_scale=time_scale,
                                impairment=impairment or Impairment(), lockstep=lockstep)
        from piezonav.deploy.vehicle import SimVehicle
        env, params = make_env(dynamics, num_obstacles=num_obstacles)
        self.sitl = Sitl(settings, SimVehicle(env, params, seed, episode))
        self.seen = []
        handle = self.sitl.handle

        self.commands = []

        def spy(msg, now):
            if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
                self.seen.append((msg.type_mask, (msg.afx, msg.afy, msg.afz), (msg.x, msg.y, msg.z)))
            elif msg.get_type() == "COMMAND_LONG":
                self.commands.append((msg.command, (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5,
                                                    msg.param6, msg.param7)))
            return handle(msg, now)                  # an answer (a lockstep step) or not

        self.sitl.handle = spy
        self.thread = threading.Thread(target=self.sitl.run, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.sitl.stop.set()
        self.thread.join(timeout=10)

    def connect(self) -> str:
        return f"udp:127.0.0.1:{self.port}"


def _fly(policy, settings, seed=0, episode=0, **kw):
    """``fly`` from the ground of that world: home below the episode's start, take-off to its altitude."""
    env, params = policy.env, policy.params
    return fly(policy, settings, world_goal(env, params, seed, episode), world_home(env, params, seed, episode),
               world_start(env, params, seed, episode)[2], **kw)


def _settings(vehicle, **kw) -> FlySettings:
    return FlySettings(connect=vehicle.connect(), time_scale=vehicle.time_scale,
                       **{"seconds": 25.0, "land_timeout_s": 20.0, **kw})


@pytest.mark.slow       # 18-35 s at 2x on a loaded 2-core machine; the default suite flies the ground-to-ground
#                         loopback in test_cli_deploy (4x, 2 s of mission) and every phase against fake_autopilot
@pytest.mark.parametrize("dynamics, episode", [("point-mass", 0), pytest.param("point-mass", 1, marks=pytest.mark.slow),
                                               pytest.param("quadrotor", 0, marks=pytest.mark.slow)])
def test_protocol_flight_from_the_ground_reaches_the_goal_lands_and_disarms(dynamics, episode):
    """The sitl vehicle starts on the floor below the episode's start: fly arms, takes off to the start altitude,
    flies the policy to the goal the env reaches in process — inside fly's envelope there too (``stop_in_arena``) —,
    lands and sees the vehicle disarm."""
    env, params = make_env(dynamics, num_obstacles=0)
    success, _, end = _in_process(*make_env(dynamics, num_obstacles=0, stop_in_arena=1), _steer_gently, 0, episode)
    assert success                                   # the scripted policy reaches this goal in process
    policy = FlightPolicy(_steer_gently, env, params, "scripted", "test")
    with _Vehicle(0, episode, dynamics=dynamics, time_scale=2.0) as v:   # 25 ms a step: slack for a busy machine
        result = _fly(policy, _settings(v), 0, episode)
        vehicle = v.sitl.vehicle
    assert result.outcome == "goal" and result.ok, result.phases
    assert result.phase_names == ["connect", "preflight", "arm", "offboard", "takeoff", "mission", "land", "disarm"]
    assert not vehicle.armed and vehicle.on_ground
    # the mission's last position is at the goal, as the env's episode ended (the take-off's few cm of altitude
    # error and the steps it took — other noise keys — make the path not the same to the step)
    at_goal = [r for r in result.rows if r[-2] == "mission" and r[-1] == ""][-1]
    assert np.linalg.norm(np.asarray(at_goal[1:4], float) - end) < 0.6
    assert v.seen and all(np.isfinite(acc).all() for _, acc, _ in v.seen)


@pytest.mark.slow
def test_a_lockstep_vehicle_is_flown_from_the_ground_to_the_goal_and_lands_and_disarms():
    """``sitl --lockstep`` steps once per set-point or command, and by itself while it lands (``fly`` sends
    nothing then, as to PX4): every phase, the goal, the landing and the disarm."""
    env, params = make_env("point-mass", num_obstacles=0)
    policy = FlightPolicy(_steer, env, params, "scripted", "test")
    with _Vehicle(0, 0, time_scale=1.0, lockstep=True) as v:       # the landing's ~8 s at one step per 50 ms
        result = _fly(policy, _settings(v, land_timeout_s=40.0), 0, 0)
        vehicle = v.sitl.vehicle
    assert result.outcome == "goal" and result.ok, (result.reason, result.phases)
    assert result.phase_names == ["connect", "preflight", "arm", "offboard", "takeoff", "mission", "land", "disarm"]
    assert not vehicle.armed and vehicle.on_ground


def _in_mission(v: _Vehicle, then, setpoints: int = 20, timeout_s: float = 60.0) -> threading.Thread:
    """A thread that calls ``then()`` once the vehicle has received ``setpoints`` of the mission's acceleration
    set-points, however long connect and take-off took on this machine (a fixed wall-clock timer fired before
    the first heartbeat under CI's load)."""
    def wait():
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and sum(m == frames.MASK_ACCEL for m, _, _ in list(v.seen)) < setpoints:
            time.sleep(0.01)
        then()

    thread = threading.Thread(target=wait, daemon=True)
    thread.start()
    return thread


@pytest.mark.slow
def test_killing_the_vehicle_is_a_lost_link_not_a_landing(world):
    env, params = world
    policy = FlightPolicy(_steer, env, params, "scripted", "test")
    v = _Vehicle(0, 0)
    v.thread.start()
    _in_mission(v, v.sitl.stop.set)
    result = _fly(policy, _settings(v, land_timeout_s=1.0))
    v.thread.join(timeout=10)
    assert sum(mask == frames.MASK_ACCEL for mask, _, _ in v.seen) >= 20   # it was killed in the mission
    assert result.outcome == "lost" and "autopilot's own failsafe" in result.reason and not result.landed


@pytest.mark.slow
def test_a_gimbal_relayed_by_the_autopilot_does_not_change_what_fly_believes(world):
    """PX4 relays its components' heartbeats; a gimbal's says "disarmed, mode 0". Taken as the vehicle's, ``fly``
    would report that the vehicle left offboard and skip the landing."""
    from pymavlink.dialects.v20 import common as mavlink

    env, params = world
    policy = FlightPolicy(_steer, env, params, "scripted", "test")
    with _Vehicle(0, 0) as v:
        gimbal = mavlink.MAVLink(v.sitl.link.conn, srcSystem=1, srcComponent=mavlink.MAV_COMP_ID_GIMBAL)

        def relay():
            for _ in range(10):
                gimbal.send(gimbal.heartbeat_encode(mavlink.MAV_TYPE_GIMBAL, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                                    mavlink.MAV_STATE_ACTIVE))
                time.sleep(0.1)

        relayed = _in_mission(v, relay)
        result = _fly(policy, _settings(v))
        relayed.join()
    assert result.outcome == "goal" and result.ok, result.reason
    assert result.ignored >= 5 and f"1:{mavlink.MAV_COMP_ID_GIMBAL} HEARTBEAT" in result.rows[-1][-1]
    # the landing keeps the heading and lands where the vehicle is: yaw, latitude and longitude NaN, not 0
    land = [p for c, p in v.commands if c == mavlink.MAV_CMD_NAV_LAND]
    assert land and all(np.isnan(p[3:6]).all() for p in land)


@pytest.mark.slow
def test_nan_action_never_reaches_the_link(world):
    env, params = world
    calls = itertools.count()

    def broken(obs):
        return np.full(3, np.nan, np.float32) if next(calls) > 80 else _steer(obs)

    policy = FlightPolicy(broken, env, params, "scripted", "test")
    with _Vehicle(0, 0) as v:
        result = _fly(policy, _settings(v))
    assert result.outcome == "failsafe" and "not finite" in result.reason and result.landed
    accel = [acc for mask, acc, _ in v.seen if mask == frames.MASK_ACCEL]
    assert len(accel) > 40 and np.isfinite(accel).all()
    # after the failsafe: position set-points at a finite position
    holds = [pos for mask, _, pos in v.seen if mask == MASK_HOLD]
    assert holds and np.isfinite(holds).all()


def test_a_vehicle_without_range_sensors_is_refused_naming_what_is_missing(world):
    env, params = world
    policy = FlightPolicy(_steer, env, params, "scripted", "test")
    with _Vehicle(0, 0) as v:
        v.sitl.distance_sensors = lambda ms, r_ned: []
        with pytest.raises(FlightError, match=r"incomplete telemetry within 2 s: no DISTANCE_SENSOR 0 \(NONE\), .*7 \(CUSTOM\)$"):
            _fly(policy, _settings(v, connect_timeout_s=2.0))
    assert not [s for s in v.seen if s[0] == frames.MASK_ACCEL]      # nothing was flown


@pytest.mark.slow
def test_geofence_breach_lands(world):
    env, params = world
    policy = FlightPolicy(lambda obs: np.array([1.0, 0.0, 0.0], np.float32), env, params, "scripted", "test")
    with _Vehicle(0, 0) as v:
        result = _fly(policy, _settings(v, limits=Limits(fence_m=4.0)))
    assert result.outcome == "failsafe" and "geofence" in result.reason and result.landed


def test_lost_link_at_start_is_a_refusal_not_a_flight(world):
    env, params = world
    policy = FlightPolicy(_steer, env, params, "scripted", "test")
    with pytest.raises(FlightError, match="no autopilot heartbeat"):
        fly(policy, FlySettings(connect="udp:127.0.0.1:14699", connect_timeout_s=0.3), (0.0, 0.0, 0.0))


def test_total_packet_loss_never_takes_off(world):
    env, params = world
    policy = FlightPolicy(_steer, env, params, "scripted", "test")
    with _Vehicle(0, 0, impairment=Impairment(loss=1.0)) as v, pytest.raises(FlightError):
        fly(policy, _settings(v, connect_timeout_s=1.0), (0.0, 0.0, 0.0))
    assert v.sitl.vehicle.t == 0 and not v.sitl.vehicle.armed


@pytest.mark.slow
def test_policy_that_raises_holds_and_lands(world):
    env, params = world
    calls = itertools.count()

    def crashing(obs):
        if next(calls) > 60:
            raise RuntimeError("onnxruntime: bad input")
        return _steer(obs)

    policy = FlightPolicy(crashing, env, params, "scripted", "test")
    with _Vehicle(0, 0) as v:
        result = _fly(policy, _settings(v))
    assert result.outcome == "failsafe" and "policy failed: RuntimeError" in result.reason and result.landed


def test_streams_keep_their_rate_whatever_the_loop_jitter():
    """Every env step sends one LOCAL_POSITION_NED, stamped 50 ms after the last (the loop wakes a little late or
    early; a stream's period counts steps, not the loop's clock)."""
    v = _Vehicle(0, 0)
    stamps = []
    send = v.sitl.link.send

    def spy(msg):
        if msg.get_type() == "LOCAL_POSITION_NED":
            stamps.append(msg.time_boot_ms)
        send(msg)

    v.sitl.link.send = spy
    with v:
        time.sleep(6.0 / TIME_SCALE)
    gaps = np.diff(stamps)[5:]                        # after the start (its first sends compile)
    assert len(gaps) >= 40 and set(gaps.tolist()) <= {49, 50, 51}
