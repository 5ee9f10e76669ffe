"""A fourth algorithm (``tests/agents/fixture_algo.py``, registered here by one entry of ``ALGORITHMS``) trains,
evaluates, exports, flies and appears in the experiment matrix and the reproduction report, with no other module
touched: everything that differs between algorithms is a member of the ``Algorithm`` protocol."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from piezonav.agents import registry
from piezonav.agents.registry import ALGORITHM_MEMBERS
from piezonav.cli import main


def _load_fixture_algo():
    path = Path(__file__).parents[1] / "agents" / "fixture_algo.py"
    spec = importlib.util.spec_from_file_location("fixture_algo", path)
    mod = sys.modules[spec.name] = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


fixture_algo = _load_fixture_algo()
#: One schedule for the CLI run and the matrix batch, so that both use one compiled program.
STEPS, CURVE_EVERY, CHECKPOINT_EVERY, EPISODES = 256, 64, 128, 2


@pytest.fixture(scope="module")
def registered():
    """The fixture algorithm as registry entry ``fixture`` for this module's tests."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setitem(registry.ALGORITHMS, "fixture", fixture_algo)
        yield "fixture"


def test_the_fixture_provides_the_whole_protocol():
    assert not [m for m in ALGORITHM_MEMBERS if not hasattr(fixture_algo, m)]


