"""The harvest-bonus cells' sequential design (issue 35): the stage-2 seed count follows from the pilot's spread, is
capped, is zero when the pilot already has the power, and replanning the same finished pilot gives the same plan."""

from __future__ import annotations

import json

import numpy as np
import pytest

from piezonav.experiments import sequential
from piezonav.experiments.execution import STAGE2_BATCH, manifest_for, plan_stage2, prepare_results_dir, stage1_manifest
from piezonav.experiments.matrix import PAPER_SEEDS, SCALE, STAGE2_MAX_SEEDS, experiment_matrix, plan_batches

#: Five values with mean 0 and sample standard deviation exactly 1 (±√1.6, ±√0.4, 0).
Z = np.array([-np.sqrt(1.6), -np.sqrt(0.4), 0.0, np.sqrt(0.4), np.sqrt(1.6)])
GAIN, MEAN = 0.255, 2.0


def _pilot(sd):
    """Pilot harvests whose pooled sd is ``sd`` and whose bonus side is GAIN higher (mJ)."""
    return MEAN + sd * Z, MEAN * (1 + GAIN) + sd * Z


def test_the_pilots_spread_sets_the_seed_count():
    # standardised difference 1 (sd = the difference to detect): Cohen (1988) Table 2.4.1, d = 1.0, α = 0.05
    # two-sided, power 0.80 → 17 per group
    p = sequential.seeds_plan(*_pilot(GAIN * MEAN), GAIN, max_seeds=20)
    assert p["sd_mj"] == pytest.approx(GAIN * MEAN) and p["diff_mj"] == pytest.approx(GAIN * MEAN)
    assert p["seeds_needed"] == 17 and p["total"] == 17 and not p["capped"]
    assert p["extra_seeds"] == list(sequential.STAGE2_SEEDS[:12]) and p["power_after"] >= 0.8
    # twice the spread asks for more seeds than the cap: it stops at the cap, and says so
    q = sequential.seeds_plan(*_pilot(2 * GAIN * MEAN), GAIN, max_seeds=20)
    assert q["capped"] and q["seeds_needed"] is None and q["total"] == 20 and len(q["extra_seeds"]) == 15
    assert q["power_after"] < 0.8


def test_no_stage_2_when_the_pilot_already_has_the_power():
    p = sequential.seeds_plan(*_pilot(0.01 * MEAN), GAIN, max_seeds=20)
    assert p["seeds_needed"] < 5 and p["total"] == 5 and p["extra_seeds"] == []


def test_stage_2_seeds_are_beyond_the_papers_and_their_evaluation_keys():
    used = set(PAPER_SEEDS) | {s + 9999 for s in PAPER_SEEDS}
    assert not used & (set(sequential.STAGE2_SEEDS) | {s + 9999 for s in sequential.STAGE2_SEEDS})
    assert len(sequential.STAGE2_SEEDS) >= STAGE2_MAX_SEEDS - len(PAPER_SEEDS)
    assert SCALE["quick"].stage2_max_seeds == 0 and SCALE["full"].stage2_max_seeds == STAGE2_MAX_SEEDS


@pytest.mark.parametrize("kw", [{"max_seeds": 1}, {"max_seeds": 99}])
def test_bad_cap_is_refused(kw):
    with pytest.raises(ValueError, match="max_seeds"):
        sequential.seeds_plan(*_pilot(1.0), GAIN, **kw)


def _full_pilot_dir(tmp_path, sd_of):
    """A full-scale results directory whose pilot cells have finished with harvests of spread ``sd_of(vehicle)``
    (the rest of the matrix is not needed for planning)."""
    out = tmp_path / "res"
    cells = experiment_matrix("full", dynamics="quadrotor")
    prepare_results_dir(out, manifest_for("full", cells, plan_batches(cells), dynamics="quadrotor"))
    for vehicle, pair in sequential.pilot_cells(cells).items():
        for c, values in zip(pair, _pilot(sd_of[vehicle]), strict=True):
            for key, seed, v in zip(c.run_keys(), c.seeds, values, strict=True):
                d = out / "runs" / key
                d.mkdir(parents=True, exist_ok=True)
                ev = {"success": [1.0], "battery_used_pct": [20.0], "episode_return": [1.0], "climb_fraction": [0.2],
                      "harvested_energy_j": [v * 1e-3], "crash": [0.0], "steps": [100.0]}
                (d / "run.json").write_text(json.dumps({"seed": seed}))
                (d / "eval.json").write_text(json.dumps(ev))
                (d / "curves.json").write_text(json.dumps({"env_steps": [1.0], "success": [1.0]}))
    return out, cells


