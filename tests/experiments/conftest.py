"""Shared by the report tests: render a results directory's report with a stub Section 2."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="module")
def render_results():
    """``render(out) -> (markdown, summaries, results)`` for a results directory with every run finished."""
    from piezonav.experiments.execution import load_results
    from piezonav.experiments.reproduction_report import render, summaries
    from piezonav.harvest.inputs.presets import preset
    from piezonav.harvest.report.document import compute

    hres = dict(compute(preset("paper"), sobol_n=16), audit_count=3)

    def run(out):
        results = load_results(out)
        assert results["missing"] == []
        results["dir"] = out
        sums = summaries(results)
        md = render(results, sums, summaries(results, "eval_paper_budget"), None,
                    {"md": "# stub\n## Table 4 — stub", "res": hres}, {f"fig{i}": "x.png" for i in range(1, 6)})
        return md, sums, results

    return run


#: Timings (µs) under which ``matmul_dtype = "auto"`` picks each precision for SAC (DQN, never given bf16 weight
#: gradients, gets float32, bfloat16, bfloat16).
AUTO_TIMES = {"float32": {"float32": 100.0, "bfloat16": 121.0, "bfloat16_all": 143.0},
              "bfloat16": {"float32": 100.0, "bfloat16": 61.0, "bfloat16_all": 60.0},
              "bfloat16_all": {"float32": 100.0, "bfloat16": 70.0, "bfloat16_all": 60.0}}


@pytest.fixture
def auto_picks(monkeypatch, tmp_path):
    """``pick(dtype)``: from then on ``auto`` resolves as on a machine where SAC's pick is ``dtype`` (fake timings,
    a cache of its own)."""
    from piezonav.agents import precision
    from piezonav.agents.registry import make_config

    def pick(dtype: str) -> None:
        monkeypatch.setenv("PIEZONAV_CACHE_DIR", str(tmp_path / f"cache-{dtype}"))
        monkeypatch.setattr(precision, "_memo", {})
        monkeypatch.setattr(precision, "measure_in_fresh_process", lambda *_, **__: dict(AUTO_TIMES[dtype]))
        assert make_config("sac").matmul_dtype == dtype

    return pick


@pytest.fixture(scope="module")
def synthetic_runs():
    """``write(out, manifest, evaluation)``: :func:`write_synthetic_runs`."""
    return write_synthetic_runs


def write_synthetic_runs(out, manifest: dict, evaluation) -> None:
    """Write a finished run (``run.json``, ``eval.json``, a rising ``curves.json``) for every run of ``manifest``'s
    cells into the results directory ``out``; ``evaluation(cell, seed)`` returns the run's per-episode
    ``eval.json`` (a run shared by several cells is written once, for the first)."""
    import json

    import numpy as np

    for cell in manifest["cells"].values():
        for key, seed in zip(cell["runs"], cell["seeds"], strict=True):
            d = out / "runs" / key
            if d.exists():
                continue
            d.mkdir(parents=True)
            (d / "run.json").write_text(json.dumps({"algo": cell["algo"], "agent": cell["config"], "env": cell["env"],
                                                    "steps": cell["steps"], "seed": seed}))
            (d / "eval.json").write_text(json.dumps(evaluation(cell, seed)))
            steps = np.linspace(1000, cell["steps"], 10)
            (d / "curves.json").write_text(json.dumps({"env_steps": steps.tolist(),
                                                       "success": np.linspace(0, .8, 10).tolist(),
                                                       "episode_return": np.linspace(-50, 100, 10).tolist()}))
