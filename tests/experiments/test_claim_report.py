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


def _autonomy_sums(prefix, harvest_mj, steps, climb_steps):
    """Harvest-bonus cells whose seeds all harvest ``harvest_mj`` (the vehicle's harvest, mJ) in ``steps`` steps of
    which ``climb_steps`` climb."""
    seed = {"harvest_mj": harvest_mj, "steps": float(steps), "climb_steps": float(climb_steps),
            "climb_pct": 100 * climb_steps / steps}
    return {prefix + c: {"per_seed": [dict(seed, seed=i) for i in range(3)]}
            for c in ("harvest/energy_no_bonus", "harvest/energy_bonus")}


def test_sensor_autonomy_credits_the_harvest_to_the_climbs_on_four_arms():
    env, params = make_env("point-mass")
    dt = float(params.world.dt_s)
    rows = claim_report.sensor_autonomy(_autonomy_sums("", 0.05, 40, 10), "point-mass")
    assert [r["cell"] for r in rows] == ["energy-aware", "+ harvest bonus"]
    r = rows[0]
    # the point mass instruments one arm of four, all motors at one speed: four times its harvest
    assert r["harvest_4arm_mj"] == pytest.approx(4 * 0.05)
    assert r["mean_power_mw"] == pytest.approx(4 * 0.05 / (40 * dt))
    assert r["climb_bound_mw"] == pytest.approx(4 * 0.05 / (10 * dt))           # every millijoule while climbing
    assert r["climb_bound_mw"] >= r["mean_power_mw"]
    # more harvest than the table can give while climbing: the bound is the table's four-arm maximum
    capped = claim_report.sensor_autonomy(_autonomy_sums("", 1e3, 40, 10), "point-mass")[0]
    assert capped["climb_bound_mw"] == pytest.approx(4e3 * float(env.vehicle.max_power_w(params)))
    # the quadrotor's harvest is already its four arms'
    q = claim_report.sensor_autonomy(_autonomy_sums("quadrotor-", 0.05, 40, 10), "quadrotor")[0]
    assert q["harvest_4arm_mj"] == pytest.approx(0.05)


def test_the_sensor_autonomy_verdict_follows_the_bound():
    dt = float(make_env("point-mass")[1].world.dt_s)
    # 4 arms × E / (climbing steps × dt) = 2 mW: below the paper's 5 mW (and the table's four-arm maximum)
    below = claim_report._autonomy_md(claim_report.sensor_autonomy(_autonomy_sums("", 0.5 * dt * 10, 40, 10),
                                                                   "point-mass"))
    assert "at most 2.000 mW" in below[1] and "40.0 % of 5 mW" in below[1] and "the claim is not supported" in below[1]
    # the point mass's table tops out below 5 mW on four arms; the quadrotor's reaches it: 6 mW while climbing
    dt = float(make_env("quadrotor")[1].world.dt_s)
    above = claim_report._autonomy_md(claim_report.sensor_autonomy(_autonomy_sums("quadrotor-", 6 * dt * 10, 40, 10),
                                                                   "quadrotor"))
    assert "do not rule out the paper's load" in above[1] and "the datasheet's is out of reach" in above[1]
    # a cell that never climbs has no bound and no verdict
    assert claim_report._autonomy_md(claim_report.sensor_autonomy(_autonomy_sums("", 0.05, 40, 0), "point-mass")) == []
