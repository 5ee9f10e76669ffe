"""The Ray executor on a local Ray cluster: one task per batch, results in the same directory layout."""

from __future__ import annotations

import dataclasses

import pytest

from piezonav.experiments import matrix
from piezonav.experiments.execution import load_results, reproduce

ray = pytest.importorskip("ray")


@pytest.mark.slow
def test_ray_executor_fills_the_results_directory(tmp_path, monkeypatch):
    steps = matrix.same_steps(2_048)
    tiny = dataclasses.replace(matrix.SCALE["quick"], main_steps=steps, side_steps=steps, seeds=(42,),
                               side_seeds=(42,), ablation_seeds=(42,), robustness=("clean",), learning_rates=(1e-3,),
                               batch_sizes=(64,), buffer_sizes=(40_000,), obstacle_counts=(8,), eval_episodes=2,
                               paper_budget_steps=1_024, curve_every=1_024)
    monkeypatch.setitem(matrix.SCALE, "quick", tiny)
    ray.init(num_cpus=2, include_dashboard=False, ignore_reinit_error=True, log_to_driver=False)
    try:
        out = tmp_path / "res"
        timings = reproduce(out, scale="quick", executor="ray", log=lambda m: None)
        assert {v["status"] for k, v in timings.items() if k != "astar"} == {"done"}
        assert load_results(out)["missing"] == []
        again = reproduce(out, scale="quick", executor="ray", log=lambda m: None)
        assert {v["status"] for k, v in again.items() if k != "astar"} == {"skipped"}
    finally:
        ray.shutdown()
