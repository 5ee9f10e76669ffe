"""Statistics of multi-seed results: the paper's tests and the robust practice for few seeds.

- Pairwise two-sample t-tests (Student's, equal variances, as the paper's Table 12 — it reproduces from
  Table 11 only with Student's test; Welch's is available with ``equal_var=False``), Bonferroni-corrected
  (α/m for m comparisons), with Cohen's d on the pooled sample standard deviation.
- One-way ANOVA (``scipy.stats.f_oneway``).
- The power of the two-sample t-test (noncentral t) and the number of seeds per group it needs to detect a
  given difference (Cohen, *Statistical Power Analysis for the Behavioral Sciences*, 2nd ed. 1988, ch. 2).
- Interquartile mean with stratified-bootstrap 95 % confidence intervals and the probability of
  improvement P(X > Y) (Agarwal et al., "Deep RL at the edge of the statistical precipice", NeurIPS 2021).

Scores are arrays of shape (n_runs,) or (n_runs, n_tasks): one row per seed.
"""

from __future__ import annotations

import warnings
from itertools import combinations

import numpy as np
from scipy import stats


def _as_runs(x) -> np.ndarray:
    a = np.asarray(x, float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] < 1 or not np.all(np.isfinite(a)):
        raise ValueError(f"scores must be a finite (n_runs,) or (n_runs, n_tasks) array, got shape {a.shape}")
    return a


def pooled_sd(x, y) -> float:
    """Pooled sample standard deviation of two groups (each of ≥ 2 values)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    nx, ny = len(x), len(y)
    return float(np.sqrt(((nx - 1) * x.var(ddof=1) + (ny - 1) * y.var(ddof=1)) / (nx + ny - 2)))


def cohens_d(x, y) -> float:
    """(mean x − mean y) / pooled sample standard deviation."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    pooled = pooled_sd(x, y)
    diff = float(x.mean() - y.mean())
    if pooled > 0:
        return diff / pooled
    return 0.0 if diff == 0 else float(np.copysign(np.inf, diff))


def pairwise_tests(groups: dict[str, np.ndarray], alpha: float = 0.05, equal_var: bool = True) -> list[dict]:
    """All pairwise t-tests in the order of ``groups``, Bonferroni-corrected (α/m).

    Two groups that are each constant and equal have no t-statistic (0/0): they are reported as
    ``identical`` with t = 0, p = 1 and d = 0 instead of NaN.
    """
    if len(groups) < 2:
        raise ValueError("pairwise_tests needs at least two groups")
    for name, g in groups.items():
        if len(np.asarray(g)) < 2:
            raise ValueError(f"group {name!r} needs at least two runs for a t-test")
    pairs = list(combinations(groups, 2))
    alpha_corrected = alpha / len(pairs)
    rows = []
    for a, b in pairs:
        x, y = np.asarray(groups[a], float), np.asarray(groups[b], float)
        identical = bool(np.ptp(x) == 0 and np.ptp(y) == 0 and x[0] == y[0])
        if identical:
            t, p = 0.0, 1.0
        else:
            with warnings.catch_warnings():
                # a constant group (every seed at 100 %) has variance exactly 0, which SciPy's moment check takes for
                # round-off ("catastrophic cancellation"); the statistic is the textbook one (tested)
                warnings.filterwarnings("ignore", "Precision loss occurred in moment calculation", RuntimeWarning)
                res = stats.ttest_ind(x, y, equal_var=equal_var)
            t, p = float(res.statistic), float(res.pvalue)
        rows.append({
            "a": a, "b": b, "delta": float(x.mean() - y.mean()), "t": t, "p": p, "identical": identical,
            "p_bonferroni": min(1.0, p * len(pairs)), "alpha_corrected": alpha_corrected,
            "cohens_d": cohens_d(x, y), "significant": bool(p < alpha_corrected),
            "test": "Student" if equal_var else "Welch",
        })
    return rows


