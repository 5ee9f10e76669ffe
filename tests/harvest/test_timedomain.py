"""Time-domain harvester + circuits: steady state against the frequency domain, energy balance, the
textbook rectifier optima in the weak-coupling limit, the LTC3588-like chain's thresholds, the frame."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.optimize

from piezonav.harvest import build_model, preset, solve_harmonic, speed_response
from piezonav.harvest.circuits.optima import ac_optimum, rectified_optimum, rectified_power_w
from piezonav.harvest.circuits.reduced_model import reduce_arm
from piezonav.harvest.circuits.timedomain import simulate
from piezonav.harvest.coupled.arm_solvers import tip_load_vectors
from piezonav.harvest.inputs.circuit_spec import CircuitSpec
from piezonav.harvest.inputs.excitation import harmonics
from piezonav.harvest.inputs.frame_spec import frame_preset
from piezonav.harvest.inputs.rotors import four_root_patches
from piezonav.harvest.inputs.spec import ExcitationSpec

INTERVAL = 0.01


def steady_power(red, circuit, rpm, seconds=2.5, last=1.0, spp=20):
    res = simulate(red, circuit, np.full(int(seconds / INTERVAL) + 1, rpm), INTERVAL, spp)
    return res.mean_power_w(last), res


@pytest.mark.parametrize("name", ["paper", "f450"])
def test_resistive_steady_state_equals_the_frequency_domain(name):
    model = build_model(preset(name).spec_for("P3"))
    red = reduce_arm(model)
    rpm = np.array([5200.0, 7100.0, 9000.0])
    exact = speed_response(model, rpm).power_w
    for r, p_ref in zip(rpm, exact, strict=True):
        p, res = steady_power(red, CircuitSpec(kind="ac", load_ohm=model.spec.load_ohm), r)
        assert p == pytest.approx(p_ref, rel=1e-2)             # 20 samples per period of the highest tone
        assert res.balance_error < 1e-2


def short_circuit_current(spec, rpm):
    """I₀ = ω|ΘᵀU| of the short-circuited arm at the single tone of the paper's convention."""
    sc = build_model(replace(spec, load_ohm=1e-9))
    f, force, moment = harmonics(spec.excitation, [rpm])
    u = solve_harmonic(sc, f[0], tip_load_vectors(sc, force[0], moment[0])).displacement[0]
    w = 2 * math.pi * f[0, 0]
    return w * abs(sc.theta @ u), w, sc.capacitance_f


def weakly_coupled_spec(factor=0.2):
    """The paper's P3 with d31 scaled down: k² × factor², the displacement no longer feels the circuit."""
    spec = preset("paper").spec_for("P3")
    material = replace(spec.patch.material, d31_m_per_v=spec.patch.material.d31_m_per_v * factor)
    return replace(spec, patch=replace(spec.patch, material=material))


@pytest.mark.parametrize("drop_v, kind, q", [(0.0, "dc", 3.0), (0.4, "dc", 3.0), (0.4, "sshi", 3.0), (0.0, "sshi", 1.0)])
def test_rectified_power_matches_the_analytic_curve_in_the_weak_coupling_limit(drop_v, kind, q):
    spec = weakly_coupled_spec()
    i0, w, cp = short_circuit_current(spec, 5200.0)
    red = reduce_arm(build_model(spec))
    gamma = CircuitSpec(kind="sshi", inversion_q=q).inversion_factor if kind == "sshi" else -1.0
    v_opt = rectified_optimum(i0, w, cp, drop_v, gamma)["storage_v"]
    for v in (0.5 * v_opt, v_opt, 1.4 * v_opt):
        circuit = CircuitSpec(kind=kind, storage_v=v, bridge_drop_v=drop_v, inversion_q=q)
        p, res = steady_power(red, circuit, 5200.0, spp=80 if kind == "sshi" else 40)    # SSHI: switch timing
        assert p == pytest.approx(rectified_power_w(v, i0, w, cp, drop_v, gamma), rel=1.5e-2)
        assert res.balance_error < 5e-3


