"""The A*+PID baseline: planner geometry, tracking through the env, evaluation protocol, CLI."""

import json

import numpy as np
import pytest
from _navtest import mk

from piezonav.cli import main
from piezonav.nav import astar_pid as A


def test_segment_clear():
    c = np.array([[0.0, 0.0, 0.0]])
    assert not A.segment_clear(np.array([-2.0, 0.5, 0]), np.array([2.0, 0.5, 0]), c, 0.95, 4.6)
    assert A.segment_clear(np.array([-2.0, 1.0, 0]), np.array([2.0, 1.0, 0]), c, 0.95, 4.6)
    assert not A.segment_clear(np.array([-2.0, 1.0, 0]), np.array([4.8, 1.0, 0]), c, 0.95, 4.6)  # box
    assert A.segment_clear(np.array([-2.0, 0, 0]), np.array([2.0, 0, 0]), np.zeros((0, 3)), 0.95, 4.6)


def test_astar_grid_finds_shortest_and_reports_blocked():
    occ = np.zeros((5, 5, 5), bool)
    path = A.astar_grid(occ, (0, 0, 0), (4, 4, 4))
    assert len(path) == 5  # the straight diagonal
    occ[2] = True  # a full wall x = 2
    assert A.astar_grid(occ, (0, 0, 0), (4, 4, 4)) is None
    occ[2, 4, 4] = False  # one hole
    path = A.astar_grid(occ, (0, 0, 0), (4, 0, 0))
    assert (2, 4, 4) in path


def test_plan_path_detours_around_obstacles_and_is_short():
    start, goal = np.array([-3.0, 0.0, 0.0]), np.array([3.0, 0.0, 0.0])
    centers = np.array([[0.0, 0.0, 0.0], [1.5, 0.8, 0.3]])
    cfg = A.AStarPIDConfig()
    wp, found = A.plan_path(start, goal, centers, 0.6, 5.0, cfg)
    assert found and len(wp) >= 3
    np.testing.assert_allclose(wp[0], start)
    np.testing.assert_allclose(wp[-1], goal)
    clearance = 0.6 + cfg.inflation_m
    for a, b in zip(wp[:-1], wp[1:], strict=True):
        assert A.segment_clear(a, b, centers, clearance - 0.12, 5.0)  # grid corners may cut a little
    length = np.sum(np.linalg.norm(np.diff(wp, axis=0), axis=1))
    assert length < 1.15 * 6.0
    # no obstacle in the way: the straight line
    wp, found = A.plan_path(start, goal, np.array([[0.0, 3.0, 0.0]]), 0.6, 5.0, cfg)
    assert found and len(wp) == 2


def test_config_validation():
    with pytest.raises(ValueError, match="cruise_speed_mps"):
        A.AStarPIDConfig(cruise_speed_mps=-1.0)
    with pytest.raises(ValueError, match="max_waypoints"):
        A.AStarPIDConfig(max_waypoints=2.5)


@pytest.fixture(scope="module")
def evaluated():
    p = mk(num_obstacles=12)
    return p, A.evaluate_seed(42, 6, p, return_trajectories=True)


def test_evaluate_seed_metrics_are_consistent(evaluated):
    p, out = evaluated
    n = 6
    for k in A.METRIC_KEYS:
        assert out[k].shape == (n,)
    outcome = out["success"].astype(int) + out["crash"] + out["out_of_bounds"] + out["depleted"] + out["truncated"]
    np.testing.assert_array_equal(outcome, 1)  # exactly one way each episode ended
    assert out["success"].mean() >= 0.8  # a competent planner on this world
    assert np.all(out["battery_used_pct"] > 0) and np.all(out["steps"] > 0)
    # the trajectory's length matches the env's path accounting
    traj = out["trajectories"]
    for i in range(n):
        steps = int(out["steps"][i])
        seg = np.linalg.norm(np.diff(traj[i, : steps + 1], axis=0), axis=1).sum()
        np.testing.assert_allclose(seg, out["path_length_m"][i], rtol=1e-3)


def test_evaluate_is_deterministic_and_uses_eval_keys(evaluated):
    p, out = evaluated
    again = A.evaluate_seed(42, 6, p)
    for k in A.METRIC_KEYS:
        np.testing.assert_array_equal(out[k], again[k])
    summary = A.summarize(out, 42)
    assert 0 <= summary["success"] <= 1 and summary["episodes"] == 6 and summary["seed"] == 42
    assert summary["success"] == pytest.approx(float(np.mean(out["success"])))


def test_cli_baseline_astar_json(capsys):
    # 6 episodes: the same batch shape as the fixture, so the compiled rollout is reused
    rc = main(["baseline", "astar", "--episodes", "6", "--seeds", "1,2", "--harvest-table", "paper-p3", "--json"])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert [r["seed"] for r in data["per_seed"]] == [1, 2]
    assert set(data["mean"]) == set(data["std"]) and "success" in data["mean"]
    v = [r["success"] for r in data["per_seed"]]
    assert data["std"]["success"] == pytest.approx(float(np.std(v, ddof=1)))      # sample std everywhere
    assert data["episodes_per_seed"] == 6


def test_cli_table_and_bad_input(capsys):
    rc = main(["baseline", "astar", "--episodes", "6", "--seeds", "5", "--harvest-table", "paper-p3"])
    out = capsys.readouterr().out
    assert rc == 0 and "mean ± std" in out and "success (%)" in out
    assert main(["baseline", "astar", "--episodes", "0", "--harvest-table", "paper-p3"]) == 2
    assert main(["baseline", "astar", "--episodes", "1", "--num-obstacles", "99", "--harvest-table", "paper-p3"]) == 2
    err = capsys.readouterr().err
    assert "num_obstacles" in err and "Traceback" not in err


@pytest.mark.slow
def test_full_protocol_five_seeds_forty_episodes():
    # the reported figure: 5 seeds × 40 evaluation episodes on the default 8-obstacle world
    res = A.evaluate([42, 123, 456, 789, 1011], 40, mk())
    assert res["mean"]["success"] >= 0.95
    assert 5.0 < res["mean"]["battery_used_pct"] < 40.0
    assert len(res["per_seed"]) == 5
