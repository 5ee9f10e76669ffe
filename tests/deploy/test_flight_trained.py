"""A trained SAC policy survives the protocol: the evaluation episodes ``piezonav evaluate`` flies in process, flown
again through ``fly`` ↔ ``sitl`` on the loopback (and once through MAVProxy, a real ground-station router)."""

import shutil
import subprocess
import sys
import threading
import time

import jax
import numpy as np
import pytest

from piezonav.agents import rundir
from piezonav.agents.evaluation import evaluate
from piezonav.agents.policy import export_onnx, load_policy
from piezonav.cli import main
from piezonav.deploy.flight_policy import load_flight_policy, run_env_spec
from piezonav.deploy.fly import FlySettings, fly
from piezonav.deploy.sitl import Sitl, SitlSettings
from piezonav.deploy.vehicle import world_goal

pytestmark = pytest.mark.slow
SEED, EPISODES, TIME_SCALE = 42, 10, 2.0


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("deploy") / "sac"
    assert main(["train", "--algo", "sac", "--seeds", str(SEED), "--steps", "100000", "--out", str(out)]) == 0
    return str(out)


def _in_process_success(run_dir) -> np.ndarray:
    policy = load_flight_policy(run_dir)
    saved = load_policy(rundir.policy_path(run_dir, SEED))
    stats = evaluate("sac", saved.config, policy.env, jax.tree.map(lambda x: x[None], saved.params), policy.params,
                     [SEED], episodes=EPISODES)
    return stats["success"][0].astype(bool)


def _high_goal_episode(run_dir) -> int:
    """Of the episodes the policy flies to the goal in process, the one with the highest goal: the farthest from
    fly's floor fence, which the env the policy trained in does not have."""
    policy, ok = load_flight_policy(run_dir), _in_process_success(run_dir)
    goal_z = [world_goal(policy.env, policy.params, SEED, i)[2] for i in range(EPISODES)]
    return int(max(np.flatnonzero(ok), key=lambda i: goal_z[i]))


def _fly_episode(policy, episode, port, connect_port=None):
    sitl = Sitl(SitlSettings(port=port, seed=SEED, episode=episode, time_scale=TIME_SCALE))
    thread = threading.Thread(target=sitl.run, daemon=True)
    thread.start()
    try:
        settings = FlySettings(connect=f"udp:127.0.0.1:{connect_port or port}", time_scale=TIME_SCALE, seconds=25.0,
                               land_timeout_s=20.0)
        return fly(policy, settings, world_goal(policy.env, policy.params, SEED, episode))
    finally:
        sitl.stop.set()
        thread.join(timeout=10)


def test_link_success_agrees_with_in_process_evaluation(run_dir):
    """Tolerance: the same outcome on at least 8 of 10 episodes (the link's ranges are whole centimetres and its
    battery whole percent, and a late set-point repeats the previous one: a marginal episode may go either way)."""
    want = _in_process_success(run_dir)
    assert want.mean() >= 0.6                          # a policy that flies: the comparison means something
    policy = load_flight_policy(run_dir)
    flights = [_fly_episode(policy, i, 14_800 + i) for i in range(EPISODES)]
    # fly's envelope holds where the stopping point would pass below the floor fence, a rule the env the policy
    # trained in does not have: those episodes say nothing about the link (issue 34, open) and are left out
    fenced = np.array([f.outcome == "failsafe" and "floor breach" in f.reason for f in flights])
    got = np.array([f.reached_goal for f in flights])
    assert (~fenced).sum() >= 4, [f.reason for f in flights]
    assert (got == want)[~fenced].mean() >= 0.8, (got, want, fenced)


def test_exported_onnx_policy_flies(run_dir, tmp_path):
    saved = load_policy(rundir.policy_path(run_dir, SEED))
    path = str(tmp_path / "policy.onnx")
    algo, env_spec = run_env_spec(run_dir)
    export_onnx(saved, path, {"algo": algo, "env": env_spec})
    onnx_policy, jax_policy = load_flight_policy(path), load_flight_policy(run_dir)
    obs = np.random.default_rng(0).uniform(0, 1, 17).astype(np.float32)
    np.testing.assert_allclose(onnx_policy.act(obs), jax_policy.act(obs), atol=1e-5)
    assert _fly_episode(onnx_policy, _high_goal_episode(run_dir), 14_830).reached_goal


@pytest.mark.skipif(shutil.which("mavproxy.py") is None, reason="MAVProxy not installed (the mavproxy extra)")
def test_flight_through_mavproxy(run_dir, tmp_path):
    """sitl → MAVProxy (udpin 14840, forwarding to udpout 14841) → fly, and fly's commands back the same way."""
    episode = _high_goal_episode(run_dir)
    proxy = subprocess.Popen([sys.executable, shutil.which("mavproxy.py"), "--master=udpin:127.0.0.1:14840",
                              "--out=udpout:127.0.0.1:14841", "--daemon", "--non-interactive",
                              f"--state-basedir={tmp_path}"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(3.0)                                 # MAVProxy's start-up
        result = _fly_episode(load_flight_policy(run_dir), episode, 14_840, connect_port=14_841)
    finally:
        proxy.terminate()
        proxy.wait(timeout=10)
    assert result.reached_goal and result.landed
