"""``reproduce --dynamics quadrotor``: the quadrotor cells, their batches, the results dir, and the report's
side-by-side section (on synthetic evaluations whose statistics are known)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from piezonav.experiments import dynamics_report
from piezonav.experiments.matrix import SCALE, experiment_matrix, plan_batches, point_mass_twin
from piezonav.experiments.runner import manifest_for, prepare_results_dir


@pytest.fixture(scope="module")
def both():
    point = {c.name: c for c in experiment_matrix("quick")}
    quad = {c.name: c for c in experiment_matrix("quick", dynamics="quadrotor")}
    return point, quad


def test_the_quadrotor_repeats_main_ablation_and_table_10_and_leaves_the_point_mass_alone(both):
    point, quad = both
    extra = set(quad) - set(point)
    assert {c.split("/")[0] for c in extra} == {"quadrotor-main", "quadrotor-ablation", "quadrotor-harvest"}
    assert {point_mass_twin(c) for c in extra} == {c for c in point if c.split("/")[0] in ("main", "ablation", "harvest")}
    for name, c in point.items():                                   # the point-mass runs are the same runs
        assert quad[name].run_keys() == c.run_keys()
    for name in extra:
        twin = point[point_mass_twin(name)]
        assert quad[name].env == {**twin.env, "dynamics": "quadrotor"}
        assert quad[name].seeds == twin.seeds and quad[name].steps == SCALE["quick"].quadrotor_steps[twin.algo] >= 150_000
        assert not set(quad[name].run_keys()) & set(twin.run_keys())
    with pytest.raises(ValueError, match="dynamics"):
        experiment_matrix("quick", dynamics="helicopter")
    with pytest.raises(ValueError, match="not a quadrotor cell"):
        point_mass_twin("main/sac")


def test_quadrotor_runs_train_in_their_own_compiled_programs(both):
    _, quad = both
    batches = plan_batches(list(quad.values()))
    for b in batches:                                 # the dynamics is static: never two in one batch
        assert len({r.env["dynamics"] for r in b.runs}) == 1
        assert b.key.endswith("-quadrotor") == (b.dynamics == "quadrotor")
    assert sorted(b.algo for b in batches if b.dynamics == "quadrotor") == ["dqn", "ppo", "sac"]


def test_a_point_mass_results_dir_is_not_reused_for_the_quadrotor(tmp_path):
    cells = experiment_matrix("quick")
    prepare_results_dir(tmp_path / "r", manifest_for("quick", cells, plan_batches(cells)))
    qcells = experiment_matrix("quick", dynamics="quadrotor")
    with pytest.raises(ValueError, match="dynamics"):
        prepare_results_dir(tmp_path / "r", manifest_for("quick", qcells, plan_batches(qcells), dynamics="quadrotor"))


def _sums(point_no, point_yes, quad_no, quad_yes, energy=(500.0, 600.0)):
    """Summaries of the four Table-10 cells from per-seed harvest per arm (mJ)."""
    def cell(vals, e=None):
        per = [{"seed": i, "harvest_per_arm_mj": v, "climb_pct": 10.0, **({"energy_j": e} if e else {})}
               for i, v in enumerate(vals)]
        return {"per_seed": per}
    return {"harvest/energy_no_bonus": cell(point_no), "harvest/energy_bonus": cell(point_yes),
            "quadrotor-harvest/energy_no_bonus": cell(quad_no, energy[0]),
            "quadrotor-harvest/energy_bonus": cell(quad_yes, energy[1])}


def _effects(sums):
    return dynamics_report.harvest_effect(sums), dynamics_report.harvest_effect(sums, "quadrotor-")


def test_the_verdict_follows_from_the_two_tests():
    low, high = [0.10, 0.11, 0.09, 0.10, 0.10], [0.20, 0.21, 0.19, 0.20, 0.20]
    e_p, e_q = _effects(_sums(low, high, low, high))
    assert e_p["change_pct"] == pytest.approx(100.0) and e_p["p"] < 1e-6
    assert "survives" in dynamics_report.verdict(e_p, e_q)
    assert "reverses" in dynamics_report.verdict(*_effects(_sums(low, high, high, low)))
    noisy = [0.05, 0.30, 0.10, 0.02, 0.25]
    e_p, e_q = _effects(_sums(low, high, low, noisy))
    assert e_q["p"] > 0.05 and "does not survive" in dynamics_report.verdict(e_p, e_q)
    assert "no effect to carry over" in dynamics_report.verdict(*_effects(_sums(low, low[::-1], low, high)))
    one_seed = _effects(_sums([0.1], [0.2], [0.1], [0.2]))
    assert one_seed[0]["p"] is None and "no effect" in dynamics_report.verdict(*one_seed)


def _quad_results(tmp_path):
    """A quadrotor results dir with synthetic evaluations: the bonus doubles the quadrotor's per-arm harvest
    (0.1 → 0.2 mJ on every arm) and adds 100 J of pack energy (500 → 600 J)."""
    out = tmp_path / "res"
    cells = experiment_matrix("quick", dynamics="quadrotor")
    manifest = manifest_for("quick", cells, plan_batches(cells), dynamics="quadrotor")
    prepare_results_dir(out, manifest)
    rng = np.random.default_rng(1)
    for cell in manifest["cells"].values():
        quad = cell["env"].get("dynamics") == "quadrotor"
        bonus = cell["env"]["harvest_bonus"] > 0
        for key, seed in zip(cell["runs"], cell["seeds"], strict=True):
            d = out / "runs" / key
            if d.exists():
                continue
            d.mkdir(parents=True)
            succ = (rng.random(10) < 0.8).astype(float)
            ev = {"success": succ.tolist(), "battery_used_pct": (0.5 + 0.1 * rng.random(10)).tolist(),
                  "episode_return": (100 * succ).tolist(), "harvested_energy_j": (1e-4 * rng.random(10)).tolist(),
                  "climb_fraction": [0.1] * 10, "crash": (1 - succ).tolist(), "steps": [100.0] * 10}
            if quad:
                arm = (2e-4 if bonus else 1e-4) * np.tile([0.999, 1.001, 0.9995, 1.0005], (10, 1))   # spread 0.2 %
                ev |= {"arm_harvested_energy_j": arm.tolist(), "harvested_energy_j": arm.sum(1).tolist(),
                       "energy_used_j": [600.0 if bonus else 500.0] * 10}
            (d / "run.json").write_text(json.dumps({"algo": cell["algo"], "agent": cell["config"], "env": cell["env"],
                                                    "steps": cell["steps"], "seed": seed}))
            (d / "eval.json").write_text(json.dumps(ev))
            steps = np.linspace(1000, cell["steps"], 10)
            (d / "curves.json").write_text(json.dumps({"env_steps": steps.tolist(), "success": np.linspace(0, .8, 10).tolist(),
                                                       "episode_return": np.linspace(-50, 100, 10).tolist()}))
    return out


def test_the_report_sets_both_dynamics_side_by_side(tmp_path, render_results):
    md, sums, _ = render_results(_quad_results(tmp_path))
    q = sums["quadrotor-harvest/energy_bonus"]
    assert q["harvest_per_arm_mj"][0] == pytest.approx(0.2, rel=1e-3) and q["energy_j"][0] == pytest.approx(600.0)
    assert q["arm_spread_pct"][0] == pytest.approx(0.2)
    assert "## Point mass vs quadrotor" in md and "[Point mass vs quadrotor](#point-mass-vs-quadrotor)" in md
    section = md.split("## Point mass vs quadrotor")[1].split("\n## ")[0]
    quick = SCALE["quick"].main_steps
    for cell, seeds, algo in (("main/sac", 2, "sac"), ("main/dqn", 2, "dqn"), ("ablation/standard", 1, "sac"),
                              ("harvest/energy_bonus", 2, "sac")):
        steps = f"{quick[algo] // 1000}k"
        assert f"| {cell} | {seeds} | {steps} / 200k |" in section          # point mass / quadrotor budgets
    # +100 J of pack energy for 4 arms × 0.1 mJ more harvest: 100 / 4e-4 = 250,000 J per joule harvested
    assert "250,000 J of pack energy" in section and "+0.4000 mJ" in section
    assert "Quadrotor (rigid body" in md.split("## Setting")[0]     # in the summary too