@pytest.mark.parametrize("drop_v", [0.0, 0.4, 1.5])
@pytest.mark.parametrize("gamma", [-1.0, 0.0, 0.6])
def test_rectified_optimum_maximises_the_power_and_equals_its_closed_form(drop_v, gamma):
    """P(V) = (ω/π)·V·[2I₀/ω − (1 − γ)C_p(V + V_D)] is a parabola in V: a bounded 1-D search finds the same
    V* = A/(2B) and P* = ωA²/(4πB), A = 2I₀/ω − (1 − γ)C_p·V_D, B = (1 − γ)C_p (Guyomar et al. 2005, with the
    diode drop of Lefeuvre et al. 2006); at V_D = 0 parallel SSHI gains 2/(1 − γ) over the bridge."""
    i0, w, cp = 40e-6, 2 * math.pi * 87.0, 20e-9              # a patch's short-circuit current, 87 Hz, 20 nF
    opt = rectified_optimum(i0, w, cp, drop_v, gamma)
    v_open = 2 * i0 / (w * (1 - gamma) * cp)                   # no charge flows from here on
    search = scipy.optimize.minimize_scalar(lambda v: -rectified_power_w(v, i0, w, cp, drop_v, gamma),
                                            bounds=(0.0, v_open), method="bounded", options={"xatol": 1e-10})
    assert opt["storage_v"] == pytest.approx(search.x, rel=1e-6)
    a, b = 2 * i0 / w - (1 - gamma) * cp * drop_v, (1 - gamma) * cp
    assert opt["storage_v"] == pytest.approx(a / (2 * b), rel=1e-12)
    assert opt["power_w"] == pytest.approx(w * a**2 / (4 * math.pi * b), rel=1e-12)
    if drop_v == 0.0:
        bridge = rectified_optimum(i0, w, cp)
        assert opt["power_w"] / bridge["power_w"] == pytest.approx(2 / (1 - gamma), rel=1e-12)


def test_rectified_power_is_zero_where_the_patch_cannot_conduct():
    i0, w, cp = 40e-6, 2 * math.pi * 87.0, 20e-9
    v_oc = i0 / (w * cp)                                       # open-circuit amplitude
    assert rectified_power_w(v_oc, i0, w, cp) == 0.0
    # an ideal bridge (the defaults: no diode drop, γ = −1) peaks at V_oc/2 with V_oc·I₀/(2π)
    assert rectified_power_w(0.5 * v_oc, i0, w, cp) == pytest.approx(v_oc * i0 / (2 * math.pi), rel=1e-12)
    assert rectified_optimum(i0, w, cp, bridge_drop_v=1.01 * v_oc) == {"storage_v": 0.0, "power_w": 0.0}


def test_bridge_optimum_is_two_over_pi_of_the_resistive_one_and_sshi_beats_both():
    spec = weakly_coupled_spec()
    i0, w, cp = short_circuit_current(spec, 5200.0)
    red = reduce_arm(build_model(spec))
    ac = ac_optimum(i0, w, cp)
    p_ac, _ = steady_power(red, CircuitSpec(kind="ac", load_ohm=ac["load_ohm"]), 5200.0)
    assert p_ac == pytest.approx(ac["power_w"], rel=1e-2)
    dc = rectified_optimum(i0, w, cp)
    p_dc, _ = steady_power(red, CircuitSpec(kind="dc", storage_v=dc["storage_v"], bridge_drop_v=0.0), 5200.0, spp=40)
    assert p_dc / p_ac == pytest.approx(2 / math.pi, rel=1.5e-2)
    sshi = CircuitSpec(kind="sshi", bridge_drop_v=0.0)
    v = rectified_optimum(i0, w, cp, 0.0, sshi.inversion_factor)["storage_v"]
    p_sshi, _ = steady_power(red, replace(sshi, storage_v=v), 5200.0, spp=80)
    assert p_sshi / p_dc == pytest.approx(2 / (1 - sshi.inversion_factor), rel=2e-2) and p_sshi > p_ac


def test_strong_enough_coupling_lowers_the_rectified_power_below_the_constant_displacement_estimate():
    spec = preset("paper").spec_for("P3")
    i0, w, cp = short_circuit_current(spec, 5200.0)
    dc = rectified_optimum(i0, w, cp)
    p, _ = steady_power(reduce_arm(build_model(spec)), CircuitSpec(kind="dc", storage_v=dc["storage_v"], bridge_drop_v=0.0),
                        5200.0, spp=40)
    assert 0.9 * dc["power_w"] < p < 0.995 * dc["power_w"]       # electrical damping cuts the displacement


