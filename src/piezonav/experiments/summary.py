"""Per-cell numbers from a results directory: the rows of the paper's Tables 10–13 and its figures' data.

Success rate and battery are per-seed means over the evaluation episodes (%), then mean ± sample
standard deviation (ddof = 1, as the paper's Table 11) across seeds.
"""

from __future__ import annotations

import numpy as np

from piezonav.agents.registry import ALGORITHMS, get_algorithm
from piezonav.experiments.execution import cell_runs


def seed_metrics(ev: dict, seed: int) -> dict:
    """Evaluation means of one seed's episodes ``ev`` (env info names), in report units (%, mJ, J).

    ``climb_steps``: the climbing steps per episode (climb share × steps, episode by episode).
    ``harvest_per_arm_mj``: the mean arm's harvest per episode — the quadrotor's per-arm accounts, or for the
    point mass (one instrumented arm, all motors at one speed) its harvest. The quadrotor adds ``energy_j``
    (drawn from the pack per episode) and ``arm_spread_pct`` (spread of the four arms' harvest, max − min,
    in % of their mean).
    """
    out = {
        "seed": int(seed),
        "success_pct": 100 * float(np.mean(ev["success"])),
        "battery_pct": float(np.mean(ev["battery_used_pct"])),
        "reward": float(np.mean(ev["episode_return"])),
        "harvest_mj": 1e3 * float(np.mean(ev["harvested_energy_j"])),
        "climb_pct": 100 * float(np.mean(ev["climb_fraction"])),
        "climb_steps": float(np.mean(np.asarray(ev["climb_fraction"], float) * np.asarray(ev["steps"], float))),
        "crash_pct": 100 * float(np.mean(ev["crash"])),
        "steps": float(np.mean(ev["steps"])),
        "harvest_per_arm_mj": 1e3 * float(np.mean(ev["harvested_energy_j"])),
    }
    if "path_length_m" in ev:
        out["path_length_m"] = float(np.mean(ev["path_length_m"]))
    if "arm_harvested_energy_j" in ev:
        arms = 1e3 * np.mean(np.asarray(ev["arm_harvested_energy_j"], float), axis=0)
        out |= {"harvest_per_arm_mj": float(arms.mean()), "energy_j": float(np.mean(ev["energy_used_j"])),
                "arm_spread_pct": float(100 * np.ptp(arms) / arms.mean()) if arms.mean() > 0 else float("nan")}
    return out


def _summary(name: str, per_seed: list[dict]) -> dict:
    """Per-seed metrics and (mean, sample std) of each across seeds (empty ``per_seed``: nothing finished;
    one seed: std NaN, a sample std needs two)."""
    out = {"cell": name, "per_seed": per_seed}
    for k in (per_seed[0] if per_seed else ()):
        if k != "seed":
            v = np.asarray([p[k] for p in per_seed], float)
            out[k] = (float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else float("nan"))
    return out


def cell_summary(results: dict, cell: str, which: str = "eval") -> dict:
    """A cell's summary; ``which``: ``eval`` (final policy) or ``eval_paper_budget`` (the policy at the
    paper's budget; runs without one are left out)."""
    return _summary(cell, [seed_metrics(r[which], r["run"]["seed"]) for r in cell_runs(results, cell)
                           if r.get(which) is not None])


def astar_summary(results: dict, key: str = "astar") -> dict:
    """A*+PID's summary: ``key`` ``astar`` (point mass) or ``astar_quadrotor``."""
    return _summary(key, [seed_metrics(r, seed) for seed, r in sorted(results.get(key, {}).items())])


def curves(results: dict, cell: str, key: str = "success") -> tuple[np.ndarray, np.ndarray]:
    """(steps, values (n_seeds, n_points)) of a learning-curve quantity; NaN windows carried forward."""
    runs = cell_runs(results, cell)
    if not runs:
        return np.array([]), np.zeros((0, 0))
    steps = np.asarray(runs[0]["curves"]["env_steps"], float)
    vals = []
    for r in runs:
        v = np.asarray(r["curves"][key], float)
        for i in range(1, len(v)):  # a window with no finished episode keeps the last value
            if np.isnan(v[i]):
                v[i] = v[i - 1]
        vals.append(v)
    return steps, np.array(vals)


def sample_efficiency(results: dict, cell: str, threshold: float = 0.5) -> dict:
    """Steps until the seed-mean success curve first reaches ``threshold``, and its normalised AUC."""
    steps, v = curves(results, cell, "success")
    if v.size == 0:
        return {"cell": cell, "steps_to_threshold": None, "auc": None}
    mean = np.nanmean(v, axis=0)
    hit = np.flatnonzero(mean >= threshold)
    return {"cell": cell, "steps_to_threshold": float(steps[hit[0]]) if hit.size else None,
            "auc": float(np.nanmean(mean)), "final_success": float(mean[-1])}


#: How a one-seed number is marked wherever it is shown: one seed at a reduced budget says nothing about
#: the method (a different CPU's rounding can move such a run by tens of points; README, "Reproducibility").
ONE_SEED = "1 seed — not a result"


def pm(ms, digits: int = 1, mark: bool = True) -> str:
    """``mean ± std`` of a (mean, std) pair; ``—`` for None; one seed (std NaN): the value, marked
    :data:`ONE_SEED` unless ``mark`` is False (a table whose seeds column carries the mark)."""
    if ms is None:
        return "—"
    m, s = ms
    if np.isfinite(s):
        return f"{m:.{digits}f} ± {s:.{digits}f}"
    return f"{m:.{digits}f} ({ONE_SEED})" if mark else f"{m:.{digits}f}"


def seed_values(summary: dict, key: str = "success_pct") -> list[float]:
    """The per-seed values of ``key`` in a cell summary (empty if the cell has none)."""
    return [p[key] for p in summary.get("per_seed", []) if key in p]


def algo_label(algo: str) -> str:
    """An algorithm's display name (its ``LABEL``)."""
    return get_algorithm(algo).LABEL


def main_algorithms(cells) -> list[str]:
    """The algorithms of the main comparison the matrix ran — those with a ``main/ALGO`` cell in ``cells`` (a
    manifest's cells, or the summaries) — in registry order."""
    return [a for a in ALGORITHMS if f"main/{a}" in cells]


def harvest_twin(algo: str) -> str:
    """The cell of ``algo`` trained with the harvest bonus beside its main cell (the paper's ``main/sac_harvest``)."""
    return f"main/{algo}_harvest"


def experiment_cells(results: dict, experiment: str) -> list[str]:
    return [c for c in results["manifest"]["cells"] if c.startswith(experiment + "/")]
