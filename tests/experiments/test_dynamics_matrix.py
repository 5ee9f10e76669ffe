"""``reproduce --dynamics quadrotor``: the quadrotor cells, their batches, the results dir, and the report's
side-by-side section (on synthetic evaluations whose statistics are known)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from piezonav.experiments import dynamics_report
from piezonav.experiments.execution import manifest_for, prepare_results_dir
from piezonav.experiments.matrix import (
    QUADROTOR_RANDOMISED,
    SCALE,
    canonical_env,
    experiment_matrix,
    plan_batches,
    point_mass_twin,
    run_key,
)


@pytest.fixture(scope="module")
def both():
    point = {c.name: c for c in experiment_matrix("quick")}
    quad = {c.name: c for c in experiment_matrix("quick", dynamics="quadrotor")}
    return point, quad


def test_the_quadrotor_repeats_main_ablation_and_table_10_and_leaves_the_point_mass_alone(both):
    point, quad = both
    extra = {c for c in set(quad) - set(point) if point_mass_twin(c)}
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


def test_the_quadrotor_robustness_pair_is_the_main_runs_and_their_randomised_twins(both):
    _, quad = both
    nominal, rand, main = (quad[f"quadrotor-{c}"] for c in ("robustness/nominal", "robustness/randomised", "main/sac"))
    assert point_mass_twin(nominal.name) is None and point_mass_twin(rand.name) is None
    assert nominal.run_keys() == main.run_keys()                     # no extra training for the nominal side
    assert rand.seeds == main.seeds and rand.steps == main.steps and rand.algo == "sac"
    assert {k: rand.env[k] for k in QUADROTOR_RANDOMISED} == QUADROTOR_RANDOMISED
    assert not set(rand.run_keys()) & set(main.run_keys())
    # a randomisation leaf set to 0 (off) is the same run as no leaf; an unknown key is refused
    conf = main.config_dict()
    assert run_key("sac", conf, {**main.env, "dr_mass": 0.0}, main.steps, 42) == run_key("sac", conf, main.env, main.steps, 42)
    assert run_key("sac", conf, {**main.env, "dr_mass": 0.1}, main.steps, 42) != run_key("sac", conf, main.env, main.steps, 42)
    with pytest.raises(ValueError, match="dr_mas"):
        canonical_env({"dr_mas": 0.1})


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
    assert "- Point mass: the paper's +25.5 % is" in section and "seeds a side for 80 % power" in section
    assert "% nominal →" in section and "% randomised (per seed" in section


def test_the_power_analysis_asks_for_more_seeds_when_the_seeds_spread_more():
    low, high = [0.10, 0.11, 0.09, 0.10, 0.10], [0.12, 0.13, 0.11, 0.12, 0.12]
    tight = dynamics_report.harvest_power(_sums(low, high, low, high))
    assert tight["gain_pct"] == pytest.approx(100 * (6.4 / 5.1 - 1))             # Table 10: 5.1 → 6.4 mJ
    assert tight["diff_mj"] == pytest.approx(0.10 * 6.4 / 5.1 - 0.10)             # on this run's no-bonus mean
    assert tight["sd_mj"] == pytest.approx(np.std(low, ddof=1))                   # both sides spread alike
    assert tight["enough"] and tight["seeds_needed"] <= 5 and tight["power_of_run"] >= 0.8
    spread = [0.10 + 4 * (v - 0.10) for v in low]                                 # 4× the spread, same mean
    wide = dynamics_report.harvest_power(_sums(spread, spread, low, high))
    assert wide["sd_mj"] == pytest.approx(4 * tight["sd_mj"])
    assert not wide["enough"] and wide["seeds_needed"] > 5 > wide["power_of_run"] * 10
    assert dynamics_report.harvest_power(_sums([0.1], [0.2], [0.1], [0.2])) is None   # one seed: no variance estimate
    assert dynamics_report.harvest_power(_sums(low, high, [0.1] * 5, [0.2] * 5), "quadrotor-") is None   # no spread


def test_the_robustness_pair_compares_success_with_and_without_randomisation():
    def cell(vals):
        return {"per_seed": [{"seed": i, "success_pct": v} for i, v in enumerate(vals)]}
    sums = {dynamics_report.NOMINAL: cell([95, 100, 90, 95, 100]), dynamics_report.RANDOMISED: cell([60, 55, 70, 65, 50])}
    r = dynamics_report.robustness_pair(sums)
    assert r["success_pct"] == pytest.approx((96.0, 60.0)) and r["p"] < 1e-3
    assert "96.0 % nominal → 60.0 % randomised" in "\n".join(dynamics_report._robustness_md(sums))
    assert dynamics_report.robustness_pair({dynamics_report.NOMINAL: cell([95])}) is None
