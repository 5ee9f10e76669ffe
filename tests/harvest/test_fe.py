"""Euler-Bernoulli FE of the bare (and patched) arm against closed-form beam theory."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from piezonav.harvest.coupled.arm_model import build_model
from piezonav.harvest.coupled.arm_solvers import along_arm, solve_harmonic, tip_force_vector
from piezonav.harvest.inputs.spec import ArmSpec, DampingSpec, HarvesterSpec, PatchSpec
from piezonav.harvest.structure import arm_mesh, closed_form
from piezonav.harvest.structure.beam_elements import element_mass, element_stiffness
from piezonav.harvest.structure.section import section_properties
from piezonav.harvest.studies import section2 as studies

EPS = np.finfo(float).eps
COUNTS = (2, 4, 8, 16, 32, 64)
STATIC_HZ = 1e-4  # four to five decades below the first resonance (57.7 Hz)


def _relative_errors(study, n_modes=3):
    """Relative FE frequency error per mesh (rows) and mode (columns) plus a round-off bound.

    The round-off bound of a generalised symmetric eigenvalue is ~ eps·λ_max/λ_r, i.e. a relative
    frequency error of ½·eps·(ω_max/ω_r)²; we take the full eps·(ω_max/ω_r)².
    """
    errors, roundoff = [], []
    for n in COUNTS:
        table = studies.modal_table(study, n_elements=n, n_modes=n_modes)
        errors.append([(row["fe_hz"] - row["closed_form_hz"]) / row["closed_form_hz"] for row in table])
        w = build_model(replace(study.base.with_patch(None), n_elements=n)).omegas_rad_s
        roundoff.append(EPS * (w[-1] / w[:n_modes]) ** 2)
    return np.array(errors), np.array(roundoff)


def test_frequencies_converge_from_above_monotonically(paper_study):
    err, tol = _relative_errors(paper_study)
    # Consistent-mass Hermite elements are a Rayleigh-Ritz method: every FE frequency is an upper bound.
    assert np.all(err > -tol), (err, tol)
    # Clearly positive wherever the error is above round-off (all meshes up to 16 elements).
    assert np.all(err[:4] > 0)
    # Refining by nested halving can only lower a Rayleigh-Ritz bound.
    assert np.all(np.diff(err, axis=0) <= tol[1:]), err
    # And it must actually converge.
    assert np.all(np.abs(err[-1]) < 1e-6)


def test_frequency_convergence_rate_is_h4(paper_study):
    err, tol = _relative_errors(paper_study)
    for mode in range(3):
        orders = []
        for k in range(len(COUNTS) - 1):
            if COUNTS[k] < 8 or err[k + 1, mode] < 10 * tol[k + 1, mode]:
                continue  # pre-asymptotic coarse meshes, or round-off reached
            orders.append(np.log2(err[k, mode] / err[k + 1, mode]))
        assert len(orders) >= 1, f"mode {mode + 1}: no asymptotic pair"
        assert min(orders) >= 3.8, f"mode {mode + 1}: observed orders {orders}"


def test_closed_form_eigenvalues_satisfy_characteristic_equation():
    beta_l = closed_form.cantilever_eigenvalues(6)
    np.testing.assert_allclose(beta_l[:3], [1.8751040687, 4.6940911330, 7.8547574382], rtol=1e-10)
    # Scaled by 1/cosh so the residual is O(1): 1/cosh(x) + cos(x) = 0.
    np.testing.assert_allclose(1 / np.cosh(beta_l) + np.cos(beta_l), 0, atol=1e-12)
    for bad in (0, 201, 2.5):
        with pytest.raises(ValueError, match=r"\bn_modes\b"):
            closed_form.cantilever_eigenvalues(bad)


def test_mode_shapes_mass_normalised_and_k_orthogonal():
    model = build_model(HarvesterSpec(patch=PatchSpec(start_m=0.03), n_elements=30))
    phi, m, k = model.modes, model.mass, model.stiffness
    np.testing.assert_allclose(phi.T @ m @ phi, np.eye(len(phi)), atol=1e-9)
    np.testing.assert_allclose(phi.T @ k @ phi, np.diag(model.omegas_rad_s**2), atol=1e-9 * model.omegas_rad_s[-1] ** 2)


def test_closed_form_mode_shapes_are_normalised_and_meet_the_cantilever_boundary_conditions():
    """∫ρAφ² dx = 1; φ(0) = φ′(0) = 0 (clamp), φ″(L) = φ‴(L) = 0 (free end); each derivative is the
    x-derivative of the one below (central differences)."""
    arm = ArmSpec()
    length, rho_a = arm.length_m, arm.mass_per_length_kg_m
    x = np.linspace(0.0, length, 4001)
    shapes = [closed_form.cantilever_mode_shapes(x, rho_a, length, 4, derivative=d) for d in range(4)]
    np.testing.assert_allclose(rho_a * np.trapezoid(shapes[0] ** 2, x, axis=0), 1.0, rtol=1e-6)
    scale = [np.abs(s).max(axis=0) for s in shapes]
    for d, end in ((0, 0), (1, 0), (2, -1), (3, -1)):
        np.testing.assert_allclose(shapes[d][end], 0.0, atol=1e-9 * scale[d].max())
    for d in range(3):
        np.testing.assert_allclose(np.gradient(shapes[d], x, axis=0)[1:-1], shapes[d + 1][1:-1],
                                   atol=2e-3 * scale[d + 1].max())
    with pytest.raises(ValueError, match="derivative"):
        closed_form.cantilever_mode_shapes(x, rho_a, length, 2, derivative=4)


def test_fe_mode_shapes_match_closed_form():
    """FE displacement, slope and curvature of the first three modes against the closed form (each FE mode's
    sign fixed by the closed form's tip value, which must itself be |φ_r(L)| = 2/√(ρAL), never zero)."""
    arm = ArmSpec()
    model = build_model(HarvesterSpec(arm=arm, n_elements=60))
    x = np.linspace(0, arm.length_m, 101)
    tip = closed_form.cantilever_mode_shapes(np.array([arm.length_m]), arm.mass_per_length_kg_m, arm.length_m, 3)[0]
    np.testing.assert_allclose(np.abs(tip), 2 / np.sqrt(arm.mass_per_length_kg_m * arm.length_m), rtol=1e-6)
    for d, rtol in ((0, 1e-6), (1, 5e-5), (2, 5e-3)):
        exact = closed_form.cantilever_mode_shapes(x, arm.mass_per_length_kg_m, arm.length_m, 3, derivative=d)
        b = arm_mesh.field_operator(model.mesh, x, d)
        for r in range(3):
            shape = b @ model.modes[:, r] * np.sign(model.modes[model.tip_dof, r]) * np.sign(tip[r])
            np.testing.assert_allclose(shape, exact[:, r], atol=rtol * np.abs(exact[:, r]).max())


def test_mesh_nodes_and_field_points_are_checked():
    """A node is found only where one is (to 1e-9 m); field points must lie on the arm (to 1e-12 m, a point
    that far behind the hub belongs to the first element); only derivatives 0–2 exist."""
    arm = ArmSpec()
    model = build_model(HarvesterSpec(arm=arm, patch=PatchSpec(start_m=0.03), n_elements=10))
    mesh = model.mesh
    assert mesh.node_index(0.03) == int(np.flatnonzero(np.isclose(mesh.nodes_m, 0.03))[0])
    assert mesh.node_index(arm.length_m) == len(mesh.nodes_m) - 1
    assert mesh.node_index(0.03 + 5e-10) == mesh.node_index(0.03)
    with pytest.raises(ValueError, match="no mesh node at x = 0.031"):
        mesh.node_index(0.031)
    assert (mesh.free_dof(1), mesh.free_dof(1, rotation=True), mesh.free_dof(3, rotation=True)) == (0, 1, 5)
    with pytest.raises(ValueError, match="^node 0 is clamped and has no free DOF$"):
        mesh.free_dof(0)
    edge = arm_mesh.field_operator(mesh, [-5e-13, arm.length_m + 5e-13], 2)
    np.testing.assert_allclose(edge, arm_mesh.field_operator(mesh, [0.0, arm.length_m], 2), rtol=1e-9, atol=1e-6)
    for x in (-1e-9, arm.length_m + 1e-9):
        with pytest.raises(ValueError, match=rf"x_m must lie on the arm \[0, {arm.length_m}\] m"):
            arm_mesh.field_operator(mesh, [0.1, x], 0)
    with pytest.raises(ValueError, match="derivative must be 0, 1 or 2, got 3"):
        arm_mesh.field_operator(mesh, [0.1], 3)


def test_mesh_puts_nodes_on_patch_edges_and_keeps_the_clamp_and_tip():
    """An edge within 1e-6·L of a node moves that node onto it, a farther one adds a node; the clamp (x = 0)
    and the tip (x = L) never move; elements are marked covered exactly inside the patch."""
    arm = ArmSpec()
    n, le = 10, arm.length_m / 10
    bare = arm_mesh.build_mesh(arm, None, n)
    assert bare.patch_elements.dtype == bool and not bare.patch_elements.any() and len(bare.nodes_m) == n + 1
    near = arm_mesh.build_mesh(arm, PatchSpec(start_m=le + 5e-7 * arm.length_m, length_m=8 * le), n)   # nodes 1 and 9
    assert len(near.nodes_m) == n + 1 and near.nodes_m[1] == le + 5e-7 * arm.length_m
    assert near.nodes_m[n - 1] == pytest.approx(9 * le + 5e-7 * arm.length_m, abs=1e-15)
    assert near.patch_elements.tolist() == [False] + [True] * 8 + [False]
    far = arm_mesh.build_mesh(arm, PatchSpec(start_m=2 * le + 4e-6 * arm.length_m, length_m=3 * le), n)
    assert len(far.nodes_m) == n + 3                   # both edges 4e-6·L off a node: two nodes added
    ends = arm_mesh.build_mesh(arm, PatchSpec(start_m=1e-7 * arm.length_m, length_m=arm.length_m * (1 - 2e-7)), n)
    assert ends.nodes_m[0] == 0.0 and ends.nodes_m[-1] == arm.length_m and len(ends.nodes_m) == n + 1
    assert ends.patch_elements.all()


def test_element_matrices_rigid_body_and_mass():
    ei, rho_a, le = 3.3, 2.0, 0.07
    k, m = element_stiffness(ei, le), element_mass(rho_a, le)
    translation = np.array([1.0, 0.0, 1.0, 0.0])
    rotation = np.array([0.0, 1.0, le, 1.0])
    np.testing.assert_allclose(k @ translation, 0, atol=1e-12 * np.abs(k).max())
    np.testing.assert_allclose(k @ rotation, 0, atol=1e-12 * np.abs(k).max())
    assert translation @ m @ translation == pytest.approx(rho_a * le, rel=1e-14)
    assert np.all(np.linalg.eigvalsh(m) > 0)


@pytest.mark.parametrize("n_elements", [1, 7, 20])
def test_static_tip_deflection_bare_arm(n_elements):
    """ω → 0 with a tip force gives F·L³/(3EI) (exact at the nodes for Hermite elements)."""
    arm = ArmSpec()
    model = build_model(HarvesterSpec(arm=arm, n_elements=n_elements))
    force = 0.37
    res = solve_harmonic(model, [STATIC_HZ], tip_force_vector(model, force))
    expected = force * arm.length_m**3 / (3 * arm.flexural_rigidity_n_m2)
    assert res.displacement[0, model.tip_dof] == pytest.approx(expected, rel=1e-7)
    assert abs(res.displacement[0, model.tip_dof].imag) < 1e-5 * expected


def test_static_curvature_tip_force_bare_and_patched():
    """Static curvature under a tip force is F(L − x)/EI(x), also across a stiffer patched segment."""
    arm = ArmSpec()
    force = 0.5
    x = np.linspace(0.0, arm.length_m, 97)
    for patch in (None, PatchSpec(start_m=0.04)):
        model = build_model(HarvesterSpec(arm=arm, patch=patch, load_ohm=1e-3, n_elements=12))
        res = solve_harmonic(model, [STATIC_HZ], tip_force_vector(model, force))
        fields = along_arm(model, res, x)
        element = np.clip(np.searchsorted(model.mesh.nodes_m, x, side="right") - 1, 0, model.mesh.n_elements - 1)
        ei = np.array([model.mesh.sections[e].flexural_rigidity_n_m2 for e in element])
        expected = force * (arm.length_m - x) / ei
        np.testing.assert_allclose(fields.curvature_1_m[0].real, expected, rtol=1e-6, atol=1e-9 * expected.max())
        # Upper-surface bending strain = −(h/2 − ȳ)·κ: compressive on top for an upward tip force.
        assert np.all(fields.surface_strain[0].real[:-1] < 0)


@pytest.mark.parametrize("start_m, length_m", [(0.0, None), (0.04, 0.03)])
def test_static_strain_at_the_clamp_and_at_patch_edges_comes_from_the_element_on_the_right(start_m, length_m):
    """Under a tip force κ(x) = F(L − x)/EI(x) and the top-surface strain −(h/2 − ȳ)·κ, with EI and ȳ of the
    element that starts at x: at the clamp (a patch covering exactly the first element), inside that element,
    and at both edges of a patch (where EI jumps)."""
    arm, force, n = ArmSpec(), 0.5, 12
    le = arm.length_m / n
    patch = PatchSpec(start_m=start_m, length_m=length_m or le)
    model = build_model(HarvesterSpec(arm=arm, patch=patch, load_ohm=1e-3, n_elements=n))
    res = solve_harmonic(model, [STATIC_HZ], tip_force_vector(model, force))
    x = np.array([patch.start_m, patch.start_m + 0.3 * le, patch.end_m, patch.end_m + 0.5 * le])
    covered = np.array([True, True, False, False])
    bare, composite = section_properties(arm), section_properties(arm, patch)
    ei = np.where(covered, composite.flexural_rigidity_n_m2, bare.flexural_rigidity_n_m2)
    neutral = np.where(covered, composite.neutral_axis_m, bare.neutral_axis_m)
    assert composite.flexural_rigidity_n_m2 > 1.2 * bare.flexural_rigidity_n_m2 and composite.neutral_axis_m > 0
    curvature = force * (arm.length_m - x) / ei
    fields = along_arm(model, res, x)
    np.testing.assert_allclose(fields.curvature_1_m[0].real, curvature, rtol=1e-6)
    np.testing.assert_allclose(fields.surface_strain[0].real, -(0.5 * arm.thickness_m - neutral) * curvature, rtol=1e-6)


def test_along_arm_derivatives_match_finite_differences():
    """Slope and curvature from the FE interpolation are the derivatives of its displacement field."""
    spec = HarvesterSpec(patch=PatchSpec(start_m=0.06), n_elements=9, damping=DampingSpec(0.03, (1, 2)))
    model = build_model(spec)
    res = solve_harmonic(model, [150.0, 300.0], tip_force_vector(model, 1.0))
    nodes = model.mesh.nodes_m
    x = np.linspace(0.003, spec.arm.length_m - 0.003, 61)
    h = 1e-5
    x = x[np.min(np.abs(x[:, None] - nodes[None, :]), axis=1) > 10 * h]  # stay inside elements
    f0, fm, fp = (along_arm(model, res, x + d) for d in (0.0, -h, h))
    slope_fd = (fp.displacement_m - fm.displacement_m) / (2 * h)
    curv_fd = (fp.displacement_m - 2 * f0.displacement_m + fm.displacement_m) / h**2
    scale_s = np.abs(f0.slope_rad).max()
    scale_k = np.abs(f0.curvature_1_m).max()
    np.testing.assert_allclose(slope_fd, f0.slope_rad, atol=1e-6 * scale_s)
    np.testing.assert_allclose(curv_fd, f0.curvature_1_m, atol=1e-4 * scale_k)
    # Curvature is linear in each cubic element: its FD of the slope is exact too.
    np.testing.assert_allclose((fp.slope_rad - fm.slope_rad) / (2 * h), f0.curvature_1_m, atol=1e-6 * scale_k)


@pytest.mark.parametrize("modes", [(1, 2), (1, 3), (2, 4), (3, 1)])
@pytest.mark.parametrize("zeta", [0.005, 0.02, 0.1])
def test_rayleigh_fit_exact_at_chosen_modes(modes, zeta):
    model = build_model(HarvesterSpec(patch=PatchSpec(), damping=DampingSpec(zeta, modes), n_elements=16))
    z = model.zetas
    i, j = sorted(m - 1 for m in modes)
    assert z[i] == pytest.approx(zeta, rel=1e-12)
    assert z[j] == pytest.approx(zeta, rel=1e-12)
    # Rayleigh damping: below ζ strictly between the two modes, above it outside.
    assert np.all(z[i + 1 : j] < zeta)
    assert np.all(z[j + 1 :] > zeta)
    assert np.all(z[:i] > zeta)
    # The damping matrix is diagonal in the modal basis with 2ζ_r ω_r on the diagonal.
    modal_c = model.modes.T @ model.damping @ model.modes
    np.testing.assert_allclose(modal_c, np.diag(2 * z * model.omegas_rad_s), atol=1e-8 * modal_c.max())


def test_assembly_refuses_a_mesh_whose_sections_do_not_match_its_elements():
    """One section per element: a mesh with one too few must not assemble into a matrix with an empty block (a
    singular K with a zero-frequency 'mode' at the tip)."""
    mesh = arm_mesh.build_mesh(ArmSpec(), None, 8)
    k, _ = arm_mesh.assemble(mesh)
    assert np.linalg.matrix_rank(k) == k.shape[0]
    short = arm_mesh.Mesh(mesh.nodes_m, mesh.sections[:-1], mesh.patch_elements)
    with pytest.raises(ValueError):
        arm_mesh.assemble(short)
