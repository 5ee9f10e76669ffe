"""Statistics: the paper's Table 12 from its Table 11, bootstrap and probability-of-improvement properties."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy import stats as scipy_stats

from piezonav.data import paper_values
from piezonav.experiments import stats
from piezonav.experiments.stats import (
    anova,
    cohens_d,
    iqm,
    off_lattice,
    pairwise_tests,
    probability_of_improvement,
    probability_of_improvement_ci,
    stratified_bootstrap_ci,
)


@pytest.fixture(scope="module")
def table11():
    t = paper_values()["table11"]
    return {"SAC": t["sac_sr"], "PPO": t["ppo_sr"], "DQN": t["dqn_sr"]}


def test_student_t_tests_reproduce_table12_from_table11(table11):
    t12 = paper_values()["table12"]
    rows = {(r["a"], r["b"]): r for r in pairwise_tests(table11)}
    for (a, b), key in [(("SAC", "PPO"), "sac_vs_ppo"), (("SAC", "DQN"), "sac_vs_dqn"), (("PPO", "DQN"), "ppo_vs_dqn")]:
        assert rows[(a, b)]["t"] == pytest.approx(t12[key]["t"], abs=5e-4)
        assert rows[(a, b)]["cohens_d"] == pytest.approx(t12[key]["d"], abs=5e-4)
        assert rows[(a, b)]["alpha_corrected"] == pytest.approx(0.05 / 3)
    assert anova(table11)["f"] == pytest.approx(t12["anova_f"], abs=5e-3)


def test_welch_differs_from_student_on_unequal_variances():
    x, y = [0.0, 0.1, -0.1, 0.05, 1.0, 1.2], [0.5, 0.51, 0.49]
    s = pairwise_tests({"x": x, "y": y})[0]
    w = pairwise_tests({"x": x, "y": y}, equal_var=False)[0]
    assert s["t"] == pytest.approx(w["t"], rel=0.5) and s["p"] != pytest.approx(w["p"])


def test_cohens_d_is_antisymmetric_and_scale_free():
    rng = np.random.default_rng(1)
    x, y = rng.normal(1, 1, 8), rng.normal(0, 1, 8)
    assert cohens_d(x, y) == pytest.approx(-cohens_d(y, x))
    assert cohens_d(10 * x, 10 * y) == pytest.approx(cohens_d(x, y))


def test_iqm_ignores_outer_quartiles():
    assert iqm([0, 1, 2, 3, 4, 5, 6, 1000]) == pytest.approx(np.mean([2, 3, 4, 5]))


def test_bootstrap_ci_brackets_point_and_is_deterministic():
    x = np.random.default_rng(0).normal(50, 5, (10, 2))
    p, lo, hi = stratified_bootstrap_ci(x, n_boot=500, seed=3)
    assert lo <= p <= hi and hi - lo > 0
    assert stratified_bootstrap_ci(x, n_boot=500, seed=3) == (p, lo, hi)


def test_bootstrap_of_constant_scores_is_degenerate():
    assert stratified_bootstrap_ci(np.full(5, 7.0), n_boot=100) == (7.0, 7.0, 7.0)


def test_probability_of_improvement_limits_and_symmetry():
    assert probability_of_improvement([3, 4, 5], [0, 1, 2]) == 1.0
    assert probability_of_improvement([1, 1], [1, 1]) == 0.5
    rng = np.random.default_rng(2)
    x, y = rng.normal(size=6), rng.normal(size=7)
    assert probability_of_improvement(x, y) + probability_of_improvement(y, x) == pytest.approx(1.0)
    p, lo, hi = probability_of_improvement_ci(x, y, n_boot=300)
    assert 0 <= lo <= p <= hi <= 1


def test_table11_success_rates_are_not_counts_out_of_40():
    t = paper_values()["table11"]
    values = t["sac_sr"] + t["ppo_sr"] + t["dqn_sr"]
    assert off_lattice([82.5, 80.0, 2.5], 40) == []
    assert len(off_lattice(values, 40)) == len(values)


@pytest.mark.parametrize("bad", [[], [[np.nan, 1.0]], np.zeros((2, 2, 2))])
def test_bad_scores_raise(bad):
    with pytest.raises(ValueError, match="scores"):
        iqm(bad)


def test_pairwise_needs_two_runs_per_group():
    with pytest.raises(ValueError, match="at least two runs"):
        pairwise_tests({"a": [1.0], "b": [1.0, 2.0]})


def test_identical_constant_groups_have_no_t_statistic():
    rows = stats.pairwise_tests({"A": [100.0, 100.0, 100.0], "B": [100.0, 100.0, 100.0], "C": [90.0, 95.0, 100.0]})
    ab = rows[0]
    assert ab["identical"] and ab["t"] == 0.0 and ab["p"] == 1.0 and not ab["significant"] and ab["cohens_d"] == 0.0
    assert not rows[1]["identical"] and np.isfinite(rows[1]["t"])
    # constant but different groups are not 'identical': the difference is certain (t = ±inf, p = 0)
    diff = stats.pairwise_tests({"A": [1.0, 1.0], "B": [0.0, 0.0]})[0]
    assert not diff["identical"] and diff["p"] == 0.0


def test_a_constant_group_beside_a_varying_one_gets_the_textbook_t_without_a_warning():
    # every seed at 100 % against 65 / 100 %: pooled variance (0 + 612.5) / 2, standard error 17.5, t = 17.5 / 17.5
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        row = stats.pairwise_tests({"SAC": [100.0, 100.0], "DQN": [65.0, 100.0]})[0]
    assert row["t"] == pytest.approx(1.0, rel=1e-12)
    assert row["p"] == pytest.approx(2 * scipy_stats.t.sf(1.0, df=2), rel=1e-12)
    assert not row["identical"] and not row["significant"]


def test_bootstrap_mean_ci_brackets_the_mean_stays_in_range_and_needs_two_seeds():
    v = [90.0, 100.0, 100.0, 95.0, 100.0]
    mean, lo, hi = stats.bootstrap_mean_ci(v, clip=(0.0, 100.0))
    assert mean == pytest.approx(np.mean(v)) and 90.0 <= lo <= mean <= hi <= 100.0
    assert stats.bootstrap_mean_ci([10.0, 100.0], clip=(0.0, 100.0))[2] <= 100.0
    # a symmetric ± std would leave the range; the resampled means never do
    assert np.mean([10.0, 100.0]) + np.std([10.0, 100.0], ddof=1) > 100.0
    assert stats.bootstrap_mean_ci([55.0]) is None


def test_best_of_names_a_best_group_only_when_it_is_significantly_above_every_other():
    clear = {"SAC": [95.0, 100.0, 97.5], "PPO": [15.0, 20.0, 17.5], "DQN": [40.0, 45.0, 42.5]}
    b = stats.best_of(clear)
    assert b["best"] == "SAC" and b["runner_up"] == "DQN" and b["test"]["significant"]
    # issue 18's quick run: SAC 10 / 100 against DQN 97.5 / 97.5 — DQN has the higher mean, not significantly
    noisy = {"SAC": [10.0, 100.0], "PPO": [15.0, 20.0], "DQN": [97.5, 97.5]}
    b = stats.best_of(noisy)
    assert b["top"] == "DQN" and b["best"] is None and b["runner_up"] == "SAC" and not b["test"]["significant"]
    # significantly above one group but not the other: no best
    assert stats.best_of({"SAC": [95.0, 100.0, 97.5], "PPO": [15.0, 20.0, 17.5], "DQN": [90.0, 99.0, 93.0]})["best"] is None
    one = stats.best_of({"SAC": [100.0], "DQN": [50.0, 60.0]})
    assert one["best"] is None and one["test"] is None and one["top"] == "SAC"


@pytest.mark.parametrize("d, n", [(0.2, 394), (0.5, 64), (0.8, 26), (1.0, 17), (2.0, 6)])
def test_seeds_for_80_percent_power_match_the_exact_t_test_tables(d, n):
    # Two-sided α = 0.05, power 0.80, equal groups: the exact noncentral-t sample sizes (G*Power; Cohen 1988,
    # Table 2.4.1, gives 393 / 64 / 26 / 17 from a normal approximation with a correction).
    assert stats.runs_for_power(d, 1.0) == n
    assert stats.runs_for_power(3.0 * d, 3.0) == n                     # only the ratio diff / sd matters
    assert stats.t_test_power(d, 1.0, n) >= 0.8 > stats.t_test_power(d, 1.0, n - 1)


def test_power_rises_with_seeds_and_effect_and_falls_to_alpha_without_an_effect():
    powers = [stats.t_test_power(0.5, 1.0, n) for n in (2, 5, 10, 50, 200, 2000)]
    assert np.all(np.diff(powers) > 0) and powers[-1] == pytest.approx(1.0)
    assert stats.t_test_power(1e-9, 1.0, 10) == pytest.approx(0.05, abs=1e-6)
    assert stats.t_test_power(1e-9, 1.0, 10, alpha=0.01) == pytest.approx(0.01, abs=1e-6)
    assert stats.t_test_power(-0.5, 1.0, 30) == stats.t_test_power(0.5, 1.0, 30)      # two-sided
    assert stats.runs_for_power(0.01, 1.0, n_max=1000) is None


@pytest.mark.parametrize("args, field", [((0.5, 0.0, 5), "sd"), ((np.nan, 1.0, 5), "diff"), ((0.5, 1.0, 1), "n"),
                                         ((0.5, 1.0, 5, 1.5), "alpha")])
def test_power_refuses_bad_inputs(args, field):
    with pytest.raises(ValueError, match=field):
        stats.t_test_power(*args)
    with pytest.raises(ValueError, match="power"):
        stats.runs_for_power(0.5, 1.0, power=1.0)


@pytest.mark.parametrize("shape", [(2, 1), (3, 1), (5, 3), (10, 1), (40, 2)])
def test_the_bootstrap_iqm_of_all_resamples_at_once_is_scipys_bit_for_bit(shape):
    rng = np.random.default_rng(len(shape) + shape[0])
    for a in (rng.integers(0, 41, size=shape) * 2.5, rng.normal(size=shape)):
        samples = np.take_along_axis(np.broadcast_to(a, (500, *shape)), rng.integers(0, shape[0], (500, *shape)), axis=1)
        np.testing.assert_array_equal(stats._iqm_of_each(samples), [stats.iqm(s) for s in samples])