def anova(groups: dict[str, np.ndarray]) -> dict:
    """One-way ANOVA F and p over the groups."""
    res = stats.f_oneway(*[np.asarray(g, float) for g in groups.values()])
    return {"f": float(res.statistic), "p": float(res.pvalue)}


def iqm(scores) -> float:
    """Interquartile mean over all runs × tasks (mean of the middle 50 %)."""
    return float(stats.trim_mean(_as_runs(scores).ravel(), 0.25))


def _iqm_of_each(samples: np.ndarray) -> np.ndarray:
    """:func:`iqm` of each ``samples[i]`` at once, as ``scipy.stats.trim_mean(·, 0.25)`` computes it (the same
    partition, ``int(n / 4)`` values off each end, the mean of the rest): one NumPy call for every resample instead
    of one SciPy call each, the same floats."""
    flat = samples.reshape(len(samples), -1)
    n = flat.shape[1]
    cut = int(0.25 * n)
    return np.partition(flat, (cut, n - cut - 1), axis=1)[:, cut:n - cut].mean(axis=1)


def stratified_bootstrap_ci(scores, statistic=iqm, n_boot: int = 2000, confidence: float = 0.95,
                            seed: int = 0) -> tuple[float, float, float]:
    """(point, low, high): percentile bootstrap resampling runs independently within each task."""
    a = _as_runs(scores)
    rng = np.random.default_rng(seed)
    n_runs, n_tasks = a.shape
    idx = rng.integers(0, n_runs, size=(n_boot, n_runs, n_tasks))
    samples = np.take_along_axis(np.broadcast_to(a, (n_boot, n_runs, n_tasks)), idx, axis=1)
    boot = _iqm_of_each(samples) if statistic is iqm else np.array([statistic(s) for s in samples])
    lo, hi = np.quantile(boot, [(1 - confidence) / 2, (1 + confidence) / 2])
    return float(statistic(a)), float(lo), float(hi)


def bootstrap_mean_ci(values, n_boot: int = 2000, confidence: float = 0.95, seed: int = 0,
                      clip: tuple[float, float] | None = None) -> tuple[float, float, float] | None:
    """(mean, low, high): percentile-bootstrap CI of the mean over seeds, clipped to ``clip`` (e.g. 0–100 %
    for a success rate, which the resampled means cannot leave anyway but a symmetric ± std can); None for
    fewer than two values (one seed has no spread to resample)."""
    v = np.asarray(values, float)
    if v.size < 2:
        return None
    mean, lo, hi = stratified_bootstrap_ci(v, statistic=np.mean, n_boot=n_boot, confidence=confidence, seed=seed)
    if clip is not None:
        mean, lo, hi = (float(np.clip(x, *clip)) for x in (mean, lo, hi))
    return mean, lo, hi


def best_of(groups: dict[str, np.ndarray], alpha: float = 0.05) -> dict:
    """Which group is best, if the data say so: the group with the highest mean is named ``best`` only when
    Student's t-test (Bonferroni over all pairs, as Table 12) finds it significantly above every other
    group; else ``best`` is None. ``runner_up`` is the group closest to it, ``test`` that pair's row of
    :func:`pairwise_tests`; with fewer than two runs in some group no test is possible (``test`` None)."""
    means = {k: float(np.mean(v)) for k, v in groups.items()}
    top = max(means, key=means.get)
    if any(len(np.asarray(v)) < 2 for v in groups.values()):
        return {"best": None, "top": top, "runner_up": None, "test": None, "means": means}
    rows = [r for r in pairwise_tests(groups, alpha) if top in (r["a"], r["b"])]
    above = [r for r in rows if r["significant"] and (r["delta"] > 0) == (r["a"] == top)]
    closest = max(rows, key=lambda r: means[r["b"] if r["a"] == top else r["a"]])
    return {"best": top if len(above) == len(rows) else None, "top": top,
            "runner_up": closest["b"] if closest["a"] == top else closest["a"], "test": closest, "means": means}


