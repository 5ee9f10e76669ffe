"""``reproduce --sensors body``: the body-ring cells beside the paper layout's, their runs and batches, the results
dir, and the report's comparison (on synthetic evaluations whose statistics are known)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as sps

from piezonav.experiments import sensors_report
from piezonav.experiments.execution import manifest_for, prepare_results_dir
from piezonav.experiments.matrix import BODY_SENSORS, algorithms, experiment_matrix, plan_batches


@pytest.fixture(scope="module")
def body():
    return {c.name: c for c in experiment_matrix("quick", dynamics="quadrotor", sensors="body")}


def test_body_cells_repeat_the_main_comparison_on_both_vehicles_without_moving_a_paper_run(body):
    paper = {c.name: c for c in experiment_matrix("quick", dynamics="quadrotor")}
    assert {n: c.run_keys() for n, c in body.items() if n in paper} == {n: c.run_keys() for n, c in paper.items()}
    assert set(body) - set(paper) == {f"{p}{BODY_SENSORS}/{a}" for a in algorithms() for p in ("", "quadrotor-")}
    for prefix in ("", "quadrotor-"):
        for algo in algorithms():
            twin, cell = body[f"{prefix}main/{algo}"], body[f"{prefix}{BODY_SENSORS}/{algo}"]
            assert (cell.algo, cell.seeds, cell.steps, cell.agent) == (twin.algo, twin.seeds, twin.steps, twin.agent)
            assert cell.env == {**twin.env, "sensors": "body"}
            assert set(cell.run_keys()).isdisjoint(twin.run_keys())


def test_body_runs_train_in_their_own_compiled_programs(body):
    for b in plan_batches(list(body.values())):
        layouts = {r.env.get("sensors", "paper") for r in b.runs}
        assert len(layouts) == 1 and (b.key.endswith("-body-sensors") == (layouts == {"body"}))


def test_a_paper_results_dir_is_not_reused_for_the_body_layout(tmp_path):
    cells = experiment_matrix("quick")
    manifest = manifest_for("quick", cells, plan_batches(cells))
    assert "sensors" not in manifest                                  # the paper's matrix keeps its manifest
    prepare_results_dir(tmp_path / "r", manifest)
    bcells = experiment_matrix("quick", sensors="body")
    with pytest.raises(ValueError, match="sensors 'paper'; requested 'body'"):
        prepare_results_dir(tmp_path / "r", manifest_for("quick", bcells, plan_batches(bcells), sensors="body"))
    with pytest.raises(ValueError, match="sensors must be one of paper, body; got 'ring'"):
        experiment_matrix("quick", sensors="ring")


def _sums(paper: list[float], body: list[float], algo: str = "sac", prefix: str = "") -> dict:
    def cell(vals):
        return {"per_seed": [{"seed": i, "success_pct": v} for i, v in enumerate(vals)]}
    return {f"{prefix}main/{algo}": cell(paper), f"{prefix}{BODY_SENSORS}/{algo}": cell(body)}


def test_the_comparison_is_the_change_in_mean_success_and_welchs_test():
    paper, body = [100.0, 95.0, 97.5, 92.5, 100.0], [80.0, 85.0, 75.0, 90.0, 82.5]
    (row,) = sensors_report.comparison(_sums(paper, body))
    assert (row["vehicle"], row["algo"]) == ("point mass", "sac")
    assert row["change_pp"] == pytest.approx(np.mean(body) - np.mean(paper))
    assert row["p"] == pytest.approx(sps.ttest_ind(body, paper, equal_var=False).pvalue)
    assert row["body_pct"] == pytest.approx((np.mean(body), np.std(body, ddof=1)))
    assert "significantly lower" in sensors_report.section(_sums(paper, body))[-1]
    same = sensors_report.comparison(_sums(paper, paper[::-1], prefix="quadrotor-"))
    assert same[0]["vehicle"] == "quadrotor" and same[0]["change_pp"] == pytest.approx(0.0) and same[0]["p"] > 0.9
    assert sensors_report.comparison(_sums([90.0], [80.0]))[0]["p"] is None     # one seed: no test
    assert sensors_report.comparison({"main/sac": _sums(paper, body)["main/sac"]}) == []
    assert sensors_report.section({}) == [] and sensors_report.headline({}) is None


def test_the_headline_names_the_largest_loss():
    sums = _sums([90.0, 95.0], [88.0, 93.0]) | _sums([90.0, 95.0], [60.0, 70.0], "dqn", "quadrotor-")
    sums |= {"main/dqn": {"per_seed": []}}
    line = sensors_report.headline(sums)
    assert "Largest loss: DQN on the quadrotor, -27.5 pp" in line and "SAC on the point mass 92.5 → 90.5 %" in line


def test_the_report_shows_the_layouts_side_by_side(tmp_path, render_results, synthetic_runs):
    """Synthetic runs: every body-ring run succeeds in 6 of 10 episodes, every other run in 9 of 10."""
    out = tmp_path / "res"
    cells = experiment_matrix("quick", sensors="body")
    manifest = manifest_for("quick", cells, plan_batches(cells), sensors="body")
    prepare_results_dir(out, manifest)

    def evaluation(cell, seed):
        succ = np.arange(10) < (6 if cell["env"].get("sensors") == "body" else 9)
        return {"success": succ.astype(float).tolist(), "battery_used_pct": [0.5] * 10,
                "episode_return": (100 * succ).tolist(), "harvested_energy_j": [1e-4] * 10, "climb_fraction": [0.1] * 10,
                "crash": (~succ).astype(float).tolist(), "steps": [100.0] * 10}

    synthetic_runs(out, manifest, evaluation)
    md, _, _ = render_results(out)
    title = sensors_report.TITLE
    assert f"## {title}" in md and f"](#{title.lower()}" not in md      # the contents link uses the slug
    section = md.split(f"## {title}")[1].split("\n## ")[0]
    assert section.count("| point mass |") == len(algorithms())
    assert "| 90.0 / 90.0 | 90.0 ± 0.0 | 60.0 / 60.0 | 60.0 ± 0.0 | -30.0 |" in section
    assert "Body-fixed sensor ring" in md.split("## Setting")[0]
