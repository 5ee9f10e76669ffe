"""The report's "Sensor layouts" section (``piezonav reproduce --sensors body``).

Each main-comparison algorithm trained on the body-fixed sensor ring a real frame carries (cells
``body-sensors/ALGO``, ``quadrotor-body-sensors/ALGO``; :mod:`piezonav.nav.sensors`) is set beside the same
algorithm on the paper's layout (``main/ALGO``, ``quadrotor-main/ALGO``: the same seeds, steps and reward): success
per seed, the change in percentage points and Welch's p on per-seed success. Every sentence is computed from the
numbers in the table.
"""

from __future__ import annotations

import numpy as np

from piezonav.experiments import stats
from piezonav.experiments.matrix import BODY_SENSORS, QUADROTOR_PREFIX, algorithms
from piezonav.experiments.summary import algo_label, pm, seed_values
from piezonav.reporting import md_table

TITLE = "Sensor layouts: the paper's vs a body-fixed ring"
ALPHA = 0.05
#: Vehicle name → the prefix of its cells.
VEHICLES = {"point mass": "", "quadrotor": QUADROTOR_PREFIX}


def comparison(sums: dict) -> list[dict]:
    """One row per vehicle and algorithm with finished runs on both layouts: per-seed success (%) on the paper's
    layout and on the body ring, their means and sample stds, the change (pp) and Welch's p (None below two seeds a
    side or for two identical groups)."""
    rows = []
    for vehicle, prefix in VEHICLES.items():
        for algo in algorithms():
            paper = seed_values(sums.get(f"{prefix}main/{algo}", {}))
            body = seed_values(sums.get(f"{prefix}{BODY_SENSORS}/{algo}", {}))
            if not paper or not body:
                continue
            rows.append({"vehicle": vehicle, "algo": algo, "paper": paper, "body": body,
                         "paper_pct": _mean_std(paper), "body_pct": _mean_std(body),
                         "change_pp": float(np.mean(body) - np.mean(paper)), "p": stats.welch_p(body, paper)})
    return rows


def _mean_std(v: list[float]) -> tuple[float, float]:
    return float(np.mean(v)), float(np.std(v, ddof=1)) if len(v) > 1 else float("nan")


def _verdict(row: dict) -> str:
    if row["p"] is None:
        return "no test (too few seeds or identical groups)"
    if row["p"] >= ALPHA:
        return f"no significant change at α = {ALPHA}"
    return f"significantly {'lower' if row['change_pp'] < 0 else 'higher'} at α = {ALPHA}"


def headline(sums: dict) -> str | None:
    """One line for the report's summary, or None without body-layout results."""
    rows = comparison(sums)
    if not rows:
        return None
    worst = min(rows, key=lambda r: r["change_pp"])
    return ("- Body-fixed sensor ring (what a real frame carries) against the paper's steered rays: success "
            + "; ".join(f"{algo_label(r['algo'])} on the {r['vehicle']} {r['paper_pct'][0]:.1f} → {r['body_pct'][0]:.1f} %"
                        for r in rows)
            + f". Largest loss: {algo_label(worst['algo'])} on the {worst['vehicle']}, {worst['change_pp']:+.1f} pp "
            f"({_verdict(worst)}).")


def section(sums: dict) -> list[str]:
    """The section's Markdown lines (empty without body-layout results)."""
    rows = comparison(sums)
    if not rows:
        return []
    table = [[r["vehicle"], algo_label(r["algo"]), len(r["paper"]), len(r["body"]),
              " / ".join(f"{x:.1f}" for x in r["paper"]), pm(r["paper_pct"]),
              " / ".join(f"{x:.1f}" for x in r["body"]), pm(r["body_pct"]), f"{r['change_pp']:+.1f}",
              "—" if r["p"] is None else f"{r['p']:.2g}"] for r in rows]
    md = [f"## {TITLE}", "",
          "The paper's layout (indices 8–15 of the observation) reads six world-fixed rays and two that steer along "
          "the goal direction and the velocity: no range sensor can steer, so a real frame cannot carry it. The body "
          "ring is eight body-fixed VL53L1X (the six faces, forward-left and forward-right at 45°) turning with the "
          "quadrotor's attitude (`piezonav.nav.sensors`). Each algorithm trained on it with the main comparison's "
          "seeds, steps and reward; success per seed in %, Welch's t on per-seed success.", "",
          md_table(["vehicle", "algorithm", "seeds paper", "seeds body", "paper layout per seed", "paper layout",
                    "body ring per seed", "body ring", "change pp", "Welch p"], table), ""]
    md += [f"- {algo_label(r['algo'])} on the {r['vehicle']}: {r['change_pp']:+.1f} pp, {_verdict(r)}." for r in rows]
    return md
