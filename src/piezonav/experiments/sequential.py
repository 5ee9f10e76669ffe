"""The harvest-bonus cells' sequential design (issue 35): a pilot, its power analysis, then the seeds it asks for.

Stage 1 (the pilot) is the matrix's own ``harvest/energy_no_bonus`` and ``harvest/energy_bonus`` cells (and their
``quadrotor-`` twins) on the matrix's seeds. When every pilot run has finished, :func:`plan` reads their per-seed
harvest per arm, takes the pooled standard deviation between seeds and the paper's relative gain (Table 10, 5.1 →
6.4 mJ, :func:`piezonav.experiments.dynamics_report.paper_harvest_gain`) on the pilot's no-bonus mean as the
difference to detect, and asks :func:`piezonav.experiments.stats.runs_for_power` (Student's t, noncentral t) for the
seeds a side that give :data:`POWER` at :data:`ALPHA`, capped at the scale's ``stage2_max_seeds``. Stage 2 is the
missing seeds as cells of their own, ``harvest/energy_no_bonus+`` and ``harvest/energy_bonus+`` (same configs,
seeds from :data:`STAGE2_SEEDS`), so every stage-2 run has a run key, resumes and is skipped when done like any
other run. The plan is a function of the finished pilot runs only (their ``eval.json`` never changes), so a rerun
plans the same stage 2; :func:`record` is what the manifest keeps of it, and a manifest whose stage 2 differs is
refused. The report pools each pilot cell with its ``+`` cell (:func:`pooled_seeds`).
"""

from __future__ import annotations

import numpy as np

from piezonav.experiments import stats
from piezonav.experiments.matrix import QUADROTOR_PREFIX, Cell

NO_BONUS, BONUS = "harvest/energy_no_bonus", "harvest/energy_bonus"
STAGE2_SUFFIX = "+"
#: The power and the two-sided α the design asks of the harvest test (Cohen 1988's conventional 80 %, α = 0.05; the
#: same as the report's power paragraph).
POWER, ALPHA = 0.8, 0.05
#: The stage-2 seeds, in the order they are added: 2000, 2001, … — beyond the paper's five (42, 123, 456, 789, 1011),
#: and chosen so that neither a seed nor its evaluation key (seed + 9999) equals another run's seed or evaluation key
#: (the paper's evaluation keys are 10041–11010; these train on 2000–2019 and evaluate on 11999–12018).
STAGE2_SEEDS = tuple(range(2000, 2020))
VEHICLES = {"point-mass": "", "quadrotor": QUADROTOR_PREFIX}


def seeds_plan(no_bonus, bonus, gain: float, max_seeds: int, power: float = POWER, alpha: float = ALPHA) -> dict:
    """How many seeds a side the harvest test needs given the pilot's per-seed harvest ``no_bonus`` / ``bonus`` (mJ):
    the difference to detect is ``gain`` × mean(no_bonus), the spread the pooled sample standard deviation. Returns
    ``seeds_needed`` (None: more than ``max_seeds``), ``total`` (the seeds a side after stage 2: the need, capped at
    ``max_seeds``, never below the pilot's) and ``extra_seeds`` (the :data:`STAGE2_SEEDS` to add)."""
    a, b = np.asarray(no_bonus, float), np.asarray(bonus, float)
    if not 2 <= max_seeds <= len(STAGE2_SEEDS) + 2:
        raise ValueError(f"max_seeds = {max_seeds!r} is invalid; allowed: 2 … {len(STAGE2_SEEDS) + 2}")
    n_pilot = min(a.size, b.size)
    if n_pilot < 2:
        raise ValueError(f"pilot seeds = {n_pilot} is invalid; allowed: ≥ 2 finished runs a side")
    sd, diff = stats.pooled_sd(a, b), gain * float(a.mean())
    if not diff > 0:
        raise ValueError(f"gain × mean(no_bonus) = {diff!r} mJ is invalid; allowed: > 0")
    needed = n_pilot if sd == 0 else stats.runs_for_power(diff, sd, power, alpha, n_max=max_seeds)
    total = max(n_pilot, max_seeds if needed is None else needed)
    return {"pilot_seeds": int(n_pilot), "sd_mj": sd, "diff_mj": diff, "seeds_needed": needed, "max_seeds": max_seeds,
            "capped": needed is None, "total": int(total), "extra_seeds": list(STAGE2_SEEDS[:total - n_pilot]),
            "power_after": stats.t_test_power(diff, sd, total, alpha) if sd > 0 else 1.0}


def pilot_cells(cells: list[Cell]) -> dict[str, tuple[Cell, Cell]]:
    """Vehicle → (no-bonus, bonus) pilot cells of the matrix ``cells`` (the vehicles it has)."""
    by_name = {c.name: c for c in cells}
    return {v: (by_name[p + NO_BONUS], by_name[p + BONUS]) for v, p in VEHICLES.items()
            if p + NO_BONUS in by_name and p + BONUS in by_name}


def plan(per_seed: dict[str, list[float]], cells: list[Cell], gain: float, max_seeds: int) -> dict[str, dict]:
    """Vehicle → :func:`seeds_plan` from ``per_seed`` (cell name → the finished pilot runs' harvest per arm, mJ, in
    seed order). ValueError if a pilot cell has not finished all its seeds (the plan needs the whole pilot)."""
    out = {}
    for vehicle, pair in pilot_cells(cells).items():
        for c in pair:
            if len(per_seed.get(c.name, ())) != len(c.seeds):
                raise ValueError(f"pilot cell {c.name!r} has {len(per_seed.get(c.name, ()))} of {len(c.seeds)} "
                                 "finished runs; stage 2 is planned on the whole pilot")
        out[vehicle] = seeds_plan(per_seed[pair[0].name], per_seed[pair[1].name], gain, max_seeds)
    return out


def stage2_cells(cells: list[Cell], plans: dict[str, dict]) -> list[Cell]:
    """The stage-2 cells: each pilot cell again as ``NAME+`` on its vehicle's ``extra_seeds`` (none where the pilot
    already has the power)."""
    out = []
    for vehicle, pair in pilot_cells(cells).items():
        extra = tuple(plans[vehicle]["extra_seeds"])
        out += [Cell(c.experiment, c.label + STAGE2_SUFFIX, c.algo, extra, c.steps, dict(c.env), dict(c.agent), c.preset)
                for c in pair if extra]
    return out


def record(plans: dict[str, dict], cells: list[Cell]) -> dict:
    """What a manifest keeps of stage 2: the plans and the stage-2 cells' names (JSON-ready)."""
    return {"plans": plans, "cells": [c.name for c in cells]}


def pooled_seeds(sums: dict, cell: str, key: str) -> list[float]:
    """The per-seed ``key`` of a pilot cell and its stage-2 cell together (pilot seeds first)."""
    return [p[key] for name in (cell, cell + STAGE2_SUFFIX) for p in sums.get(name, {}).get("per_seed", []) if key in p]
