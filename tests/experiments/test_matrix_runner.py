"""Experiment matrix, results-directory safety, and the report on synthetic results."""

from __future__ import annotations

import json

import numpy as np
import pytest

from piezonav.agents.registry import make_config
from piezonav.experiments import stats
from piezonav.experiments.execution import load_results, manifest_for, prepare_results_dir, reproduce
from piezonav.experiments.matrix import (
    PAPER_SEEDS,
    SCALE,
    canonical_env,
    experiment_matrix,
    plan_batches,
)
from piezonav.reporting import markdown_to_html


@pytest.fixture(scope="module")
def full():
    cells = experiment_matrix("full")
    return {c.name: c for c in cells}, plan_batches(cells)


def test_full_matrix_covers_the_paper(full):
    cells, _ = full
    assert {c.split("/")[0] for c in cells} == {"main", "ablation", "harvest", "robustness", "hyperparameters", "density"}
    assert cells["main/sac"].seeds == PAPER_SEEDS and cells["main/sac"].steps == 200_000
    assert cells["robustness/noise_5_wind_0.3"].env["wind_std"] == 0.3
    # the side experiments run where the agents have learned (>= 150k), 3 seeds as the paper, and are also
    # evaluated at the paper's 50k
    assert cells["hyperparameters/sac/lr=0.001"].steps >= 150_000 and len(cells["density/dqn/16"].seeds) == 3
    assert SCALE["full"].paper_budget_steps == 50_000
    assert len([c for c in cells if c.startswith("density/")]) == 12


def test_shared_configurations_share_runs(full):
    cells, _ = full
    main = set(cells["main/sac"].run_keys())
    assert set(cells["ablation/full"].run_keys()) == main
    assert set(cells["harvest/energy_no_bonus"].run_keys()) == main
    assert set(cells["robustness/clean"].run_keys()) < main
    # an override equal to the default is the same run as no override
    default_lr = make_config("sac", resolve=False).lr
    assert set(cells["density/sac/8"].run_keys()) == set(cells[f"hyperparameters/sac/lr={default_lr:g}"].run_keys())
    assert set(cells["density/sac/8"].run_keys()) < main
    assert set(cells["harvest/energy_bonus"].run_keys()) == set(cells["main/sac_harvest"].run_keys())


def test_batches_share_one_static_config_and_traced_variants_train_together(full):
    cells, batches = full
    keys = [r.key for b in batches for r in b.runs]
    assert len(keys) == len(set(keys)) == len({k for c in cells.values() for k in c.run_keys()})
    from piezonav.agents.common import config_from_dict
    from piezonav.agents.registry import get_algorithm, static_config
    for b in batches:  # one compiled program: one algorithm, static agent config and step count
        mod = get_algorithm(b.algo)
        assert len({static_config(mod, config_from_dict(mod.Config, r.agent)) for r in b.runs}) == 1
        assert {r.steps for r in b.runs} == {b.steps}
    sac_main = next(b for b in batches if cells["main/sac"].run_keys()[0] in {r.key for r in b.runs})
    members = {r.key for r in sac_main.runs}
    for name in ("ablation/no_energy", "robustness/wind_0.5", "hyperparameters/sac/lr=0.0001", "density/sac/16"):
        assert set(cells[name].run_keys()) <= members, name         # traced: same program as the main runs
    assert not set(cells["hyperparameters/sac/batch_size=128"].run_keys()) & members   # static: its own


def test_cells_use_the_default_preset_unless_asked(full):
    cells, _ = full
    for algo in ("sac", "ppo", "dqn"):
        from piezonav.agents.registry import config_to_dict
        assert cells[f"main/{algo}"].config_dict() == config_to_dict(make_config(algo, resolve=False))
    paper = {c.name: c for c in experiment_matrix("full", agent_preset="paper")}
    assert paper["main/sac"].config_dict()["n_step"] == 1 and paper["main/dqn"].config_dict()["n_step"] == 1
    for lr in (1e-4, 3e-4, 1e-3):       # each point of the sweep trains its own rate, the preset's one included
        assert cells[f"hyperparameters/sac/lr={lr:g}"].config_dict()["lr"] == lr


