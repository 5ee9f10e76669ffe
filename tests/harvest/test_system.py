"""The coupled core: the direct and modal solves are the same equations, balance energy, and the arm is a system."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from piezonav.harvest.coupled import frame_coupled as rsp
from piezonav.harvest.coupled.arm_model import build_model
from piezonav.harvest.coupled.arm_solvers import solve_harmonic, tip_load_vectors
from piezonav.harvest.coupled.system import CoupledSystem
from piezonav.harvest.inputs.excitation import harmonics
from piezonav.harvest.inputs.frame_spec import frame_preset
from piezonav.harvest.inputs.presets import preset
from piezonav.harvest.inputs.rotors import F450_SPINS, Rotor, four_root_patches
from piezonav.harvest.structure import frame as fr


@pytest.fixture(scope="module")
def arm():
    spec = preset("paper").spec_for("P3")
    model = build_model(spec)
    freqs, forces, moments = harmonics(spec.excitation, np.linspace(4000.0, 10_000.0, 7))
    return model, freqs.ravel(), tip_load_vectors(model, forces.ravel(), moments.ravel())


@pytest.fixture(scope="module")
def clamped_frame():
    fspec = replace(frame_preset("paper-frame"), patches=four_root_patches())
    frame = fr.build_frame(fspec)
    system = rsp.frame_system(frame, fspec.patches, *rsp.default_damping(frame))
    rotors = [Rotor(6000.0, 0.3 * a, F450_SPINS[a % 4]) for a in range(frame.n_arms)]
    return frame, system, rsp.rotor_tones(frame, rotors)


def _structural_residual(system, w, q, v, f):
    dyn = system.stiffness - w**2 * system.mass + 1j * w * system.damping
    return np.linalg.norm(dyn @ q - system.theta @ v - f) / np.linalg.norm(f)


def test_the_arm_is_a_one_patch_system_with_its_modal_basis(arm):
    model, _, _ = arm
    s = model.system
    assert s.n_patches == 1 and s.theta.shape == (model.mesh.n_free_dofs, 1)
    omegas, phi = s.modal
    np.testing.assert_allclose(phi.T @ s.mass @ phi, np.eye(s.n_dofs), atol=1e-9)
    np.testing.assert_allclose(phi.T @ s.stiffness @ phi, np.diag(omegas**2), rtol=1e-9, atol=1e-6 * omegas.max() ** 2)


def test_modal_and_direct_solves_agree_on_the_arm_and_satisfy_the_equations(arm):
    model, freqs, forces = arm
    s = model.system
    load = model.spec.load_ohm
    modal = s.solve_modal(freqs, forces, load)
    for i in range(0, len(freqs), 5):
        direct = s.solve_direct(freqs[i], forces[i][:, None], [load])
        np.testing.assert_allclose(modal.voltages_v[i], direct.voltages_v[0], rtol=1e-8)
        w = 2 * math.pi * freqs[i]
        assert _structural_residual(s, w, direct.q[0], direct.voltages_v[0], forces[i]) < 1e-10
        assert _structural_residual(s, w, modal.displacement[i], modal.voltages_v[i], forces[i]) < 1e-8
        # the electrical equation: jωΘᵀq + (jωC_p + 1/R) V = 0
        v = direct.voltages_v[0]
        current = 1j * w * s.theta.T @ direct.q[0] + (1j * w * s.capacitance_f + 1 / load) * v
        assert np.abs(current).max() < 1e-10 * np.abs(v / load).max()
    assert modal.energy_balance_error.max() < 1e-9
    # the arm's solver is the system's modal solve
    np.testing.assert_array_equal(solve_harmonic(model, freqs, forces).voltage_v, modal.voltages_v[:, 0])


def test_modal_solve_of_several_patches_agrees_with_the_direct_one_on_the_clamped_frame(clamped_frame):
    frame, system, tones = clamped_frame
    loads = np.array([50e3, 100e3, 150e3, 200e3])
    for tone in tones[::4]:
        f = frame.transform.T @ tone.load.reshape(-1)
        direct = system.solve_direct(tone.freq_hz, f[:, None], loads)
        modal = system.solve_modal([tone.freq_hz], f[None, :], loads)
        scale = np.abs(direct.voltages_v).max()
        assert np.abs(modal.voltages_v[0] - direct.voltages_v[0]).max() < 1e-8 * scale
        np.testing.assert_allclose(modal.load_power_w[0], direct.load_power_w[0], rtol=1e-6,
                                   atol=1e-12 * direct.load_power_w.max())
        assert direct.energy_balance_error.max() < 1e-9 and modal.energy_balance_error.max() < 1e-7


@pytest.mark.parametrize("circuit", ["separate", "parallel", "series"])
def test_every_wiring_balances_energy_and_obeys_its_circuit_law(clamped_frame, circuit):
    frame, system, tones = clamped_frame
    loads = [100e3] * 4 if circuit == "separate" else [100e3]
    same = [t for t in tones if abs(t.freq_hz - tones[2].freq_hz) < 1e-9]          # every motor's tone, one frequency
    assert len(same) == 4
    f = frame.transform.T @ sum(t.load for t in same).reshape(-1)
    sol = system.solve_direct(tones[2].freq_hz, f[:, None], loads, circuit)
    assert sol.energy_balance_error.max() < 1e-9 and sol.load_power_w.min() > 0
    v = sol.voltages_v[0]
    w = 2 * math.pi * tones[2].freq_hz
    currents = -(1j * w * system.theta.T @ sol.q[0] + 1j * w * system.capacitance_f * v)    # into the circuit
    if circuit == "parallel":                       # one voltage; the currents add into R
        np.testing.assert_allclose(v, v[0], rtol=1e-12)
        assert abs(currents.sum() - v[0] / loads[0]) < 1e-9 * abs(v[0] / loads[0])
    elif circuit == "series":                       # one current; the voltages add across R
        np.testing.assert_allclose(currents, currents[0], rtol=1e-9)
        assert abs(v.sum() - loads[0] * currents[0]) < 1e-9 * abs(v.sum())
    else:
        np.testing.assert_allclose(currents, v / np.array(loads), rtol=1e-9)


def test_the_reduction_keeps_elastic_modes_and_drops_a_free_hubs_rigid_ones():
    fspec = replace(frame_preset("f450-frame").with_hub("free"), patches=four_root_patches())
    frame = fr.build_frame(fspec)
    system = rsp.frame_system(frame, fspec.patches, *rsp.default_damping(frame))
    n = system.n_dofs
    src = np.zeros((n, 1), complex)
    with np.errstate(divide="ignore"):                                      # ζ of a rigid-body mode is infinite
        red_all = system.reduced(src, [0], [1.0], 1, np.zeros(n))
    red = system.reduced(src, [0], [1.0], 1, np.zeros(n), rigid_below_hz=fr.RIGID_BODY_HZ)
    assert red_all.n_modes == n and red.n_modes == n - 6
    assert red.omega_rad_s.min() / (2 * math.pi) >= fr.RIGID_BODY_HZ
    cut_hz = 1.5 * red.omega_rad_s.min() / (2 * math.pi)                   # the threshold is in hertz
    above = int(np.sum(red_all.omega_rad_s / (2 * math.pi) >= cut_hz))
    assert above < red.n_modes and system.reduced(src, [0], [1.0], 1, np.zeros(n), rigid_below_hz=cut_hz).n_modes == above
    np.testing.assert_allclose(red.zeta, system.alpha / (2 * red.omega_rad_s) + system.beta * red.omega_rad_s / 2)


@pytest.mark.parametrize("call, match", [
    (lambda s: s.solve_direct(100.0, np.ones((s.n_dofs, 1)), [1e5], "ring"), "circuit"),
    (lambda s: s.solve_direct(100.0, np.ones((s.n_dofs, 1)), [1e5, 1e5]), "loads_ohm"),
    (lambda s: s.solve_direct(100.0, np.ones((s.n_dofs, 1)), [-1.0]), "loads_ohm"),
    (lambda s: s.solve_modal([0.0], np.ones(s.n_dofs), 1e5), "freqs_hz"),
    (lambda s: s.solve_modal([np.nan], np.ones(s.n_dofs), 1e5), "freqs_hz"),
])
def test_bad_solves_name_the_field(arm, call, match):
    with pytest.raises(ValueError, match=match):
        call(arm[0].system)


def test_a_system_without_patches_has_no_direct_solve_and_a_modal_one_without_voltage(arm):
    model = arm[0]
    bare = CoupledSystem(model.stiffness, model.mass, model.alpha, model.beta, np.zeros((model.mesh.n_free_dofs, 0)),
                         np.zeros(0))
    with pytest.raises(ValueError, match="at least one patch"):
        bare.solve_direct(100.0, np.ones((bare.n_dofs, 1)), [])
    sol = bare.solve_modal([100.0], np.ones(bare.n_dofs), [])
    assert sol.voltages_v.shape == (1, 0) and sol.energy_balance_error.max() < 1e-9
