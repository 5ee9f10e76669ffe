"""Sensitivity (one-at-a-time and Sobol) and the length × load optimisation."""

from __future__ import annotations

import numpy as np
import pytest

from piezonav.harvest import preset
from piezonav.harvest.studies.optimise import optimise_patch
from piezonav.harvest.studies.sensitivity import PARAMETERS, one_at_a_time, scaled_spec, sobol_indices


@pytest.fixture(scope="module")
def study():
    return preset("paper")


def test_scaled_spec_identity_and_scaling(study):
    assert scaled_spec(study.base, {}) == study.base
    s = scaled_spec(study.base, {"d31": 1.1, "R_load": 2.0})
    assert s.patch.material.d31_m_per_v == pytest.approx(1.1 * study.base.patch.material.d31_m_per_v)
    assert s.load_ohm == pytest.approx(2 * study.base.load_ohm)
    with pytest.raises(ValueError, match="sensitivity parameters"):
        scaled_spec(study.base, {"colour": 1.0})


def test_oat_d31_follows_weak_coupling_square_law(study):
    rows = {r["parameter"]: r for r in one_at_a_time(study)["rows"]}
    assert set(rows) == set(PARAMETERS)
    # Weakly coupled: P ∝ d31² to first order → ≈ (0.9² − 1, 1.1² − 1) = (−19 %, +21 %), stiffening aside.
    assert -25 < rows["d31"]["low_change_pct"] < -15
    assert 15 < rows["d31"]["high_change_pct"] < 30


def test_sobol_total_indices_bound_first_order(study):
    res = sobol_indices(study, n_base=32)
    assert res["n_evaluations"] == 32 * (len(PARAMETERS) + 2)
    top = res["rows"][0]
    assert top["parameter"] in {"d31", "eps_r"}
    assert all(r["ST"] >= -0.05 for r in res["rows"])


@pytest.mark.parametrize("seed", [0, 3])      # 0 is the default, and SALib ignores a falsy seed of its own
def test_sobol_is_deterministic_confidence_intervals_included(study, seed):
    a = sobol_indices(study, n_base=16, seed=seed)
    b = sobol_indices(study, n_base=16, seed=seed)
    assert a == b
    assert a != sobol_indices(study, n_base=16, seed=seed + 1)


def test_optimum_beats_every_grid_point_and_baseline(study):
    res = optimise_patch(study, lengths_m=np.linspace(0.02, 0.06, 9), loads_ohm=np.logspace(3.5, 5.5, 21))
    assert res["optimum"]["power_w"] >= np.nanmax(res["power_w"]) * (1 - 1e-6)
    assert res["optimum"]["power_w"] >= res["baseline"]["power_w"]


def test_optimise_rejects_unknown_condition(study):
    with pytest.raises(ValueError, match="condition"):
        optimise_patch(study, condition="cruise")