def test_quick_matrix_is_smaller_with_the_same_experiments_and_says_what_it_cuts(full):
    quick = experiment_matrix("quick")
    assert {c.experiment for c in quick} == {c.split("/")[0] for c in full[0]}
    def run_steps(cells):
        return sum(r.steps for b in plan_batches(cells) for r in b.runs)

    assert run_steps(quick) < 0.125 * run_steps(list(full[0].values()))
    # one compiled program per algorithm (a static-shape variant would compile its own)
    assert sorted(b.algo for b in plan_batches(quick)) == ["dqn", "ppo", "sac"]
    assert SCALE["quick"].reduced and not SCALE["full"].reduced


def test_canonical_env_rejects_unknown_settings():
    assert canonical_env({})["num_obstacles"] == 8
    with pytest.raises(ValueError, match="env overrides"):
        canonical_env({"gravity": 1})


def _manifest(scale="quick"):
    cells = experiment_matrix(scale)
    return manifest_for(scale, cells, plan_batches(cells))


def test_results_dir_refuses_foreign_or_other_scale(tmp_path):
    stray = tmp_path / "stray"
    stray.mkdir()
    (stray / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="not a piezonav results directory"):
        prepare_results_dir(stray, _manifest())
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "manifest.json").write_text("{half")
    with pytest.raises(ValueError, match="unreadable manifest"):
        prepare_results_dir(bad, _manifest())
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "manifest.json").write_text(json.dumps({"format": "other/1"}))
    with pytest.raises(ValueError, match="foreign manifest"):
        prepare_results_dir(foreign, _manifest())
    ok = tmp_path / "ok"
    prepare_results_dir(ok, _manifest("quick"))
    prepare_results_dir(ok, _manifest("quick"))  # same matrix: reused
    with pytest.raises(ValueError, match="quick"):
        prepare_results_dir(ok, _manifest("full"))
    with pytest.raises(ValueError, match="agent_preset"):
        cells = experiment_matrix("quick", "paper")
        prepare_results_dir(ok, manifest_for("quick", cells, plan_batches(cells), "paper"))
    with pytest.raises(ValueError, match="not a piezonav results directory"):
        load_results(stray)
    with pytest.raises(ValueError, match="no such results directory"):
        load_results(tmp_path / "nowhere")
    assert (stray / "notes.txt").read_text() == "mine"


def test_reproduce_rejects_unknown_executor(tmp_path):
    with pytest.raises(ValueError, match="executor"):
        reproduce(tmp_path / "r", scale="quick", executor="slurm")


def _fake_results(tmp_path):
    """A results dir whose runs have synthetic evaluations and curves (no training)."""
    out = tmp_path / "res"
    manifest = _manifest("quick")
    prepare_results_dir(out, manifest)
    rng = np.random.default_rng(0)
    level = {"sac": 0.8, "ppo": 0.6, "dqn": 0.4}
    for cell in manifest["cells"].values():
        for key, seed in zip(cell["runs"], cell["seeds"], strict=True):
            d = out / "runs" / key
            if d.exists():
                continue
            d.mkdir(parents=True)
            p = level[cell["algo"]]
            succ = (rng.random(10) < p).astype(float)
            (d / "run.json").write_text(json.dumps({"algo": cell["algo"], "agent": cell["config"], "env": cell["env"],
                                                    "steps": cell["steps"], "seed": seed}))
            (d / "eval.json").write_text(json.dumps({
                "success": succ.tolist(), "battery_used_pct": (30 + 10 * rng.random(10)).tolist(),
                "episode_return": (100 * succ).tolist(), "harvested_energy_j": (1e-3 * rng.random(10)).tolist(),
                "climb_fraction": rng.random(10).tolist(), "crash": (1 - succ).tolist(), "steps": [100.0] * 10}))
            early = (rng.random(10) < p / 2).astype(float)
            (d / f"eval_at_{manifest['paper_budget_steps']}.json").write_text(json.dumps({
                "success": early.tolist(), "battery_used_pct": [50.0] * 10, "episode_return": (100 * early).tolist(),
                "harvested_energy_j": [1e-3] * 10, "climb_fraction": [0.5] * 10, "crash": (1 - early).tolist(),
                "steps": [200.0] * 10}))
            steps = np.linspace(1000, cell["steps"], 10)
            (d / "curves.json").write_text(json.dumps({
                "env_steps": steps.tolist(), "success": np.linspace(0, p, 10).tolist(),
                "episode_return": np.linspace(-50, 100, 10).tolist(), "battery_used_pct": [40.0] * 10}))
    return out