def probability_of_improvement(x, y) -> float:
    """P(X > Y) + ½P(X = Y) over all run pairs, averaged over tasks (the Mann-Whitney U statistic / nm)."""
    a, b = _as_runs(x), _as_runs(y)
    if a.shape[1] != b.shape[1]:
        raise ValueError("x and y must have the same number of tasks")
    per_task = [np.mean((a[:, t, None] > b[None, :, t]) + 0.5 * (a[:, t, None] == b[None, :, t])) for t in range(a.shape[1])]
    return float(np.mean(per_task))


def probability_of_improvement_ci(x, y, n_boot: int = 2000, confidence: float = 0.95, seed: int = 0):
    """(point, low, high) of :func:`probability_of_improvement` by a stratified bootstrap of both sides."""
    a, b = _as_runs(x), _as_runs(y)
    rng = np.random.default_rng(seed)
    vals = []
    for _ in range(n_boot):
        ia = rng.integers(0, a.shape[0], a.shape[0])
        ib = rng.integers(0, b.shape[0], b.shape[0])
        vals.append(probability_of_improvement(a[ia], b[ib]))
    lo, hi = np.quantile(vals, [(1 - confidence) / 2, (1 + confidence) / 2])
    return probability_of_improvement(a, b), float(lo), float(hi)


def off_lattice(values_pct, n_episodes: int, tol_pct: float = 0.05) -> list[float]:
    """Success rates (%) that no count k/n_episodes can produce (beyond ``tol_pct`` rounding)."""
    step = 100.0 / n_episodes
    return [float(v) for v in values_pct if abs(v / step - round(v / step)) * step > tol_pct]


def t_test_power(diff: float, sd: float, n: int, alpha: float = 0.05) -> float:
    """Power of the two-sided two-sample Student's t-test with ``n`` runs per group to detect a true difference
    of means ``diff`` when both groups have standard deviation ``sd`` (noncentral t, df = 2n − 2,
    noncentrality diff / (sd·√(2/n)))."""
    if not (np.isfinite(diff) and np.isfinite(sd) and sd > 0):
        raise ValueError(f"sd = {sd!r} and diff = {diff!r} must be finite with sd > 0")
    if not 0 < alpha < 1:
        raise ValueError(f"alpha = {alpha!r} is invalid; allowed: 0 < alpha < 1")
    if n < 2:
        raise ValueError(f"n = {n!r} is invalid; allowed: ≥ 2 runs per group")
    df = 2 * n - 2
    ncp = abs(diff) / (sd * np.sqrt(2.0 / n))
    t_crit = stats.t.ppf(1 - alpha / 2, df)
    power = float(stats.nct.sf(t_crit, df, ncp) + stats.nct.cdf(-t_crit, df, ncp))
    # SciPy's noncentral t returns NaN far in its tail (ncp ≳ 30), where the normal limit is exact to print precision
    return power if np.isfinite(power) else float(stats.norm.sf(t_crit - ncp))


def runs_for_power(diff: float, sd: float, power: float = 0.8, alpha: float = 0.05, n_max: int = 1000) -> int | None:
    """The fewest runs per group with which :func:`t_test_power` reaches ``power`` (None if more than ``n_max``)."""
    if not 0 < power < 1:
        raise ValueError(f"power = {power!r} is invalid; allowed: 0 < power < 1")
    return next((n for n in range(2, n_max + 1) if t_test_power(diff, sd, n, alpha) >= power), None)


def welch_p(a, b) -> float | None:
    """Welch's two-sided p of two groups; None below two values a side or for two identical constant groups."""
    if len(a) < 2 or len(b) < 2:
        return None
    r = pairwise_tests({"b": b, "a": a}, equal_var=False)[0]
    return None if r["identical"] else r["p"]


# ---- the effect of a treatment on a per-seed quantity: CI (Welch, bootstrap), relative effect, TOST ----

