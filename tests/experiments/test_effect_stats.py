"""The harvest-bonus effect's statistics (issue 35): Welch and bootstrap intervals, the relative effect, TOST,
and the verdict, checked against hand computations and known cases."""

import numpy as np
import pytest
from scipy import stats as sps

from piezonav.experiments import stats

A = np.array([5.0, 5.4, 4.8, 5.2, 5.1])
B = np.array([6.5, 6.2, 6.9, 6.3, 6.6, 6.1])


def test_welch_interval_matches_a_hand_computation():
    va, vb = A.var(ddof=1) / 5, B.var(ddof=1) / 6
    df = (va + vb) ** 2 / (va ** 2 / 4 + vb ** 2 / 5)
    half = sps.t.ppf(0.975, df) * np.sqrt(va + vb)
    d, lo, hi = stats.welch_ci(A, B)
    assert d == pytest.approx(B.mean() - A.mean())          # treatment minus control: positive here
    assert (lo, hi) == pytest.approx((d - half, d + half))
    assert stats.welch_se_df(A, B)[1] == pytest.approx(df)
    # the interval is the inversion of SciPy's Welch test: p = 0.05 exactly at its ends
    assert sps.ttest_ind(B - lo, A, equal_var=False).pvalue == pytest.approx(0.05, rel=1e-6)


def test_welch_df_of_equal_groups_is_the_pooled_df():
    x = np.array([1.0, 2.0, 3.0, 4.0])
    assert stats.welch_se_df(x, x + 1)[1] == pytest.approx(6.0)


def test_bootstrap_interval_covers_the_difference_and_is_deterministic():
    d, lo, hi, method = stats.bootstrap_diff_ci(A, B, seed=3)
    assert d == pytest.approx(B.mean() - A.mean()) and lo < d < hi and lo > 0
    assert stats.bootstrap_diff_ci(A, B, seed=3) == (d, lo, hi, method)
    d_rev, lo_rev, hi_rev, _ = stats.bootstrap_diff_ci(B, A, seed=3, method="percentile")
    assert d_rev == pytest.approx(-d) and hi_rev < 0


def test_relative_effect_is_the_ratio_of_means():
    r, lo, hi, method = stats.relative_effect_ci(A, B)
    assert r == pytest.approx(100 * (B.mean() / A.mean() - 1))
    assert lo < r < hi and method == "percentile"
    with pytest.raises(ValueError, match="mean"):
        stats.relative_effect_ci([-1.0, -2.0], [1.0, 2.0])


def test_tost_p_values_by_hand():
    margin = 0.3
    d = B.mean() - A.mean()
    se, df = stats.welch_se_df(A, B)
    t = stats.tost_welch(A, B, margin)
    assert t["p_lower"] == pytest.approx(sps.t.sf((d + margin) / se, df))
    assert t["p_upper"] == pytest.approx(sps.t.cdf((d - margin) / se, df))
    assert not t["equivalent"]                              # d ≈ 1.3 is far outside ±0.3


def test_tost_equals_the_90_percent_interval_inside_the_margin():
    rng = np.random.default_rng(0)
    for _ in range(20):
        x, y = rng.normal(10, 1, 6), rng.normal(10.2, 1, 6)
        m = rng.uniform(0.2, 3.0)
        _, lo, hi = stats.welch_ci(x, y, 0.90)
        assert stats.tost_welch(x, y, m)["equivalent"] == (-m < lo and hi < m)


def test_zero_effect_with_tight_spread_is_equivalent_to_the_papers_margin():
    base = np.array([5.0, 5.05, 4.95, 5.02, 4.98])
    v = stats.effect_verdict(base, base[::-1] + 0.0, 0.255)
    assert v["outcome"] == "equivalent" and v["tost"]["equivalent"]
    assert v["welch_ci"][1] < 0 < v["welch_ci"][2]


def test_a_fifty_percent_gain_is_an_effect_and_not_equivalent():
    base = np.array([5.0, 5.05, 4.95, 5.02, 4.98])
    v = stats.effect_verdict(base, 1.5 * base, 0.255)
    assert v["outcome"] == "effect" and not v["tost"]["equivalent"]
    assert v["welch_ci"][1] > 0 and v["bootstrap_ci"][1] > 0
    assert v["relative_pct"][0] == pytest.approx(50.0) and v["relative_pct"][1] > 25.5


def test_a_small_real_effect_is_both():
    base = np.array([5.0, 5.01, 4.99, 5.005, 4.995])
    v = stats.effect_verdict(base, base * 1.05, 0.255)
    assert v["outcome"] == "small_effect"


def test_too_few_seeds_give_no_verdict():
    assert stats.effect_verdict([5.0, 5.1], [6.0, 6.1], 0.255) is None
    assert stats.effect_verdict([5.0, 5.1, 5.2], [6.0, 6.1, 6.2], 0.255) is not None


@pytest.mark.parametrize("call", [lambda: stats.tost_welch(A, B, 0.0), lambda: stats.welch_ci(A, B, 1.5),
                                  lambda: stats.welch_ci([1.0], B), lambda: stats.effect_verdict(A, B, -0.2)])
def test_bad_input_is_one_value_error(call):
    with pytest.raises(ValueError):
        call()
