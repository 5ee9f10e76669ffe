"""The report's harvest-bonus claim section (issue 35): its verdicts, costs and bound sentences follow from the
numbers they are computed from."""

from __future__ import annotations

import numpy as np
import pytest

from piezonav.experiments import claim_report
from piezonav.experiments.harvest_bound import harvest_bound
from piezonav.nav.env import make_env

BASE = np.array([5.0, 5.05, 4.95, 5.02, 4.98])       # mJ per arm per episode, sample sd ≈ 0.04


def _sums(no_bonus, bonus, extra=(), energy=None):
    def cell(values, e):
        return {"per_seed": [{"seed": i, "harvest_per_arm_mj": v, "harvest_mj": v, "battery_pct": 20.0, "success_pct": 90.0,
                              **({"energy_j": e} if e is not None else {})} for i, v in enumerate(values)]}
    e0, e1 = energy or (None, None)
    sums = {"harvest/energy_no_bonus": cell(no_bonus, e0), "harvest/energy_bonus": cell(bonus, e1)}
    if len(extra):
        sums |= {"harvest/energy_no_bonus+": cell(extra[0], e0), "harvest/energy_bonus+": cell(extra[1], e1)}
    return sums


MANIFEST = {"scale": "full", "cells": {"harvest/energy_no_bonus": {"seeds": [1, 2, 3, 4, 5]},
                                       "harvest/energy_bonus": {"seeds": [1, 2, 3, 4, 5]}}}


def test_a_fifty_percent_gain_reads_as_an_effect_and_a_null_as_equivalent():
    eff = claim_report.vehicle_claim(_sums(BASE, 1.5 * BASE), MANIFEST, "point-mass")
    assert eff["verdict"]["outcome"] == "effect"
    assert "an effect of +50.0 %" in claim_report._verdict_line(eff["verdict"])
    null = claim_report.vehicle_claim(_sums(BASE, BASE[::-1]), MANIFEST, "point-mass")
    assert null["verdict"]["outcome"] == "equivalent"
    assert claim_report._verdict_line(null["verdict"]).startswith("no effect as large as the paper's")
    assert "no effect as large" in claim_report.headline(_sums(BASE, BASE[::-1]), MANIFEST)


def test_stage_2_seeds_are_pooled_with_the_pilot():
    c = claim_report.vehicle_claim(_sums(BASE[:2], BASE[:2], extra=(BASE[2:], BASE[2:])), MANIFEST, "point-mass")
    assert c["verdict"]["seeds"] == (5, 5)
    assert claim_report.vehicle_claim(_sums(BASE[:2], BASE[:2]), MANIFEST, "point-mass")["verdict"] is None


def test_the_cost_per_harvested_joule():
    rng = np.random.default_rng(0)
    e0, e1 = 500 + rng.normal(0, 5, 5), 600 + rng.normal(0, 5, 5)
    h0, h1 = 1e-3 * (1 + 0.01 * rng.normal(size=5)), 2e-3 * (1 + 0.01 * rng.normal(size=5))
    r, lo, hi = claim_report.cost_ratio_ci((e0, e1), (h0, h1))
    assert r == pytest.approx((e1.mean() - e0.mean()) / (h1.mean() - h0.mean()))   # ≈ 100 J / 1 mJ = 1e5
    assert 0.8e5 < lo < r < hi < 1.25e5
    assert claim_report.cost_ratio_ci((e0, e1), (h1, h0)) is None                 # less harvest: no cost per joule


def test_the_bound_sentence_follows_the_headroom():
    b = 1e3 * harvest_bound(make_env()[1])["lp_j"]
    near = claim_report.bound_vs_policies(_sums([0.95 * b] * 3, [0.96 * b] * 3))
    assert near["headroom_pct"] == pytest.approx(100 / 0.95 - 100)
    assert "no reward shaping can give the paper's +25.5 %" in "\n".join(claim_report._bound_md(near))
    far = claim_report.bound_vs_policies(_sums([0.1 * b] * 3, [0.1 * b] * 3))
    assert "does not rule out" in "\n".join(claim_report._bound_md(far))


def test_the_quick_scale_says_it_stopped_at_the_pilot():
    quick = MANIFEST | {"scale": "quick"}
    assert "the quick scale stops at the pilot" in claim_report.vehicle_claim(_sums(BASE, BASE), quick, "point-mass")["design"]
    plan = {"pilot_seeds": 5, "sd_mj": 0.5, "diff_mj": 1.2, "seeds_needed": None, "max_seeds": 20, "capped": True,
            "total": 20, "extra_seeds": list(range(15)), "power_after": 0.7}
    full = MANIFEST | {"stage2": {"plans": {"point-mass": plan}}}
    d = claim_report.vehicle_claim(_sums(BASE, BASE), full, "point-mass")["design"]
    assert "more than the cap of 20" in d and "15 seeds added (power 70 %)" in d
