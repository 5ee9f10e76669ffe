"""End to end on a tiny matrix with the quadrotor cells: train everything, rerun (all skipped), lose a run (only its
batch reruns), report both dynamics side by side."""

from __future__ import annotations

import dataclasses

import pytest

from piezonav.experiments import matrix
from piezonav.experiments.execution import reproduce
from piezonav.experiments.reproduction_report import write_report


@pytest.mark.slow
def test_tiny_reproduce_resumes_and_skips(tmp_path, monkeypatch):
    steps = matrix.same_steps(4_096)
    tiny = dataclasses.replace(matrix.SCALE["quick"], main_steps=steps, side_steps=steps, quadrotor_steps=steps, seeds=(42,),
                               side_seeds=(42,), ablation_seeds=(42,), robustness=("clean",), learning_rates=(1e-3,),
                               batch_sizes=(64,), buffer_sizes=(40_000,), obstacle_counts=(8,), eval_episodes=2,
                               paper_budget_steps=2_048, curve_every=1_024)
    monkeypatch.setitem(matrix.SCALE, "quick", tiny)
    monkeypatch.setenv("PIEZONAV_CACHE_DIR", str(tmp_path / "cache"))      # the report's Section 2 cache: not the user's
    out = tmp_path / "res"
    first = reproduce(out, scale="quick", log=lambda m: None, dynamics="quadrotor")
    assert all(v["status"] == "done" for k, v in first.items() if not k.startswith("astar"))
    assert sum(k.endswith("-quadrotor") and not k.startswith("astar") for k in first) == 3
    assert len(list((out / "astar-quadrotor").glob("*.json"))) == 1
    again = reproduce(out, scale="quick", log=lambda m: None, dynamics="quadrotor")
    assert all(v["status"] == "skipped" for k, v in again.items() if not k.startswith("astar"))
    victim = next(p for p in (out / "runs").iterdir() if '"sac"' in (p / "run.json").read_text())
    (victim / "eval.json").unlink()
    kept = {p.name: (p / "eval.json").stat().st_mtime_ns for p in (out / "runs").iterdir() if p != victim}
    third = reproduce(out, scale="quick", log=lambda m: None, dynamics="quadrotor")
    assert sorted(v["status"] for k, v in third.items() if not k.startswith("astar")).count("done") == 1
    # only the lost run trains again; its batch mates (SAC's batch has several) keep their files
    assert {p.name: (p / "eval.json").stat().st_mtime_ns for p in (out / "runs").iterdir() if p != victim} == kept
    assert (victim / "eval.json").exists()
    snap = list((out / "runs").glob("*/eval_at_2048.json"))
    assert len(snap) == len(list((out / "runs").iterdir()))       # every run also evaluated at the paper's budget
    report = write_report(out, third, sobol_n=16)
    text = report.read_text()
    assert "Table 13" in text and (out / "report.html").stat().st_size > 10_000
    assert "## Point mass vs quadrotor" in text and "| main/sac |" in text.split("## Point mass vs quadrotor")[1]
    quad = next(p for p in (out / "runs").iterdir() if "quadrotor" in (p / "run.json").read_text())
    assert "arm_harvested_energy_j" in (quad / "eval.json").read_text()
    assert "## Four-arm frame" in text and "## Deployment circuit" in text and "2/π" in text