def test_report_renders_every_table_from_results(tmp_path, render_results):
    out = _fake_results(tmp_path)
    md, _, _ = render_results(out)
    for heading in ("Summary", "Contents", "Table 11", "Table 12", "Table 13", "Table 10", "Sample efficiency", "ablation",
                    "Robustness", "Hyperparameter", "Obstacle density", "Audit — Sections 4–5", "code appendix",
                    "Section 2", "reduced matrix"):
        assert heading.lower() in md.lower(), heading
    assert "A*+PID" in md and "P(improvement)" in md and "IQM" in md
    html = markdown_to_html(md.replace("![", "[").replace("](x.png)", ""), out)
    assert html.count("<table>") >= 8
    assert 'id="table-11-per-seed-evaluation"' in html and 'href="#table-11-per-seed-evaluation"' in html
    assert "SR % at 50k (paper's budget)" in md


def test_markdown_to_html_embeds_images(tmp_path):
    from PIL import Image

    Image.new("RGB", (2, 2)).save(tmp_path / "a.png")
    html = markdown_to_html("# T\n\n![fig](a.png)\n\n| a | b |\n|---|---|\n| 1 | **2** |\n\n- x\n- y", tmp_path)
    assert "data:image/png;base64," in html and "<b>2</b>" in html and html.count("<li>") == 2


def test_the_summary_ranks_agents_only_on_a_significant_test_and_marks_one_seed_cells(tmp_path, render_results):
    from piezonav.experiments.reproduction_report import best_agent_sentence
    from piezonav.experiments.summary import ONE_SEED

    md, sums, _ = render_results(_fake_results(tmp_path))
    line = next(x for x in md.splitlines() if x.startswith("- Best agent"))
    assert line == "- " + best_agent_sentence(sums)
    # 2 seeds × 10 episodes at 0.8 / 0.6 / 0.4 success: never significant after Bonferroni with df = 2 here
    groups = {a: [p["success_pct"] for p in sums[f"main/{a}"]["per_seed"]] for a in ("sac", "ppo", "dqn")}
    verdict = stats.best_of({k.upper(): v for k, v in groups.items()})
    assert ("no significant difference" in line) == (verdict["best"] is None)
    # the quick matrix's side cells have one seed: their rows carry the mark, and their values no ± std
    rob = md[md.index("## Robustness"):md.index("## Hyperparameter")]
    assert rob.count(ONE_SEED) == len([c for c in sums if c.startswith("robustness/")])
    sums["main/ppo"]["per_seed"] = sums["main/ppo"]["per_seed"][:1]
    assert "fewer than two seeds" in best_agent_sentence(sums)
    for a in ("sac", "dqn"):
        sums[f"main/{a}"]["per_seed"] = [{"success_pct": 97.5}, {"success_pct": 100.0}, {"success_pct": 95.0}]
    sums["main/ppo"]["per_seed"] = [{"success_pct": 10.0}, {"success_pct": 15.0}, {"success_pct": 5.0}]
    assert "no significant difference" in best_agent_sentence(sums)        # SAC vs DQN: p ≫ α
    sums["main/dqn"]["per_seed"] = [{"success_pct": 40.0}, {"success_pct": 45.0}, {"success_pct": 42.5}]
    assert best_agent_sentence(sums).startswith("Best agent: SAC (97.5 % success; significantly above")


def test_report_markdown_is_unchanged(tmp_path, render_results):
    """Golden output (``tests/golden/reproduction_report.json``): the report of the synthetic results, line by line
    (numbers within one unit of their last printed digit). Rewrite it, when a change is meant, with
    ``PIEZONAV_GOLDEN_WRITE=1 python -m pytest tests/experiments/test_matrix_runner.py -k markdown_is_unchanged``."""
    import os
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parents[1] / "golden"))
    import _golden as g

    md, _, _ = render_results(_fake_results(tmp_path))
    if os.environ.get("PIEZONAV_GOLDEN_WRITE") == "1":
        g.save("reproduction_report", {"markdown": md})
    expected = g.load("reproduction_report")["markdown"]
    if os.environ.get("PIEZONAV_GOLDEN_RTOL") == "0":     # on the recording machine: identical text
        assert md == expected
    diffs = g.markdown_differences(md, expected)
    assert not diffs, "; ".join(diffs[:5])


PRECISIONS = ("float32", "bfloat16", "bfloat16_all")