def test_the_cli_trains_evaluates_and_exports_it(tmp_path, registered, capsys):
    """On the pendulum (the nav env's programs take a minute to compile; the slow test below trains it there)."""
    from piezonav.agents.policy import load_policy, onnx_session
    from piezonav.agents.reference_envs import Pendulum
    from piezonav.agents.rundir import policy_path
    from piezonav.agents.runner import init_run

    with pytest.raises(SystemExit):
        main(["train", "--help"])
    usage = " ".join(capsys.readouterr().out.split())
    assert "--algo {sac,ppo,dqn,fixture}" in usage and "DQN 300000, REINFORCE 256" in usage
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "train SAC / PPO / DQN / REINFORCE over" in " ".join(capsys.readouterr().out.split())
    out = str(tmp_path / "run")
    assert main(["train", "--algo", "fixture", "--env", "pendulum", "--seeds", "1,2", "--steps", str(STEPS),
                 "--curve-every", str(CURVE_EVERY), "--checkpoint-every", str(CHECKPOINT_EVERY), "--episodes",
                 str(EPISODES), "--workers", "1", "--out", out, "--json"]) == 0
    trained = json.loads(capsys.readouterr().out)
    assert [r["seed"] for r in trained["per_seed"]] == [1, 2]
    assert main(["evaluate", out, "--episodes", str(EPISODES), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["per_seed"] == trained["per_seed"]
    # trained: the actor has moved from its initial weights
    policy = load_policy(policy_path(out, 1))
    env = Pendulum()
    fresh = fixture_algo.policy_params(init_run("fixture", policy.config, env, jax.random.PRNGKey(1),
                                                env.default_params()))
    kernel = policy.params["params"]["Dense_0"]["kernel"]
    assert kernel.shape == (env.observation_size, env.action_size)
    assert not np.allclose(kernel, fresh["params"]["Dense_0"]["kernel"])
    obs = np.random.default_rng(0).normal(size=(5, env.observation_size)).astype(np.float32)
    action = policy.act(obs)
    assert action.shape == (5, env.action_size) and np.all(np.abs(action) <= 1.0)
    pytest.importorskip("onnxruntime")
    onnx_path = str(tmp_path / "fixture.onnx")
    assert main(["export", out, "--out", onnx_path]) == 0
    np.testing.assert_allclose(onnx_session(onnx_path).run(None, {"obs": obs})[0], action, atol=1e-5)


def _synthetic_runs(out: Path, manifest: dict, rng) -> None:
    """Synthetic evaluations and curves for every run not yet in ``out`` (no training)."""
    for cell in manifest["cells"].values():
        for key, seed in zip(cell["runs"], cell["seeds"], strict=True):
            d = out / "runs" / key
            if d.exists():
                continue
            d.mkdir(parents=True)
            succ = (rng.random(10) < 0.6).astype(float)
            (d / "run.json").write_text(json.dumps({"algo": cell["algo"], "agent": cell["config"], "env": cell["env"],
                                                    "steps": cell["steps"], "seed": seed}))
            (d / "eval.json").write_text(json.dumps({
                "success": succ.tolist(), "battery_used_pct": (30 + 10 * rng.random(10)).tolist(),
                "episode_return": (100 * succ).tolist(), "harvested_energy_j": (1e-3 * rng.random(10)).tolist(),
                "climb_fraction": rng.random(10).tolist(), "crash": (1 - succ).tolist(), "steps": [100.0] * 10}))
            steps = np.linspace(1000, cell["steps"], 10)
            (d / "curves.json").write_text(json.dumps({
                "env_steps": steps.tolist(), "success": np.linspace(0, 0.6, 10).tolist(),
                "episode_return": np.linspace(-50, 100, 10).tolist(), "battery_used_pct": [40.0] * 10}))


def _results(tmp_path: Path, train: bool):
    """The quick matrix's results directory with the fixture registered: its batch trained by the experiment runner
    (``train``) or synthetic like every other run."""
    from piezonav.experiments.execution import manifest_for, prepare_results_dir, run_batch
    from piezonav.experiments.matrix import experiment_matrix, plan_batches

    cells = experiment_matrix("quick")
    assert [c.name for c in cells if c.algo == "fixture"] == [
        "main/fixture", "hyperparameters/fixture/lr=0.001", "density/fixture/8"]   # no batch or buffer to sweep
    assert {c.steps for c in cells if c.algo == "fixture"} == {fixture_algo.DEFAULT_STEPS["point-mass"]} == {STEPS}
    batches = plan_batches(cells)
    manifest = manifest_for("quick", cells, batches)
    out = tmp_path / "res"
    prepare_results_dir(out, manifest)
    (batch,) = [b for b in batches if b.algo == "fixture"]
    if train:
        assert run_batch(out, batch, EPISODES, CURVE_EVERY, checkpoint_every=CHECKPOINT_EVERY, workers=1) == "done"
    _synthetic_runs(out, manifest, np.random.default_rng(0))
    return out, batch


def _check_report(md: str, sums: dict) -> None:
    """The fixture in every per-algorithm table, under its label, ``—`` where the paper has no value."""
    assert len(sums["main/fixture"]["per_seed"]) == 2
    t11 = md[md.index("## Table 11"):md.index("## Table 12")]
    assert "REINFORCE SR % | REINFORCE bat %" in t11 and "paper SR % SAC / PPO / DQN / REINFORCE" in t11
    assert next(x for x in t11.splitlines() if x.startswith("| mean ± std |")).endswith(" / — |")
    t12 = md[md.index("## Table 12"):md.index("## Table 13")]
    assert "Bonferroni α = 0.05/6" in t12 and "| ANOVA (all 4) |" in t12 and "paper F = —" in md
    assert next(x for x in t12.splitlines() if x.startswith("| SAC vs REINFORCE |")).endswith("| — |")
    t13 = md[md.index("## Table 13"):md.index("## Table 10")]
    assert next(x for x in t13.splitlines() if x.startswith("| REINFORCE |")).endswith("| — |")
    assert next(x for x in md[md.index("## Sample efficiency"):].splitlines()
                if x.startswith("| fixture |")).endswith("| — |")
    assert "| fixture/8 |" in md and "| fixture/lr=0.001 |" in md
    assert "REINFORCE float32" in md and "REINFORCE `{}`" in md


def test_the_report_shows_it(tmp_path, registered, render_results):
    from piezonav.experiments.reproduction_figures import draw_figures

    out, _ = _results(tmp_path, train=False)
    md, sums, results = render_results(out)
    _check_report(md, sums)
    figs = draw_figures(results, out / "figures", sums, sums)
    assert all((out / f).stat().st_size > 10_000 for f in figs.values())


@pytest.mark.slow
def test_the_experiment_runner_trains_it_on_the_nav_env_and_it_flies(tmp_path, registered, render_results):
    from piezonav.agents.policy import export_onnx, load_policy
    from piezonav.deploy.flight_policy import load_flight_policy

    out, batch = _results(tmp_path, train=True)
    md, sums, _ = render_results(out)
    _check_report(md, sums)
    policy = load_policy(str(out / "runs" / batch.runs[0].key / "policy.npz"))
    assert policy.algo == "fixture" and not policy.spec.discrete
    pytest.importorskip("onnxruntime")
    onnx_path = str(tmp_path / "nav.onnx")
    export_onnx(policy, onnx_path, {"algo": "fixture", "env": {"name": "nav", "params": {}}})
    flying = load_flight_policy(onnx_path)
    obs = np.zeros(policy.spec.observation_size, np.float32)
    assert flying.algo == "fixture" and not flying.env.discrete
    np.testing.assert_allclose(flying.act(obs), policy.act(obs), atol=1e-5)