#: Fewest seeds a side for an effect verdict. Assumption: with two seeds a side the bootstrap has three distinct
#: resampled means per side and Welch's df can fall to 1 (a t quantile of 12.7 at 95 %), so no interval is worth
#: reading; three is the least where both methods give a finite, non-degenerate interval.
MIN_EFFECT_SEEDS = 3
#: Bootstrap resamples for the effect's intervals (fixed seed: the same data give the same interval). 9,999 is SciPy's
#: default for ``scipy.stats.bootstrap``; Monte-Carlo error of a 2.5 % quantile at that count ≈ 0.3 % of the spread.
N_RESAMPLES = 9_999


def _two_groups(a, b, min_n: int = 2) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
    for name, v in (("a", x), ("b", y)):
        if v.size < min_n or not np.all(np.isfinite(v)):
            raise ValueError(f"{name} must hold ≥ {min_n} finite per-seed values; got {v.tolist()}")
    return x, y


def _check_confidence(confidence: float) -> None:
    if not 0 < confidence < 1:
        raise ValueError(f"confidence = {confidence!r} is invalid; allowed: 0 < confidence < 1")


def welch_se_df(a, b) -> tuple[float, float]:
    """Standard error of mean(b) − mean(a) without pooling and its Welch–Satterthwaite degrees of freedom
    ``(va/na + vb/nb)² / ((va/na)²/(na − 1) + (vb/nb)²/(nb − 1))`` (units of the values; df dimensionless)."""
    x, y = _two_groups(a, b)
    ua, ub = x.var(ddof=1) / x.size, y.var(ddof=1) / y.size
    se2 = ua + ub
    if not se2 > 0:
        return 0.0, float("inf")
    return float(np.sqrt(se2)), float(se2 ** 2 / (ua ** 2 / (x.size - 1) + ub ** 2 / (y.size - 1)))


def welch_ci(a, b, confidence: float = 0.95) -> tuple[float, float, float]:
    """(mean(b) − mean(a), low, high): Welch's two-sided ``confidence`` interval of the difference of means."""
    _check_confidence(confidence)
    x, y = _two_groups(a, b)
    d = float(y.mean() - x.mean())
    se, df = welch_se_df(x, y)
    half = se * float(stats.t.ppf(0.5 + confidence / 2, df)) if se > 0 else 0.0
    return d, d - half, d + half