def test_run_and_batch_keys_are_the_same_whatever_auto_picks(auto_picks):
    """The plan hashes the requested ``"auto"``: a results directory, or a Ray cluster, may mix machines."""
    plans = {}
    for dtype in PRECISIONS:
        auto_picks(dtype)
        plans[dtype] = []
        for scale, preset, dynamics in (("quick", "default", "quadrotor"), ("full", "default", "point-mass")):
            cells = experiment_matrix(scale, preset, dynamics)
            batches = plan_batches(cells)
            plans[dtype].append(([c.run_keys() for c in cells], [b.key for b in batches],
                                 json.dumps(manifest_for(scale, cells, batches, preset, dynamics), sort_keys=True)))
    assert plans["float32"] == plans["bfloat16"] == plans["bfloat16_all"]
    manifest = json.loads(plans["float32"][0][2])
    assert manifest["cells"]["main/sac"]["config"]["matmul_dtype"] == "auto"
    assert manifest["cells"]["main/dqn"]["config"]["matmul_dtype"] == "auto"


def test_the_report_is_the_same_whatever_auto_picks(tmp_path, auto_picks, render_results):
    reports = []
    for dtype in PRECISIONS:
        auto_picks(dtype)
        reports.append(render_results(_fake_results(tmp_path / dtype))[0])
    assert reports[0] == reports[1] == reports[2]
    settings = next(x for x in reports[0].splitlines() if "settings that differ from Table 9" in x)
    assert 'SAC `{"autotune_alpha": true, "lr": 0.001, "matmul_dtype": "auto"' in settings     # what the preset asks
    assert "SAC not recorded (all 12 cells); PPO float32 (all 3 cells)" in reports[0]   # synthetic runs: no record


def test_the_report_names_the_precision_each_cell_trained_with():
    from piezonav.experiments.reproduction_report import _precision_md, trained_precision

    def run(agent_dtype, recorded=None):
        return {"run": {"agent": {"matmul_dtype": agent_dtype}, **({"matmul_dtype": recorded} if recorded else {})}}

    runs = {"s1": run("auto", "bfloat16_all"), "s2": run("auto", "bfloat16_all"), "s3": run("auto", "float32"),
            "p1": run("float32"), "d1": run("auto")}
    cells = {"main/sac": {"algo": "sac", "runs": ["s1", "s2"]}, "robustness/clean": {"algo": "sac", "runs": ["s1", "s3"]},
             "density/sac/16": {"algo": "sac", "runs": ["s3", "lost"]}, "main/ppo": {"algo": "ppo", "runs": ["p1"]},
             "main/dqn": {"algo": "dqn", "runs": ["d1"]}, "hyperparameters/dqn/lr=0.001": {"algo": "dqn", "runs": []}}
    line = _precision_md({"manifest": {"cells": cells}, "runs": runs})
    assert line.endswith(": SAC bfloat16_all (1 of 3 cells; robustness/clean: bfloat16_all / float32; density/sac/16: "
                         "float32); PPO float32 (its one cell); DQN not recorded (its one cell).")
    assert trained_precision({"agent": {"matmul_dtype": "auto"}, "matmul_dtype": "bfloat16"}) == "bfloat16"
    assert trained_precision({"agent": {}}) == trained_precision({}) == "not recorded"


def test_the_matrix_seeds_are_the_papers_table_11_seeds():
    from piezonav.data import paper_seeds

    assert paper_seeds() == (42, 123, 456, 789, 1011) == PAPER_SEEDS     # Table 11's seed column


def test_report_golden_fails_when_one_runs_evaluation_changes(tmp_path, render_results):
    """The report golden's strength: one SAC main run with one more successful episode (10 pp on its seed)
    changes the report."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parents[1] / "golden"))
    import _golden as g

    out = _fake_results(tmp_path)
    key = json.loads((out / "manifest.json").read_text())["cells"]["main/sac"]["runs"][0]
    path = out / "runs" / key / "eval.json"
    ev = json.loads(path.read_text())
    ev["success"][ev["success"].index(0.0)] = 1.0
    path.write_text(json.dumps(ev))
    md, _, _ = render_results(out)
    assert g.markdown_differences(md, g.load("reproduction_report")["markdown"])


def test_figures_place_labels_without_pyplot():
    """The report's figures measure text on their own Agg canvas (no pyplot, no global backend)."""
    from piezonav.experiments.reproduction_figures import _place_labels
    from piezonav.reporting import new_figure

    fig, ax = new_figure()
    ax.plot([0, 1], [0, 1], "o")
    _place_labels(ax, [(0.0, 0.0), (1.0, 1.0)], ["a", "b"])
    assert sorted(t.get_text() for t in ax.texts) == ["a", "b"]
