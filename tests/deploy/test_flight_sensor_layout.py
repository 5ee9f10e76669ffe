"""``fly`` flies the sensor layout its policy was trained with and refuses, in one line and before arming, a vehicle
whose range sensors are another layout's (against the lockstep fake autopilot, :mod:`fake_autopilot`)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from piezonav.deploy.flight_policy import FlightPolicy
from piezonav.deploy.fly import Flight, FlightError, FlySettings, world_start
from piezonav.deploy.vehicle import world_goal, world_home
from piezonav.nav.env import make_env

sys.path.insert(0, str(Path(__file__).parent))
from fake_autopilot import FakeAutopilot  # noqa: E402


def _steer(obs) -> np.ndarray:
    return np.clip(3.0 * obs[0:3] - 1.0 * obs[3:6], -1.0, 1.0).astype(np.float32)


def _flight(policy_layout: str, fake: FakeAutopilot) -> Flight:
    env, params = make_env("point-mass", sensors=policy_layout, num_obstacles=0)
    policy = FlightPolicy(_steer, env, params, "scripted", "test")
    settings = FlySettings(seconds=25.0, land_timeout_s=20.0)
    return Flight(policy, settings, world_goal(env, params, 0, 0), world_home(env, params, 0, 0),
                  world_start(env, params, 0, 0)[2], link=fake)


def test_a_body_policy_flies_a_vehicle_with_the_body_ring():
    fake = FakeAutopilot("px4", sensors="body")
    result = _flight("body", fake).run()
    assert result.ok and result.outcome == "goal", result.reason
    assert np.all(np.isfinite(result.rows[-1][1:4]))


@pytest.mark.parametrize("policy_layout, vehicle_layout, names", [("body", "paper", ("CUSTOM id 6", "YAW_315")),
                                                                  ("paper", "body", ("YAW_45 id 7", "CUSTOM"))])
def test_a_vehicle_with_another_layout_is_refused_before_arming_naming_both(policy_layout, vehicle_layout, names):
    fake = FakeAutopilot("px4", sensors=vehicle_layout)
    with pytest.raises(FlightError, match=f"not the policy's {policy_layout!r} layout") as err:
        _flight(policy_layout, fake).run()
    reason = str(err.value)
    assert "\n" not in reason and all(n in reason for n in names), reason
    assert not fake.armed and not [c for c, _ in fake.commands if c == 400]      # never armed (ARM_DISARM = 400)
    assert fake.clock.now() < FlySettings().connect_timeout_s                    # told at once, not at the timeout
