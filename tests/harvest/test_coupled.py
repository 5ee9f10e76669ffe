"""Coupled electromechanical model: closed form, circuit limits, energy balance, symmetry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from piezonav.harvest.coupled.arm_model import build_model
from piezonav.harvest.coupled.arm_response import speed_response
from piezonav.harvest.coupled.arm_solvers import (
    base_force_vector,
    open_circuit_frequencies_hz,
    power_vs_load,
    solve_harmonic,
    tip_force_vector,
)
from piezonav.harvest.coupled.piezo import capacitance_f, coupling_vector
from piezonav.harvest.inputs import presets
from piezonav.harvest.inputs.spec import ArmSpec, HarvesterSpec, PatchSpec
from piezonav.harvest.structure.closed_form import erturk_inman_voltage_frf
from piezonav.harvest.structure.section import section_properties

STATIC_HZ = 1e-4


def _spec(surface="upper", start_m=0.0, load_ohm=100e3, n_elements=40, **patch_kwargs) -> HarvesterSpec:
    patch = PatchSpec(name="p", start_m=start_m, surface=surface, **patch_kwargs)
    return HarvesterSpec(patch=patch, load_ohm=load_ohm, n_elements=n_elements)


def _full_coverage(arm: ArmSpec) -> PatchSpec:
    return PatchSpec(name="full", start_m=0.0, length_m=arm.length_m, width_m=arm.width_m, surface="upper")


# --------------------------------------------------------------------------- Erturk & Inman


def test_composite_section_matches_hand_calculation():
    """Neutral axis, EI and ρA of an arm + upper layer by the transformed-section method."""
    arm = ArmSpec()
    patch = _full_coverage(arm)
    es, ep = arm.material.youngs_modulus_pa, patch.material.youngs_modulus_pa
    h, t, b = arm.thickness_m, patch.thickness_m, arm.width_m
    a_s, a_p = b * h, patch.width_m * t
    y_bar = ep * a_p * (h / 2 + t / 2) / (es * a_s + ep * a_p)
    ei = es * (b * h**3 / 12 + a_s * y_bar**2) + ep * (patch.width_m * t**3 / 12 + a_p * (h / 2 + t / 2 - y_bar) ** 2)
    sec = section_properties(arm, patch)
    assert sec.neutral_axis_m == pytest.approx(y_bar, rel=1e-12)
    assert sec.flexural_rigidity_n_m2 == pytest.approx(ei, rel=1e-12)
    assert sec.mass_per_length_kg_m == pytest.approx(
        arm.material.density_kg_m3 * a_s + patch.material.density_kg_m3 * a_p, rel=1e-12
    )
    ((y_c, sign),) = sec.piezo_offsets_m
    assert y_c == pytest.approx(h / 2 + t / 2 - y_bar, rel=1e-12) and sign == 1.0
    assert section_properties(arm).neutral_axis_m == 0.0 and section_properties(arm).piezo_offsets_m == ()
    assert section_properties(arm).flexural_rigidity_n_m2 == pytest.approx(arm.flexural_rigidity_n_m2, rel=1e-12)


def _erturk_case(load_ohm: float, n_cf_modes: int = 8, base_accel_m_s2: float = 9.80665):
    """FE and closed-form voltage FRFs of a clamp-to-tip patch at 1 g base acceleration (both are linear in it)."""
    arm = ArmSpec()
    patch = _full_coverage(arm)
    model = build_model(HarvesterSpec(arm=arm, patch=patch, load_ohm=load_ohm, n_elements=80))
    sec = section_properties(arm, patch)
    ((y_c, _),) = sec.piezo_offsets_m
    coupling = patch.material.e31_c_m2 * patch.width_m * y_c
    # The FE coupling vector of a clamp-to-tip patch is ϑ on the tip rotation only.
    theta = coupling_vector(model.mesh, patch)
    assert theta[-1] == pytest.approx(coupling, rel=1e-12)
    assert np.count_nonzero(theta) == 1
    f1 = model.freqs_hz[0]
    freqs = np.linspace(0.8 * f1, 1.2 * f1, 161)
    fe_v = solve_harmonic(model, freqs, base_force_vector(model, base_accel_m_s2)).voltage_v
    cf_v = erturk_inman_voltage_frf(
        freqs,
        flexural_rigidity_n_m2=sec.flexural_rigidity_n_m2,
        mass_per_length_kg_m=sec.mass_per_length_kg_m,
        length_m=arm.length_m,
        coupling_n_per_v=coupling,
        capacitance_f=capacitance_f(patch),
        load_ohm=load_ohm,
        zetas=model.zetas[:n_cf_modes],
        base_accel_m_s2=base_accel_m_s2,
    )
    return fe_v, cf_v


@pytest.mark.parametrize("load_ohm", [1e3, 100e3, 10e6])
def test_voltage_frf_matches_erturk_inman_closed_form(load_ohm):
    fe_v, cf_v = _erturk_case(load_ohm)
    assert np.max(np.abs(np.abs(fe_v) / np.abs(cf_v) - 1)) < 0.01
    # Phase too: the complex amplitudes agree within 1 %.
    assert np.max(np.abs(fe_v - cf_v) / np.abs(cf_v)) < 0.01
    # The resonance is in the band and is the same one.
    assert 0 < np.argmax(np.abs(fe_v)) < len(fe_v) - 1
    assert abs(np.argmax(np.abs(fe_v)) - np.argmax(np.abs(cf_v))) <= 1


def test_erturk_inman_residual_is_modal_truncation():
    """The remaining FE/closed-form gap shrinks as the closed form keeps more modes."""
    gaps = []
    for n in (2, 4, 8):
        fe_v, cf_v = _erturk_case(10e6, n_cf_modes=n)
        gaps.append(np.max(np.abs(fe_v - cf_v) / np.abs(cf_v)))
    assert gaps[0] > gaps[1] > gaps[2]


@pytest.mark.parametrize("load_ohm", [1e3, 100e3, 10e6])
@pytest.mark.parametrize("n_modes", [1, 3, 6])
def test_erturk_inman_equals_fe_with_the_same_retained_modes(load_ohm, n_modes):
    """Truncating the FE modal sum where the closed form is truncated leaves only discretisation error."""
    arm = ArmSpec()
    patch = _full_coverage(arm)
    model = build_model(HarvesterSpec(arm=arm, patch=patch, load_ohm=load_ohm, n_elements=80))
    sec = section_properties(arm, patch)
    ((y_c, _),) = sec.piezo_offsets_m
    freqs = np.linspace(0.5, 2.0, 61) * model.freqs_hz[0]
    w = 2 * np.pi * freqs[:, None]
    phi, wr, zeta = model.modes[:, :n_modes], model.omegas_rad_s[:n_modes], model.zetas[:n_modes]
    d = wr**2 - w**2 + 2j * zeta * wr * w
    f_r, th_r = base_force_vector(model, 1.0) @ phi, model.theta @ phi
    fe_v = (
        -1j
        * w[:, 0]
        * np.sum(th_r * f_r / d, axis=1)
        / (1 / load_ohm + 1j * w[:, 0] * model.capacitance_f + 1j * w[:, 0] * np.sum(th_r**2 / d, axis=1))
    )
    cf_v = erturk_inman_voltage_frf(
        freqs,
        flexural_rigidity_n_m2=sec.flexural_rigidity_n_m2,
        mass_per_length_kg_m=sec.mass_per_length_kg_m,
        length_m=arm.length_m,
        coupling_n_per_v=patch.material.e31_c_m2 * patch.width_m * y_c,
        capacitance_f=model.capacitance_f,
        load_ohm=load_ohm,
        zetas=zeta,
    )
    np.testing.assert_allclose(fe_v, cf_v, rtol=1e-5)


@pytest.mark.parametrize("surface", ["upper", "lower", "both"])
@pytest.mark.parametrize("start_m", [0.0, 0.03, 0.195])
def test_static_open_circuit_voltage_of_a_partial_patch(surface, start_m):
    """Tip force F, patch on [a, b], open circuit, ω → 0, by hand:

    Θᵀ K⁻¹ F = ϑ ∫ₐᵇ F(L − x)/EI_c dx = ϑF[(L − a)² − (L − b)²]/(2EI_c)  (Θ = slope difference),
    Θᵀ K⁻¹ Θ = ϑ² L_p / EI_c  (equal and opposite end moments bend the patch uniformly),
    V_oc = −Θᵀ K⁻¹ F / (C_p + Θᵀ K⁻¹ Θ)  (Sherman-Morrison on K + ΘΘᵀ/C_p).
    """
    patch = PatchSpec(name="p", start_m=start_m, surface=surface)
    spec = HarvesterSpec(patch=patch, load_ohm=math.inf, n_elements=10)
    model = build_model(spec)
    force = 0.7
    v = solve_harmonic(model, [STATIC_HZ], tip_force_vector(model, force)).voltage_v[0]
    sec = section_properties(spec.arm, patch)
    ei = sec.flexural_rigidity_n_m2
    coupling = sum(patch.material.e31_c_m2 * patch.width_m * y * sign for y, sign in sec.piezo_offsets_m)
    length, a, b = spec.arm.length_m, patch.start_m, patch.end_m
    v_oc = -(coupling * force * ((length - a) ** 2 - (length - b) ** 2) / (2 * ei)) / (
        capacitance_f(patch) + coupling**2 * patch.length_m / ei
    )
    assert v.real == pytest.approx(v_oc, rel=1e-6)
    assert abs(v.imag) < 1e-5 * abs(v_oc)


# --------------------------------------------------------------------------- circuit limits


def test_static_limit_with_patch_short_and_open_circuit():
    """ω → 0: finite R shorts the patch (U = K⁻¹F); R = ∞ keeps its charge (U = (K + ΘΘᵀ/C_p)⁻¹F)."""
    spec = _spec(start_m=0.02, n_elements=20)
    for load, open_circuit in ((100e3, False), (math.inf, True)):
        model = build_model(spec.with_load(load))
        f = tip_force_vector(model, 0.8)
        res = solve_harmonic(model, [STATIC_HZ], f)
        k = model.stiffness
        if open_circuit:
            k = k + np.outer(model.theta, model.theta) / model.capacitance_f
        u_static = np.linalg.solve(k, f)
        np.testing.assert_allclose(res.displacement[0].real, u_static, rtol=1e-5, atol=1e-9 * np.abs(u_static).max())
        if open_circuit:  # no charge flows: V = −ΘᵀU / C_p
            assert res.voltage_v[0].real == pytest.approx(-model.theta @ u_static / model.capacitance_f, rel=1e-6)
        else:
            assert abs(res.voltage_v[0]) < 1e-4 * abs(model.theta @ u_static / model.capacitance_f)
    # Short-circuit static tip deflection by the unit-load method, piecewise over bare/patched/bare:
    # δ = F·Σ [(L − x₀)³ − (L − x₁)³] / (3·EI_segment), exact at the nodes of Hermite elements.
    model = build_model(spec)
    length, a, b = spec.arm.length_m, spec.patch.start_m, spec.patch.end_m
    ei_bare = section_properties(spec.arm).flexural_rigidity_n_m2
    ei_patch = section_properties(spec.arm, spec.patch).flexural_rigidity_n_m2
    segments = ((0.0, a, ei_bare), (a, b, ei_patch), (b, length, ei_bare))
    delta = 0.8 * sum(((length - x0) ** 3 - (length - x1) ** 3) / (3 * ei) for x0, x1, ei in segments)
    tip = solve_harmonic(model, [STATIC_HZ], tip_force_vector(model, 0.8)).displacement[0, model.tip_dof]
    assert tip.real == pytest.approx(delta, rel=1e-6)
    assert delta < 0.8 * length**3 / (3 * ei_bare)  # the patch stiffens the arm


def test_short_circuit_limit_voltage_and_power_vanish():
    model_ref = build_model(_spec(load_ohm=1.0))
    freqs = np.array([50.0, model_ref.freqs_hz[0], 173.3, 300.0])
    loads = np.array([1e-6, 1e-4, 1e-2])
    volts, powers, currents = [], [], []
    for r in loads:
        model = build_model(_spec(load_ohm=r))
        res = solve_harmonic(model, freqs, tip_force_vector(model))
        volts.append(np.abs(res.voltage_v))
        powers.append(res.power_w)
        currents.append(res.current_a)
    volts, powers = np.array(volts), np.array(powers)
    # V ∝ R and P ∝ R as R → 0.
    np.testing.assert_allclose(volts[1:] / volts[:-1], 100, rtol=1e-3)
    np.testing.assert_allclose(powers[1:] / powers[:-1], 100, rtol=2e-3)
    matched = build_model(_spec(load_ohm=30e3))
    p_matched = solve_harmonic(matched, freqs, tip_force_vector(matched)).power_w
    assert np.all(volts[0] < 1e-6) and np.all(powers[0] < 1e-9 * p_matched)
    # The current tends to the short-circuit current −jω·ΘᵀU_sc with U_sc the uncoupled response.
    model = build_model(_spec(load_ohm=1e-6))
    w = 2 * np.pi * freqs
    u_sc = np.array(
        [np.linalg.solve(model.stiffness - wi**2 * model.mass + 1j * wi * model.damping, tip_force_vector(model)) for wi in w]
    )
    np.testing.assert_allclose(currents[0], -1j * w * (u_sc @ model.theta), rtol=1e-6)


def test_open_circuit_limit():
    freqs = np.linspace(20.0, 400.0, 77)
    oc = build_model(_spec(load_ohm=math.inf))
    res_oc = solve_harmonic(oc, freqs, tip_force_vector(oc))
    assert np.all(res_oc.power_w == 0.0)
    assert np.all(np.abs(res_oc.voltage_v) > 0)
    big = build_model(_spec(load_ohm=1e12))
    res_big = solve_harmonic(big, freqs, tip_force_vector(big))
    np.testing.assert_allclose(res_big.voltage_v, res_oc.voltage_v, rtol=1e-4)
    matched = build_model(_spec(load_ohm=30e3))
    res_matched = solve_harmonic(matched, freqs, tip_force_vector(matched))
    assert np.all(res_big.power_w < 1e-4 * res_matched.power_w)
    # Voltage grows monotonically with R at every frequency, towards V_oc.
    prev = np.zeros(len(freqs))
    for r in (1e2, 1e4, 1e6, 1e8, 1e10):
        model = build_model(_spec(load_ohm=r))
        v = np.abs(solve_harmonic(model, freqs, tip_force_vector(model)).voltage_v)
        assert np.all(v > prev) and np.all(v <= np.abs(res_oc.voltage_v) * (1 + 1e-9))
        prev = v


@pytest.mark.parametrize("surface", ["upper", "lower", "both"])
def test_open_circuit_resonance_above_short_circuit(surface):
    model = build_model(_spec(surface=surface, start_m=0.005))
    sc = model.freqs_hz[:4]
    oc = open_circuit_frequencies_hz(model, 4)
    assert np.all(oc > sc)
    # A rank-one stiffening interlaces: f_sc,r < f_oc,r ≤ f_sc,r+1.
    assert np.all(oc[:-1] <= sc[1:])
    # The open-circuit FRF (R = ∞) peaks at the open-circuit frequency, not the short-circuit one.
    oc_model = build_model(model.spec.with_load(math.inf))
    freqs = np.linspace(0.97 * sc[0], 1.03 * oc[0], 4001)
    tip = np.abs(solve_harmonic(oc_model, freqs, tip_force_vector(oc_model)).displacement[:, oc_model.tip_dof])
    f_peak = freqs[np.argmax(tip)]
    assert abs(f_peak - oc[0]) < abs(f_peak - sc[0])
    assert f_peak == pytest.approx(oc[0], rel=2e-3)


# --------------------------------------------------------------------------- energy balance


@pytest.mark.parametrize("surface", ["upper", "lower", "both"])
@pytest.mark.parametrize("load_ohm", [1e3, 100e3, 10e6, math.inf])
def test_energy_balance_over_sweep(surface, load_ohm):
    model = build_model(_spec(surface=surface, start_m=0.03, load_ohm=load_ohm, n_elements=30))
    freqs = np.linspace(5.0, 2000.0, 1500)
    for force in (tip_force_vector(model, 1.3), base_force_vector(model, 9.81)):
        res = solve_harmonic(model, freqs, force)
        assert np.all(res.input_power_w > 0)
        assert np.max(res.energy_balance_error) < 1e-9
        if np.isfinite(load_ohm):
            assert np.all(res.power_w > 0)


def test_energy_balance_error_detects_an_imbalance():
    model = build_model(_spec())
    res = solve_harmonic(model, [60.0, 200.0], tip_force_vector(model))
    # A result whose damping loss is understated by 1 % must show a 1 %-level residual.
    from dataclasses import replace

    broken = replace(res, damping_power_w=0.99 * res.damping_power_w)
    assert np.all(broken.energy_balance_error > 1e-3)


@pytest.mark.parametrize("preset_name", ["paper", "f450"])
def test_energy_balance_multiharmonic_speed_response(preset_name):
    study = presets.preset(preset_name)
    rpm = np.linspace(3000.0, 11000.0, 81)
    for patch in (study.base.patch, PatchSpec(name="b", start_m=0.0, surface="both"), None):
        model = build_model(study.base.with_patch(patch))
        resp = speed_response(model, rpm)
        n_harm = 1 if preset_name == "paper" else 1 + len(study.base.excitation.blade_pass_coefficients)
        assert resp.harmonic_freqs_hz.shape == (len(rpm), n_harm)
        assert np.max(resp.energy_balance_error) < 1e-9
        if patch is not None:
            # Harmonics are orthogonal over a period: time-averaged powers add.
            per = resp.harmonic.power_w.reshape(len(rpm), n_harm)
            np.testing.assert_allclose(resp.power_w, per.sum(axis=1), rtol=1e-12)


# --------------------------------------------------------------------------- symmetry, bimorph


def test_upper_and_lower_patch_are_mirror_images():
    freqs = np.linspace(10.0, 800.0, 400)
    results = {}
    for surface in ("upper", "lower"):
        model = build_model(_spec(surface=surface, start_m=0.06))
        results[surface] = (model, solve_harmonic(model, freqs, tip_force_vector(model)))
    (mu, ru), (ml, rl) = results["upper"], results["lower"]
    np.testing.assert_allclose(mu.freqs_hz, ml.freqs_hz, rtol=1e-12)
    np.testing.assert_allclose(rl.power_w, ru.power_w, rtol=1e-9)
    np.testing.assert_allclose(rl.displacement, ru.displacement, rtol=1e-9, atol=1e-15)
    # Mirrored neutral axis and poling (each layer poled along its surface's outward normal): the same coupling
    # (the curvature strains the lower layer the other way, its poling is reversed) and so the same voltage.
    np.testing.assert_allclose(ml.theta, mu.theta, rtol=1e-12)
    np.testing.assert_allclose(rl.voltage_v, ru.voltage_v, rtol=1e-9)
    assert section_properties(mu.spec.arm, mu.spec.patch).neutral_axis_m == pytest.approx(
        -section_properties(ml.spec.arm, ml.spec.patch).neutral_axis_m, rel=1e-12
    )


def test_bimorph_capacitance_coupling_and_power():
    uni, bi = build_model(_spec("upper", start_m=0.0)), build_model(_spec("both", start_m=0.0))
    patch = bi.spec.patch
    assert bi.capacitance_f == pytest.approx(2 * uni.capacitance_f, rel=1e-14)
    # Symmetric section: neutral axis on the mid-plane; parallel wiring adds both layers' coupling,
    # ϑ = 2·e31·b_p·(h/2 + t_p/2).
    sec = section_properties(bi.spec.arm, patch)
    assert sec.neutral_axis_m == pytest.approx(0.0, abs=1e-15)
    h, t = bi.spec.arm.thickness_m, patch.thickness_m
    expected = 2 * patch.material.e31_c_m2 * patch.width_m * (h / 2 + t / 2)
    end_node = int(np.flatnonzero(bi.mesh.patch_elements)[-1]) + 1
    assert bi.theta[bi.mesh.free_dof(end_node, rotation=True)] == pytest.approx(expected, rel=1e-12)
    # Stronger coupling: a larger open-circuit frequency shift than the unimorph's.
    shift = [(open_circuit_frequencies_hz(m, 1)[0] / m.freqs_hz[0]) ** 2 - 1 for m in (uni, bi)]
    assert shift[1] > shift[0] > 0
    # Each at its own best load, the bimorph harvests more than the unimorph.
    loads = np.logspace(2, 7, 301)
    for f_exc in (173.3, 300.0):
        p_uni = power_vs_load(uni, [f_exc], tip_force_vector(uni), loads)[0]
        p_bi = power_vs_load(bi, [f_exc], tip_force_vector(bi), loads)[0]
        assert p_bi.max() > p_uni.max()
        # Twice the capacitance: the bimorph's best load is about half the unimorph's.
        assert loads[np.argmax(p_bi)] / loads[np.argmax(p_uni)] == pytest.approx(0.5, rel=0.15)


def test_power_vs_load_agrees_with_harmonic_solve():
    base = build_model(_spec(start_m=0.01))
    freqs = np.array([40.0, 64.0, 173.3, 300.0])
    loads = np.array([1e3, 3.3e4, 1e6])
    grid = power_vs_load(base, freqs, tip_force_vector(base), loads)
    for j, r in enumerate(loads):
        model = build_model(base.spec.with_load(r))
        np.testing.assert_allclose(grid[:, j], solve_harmonic(model, freqs, tip_force_vector(model)).power_w, rtol=1e-10)


def test_bare_arm_has_no_electrical_output():
    model = build_model(HarvesterSpec(n_elements=20))
    assert not model.has_patch and np.all(model.theta == 0) and math.isnan(model.capacitance_f)
    res = solve_harmonic(model, np.linspace(10, 400, 50), tip_force_vector(model))
    assert np.all(res.voltage_v == 0) and np.all(res.power_w == 0)
    assert np.max(res.energy_balance_error) < 1e-9
