"""Optimal load resistance: matched-capacitor limit and optimality against a fine grid."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from piezonav.harvest.coupled.arm_model import build_model
from piezonav.harvest.coupled.arm_solvers import power_vs_load, tip_force_vector
from piezonav.harvest.coupled.optimal_load import optimal_load_ohm
from piezonav.harvest.inputs import presets
from piezonav.harvest.inputs.excitation import harmonics
from piezonav.harvest.inputs.materials import PZT_5A
from piezonav.harvest.inputs.spec import ExcitationSpec, PatchSpec

WEAK_PZT = replace(PZT_5A, name="weak PZT", d31_m_per_v=PZT_5A.d31_m_per_v / 100)


def _total_power(spec, rpm, loads):
    """Power summed over the harmonics of ``rpm`` for each load, computed independently of optimise."""
    model = build_model(spec)
    freqs, forces, moments = harmonics(spec.excitation, [rpm])
    load = forces[0][:, None] * tip_force_vector(model)
    load[:, model.mesh.free_dof(len(model.mesh.nodes_m) - 1, rotation=True)] = moments[0]
    return power_vs_load(model, freqs[0], load, loads).sum(axis=0)


@pytest.mark.parametrize("rpm", [5200.0, 9000.0])
def test_optimal_load_weak_coupling_is_matched_capacitor(paper_study, rpm):
    """Weak coupling: the patch is a current source across C_p, so R_opt → 1/(ωC_p)."""
    assert WEAK_PZT.k31 < 0.01
    spec = paper_study.base.with_patch(PatchSpec(name="weak", start_m=0.0, material=WEAK_PZT))
    result = optimal_load_ohm(spec, rpm)
    cp = build_model(spec).capacitance_f
    f_exc = rpm * spec.excitation.n_blades / 60
    assert result["matched_capacitor_ohm"] == pytest.approx(1 / (2 * np.pi * f_exc * cp), rel=1e-12)
    assert result["optimal_load_ohm"] == pytest.approx(result["matched_capacitor_ohm"], rel=0.03)


def test_optimal_load_strong_coupling_departs_from_matched_capacitor(paper_study):
    """With real PZT-5A the patch loads the arm and the optimum moves off 1/(ωC_p) (but not far)."""
    result = optimal_load_ohm(paper_study.base, 9000.0)
    ratio = result["optimal_load_ohm"] / result["matched_capacitor_ohm"]
    assert 0.8 < ratio < 1.0


@pytest.mark.parametrize("convention", ["paper", "physical"])
@pytest.mark.parametrize("rpm", [5200.0, 7100.0, 9000.0])
def test_power_at_optimum_beats_fine_load_grid(paper_study, convention, rpm):
    spec = replace(paper_study.base, excitation=ExcitationSpec(convention=convention))
    result = optimal_load_ohm(spec, rpm)
    loads = np.logspace(2, 8, 3001)
    grid = _total_power(spec, rpm, loads)
    assert result["power_w"] >= grid.max() * (1 - 1e-9)
    assert result["power_w"] == pytest.approx(_total_power(spec, rpm, np.array([result["optimal_load_ohm"]]))[0], rel=1e-12)
    # The optimum is interior and the power falls off on both sides.
    r_opt = result["optimal_load_ohm"]
    assert 1e2 < r_opt < 1e8
    p_side = _total_power(spec, rpm, np.array([r_opt / 1.05, r_opt * 1.05]))
    assert np.all(p_side < result["power_w"])


def test_f450_preset_optimum(paper_study):
    study = presets.preset("f450")
    result = optimal_load_ohm(study.base, study.conditions["hover"])
    grid = _total_power(study.base, study.conditions["hover"], np.logspace(2, 8, 1201))
    assert result["power_w"] >= grid.max() * (1 - 1e-9)