def test_ltc3588_chain_needs_the_uvlo_threshold_and_then_cycles_between_its_thresholds():
    spec = preset("paper").spec_for("P3")
    red = reduce_arm(build_model(spec))
    chain = CircuitSpec(kind="ltc3588")
    i0, w, cp = short_circuit_current(spec, 5200.0)
    assert i0 / (w * cp) < chain.uvlo_rising_v + chain.bridge_drop_v      # hover: the patch cannot reach UVLO
    res = simulate(red, chain, np.full(301, 5200.0), INTERVAL)
    assert res.energy_j["delivered"] == 0.0 and res.supercap_v[-1] == 0.0
    res = simulate(red, chain, np.full(2001, 9000.0), INTERVAL)          # max throttle: 20 s
    vin = res.storage_v[:, 0]
    assert res.energy_j["delivered"] > 0 and res.supercap_v[-1] > 0
    # between the buck's bursts the supercapacitor only leaks: V(t + Δt) ≥ V(t)·exp(−Δt/(R_leak·C))
    r_leak = chain.output_v / chain.supercap_leakage_a
    decay = np.exp(-INTERVAL / (r_leak * chain.supercap_f))
    assert np.all(res.supercap_v[1:] >= res.supercap_v[:-1] * decay * (1 - 1e-12))
    running = vin[np.argmax(vin > chain.uvlo_rising_v - 0.05):]
    assert running.max() <= chain.uvlo_rising_v + 0.05 and running.min() >= chain.uvlo_falling_v - 0.05
    e = res.energy_j                 # the circuit's own account closes: what left the patch went somewhere
    circuit_side = e["diode"] + e["clamp"] + e["buck"] + e["delivered"] + e["quiescent"] + e["shunt"] \
        + 0.5 * chain.input_capacitance_f * vin[-1] ** 2
    assert circuit_side == pytest.approx(e["extracted"], rel=1e-9)
    assert e["delivered"] == pytest.approx(0.5 * chain.supercap_f * res.supercap_v[-1] ** 2 + e["leakage"], rel=1e-9)
    assert e["buck"] == pytest.approx((1 - chain.buck_efficiency) / chain.buck_efficiency * e["delivered"], rel=1e-9)
    assert res.balance_error < 1e-2


def test_clamp_overshoot_is_a_first_order_numerical_loss_and_the_delivered_power_converges():
    red = reduce_arm(build_model(preset("paper").spec_for("P3")))
    circuit = CircuitSpec(kind="dc", storage_v=4.0)
    runs = [steady_power(red, circuit, 9000.0, seconds=1.5, last=0.5, spp=spp) for spp in (20, 40, 80, 160)]
    clamp = np.array([res.energy_j["clamp"] / res.energy_j["extracted"] for _, res in runs])
    np.testing.assert_allclose(clamp[1:] / clamp[:-1], 0.5, atol=0.12)           # first order in dt
    powers = np.array([p for p, _ in runs])
    np.testing.assert_allclose(powers, powers[-1], rtol=1e-2)     # the delivered charge barely notices


def test_frame_time_domain_gives_the_per_motor_tables_sum_with_four_motors_at_four_speeds():
    from piezonav.harvest.circuits.reduced_model import reduce_frame
    from piezonav.harvest.coupled import frame_coupled as rsp
    from piezonav.harvest.structure import frame as fr

    spec = replace(frame_preset("f450-frame"), n_elements=8, patches=four_root_patches())
    frame = fr.build_frame(spec)
    damping = rsp.default_damping(frame)
    speeds = [5200.0, 5600.0, 4800.0, 6000.0]
    table = rsp.power_table(frame, spec.patches, np.array(sorted(speeds)), damping=damping)
    red = reduce_frame(frame, spec.patches, ExcitationSpec(convention="physical"), damping)
    res = simulate(red, CircuitSpec(kind="ac"), np.tile(speeds, (351, 1)), INTERVAL, phases_rad=[0.3, 1.0, 2.0, 4.0])
    # 1.5 s holds whole periods of every beat between the motors (shaft frequencies 80 … 100 Hz, 6.67 Hz apart)
    assert res.mean_power_w(1.5) == pytest.approx(table.harvest_w(speeds).sum(), rel=1e-2)
    assert res.balance_error < 1e-2


@pytest.mark.parametrize("rpm, match", [
    (np.full((10, 2), 5200.0), "rpm must be"), (np.array([5200.0]), "rpm must be"),
    (np.array([5200.0, np.nan]), "finite"), (np.array([5200.0, -1.0]), "finite and ≥ 0"),
])
def test_bad_histories_are_refused(rpm, match):
    red = reduce_arm(build_model(preset("paper").spec_for("P3")))
    with pytest.raises(ValueError, match=match):
        simulate(red, CircuitSpec(), rpm, INTERVAL)


@pytest.mark.parametrize("field, value", [
    ("kind", "buck-boost"), ("supercap_f", -0.47), ("input_capacitance_f", 0.0), ("buck_efficiency", 1.5),
    ("uvlo_falling_v", 6.0), ("inversion_q", 0.0), ("bridge_drop_v", -0.1),
])
def test_bad_circuits_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"circuit.{field}" if field != "uvlo_falling_v" else "uvlo_rising_v"):
        CircuitSpec(**{field: value})
