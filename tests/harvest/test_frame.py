"""The X-frame FE against closed forms, the 1-D arm model, statics, convergence, reciprocity, symmetry."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from piezonav.harvest.inputs.frame_spec import FramePatch, FrameSpec, frame_preset
from piezonav.harvest.inputs.spec import ArmSpec
from piezonav.harvest.structure import frame as fr
from piezonav.harvest.structure.arm_mesh import assemble, build_mesh
from piezonav.harvest.structure.beam_elements import timoshenko_element
from piezonav.harvest.structure.closed_form import cantilever_frequencies_hz
from piezonav.harvest.structure.section import BeamSection, rectangle_torsion_constant

ARM = ArmSpec()


def _one_d_hz(arm: ArmSpec, n_elements: int, n_modes: int) -> np.ndarray:
    k, m = assemble(build_mesh(arm, None, n_elements))
    return np.sqrt(scipy.linalg.eigh(k, m, eigvals_only=True)[:n_modes]) / (2 * math.pi)


def test_clamped_frame_without_masses_has_each_arms_cantilever_modes():
    clusters = fr.frame_clusters(fr.build_frame(frame_preset("paper-frame")), 16)
    assert [c.multiplicity for c in clusters] == [4, 4, 4, 4]             # four identical arms, each mode ×4
    out = [c.freq_hz for c in clusters if c.family == "out-of-plane bending"]
    one_d = _one_d_hz(ARM, 10, 2)
    np.testing.assert_allclose(out, one_d, rtol=1e-4)                     # < 0.01 %
    closed = cantilever_frequencies_hz(ARM.flexural_rigidity_n_m2, ARM.mass_per_length_kg_m, ARM.length_m, 1)
    assert abs(out[0] / closed[0] - 1) < 1e-4
    # in plane the section is b/h stiffer-per-mass: frequencies scale by b/h exactly
    inplane = [c.freq_hz for c in clusters if c.family == "in-plane bending"]
    assert inplane[0] == pytest.approx(one_d[0] * ARM.width_m / ARM.thickness_m, rel=1e-4)
    assert {c.arm_pattern for c in clusters} == {"each arm independently"}   # uncoupled arms


def test_free_free_beam_matches_the_closed_form_in_both_planes():
    n, length = 40, 0.3
    nodes = np.c_[np.linspace(0, length, n + 1), np.zeros(n + 1), np.zeros(n + 1)]
    sec = BeamSection.of_arm(replace(ARM, length_m=length), 0.35)
    members = [(i, i + 1, 0, 0) for i in range(n)]
    frame = fr.assemble_frame(nodes, members, [sec], {}, np.eye(6 * (n + 1)), [tuple(range(n + 1))], True)
    f = np.sqrt(np.clip(scipy.linalg.eigh(frame.stiffness, frame.mass, eigvals_only=True)[:16], 0, None)) / (2 * math.pi)
    assert np.all(f[:6] < 1e-3 * f[6])                                    # six rigid-body modes
    beta_l = np.array([4.730041, 7.853205])

    def closed(ei):
        return beta_l**2 / (2 * math.pi * length**2) * math.sqrt(ei / sec.rho_a_kg_m)

    expected = np.r_[closed(sec.ei_out_n_m2), closed(sec.ei_in_n_m2)]
    elastic = f[6:]
    for e in expected:      # every bending closed form among the elastic modes (torsion and axial ones too)
        assert np.min(np.abs(elastic / e - 1)) < 1e-5, e


@pytest.mark.parametrize("angle", [45.0, 200.0])
def test_static_tip_deflections_in_both_planes_and_along_the_arm(angle):
    spec = FrameSpec(arm_angles_deg=(angle,), hub_radius_m=0.03, n_elements=7)
    frame = fr.build_frame(spec)
    tip = frame.arm_nodes[0][-1]
    ex = np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle)), 0.0])
    ey = np.cross([0.0, 0.0, 1.0], ex)
    sec, length = frame.sections[0], ARM.length_m
    for direction, compliance in ((np.array([0.0, 0.0, 1.0]), length**3 / (3 * sec.ei_out_n_m2)),
                                  (ey, length**3 / (3 * sec.ei_in_n_m2)), (ex, length / sec.ea_n)):
        u = fr.static_deflection(frame, tip, 2.0 * direction)[tip, :3]
        assert u @ direction == pytest.approx(2.0 * compliance, rel=1e-9)   # Hermite elements: exact
        assert np.linalg.norm(u - (u @ direction) * direction) < 1e-9 * np.linalg.norm(u)


def test_maxwell_betti_reciprocity_between_arbitrary_points_and_directions():
    frame = fr.build_frame(FrameSpec(arm_angles_deg=(30.0, 150.0, 270.0), n_elements=6))
    rng = np.random.default_rng(1)
    i, j = frame.arm_nodes[0][3], frame.arm_nodes[0][-1]
    a, b = rng.normal(size=3), rng.normal(size=3)
    u_i = fr.static_deflection(frame, j, b)[i, :3] @ a
    u_j = fr.static_deflection(frame, i, a)[j, :3] @ b
    assert u_i == pytest.approx(u_j, rel=1e-10) and abs(u_i) > 0
    np.testing.assert_array_equal(frame.stiffness, frame.stiffness.T)
    np.testing.assert_array_equal(frame.mass, frame.mass.T)


def test_frequencies_converge_from_above_with_mesh_refinement():
    f = np.array([fr.natural_frequencies_hz(fr.build_frame(FrameSpec(hub="free", n_elements=n)), 10)[6:10]
                  for n in (2, 4, 8, 16)])
    assert np.all(np.diff(f, axis=0) <= 1e-9 * f[1:])                    # consistent mass: upper bounds
    d = np.abs(np.diff(f, axis=0))
    assert np.all(d[2] < d[1] / 8)                                         # ≈ h⁴ convergence


def test_free_hub_has_six_rigid_body_modes_and_symmetric_arm_patterns():
    frame = fr.build_frame(frame_preset("f450-frame"))
    f = fr.natural_frequencies_hz(frame, 14)
    assert np.all(f[:6] < fr.RIGID_BODY_HZ) and f[6] > 10
    clusters = fr.frame_clusters(frame, 14)
    rigid, elastic = clusters[0], clusters[1:]
    assert rigid.family == "rigid body" and rigid.modes == (1, 6)
    # the alternating out-of-plane mode leaves the hub still, so it equals the clamped frame's first mode
    clamped = fr.frame_clusters(fr.build_frame(frame_preset("f450-frame").with_hub("clamped")), 1)[0]
    assert elastic[0].arm_pattern == "alternating" and elastic[0].freq_hz == pytest.approx(clamped.freq_hz, rel=1e-6)
    # a collective mode moves the hub: higher; the antisymmetric (pitch/roll-like) motions are degenerate pairs
    assert elastic[1].arm_pattern == "collective" and elastic[1].freq_hz > elastic[0].freq_hz
    anti = [c for c in elastic if c.arm_pattern == "antisymmetric"]
    assert len(anti) >= 2 and {c.multiplicity for c in anti} == {2}
    for c in elastic:      # each cluster is invariant under the frame's 90° symmetry: equal energy in every arm
        assert sum(c.energy_share.values()) == pytest.approx(1.0)
        np.testing.assert_allclose(c.arm_energy_share, 0.25, atol=1e-6)   # to the f450 eigenpairs' round-off (~1e-7)


def test_motor_mass_lowers_the_frequencies():
    base = FrameSpec(n_elements=8)
    f0 = fr.natural_frequencies_hz(fr.build_frame(base), 1)[0]
    f1 = fr.natural_frequencies_hz(fr.build_frame(replace(base, motor_mass_kg=0.05)), 1)[0]
    assert f1 < f0
    # Rayleigh estimate with the cantilever's effective tip mass 33/140·ρAL
    k = 3 * ARM.flexural_rigidity_n_m2 / ARM.length_m**3
    rayleigh = math.sqrt(k / (0.05 + 33 / 140 * ARM.mass_per_length_kg_m * ARM.length_m)) / (2 * math.pi)
    assert f1 == pytest.approx(rayleigh, rel=0.01)


STUBBY = ArmSpec(length_m=0.06, width_m=0.016, thickness_m=0.012)     # L/h = 5: shear matters


def _timoshenko_cantilever_hz(sec: BeamSection, length: float, ei: float, rho_i: float, n: int) -> np.ndarray:
    """Exact clamped-free Timoshenko frequencies from the transfer matrix of the state (w, w′, ψ, ψ′):
    κGA(w″ − ψ′) + ρAω²w = 0, EIψ″ + κGA(w′ − ψ) + ρIω²ψ = 0; clamped w = ψ = 0, free ψ′ = w′ − ψ = 0."""
    kga, rho_a = sec.kga_n, sec.rho_a_kg_m

    def det(w):
        a = np.array([[0, 1, 0, 0], [-rho_a * w**2 / kga, 0, 0, 1], [0, 0, 0, 1],
                      [0, -kga / ei, (kga - rho_i * w**2) / ei, 0]])
        y = scipy.linalg.expm(a * length)[:, [1, 3]]
        return np.linalg.det(np.array([y[3], y[1] - y[2]]))

    grid = np.linspace(1.0, 2 * math.pi * 1.5 * cantilever_frequencies_hz(ei, rho_a, length, n)[-1], 4000)
    d = np.array([det(w) for w in grid])
    roots = [scipy.optimize.brentq(det, grid[i], grid[i + 1]) for i in np.nonzero(np.diff(np.sign(d)))[0]]
    return np.array(roots[:n]) / (2 * math.pi)


def test_timoshenko_frame_converges_to_the_exact_timoshenko_cantilever_in_both_planes():
    clusters = fr.frame_clusters(fr.build_frame(FrameSpec(arm=STUBBY, arm_angles_deg=(0.0,), beam="timoshenko",
                                                          n_elements=40)), 8)
    sec = BeamSection.of_arm(STUBBY, 0.35)
    for family, ei, rho_i in (("out-of-plane bending", sec.ei_out_n_m2, sec.rho_i_out_kg_m),
                              ("in-plane bending", sec.ei_in_n_m2, sec.rho_i_in_kg_m)):
        fe = np.array([c.freq_hz for c in clusters if c.family == family][:2])
        exact = _timoshenko_cantilever_hz(sec, STUBBY.length_m, ei, rho_i, 2)
        np.testing.assert_allclose(fe, exact, rtol=1e-3)
        euler = cantilever_frequencies_hz(ei, sec.rho_a_kg_m, STUBBY.length_m, 2)
        assert np.all(exact < euler) and exact[1] / euler[1] < 0.9     # shear and rotary inertia soften


def _timoshenko_beam_hz(sec: BeamSection, length: float, ei: float, rho_i: float, n: int, modes: int) -> np.ndarray:
    """Clamped-free beam of ``n`` equal Timoshenko elements, assembled here (no frame, no symmetrising)."""
    k, m = np.zeros((2 * n + 2, 2 * n + 2)), np.zeros((2 * n + 2, 2 * n + 2))
    k_e, m_e = timoshenko_element(ei, sec.kga_n, sec.rho_a_kg_m, rho_i, length / n)
    for e in range(n):
        k[2 * e:2 * e + 4, 2 * e:2 * e + 4] += k_e
        m[2 * e:2 * e + 4, 2 * e:2 * e + 4] += m_e
    return np.sqrt(scipy.linalg.eigh(k[2:, 2:], m[2:, 2:], eigvals_only=True)[:modes]) / (2 * math.pi)


@pytest.mark.parametrize("kga_n", [1e9, 300.0, 30.0, 3.0])
def test_timoshenko_element_carries_rigid_motions_exactly(kga_n):
    """From slender (Φ ≈ 0) to shear-dominated (Φ ≫ 1): a rigid translation and a rigid rotation about node 1
    (v = x, θ = 1, no shear strain) store no strain energy, and their kinetic energies are exact:
    uᵀMu = ρA·ℓ and ρA·ℓ³/3 + ρI·ℓ (the element's shape functions reproduce both motions)."""
    ei, rho_a, rho_i, le = 3.3, 2.0, 1e-4, 0.07
    k, m = timoshenko_element(ei, kga_n, rho_a, rho_i, le)
    translation, rotation = np.array([1.0, 0.0, 1.0, 0.0]), np.array([0.0, 1.0, le, 1.0])
    for u in (translation, rotation):
        np.testing.assert_allclose(k @ u, 0.0, atol=1e-12 * np.abs(k).max())
    assert translation @ m @ translation == pytest.approx(rho_a * le, rel=1e-12)
    assert rotation @ m @ rotation == pytest.approx(rho_a * le**3 / 3 + rho_i * le, rel=1e-12)
    assert translation @ m @ rotation == pytest.approx(rho_a * le**2 / 2, rel=1e-12)   # ∫ρA·x dx


@pytest.mark.parametrize("slenderness", [5.0, 10.0, 20.0])
def test_timoshenko_element_is_symmetric_and_converges_to_the_exact_cantilever(slenderness):
    """Przemieniecki's element alone: K and M symmetric, M positive definite; with rotary inertia on, a
    clamped-free beam of them converges to the exact Timoshenko frequencies from above (a conforming
    Rayleigh-Ritz basis with its consistent mass) at second order, at L/h = 5, 10 and 20, where shear and
    rotary inertia lower the second mode by 1–20 %."""
    arm = ArmSpec(length_m=slenderness * 0.012, width_m=0.016, thickness_m=0.012)
    sec = BeamSection.of_arm(arm, 0.35)
    ei, rho_i = sec.ei_out_n_m2, sec.rho_i_out_kg_m
    assert rho_i > 0
    for mat in timoshenko_element(ei, sec.kga_n, sec.rho_a_kg_m, rho_i, arm.length_m / 7):
        np.testing.assert_array_equal(mat, mat.T)
        assert np.all(np.linalg.eigvalsh(mat)[-3:] > 0)
    assert np.all(np.linalg.eigvalsh(timoshenko_element(ei, sec.kga_n, sec.rho_a_kg_m, rho_i, 0.01)[1]) > 0)
    exact = _timoshenko_cantilever_hz(sec, arm.length_m, ei, rho_i, 3)
    err = np.array([_timoshenko_beam_hz(sec, arm.length_m, ei, rho_i, n, 3) / exact - 1 for n in (20, 40, 80)])
    assert np.all(err > 0), err
    np.testing.assert_allclose(err[:-1] / err[1:], 4.0, rtol=0.12)      # O(h²)
    assert np.all(err[-1] < 2e-4)
    euler = cantilever_frequencies_hz(ei, sec.rho_a_kg_m, arm.length_m, 3)
    assert 0.80 < exact[1] / euler[1] < 0.995


def test_timoshenko_static_tip_deflection_is_exact_and_slender_arms_barely_notice():
    frame = fr.build_frame(FrameSpec(arm=STUBBY, arm_angles_deg=(0.0,), beam="timoshenko", n_elements=3))
    sec, tip = frame.sections[0], frame.arm_nodes[0][-1]
    w = fr.static_deflection(frame, tip, np.array([0.0, 0.0, 1.5]))[tip, 2]
    assert w == pytest.approx(1.5 * (STUBBY.length_m**3 / (3 * sec.ei_out_n_m2) + STUBBY.length_m / sec.kga_n), rel=1e-9)
    # the paper's arm (L/h ≈ 41): first mode within 0.1 % of Euler-Bernoulli; a huge κGA recovers it exactly
    euler = fr.natural_frequencies_hz(fr.build_frame(FrameSpec(arm_angles_deg=(0.0,))), 1)[0]
    timo = fr.natural_frequencies_hz(fr.build_frame(FrameSpec(arm_angles_deg=(0.0,), beam="timoshenko")), 1)[0]
    assert 0.999 * euler < timo < euler
    sec = replace(BeamSection.of_arm(ARM, 0.35), kga_n=1e20, rho_i_out_kg_m=0.0, rho_i_in_kg_m=0.0)
    for a, b in zip(fr.element_matrices(sec, 0.02, timoshenko=True), fr.element_matrices(sec, 0.02), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12 * np.abs(b).max())


def test_elastic_hub_members_add_their_compliance_exactly():
    """One arm on a clamped elastic hub: a stepped cantilever, spoke (EI_h, length r) then arm (EI_a, L):
    δ_tip = F·[((r + L)³ − L³)/(3·EI_h) + L³/(3·EI_a)] (unit-load method; Hermite elements are exact)."""
    r = 0.04
    spec = FrameSpec(arm_angles_deg=(30.0,), hub_radius_m=r, hub_model="members", n_elements=5)
    frame = fr.build_frame(spec)
    tip = frame.arm_nodes[0][-1]
    ei_a, ei_h = frame.sections[0].ei_out_n_m2, frame.sections[-1].ei_out_n_m2
    assert ei_h == pytest.approx(ARM.material.youngs_modulus_pa * 0.04 * 0.004**3 / 12)
    w = fr.static_deflection(frame, tip, np.array([0.0, 0.0, 0.7]))[tip, 2]
    L = ARM.length_m
    assert w == pytest.approx(0.7 * (((r + L) ** 3 - L**3) / (3 * ei_h) + L**3 / (3 * ei_a)), rel=1e-9)
    rigid = fr.static_deflection(fr.build_frame(replace(spec, hub_model="rigid")), tip, np.array([0.0, 0.0, 0.7]))
    assert rigid[tip, 2] == pytest.approx(0.7 * L**3 / (3 * ei_a), rel=1e-9)


def test_elastic_hub_lowers_every_mode_of_the_flying_frame():
    """The rigid hub is the elastic one with its roots constrained and its members massless: relaxing
    constraints and adding mass can only lower each eigenvalue (Rayleigh's monotonicity)."""
    rigid = frame_preset("f450-frame")
    members = replace(rigid, hub_model="members")
    f_rigid = fr.natural_frequencies_hz(fr.build_frame(rigid), 20)
    f_members = fr.natural_frequencies_hz(fr.build_frame(members), 20)
    clusters = fr.frame_clusters(fr.build_frame(members), 20)
    assert clusters[0].family == "rigid body" and clusters[0].modes == (1, 6) and np.all(f_members[:6] < fr.RIGID_BODY_HZ)
    assert np.all(f_members[6:] <= f_rigid[6:] * (1 + 1e-9)) and f_members[6] < 0.99 * f_rigid[6]
    for c in clusters[1:]:
        assert sum(c.energy_share.values()) == pytest.approx(1.0)


def test_rectangle_torsion_constant_limits():
    assert rectangle_torsion_constant(1.0, 1.0) == pytest.approx(0.1406, rel=2e-3)   # square: 0.1406 a⁴
    # thin strip: (b t³/3)(1 − 0.630 t/b) (Timoshenko & Goodier, Theory of Elasticity, §109)
    assert rectangle_torsion_constant(100.0, 1.0) == pytest.approx(100 / 3 * (1 - 0.0063), rel=1e-3)


@pytest.mark.parametrize("field, value, match", [
    ("hub", "floating", "frame.hub"), ("hub_mass_kg", -1.0, "frame.hub_mass_kg"), ("n_elements", 0, "frame.n_elements"),
    ("motor_inertia_kg_m2", (1.0, 2.0), "frame.motor_inertia_kg_m2"), ("poisson_ratio", 0.7, "frame.poisson_ratio"),
    ("beam", "reissner", "frame.beam"), ("hub_model", "floppy", "frame.hub_model"),
    ("hub_member_thickness_m", 0.0, "frame.hub_member_thickness_m"),
])
def test_bad_frame_inputs_name_the_field(field, value, match):
    with pytest.raises(ValueError, match=match):
        FrameSpec(**{field: value})


def test_elastic_hub_needs_a_radius():
    with pytest.raises(ValueError, match="frame.hub_radius_m must be > 0 for hub_model = members"):
        FrameSpec(hub_model="members")


def test_the_arm_mesh_and_each_frame_arm_share_node_stations_and_the_composite_section():
    """One station rule (a station within 1e-6·L moves a node, a farther one adds one) and one composite
    computation: the frame's rigidities about the centroid, moved to the neutral axis, are the arm's."""
    patch = FramePatch()                                               # P3: 50 × 15 × 0.5 mm at x/L = 0.15
    mesh = build_mesh(ARM, patch, 10)
    frame = fr.build_frame(FrameSpec(arm=ARM, patches=(patch,)))
    ids = list(frame.arm_nodes[0])
    span = np.linalg.norm(frame.nodes_m[ids] - frame.nodes_m[ids[0]], axis=1)
    np.testing.assert_allclose(span, mesh.nodes_m, rtol=0, atol=1e-15)
    comp = next(frame.sections[s] for _, _, a, s in frame.members if a == 0 and s >= frame.n_arms)
    sec = mesh.sections[int(np.flatnonzero(mesh.patch_elements)[0])]
    assert comp.ei_out_n_m2 - comp.es_z_n_m**2 / comp.ea_n == pytest.approx(sec.flexural_rigidity_n_m2, rel=1e-14)
    assert comp.es_z_n_m / comp.ea_n == pytest.approx(sec.neutral_axis_m, rel=1e-14)
    assert comp.rho_a_kg_m == pytest.approx(sec.mass_per_length_kg_m, rel=1e-14)
    near = ARM.length_m / 10 + 5e-7 * ARM.length_m
    snapped = fr.build_frame(FrameSpec(arm=ARM, arm_angles_deg=(0.0,), stations_m=(near,)))
    assert len(snapped.arm_nodes[0]) == 11 and snapped.nodes_m[snapped.arm_nodes[0][1], 0] == near
