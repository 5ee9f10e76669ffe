"""Shared by the report tests: render a results directory's report with a stub Section 2."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="module")
def render_results():
    """``render(out) -> (markdown, summaries, results)`` for a results directory with every run finished."""
    from piezonav.experiments.report import render, summaries
    from piezonav.experiments.runner import load_results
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