def test_stage_2_is_planned_once_and_replanned_the_same(tmp_path):
    out, cells = _full_pilot_dir(tmp_path, {"point-mass": GAIN * MEAN, "quadrotor": 0.01 * MEAN})
    batches = plan_stage2(out, cells, STAGE2_MAX_SEEDS)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["stage2"]["plans"]["point-mass"]["total"] == 17
    assert manifest["stage2"]["plans"]["quadrotor"]["extra_seeds"] == []            # the quadrotor's pilot suffices
    assert manifest["stage2"]["cells"] == ["harvest/energy_no_bonus+", "harvest/energy_bonus+"]
    assert manifest["cells"]["harvest/energy_bonus+"]["seeds"] == list(sequential.STAGE2_SEEDS[:12])
    assert all(b.key.endswith(STAGE2_BATCH) for b in batches) and sum(len(b.runs) for b in batches) == 24
    assert not {r.key for b in batches for r in b.runs} & {k for c in cells for k in c.run_keys()}
    # a rerun: the matrix's own check still passes, and the same pilot plans the same stage 2
    prepare_results_dir(out, manifest_for("full", cells, plan_batches(cells), dynamics="quadrotor"))
    assert [b.key for b in plan_stage2(out, cells, STAGE2_MAX_SEEDS)] == [b.key for b in batches]
    assert json.loads((out / "manifest.json").read_text()) == manifest
    assert stage1_manifest(manifest)["cells"].keys() == {c.name for c in cells}
    # a pilot whose results changed plans another stage 2: refused, not silently replanned
    key = cells[[c.name for c in cells].index("harvest/energy_bonus")].run_keys()[0]
    ev = json.loads((out / "runs" / key / "eval.json").read_text())
    (out / "runs" / key / "eval.json").write_text(json.dumps(ev | {"harvested_energy_j": [0.05]}))
    with pytest.raises(ValueError, match="stage 2 differs"):
        plan_stage2(out, cells, STAGE2_MAX_SEEDS)


def test_stage_2_waits_for_the_whole_pilot():
    cells = experiment_matrix("quick")
    with pytest.raises(ValueError, match="finished runs"):
        sequential.plan({"harvest/energy_no_bonus": [1.0, 1.1]}, cells, GAIN, 20)


@pytest.mark.slow   # trains a tiny matrix (minutes on 2 cores)
def test_tiny_reproduce_trains_stage_2_and_resumes(tmp_path, monkeypatch):
    import dataclasses

    from piezonav.experiments import dynamics_report, matrix
    from piezonav.experiments.execution import reproduce

    steps = matrix.same_steps(4_096)
    tiny = dataclasses.replace(matrix.SCALE["quick"], main_steps=steps, side_steps=steps, seeds=(42, 123),
                               side_seeds=(42,), ablation_seeds=(42,), standard_seeds=(42,), robustness=("clean",),
                               learning_rates=(1e-3,), batch_sizes=(64,), buffer_sizes=(40_000,), obstacle_counts=(8,),
                               eval_episodes=2, paper_budget_steps=2_048, curve_every=1_024, stage2_max_seeds=3)
    monkeypatch.setitem(matrix.SCALE, "quick", tiny)
    # a gain far below any spread: the power analysis asks for more than the cap, so stage 2 adds one seed a side
    monkeypatch.setattr(dynamics_report, "paper_harvest_gain", lambda: 1e-6)
    out = tmp_path / "res"
    first = reproduce(out, scale="quick", log=lambda m: None)
    stage2 = {k: v for k, v in first.items() if k.endswith(STAGE2_BATCH)}
    assert [v["status"] for v in stage2.values()] == ["done"] and next(iter(stage2.values()))["runs"] == 2
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["stage2"]["plans"]["point-mass"]["capped"]
    assert manifest["cells"]["harvest/energy_bonus+"]["seeds"] == [sequential.STAGE2_SEEDS[0]]
    again = reproduce(out, scale="quick", log=lambda m: None)
    assert all(v["status"] == "skipped" for k, v in again.items() if not k.startswith("astar"))
