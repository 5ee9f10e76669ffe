"""Golden outputs (``tests/golden/``): the CLI's harvest results, the env's rollouts, the experiment plan and a
tiny training come out as recorded, each number at the tolerance its conditioning justifies
(``tests/golden/_golden.py``, :data:`RULES`). Rerecord with ``python tests/golden/record.py NAME`` only when a
change is meant, and say so in the commit.

Both ends of each harvest golden's tolerances are tested: the goldens hold with every harvest input perturbed by
a relative 1e-12 (another machine's round-off, ``tests/_machines.py``; ``.ci/run`` also runs this file with
``PIEZONAV_TEST_ROUND_OFF=1e-12`` and with ``OPENBLAS_NUM_THREADS=1``), and they fail when the arm's Young's
modulus is 1 % higher (slow tests: a golden that no longer fails on a real change is worse than none).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path[:0] = [str(Path(__file__).parent), str(Path(__file__).parent / "golden")]
import _golden as g  # noqa: E402

import _machines as machines  # noqa: E402

ONE_PERCENT_STIFFER_ARM = machines.scaled("arm.material.youngs_modulus_pa", 1.01)


def _differences(actual, name: str, rules: str, key: str | None = None) -> list[str]:
    expected = g.load(name)
    return g.differences(actual, expected[key] if key else expected, g.RULES[rules])


def _check(actual, name: str, rules: str, key: str | None = None):
    diffs = _differences(actual, name, rules, key)
    assert not diffs, f"{name}: {len(diffs)} differences, first: " + "; ".join(diffs[:5])


def test_harvest_report_is_unchanged(tmp_path):
    data, md = g.harvest_report(tmp_path)
    _check(data, "harvest_report", "harvest", "results")
    diffs = g.markdown_differences(md, g.load("harvest_report")["markdown"])
    assert not diffs, "; ".join(diffs[:5])


def test_harvest_commands_are_unchanged(tmp_path):
    _check(g.harvest_commands(tmp_path), "harvest_commands", "harvest")


def test_env_rollouts_are_unchanged():
    _check(g.env_rollouts(), "env_rollouts", "env")


def test_experiment_plan_is_unchanged():
    _check(g.experiment_plan(), "experiment_plan", "exact")


@pytest.mark.slow
def test_full_harvest_report_is_unchanged(tmp_path):
    data, md = g.harvest_report(tmp_path, frame=True, circuit=True)
    _check(data, "harvest_report_full", "harvest", "results")
    diffs = g.markdown_differences(md, g.load("harvest_report_full")["markdown"])
    assert not diffs, "; ".join(diffs[:5])


@pytest.mark.slow
def test_harvest_goldens_hold_at_round_off_and_fail_on_a_one_percent_stiffer_arm(tmp_path):
    """The two ends of the harvest tolerances: inputs perturbed by a relative 1e-12 (a second draw, beside
    ``.ci/run``'s) pass; a 1 % higher Young's modulus fails, through the frequencies and the powers."""
    with machines.harvest_inputs(machines.round_off(1e-12, seed=7)):
        _check(g.harvest_commands(tmp_path), "harvest_commands", "harvest")
    with machines.harvest_inputs(ONE_PERCENT_STIFFER_ARM):
        diffs = _differences(g.harvest_commands(tmp_path), "harvest_commands", "harvest")
        report, _ = g.harvest_report(tmp_path)
        report_diffs = _differences(report, "harvest_report", "harvest", "results")
    for found in (diffs, report_diffs):
        assert any("freq_hz" in d or "fe_hz" in d for d in found), found[:5]
        assert any("power_w" in d for d in found), found[:5]


@pytest.mark.slow
def test_env_rollouts_fail_on_a_one_percent_change_of_the_drag_or_the_acceleration_limit():
    for change in ({"drag": 0.05 * 1.01}, {"max_accel_mps2": 2.0 * 1.01}):
        diffs = _differences(g.env_rollouts(**change), "env_rollouts", "env")
        assert any("/obs" in d for d in diffs), (change, diffs[:5])


def test_the_plan_golden_fails_on_a_one_percent_change_of_a_default_learning_rate(monkeypatch):
    from piezonav.agents import sac

    monkeypatch.setitem(sac.PRESETS, "default", {**sac.PRESETS["default"], "lr": sac.PRESETS["default"]["lr"] * 1.01})
    diffs = _differences(g.experiment_plan(), "experiment_plan", "exact")
    assert any("/runs" in d for d in diffs) and any("/batches" in d for d in diffs), diffs[:5]


@pytest.mark.slow
def test_tiny_training_is_unchanged():
    expected = g.load("tiny_training")
    if expected["machine"] != g.machine_tag():
        pytest.skip(f"recorded on {expected['machine']}, this is {g.machine_tag()}: trained bits differ across machines")
    actual = g.tiny_training()
    for algo in g.TRAIN_TINY:
        diffs = g.differences(actual[algo], expected[algo], g.RULES["exact"])
        assert not diffs, f"{algo}: " + "; ".join(diffs[:5])


def test_each_kind_of_tolerance_passes_round_off_and_catches_a_real_change():
    rules = g.RULES["harvest"]
    base = g.fingerprint({"freq_hz": [57.7, 153.8], "power_w": 1e-4, "error_pct": 8.5e-5, "energy_balance_error_max": 1e-16,
                          "n_modes": 4, "family": "out-of-plane bending"})
    assert g.differences(base, base, rules) == []
    same_physics = g.fingerprint({"freq_hz": [57.7 * (1 + 1e-11), 153.8], "power_w": 1e-4 * (1 + 1e-7),
                                  "error_pct": 8.5e-5 * (1 + 1e-4), "energy_balance_error_max": 3e-15, "n_modes": 4,
                                  "family": "out-of-plane bending"})
    assert g.differences(same_physics, base, rules) == []
    for change in ({"freq_hz": [57.7 * 1.001, 153.8]}, {"power_w": 1.01e-4}, {"error_pct": 8.5e-5 + 1e-3},
                   {"energy_balance_error_max": 1e-6}, {"n_modes": 5}, {"family": "torsion"}, {"freq_hz": [57.7]}):
        changed = g.fingerprint({**{"freq_hz": [57.7, 153.8], "power_w": 1e-4, "error_pct": 8.5e-5,
                                    "energy_balance_error_max": 1e-16, "n_modes": 4, "family": "out-of-plane bending"},
                                 **change})
        assert g.differences(changed, base, rules), change


def test_a_signed_sum_is_compared_against_its_magnitude():
    """An array whose elements cancel (sum ≈ 0) moves its sum by round-off of the elements, not of the sum."""
    rules = g.RULES["harvest"]
    base = g.fingerprint({"v": [1.0, -1.0 + 1e-15]})
    moved = g.fingerprint({"v": [1.0 + 1e-9, -1.0 + 1e-15]})
    assert g.differences(moved, base, rules) == []
    assert g.differences(g.fingerprint({"v": [1.01, -1.0]}), base, rules)


def test_markdown_comparison_allows_one_unit_of_the_last_digit():
    assert g.markdown_differences("P = 1.234 mW", "P = 1.235 mW") == []
    assert g.markdown_differences("P = 1.237 mW", "P = 1.235 mW")
    assert g.markdown_differences("P = 1.235 W", "P = 1.235 mW")
