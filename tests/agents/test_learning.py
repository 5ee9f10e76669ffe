"""Learning checks on reference tasks with recorded budgets (slow: ``pytest -m slow tests/agents``).

Budgets (2 seeds each, paper hyperparameters unless stated):
SAC Pendulum 15k steps → eval return > −300 (random ≈ −1,200; recorded: seeds 0, 1 → −205, −239; at 10k seed 0
is still at −460 to −550 with every matmul dtype since the agents draw their randomness in one call per step);
PPO Pendulum 150k steps → mean > −400 (each > −700);
DQN CartPole 50k steps → mean episode length > 150 (random ≈ 22). Plus the nav env through the CLI.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from piezonav.agents import runner
from piezonav.agents.evaluation import evaluate
from piezonav.agents.reference_envs import CartPole, Pendulum
from piezonav.agents.registry import make_config

pytestmark = pytest.mark.slow


def _learn(algo, env, steps, overrides=None):
    cfg = make_config(algo, overrides)
    res = runner.train(algo, env, env.default_params(), [0, 1], steps, cfg, curve_every=5_000,
                       checkpoint_every=steps)
    stats = evaluate(algo, cfg, env, res.policy_params(), env.default_params(), res.seeds, episodes=10)
    return np.mean(stats["episode_return"], axis=1)


def test_sac_learns_pendulum_in_15k_steps():
    """The SAC implementation learns a standard task. With 5-step targets, lr 3e-4 and an update every env
    step (the nav preset until issue 18; −205 / −239 at 15k): the current nav preset (10-step, lr 1e-3, an
    update every second step) is tuned for the nav env's sparse goal and is slower on Pendulum's dense reward
    (seed 0: −492 at 15k with 10-step lr 1e-3; −357 with 5-step lr 3e-4 and half the updates)."""
    ret = _learn("sac", Pendulum(), 15_000, {"n_step": 5, "lr": 3e-4, "update_every": 1})
    assert np.all(ret > -300), ret


def test_ppo_learns_pendulum_in_150k_steps():
    # recorded: seeds 0, 1 → −490, −144 (PPO with a fixed σ is seed-sensitive on Pendulum)
    ret = _learn("ppo", Pendulum(), 150_000)
    assert np.mean(ret) > -400 and np.all(ret > -700), ret


def test_dqn_learns_cartpole_in_50k_steps():
    ret = _learn("dqn", CartPole(), 50_000)
    assert np.all(ret > 150), ret


@pytest.mark.parametrize("algo", ["sac", "ppo", "dqn"])
def test_nav_env_train_and_evaluate_through_cli(tmp_path, capsys, algo):
    from piezonav.cli import main
    out = str(tmp_path / algo)
    args = ["train", "--algo", algo, "--seeds", "1,2", "--steps", "4096", "--curve-every", "2048",
            "--checkpoint-every", "4096", "--episodes", "4", "--obstacles", "4", "--wind", "0.3",
            "--noise", "0.05", "--reward-mode", "no_energy", "--out", out, "--json"]
    assert main(args) == 0
    m = json.loads(capsys.readouterr().out)
    assert {"success", "battery_used_pct", "harvested_energy_j"} <= set(m["mean"]) and set(m["mean"]) == set(m["std"])
    assert main(["evaluate", out, "--episodes", "4", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["per_seed"] == m["per_seed"]
    if algo == "sac":      # a flown episode's motor RPM history, through the deployment chain
        csv = str(tmp_path / "episode.csv")
        assert main(["evaluate", out, "--episodes", "4", "--rpm-csv", csv, "--seed", "2", "--episode", "1", "--json"]) == 0
        info = json.loads(capsys.readouterr().out)["rpm_csv"]
        rows = [ln.split(",") for ln in open(csv).read().splitlines()[2:]]
        assert info["seed"] == 2 and len(rows) == info["steps"] > 1
        assert all(5200.0 <= float(r) <= 9000.0 for _, r in rows)        # the env's thrust → RPM map
        assert main(["harvest", "mission", "--profile", csv, "--circuit", "ac", "--arms", "4", "--json"]) == 0
        flight = json.loads(capsys.readouterr().out)
        assert flight["delivered_j"] > 0 and flight["duration_s"] == pytest.approx(0.05 * (len(rows) - 1), rel=1e-6)
    pytest.importorskip("tensorboardX")          # CI installs the `tensorboard` extra for the slow tests
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    ea = EventAccumulator(f"{out}/tb/seed_1")
    ea.Reload()
    assert [e.step for e in ea.Scalars("train/success")] == [2048, 4096]


def test_quadrotor_env_trains_and_evaluates_through_cli(tmp_path, capsys):
    from piezonav.cli import main
    out = str(tmp_path / "quad")
    args = ["train", "--algo", "sac", "--dynamics", "quadrotor", "--seeds", "1", "--steps", "4096", "--curve-every",
            "2048", "--checkpoint-every", "4096", "--episodes", "4", "--out", out, "--json"]
    assert main(args) == 0
    m = json.loads(capsys.readouterr().out)
    conf = json.load(open(f"{out}/config.json"))
    assert conf["env"]["dynamics"] == "quadrotor"
    assert 0.0 <= m["mean"]["battery_used_pct"] < 5.0          # joules of a 111.9 kJ pack, not 0.1 %/step
    assert main(["evaluate", out, "--episodes", "4", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["per_seed"] == m["per_seed"]
    arms = m["mean"]["arm_harvested_energy_j"]                  # per arm: four instrumented arms
    assert len(arms) == 4 and all(a > 0 for a in arms)
    assert sum(arms) == pytest.approx(m["mean"]["harvested_energy_j"], rel=1e-4) and m["mean"]["energy_used_j"] > 0
    csv = str(tmp_path / "quad.csv")                            # the flown episode's four motors
    assert main(["evaluate", out, "--episodes", "4", "--rpm-csv", csv, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rpm_csv"]["steps"] > 1
    lines = open(csv).read().splitlines()
    assert lines[1] == "time_s,rpm_1,rpm_2,rpm_3,rpm_4"
    rpm = np.array([[float(x) for x in ln.split(",")[1:]] for ln in lines[2:]])
    assert np.all((rpm > 1000) & (rpm < 12000)) and np.ptp(rpm, axis=1).max() > 1.0   # motors differ
    assert main(["harvest", "mission", "--profile", csv, "--circuit", "ac", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["delivered_j"] > 0
