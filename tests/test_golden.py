"""Golden outputs (``tests/golden/``): the CLI's harvest results, the env's rollouts, the experiment plan and a
tiny training come out as recorded. They guard restructurings (issue 19): behaviour unchanged. Rerecord with
``python tests/golden/record.py NAME`` only when a change is meant, and say so in the commit."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "golden"))
import _golden as g  # noqa: E402


def _check(actual, name: str, rtol: float, key: str | None = None):
    expected = g.load(name)
    expected = expected[key] if key else expected
    diffs = g.differences(actual, expected, g.rtol_or(rtol))
    assert not diffs, f"{name}: {len(diffs)} differences, first: " + "; ".join(diffs[:5])


def test_harvest_report_is_unchanged(tmp_path):
    data, md = g.harvest_report(tmp_path)
    _check(data, "harvest_report", g.HARVEST_RTOL, "results")
    diffs = g.markdown_differences(md, g.load("harvest_report")["markdown"])
    assert not diffs, "; ".join(diffs[:5])


def test_harvest_commands_are_unchanged(tmp_path):
    _check(g.harvest_commands(tmp_path), "harvest_commands", g.HARVEST_RTOL)


def test_env_rollouts_are_unchanged():
    _check(g.env_rollouts(), "env_rollouts", g.ENV_RTOL)


def test_experiment_plan_is_unchanged():
    _check(g.experiment_plan(), "experiment_plan", 0.0)


@pytest.mark.slow
def test_full_harvest_report_is_unchanged(tmp_path):
    data, md = g.harvest_report(tmp_path, frame=True, circuit=True)
    _check(data, "harvest_report_full", g.HARVEST_RTOL, "results")
    diffs = g.markdown_differences(md, g.load("harvest_report_full")["markdown"])
    assert not diffs, "; ".join(diffs[:5])


@pytest.mark.slow
def test_tiny_training_is_unchanged():
    expected = g.load("tiny_training")
    if expected["machine"] != g.machine_tag():
        pytest.skip(f"recorded on {expected['machine']}, this is {g.machine_tag()}: trained bits differ across machines")
    actual = g.tiny_training()
    for algo in g.TRAIN_TINY:
        diffs = g.differences(actual[algo], expected[algo], g.rtol_or(0.0))
        assert not diffs, f"{algo}: " + "; ".join(diffs[:5])


def test_golden_comparison_catches_a_changed_element():
    base = g.fingerprint({"a": [1.0, 2.0, 3.0], "b": "x", "c": 0.5})
    assert g.differences(base, base, 0.0) == []
    assert g.differences(g.fingerprint({"a": [1.0, 2.0, 3.0 + 1e-6], "b": "x", "c": 0.5}), base, 1e-9)
    assert g.differences(g.fingerprint({"a": [1.0, 2.0, 3.0], "b": "y", "c": 0.5}), base, 1e-9)
    assert g.differences(g.fingerprint({"a": [1.0, 2.0], "b": "x", "c": 0.5}), base, 1e-9)
    assert g.markdown_differences("P = 1.234 mW", "P = 1.235 mW") == []       # one unit of the last digit
    assert g.markdown_differences("P = 1.237 mW", "P = 1.235 mW")
    assert g.markdown_differences("P = 1.235 W", "P = 1.235 mW")