def _bootstrap(data: tuple, statistic, confidence: float, seed: int, method: str) -> tuple[float, float, str]:
    """scipy.stats.bootstrap over independent samples; BCa falls back to the percentile interval where it is not
    finite (a degenerate jackknife), and says which it used."""
    for m in dict.fromkeys((method, "percentile")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")     # SciPy warns on degenerate BCa; the fallback handles it
            r = stats.bootstrap(data, statistic, n_resamples=N_RESAMPLES, confidence_level=confidence,
                                method=m, rng=np.random.default_rng(seed), vectorized=True, axis=-1)
        lo, hi = float(r.confidence_interval.low), float(r.confidence_interval.high)
        if np.isfinite(lo) and np.isfinite(hi):
            return lo, hi, m
    return float("nan"), float("nan"), "percentile"


def bootstrap_diff_ci(a, b, confidence: float = 0.95, seed: int = 0, method: str = "BCa") -> tuple[float, float, float, str]:
    """(mean(b) − mean(a), low, high, method): bootstrap interval resampling the seeds of each group
    independently (``scipy.stats.bootstrap``, ``method`` BCa or percentile, fixed ``seed``)."""
    _check_confidence(confidence)
    x, y = _two_groups(a, b)
    lo, hi, used = _bootstrap((x, y), lambda u, v, axis=-1: v.mean(axis) - u.mean(axis), confidence, seed, method)
    return float(y.mean() - x.mean()), lo, hi, used


def relative_effect_ci(a, b, confidence: float = 0.95, seed: int = 0) -> tuple[float, float, float, str]:
    """(mean(b)/mean(a) − 1, low, high, method) in % of mean(a): the ratio of means, its interval by the
    percentile bootstrap of the ratio (seeds of each group resampled independently; BCa's jackknife of a ratio
    with few seeds is unstable, so the percentile interval is the one used). ValueError if mean(a) ≤ 0."""
    _check_confidence(confidence)
    x, y = _two_groups(a, b)
    if not x.mean() > 0:
        raise ValueError(f"mean(a) = {x.mean()!r} is invalid for a relative effect; allowed: > 0")
    lo, hi, used = _bootstrap((x, y), lambda u, v, axis=-1: 100 * (v.mean(axis) / u.mean(axis) - 1), confidence,
                              seed, "percentile")
    return float(100 * (y.mean() / x.mean() - 1)), lo, hi, used


def tost_welch(a, b, margin: float, alpha: float = 0.05) -> dict:
    """Two one-sided Welch tests (Schuirmann 1987) of |mean(b) − mean(a)| < ``margin`` (the values' units):
    H0₁ d ≤ −margin (p₁ = P(T ≥ (d + margin)/se)), H0₂ d ≥ margin (p₂ = P(T ≤ (d − margin)/se)), T ~ t(Welch df).
    ``equivalent`` when max(p₁, p₂) < α — the same as the 1 − 2α Welch interval lying inside ±margin."""
    if not (np.isfinite(margin) and margin > 0):
        raise ValueError(f"margin = {margin!r} is invalid; allowed: finite and > 0")
    if not 0 < alpha < 0.5:
        raise ValueError(f"alpha = {alpha!r} is invalid; allowed: 0 < alpha < 0.5")
    x, y = _two_groups(a, b)
    d = float(y.mean() - x.mean())
    se, df = welch_se_df(x, y)
    if se == 0:
        p_lo = p_hi = 0.0 if abs(d) < margin else 1.0
    else:
        p_lo, p_hi = float(stats.t.sf((d + margin) / se, df)), float(stats.t.cdf((d - margin) / se, df))
    p = max(p_lo, p_hi)
    return {"diff": d, "margin": float(margin), "p_lower": p_lo, "p_upper": p_hi, "p": p, "df": df,
            "equivalent": bool(p < alpha), "alpha": alpha}


def effect_verdict(a, b, margin_rel: float, confidence: float = 0.95, seed: int = 0) -> dict | None:
    """The effect of a treatment ``b`` against a control ``a`` (per-seed values), answered both ways: the difference
    with its Welch and bootstrap ``confidence`` intervals, the relative effect (%, ratio of means, bootstrap), and
    TOST at α = (1 − confidence)/2 · 2 = 1 − confidence against ±``margin_rel`` × mean(a) (e.g. the paper's gain).
    ``outcome``: ``equivalent`` (TOST: no effect as large as the margin), ``effect`` (Welch's interval excludes 0)
    — both can hold for a small but real effect (``small_effect``) — else ``inconclusive``. None below
    :data:`MIN_EFFECT_SEEDS` seeds a side (no verdict)."""
    if not (np.isfinite(margin_rel) and margin_rel > 0):
        raise ValueError(f"margin_rel = {margin_rel!r} is invalid; allowed: finite and > 0")
    x, y = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
    if min(x.size, y.size) < MIN_EFFECT_SEEDS:
        return None
    alpha = 1 - confidence
    welch, boot = welch_ci(x, y, confidence), bootstrap_diff_ci(x, y, confidence, seed)
    tost = tost_welch(x, y, margin_rel * float(x.mean()), alpha)
    effect = not welch[1] <= 0 <= welch[2]
    outcome = {(True, True): "small_effect", (True, False): "equivalent", (False, True): "effect",
               (False, False): "inconclusive"}[(tost["equivalent"], effect)]
    return {"seeds": (int(x.size), int(y.size)), "means": (float(x.mean()), float(y.mean())), "welch_ci": welch,
            "bootstrap_ci": boot, "relative_pct": relative_effect_ci(x, y, confidence, seed), "tost": tost,
            "margin_pct": 100 * margin_rel, "confidence": confidence, "outcome": outcome}
