"""Clusters of repeated frame modes: the multiplicities the X-frame's symmetry predicts, and every reported quantity
independent of which eigenvectors LAPACK returns inside a repeated frequency (rotations, round-off of the inputs)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from piezonav.harvest.coupled import frame_coupled as rsp
from piezonav.harvest.inputs.frame_spec import frame_preset
from piezonav.harvest.structure import frame as fr
from piezonav.harvest.structure.damping import damping_ratios

PAPER_CLAMPED = frame_preset("paper-frame")
F450_FREE = frame_preset("f450-frame")
#: Round-off of a frame's eigenpairs, repeated or not: ε·(f_max/f)² relative, f_max its highest mesh mode. The
#: paper frame's stays below 1e-9 (measured ≤ 5e-11); the f450 frame's mass matrix (condition 8.6e8: motor masses
#: on 9 mm elements) takes its lowest modes to ≈ 4e-7 (measured: energy shares move by ≤ 6e-8).
ROUND_OFF = {"paper-frame": 1e-9, "f450-frame": 1e-6}
COLLECTIVE, ALTERNATING = np.array([1.0, 1.0, 1.0, 1.0]), np.array([1.0, -1.0, 1.0, -1.0])
PAIR = np.array([[1.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, -1.0]]).T


def _rotate_within_clusters(freqs, shapes, rng):
    """``shapes`` with each cluster's M-orthonormal shapes mixed by a random orthogonal matrix (as another
    LAPACK kernel may return them)."""
    out = shapes.copy()
    for a, b in fr.cluster_bounds(freqs, fr.RIGID_BODY_HZ):
        q, _ = np.linalg.qr(rng.normal(size=(b - a, b - a)))
        out[a:b] = np.einsum("kj,k...->j...", q, shapes[a:b])
    return out


def _assert_same_clusters(actual, expected, tol):
    assert [(c.modes, c.family, c.arm_pattern) for c in actual] == [(c.modes, c.family, c.arm_pattern) for c in expected]
    for a, e in zip(actual, expected, strict=True):
        assert a.freq_hz == pytest.approx(e.freq_hz, rel=tol, abs=tol)
        np.testing.assert_allclose(list(a.energy_share.values()), list(e.energy_share.values()), atol=tol)
        np.testing.assert_allclose(a.arm_energy_share, e.arm_energy_share, atol=tol)


def _canonical_shapes(frame, shapes, clusters):
    return [fr.cluster_shape(frame, shapes[c.indices], c.family) for c in clusters if c.family != "rigid body"]


def test_clamped_paper_frame_repeats_each_cantilever_mode_four_times_with_a_quarter_of_the_energy_per_arm():
    """Four identical arms clamped to a fixed point do not couple: each cantilever frequency is a 4-fold
    eigenvalue, its eigenspace spanned by one arm's mode per arm, so the trace puts ¼ of the energy in each."""
    for beam in ("euler-bernoulli", "timoshenko"):
        clusters = fr.frame_clusters(fr.build_frame(replace(PAPER_CLAMPED, beam=beam)), 40)
        assert [c.multiplicity for c in clusters] == [4] * 10
        for c in clusters:
            assert c.arm_pattern == "each arm independently"
            np.testing.assert_allclose(c.arm_energy_share, 0.25, atol=1e-9)
            assert max(c.energy_share.values()) == pytest.approx(1.0, abs=1e-9)   # uncoupled: one family each
            assert c.freq_range_hz[1] - c.freq_range_hz[0] <= fr.CLUSTER_RTOL * c.freq_hz


def test_free_frames_have_the_multiplicities_of_the_x_frames_symmetry():
    """Flying, the hub couples the arms; the 90° symmetry leaves 1-D motions (collective, alternating) and a
    2-D pitch/roll-like pair. Torsion of all four arms about their own axes leaves the hub still whether the arms
    twist collectively or alternately, so that pair is one 2-fold frequency too."""
    for name in ("paper-frame", "f450-frame"):
        clusters = fr.frame_clusters(fr.build_frame(frame_preset(name).with_hub("free")), 30)
        assert clusters[0].family == "rigid body" and clusters[0].multiplicity == 6
        for c in clusters[1:]:
            expected = {1: {"collective", "alternating"},
                        2: {"antisymmetric"} | ({"collective + alternating"} if c.family == "torsion" else set())}
            assert c.arm_pattern in expected[c.multiplicity], c
            np.testing.assert_allclose(c.arm_energy_share, 0.25, atol=ROUND_OFF[name])


@pytest.mark.parametrize("spec", [PAPER_CLAMPED, F450_FREE], ids=["paper-frame clamped", "f450-frame free"])
def test_cluster_quantities_do_not_depend_on_the_basis_inside_a_repeated_frequency(spec):
    frame = fr.build_frame(spec)
    freqs, shapes = fr.complete_mode_shapes(frame, 24)
    rotated = _rotate_within_clusters(freqs, shapes, np.random.default_rng(3))
    assert np.abs(rotated - shapes).max() > 0.1 * np.abs(shapes).max()        # the bases do differ
    clusters = fr.clusters_from_shapes(frame, freqs, shapes)
    _assert_same_clusters(fr.clusters_from_shapes(frame, freqs, rotated), clusters, 1e-9)     # the same numbers
    for a, e in zip(_canonical_shapes(frame, rotated, clusters), _canonical_shapes(frame, shapes, clusters), strict=True):
        np.testing.assert_allclose(a, e, atol=1e-9 * np.abs(e).max())


@pytest.mark.parametrize("perturb", ["youngs modulus", "arm angle"])
@pytest.mark.parametrize("spec", [PAPER_CLAMPED, F450_FREE], ids=["paper-frame clamped", "f450-frame free"])
def test_cluster_quantities_survive_round_off_of_the_inputs(spec, perturb):
    """A relative 1e-12 on E (K scaled: the same eigenspaces, maybe another basis) or on one arm's angle (the
    symmetry broken at round-off: the repeated frequencies split by ~1e-12, well inside CLUSTER_RTOL): what
    changes is the eigensolver's own round-off (:data:`ROUND_OFF`), not the basis."""
    tol = ROUND_OFF["f450-frame" if spec.hub == "free" else "paper-frame"]
    if perturb == "youngs modulus":
        material = replace(spec.arm.material, youngs_modulus_pa=spec.arm.material.youngs_modulus_pa * (1 + 1e-12))
        other = replace(spec, arm=replace(spec.arm, material=material))
    else:
        other = replace(spec, arm_angles_deg=(*spec.arm_angles_deg[:3], spec.arm_angles_deg[3] * (1 + 1e-12)))
    frames = [fr.build_frame(s) for s in (spec, other)]
    base, moved = [fr.frame_clusters(f, 24) for f in frames]
    _assert_same_clusters(moved, base, tol)
    shapes = [fr.complete_mode_shapes(f, 24)[1] for f in frames]
    for a, e in zip(_canonical_shapes(frames[1], shapes[1], moved), _canonical_shapes(frames[0], shapes[0], base),
                    strict=True):
        np.testing.assert_allclose(a, e, atol=tol * np.abs(e).max())


def test_a_one_percent_stiffer_arm_raises_every_cluster_by_half_a_percent():
    """Every stiffness of a rigid-hub frame (EA, EI both ways, GJ with G = E/2(1 + ν)) is ∝ E and the masses do not
    change, so K → 1.01·K scales every frequency by √1.01 (≈ +0.5 %) and leaves every shape, hence every share."""
    for name in ("paper-frame", "f450-frame"):
        spec, tol = frame_preset(name), ROUND_OFF[name]
        material = replace(spec.arm.material, youngs_modulus_pa=spec.arm.material.youngs_modulus_pa * 1.01)
        base = fr.frame_clusters(fr.build_frame(spec), 24)
        stiff = fr.frame_clusters(fr.build_frame(replace(spec, arm=replace(spec.arm, material=material))), 24)
        assert [(c.modes, c.family, c.arm_pattern) for c in stiff] == [(c.modes, c.family, c.arm_pattern) for c in base]
        for s, b in zip(stiff, base, strict=True):
            if b.family != "rigid body":
                assert s.freq_hz / b.freq_hz == pytest.approx(math.sqrt(1.01), rel=tol)
                np.testing.assert_allclose(list(s.energy_share.values()), list(b.energy_share.values()), atol=tol)


def _tip_amplitudes(frame, shape, family):
    """One signed amplitude per arm tip, written out here for each family."""
    out = []
    for ids in frame.arm_nodes:
        axes = fr.local_axes(frame.nodes_m[ids[0]], frame.nodes_m[ids[-1]])
        tip = shape[ids[-1]]
        out.append({"out-of-plane bending": tip[2], "in-plane bending": axes[1] @ tip[:3], "axial": axes[0] @ tip[:3],
                    "torsion": axes[0] @ tip[3:]}[family])
    return np.array(out)


def test_a_single_mode_is_described_as_the_per_mode_classification_describes_it():
    """Multiplicity 1: its own energy split, the family holding most of it, the pattern of its tip amplitudes."""
    frame = fr.build_frame(F450_FREE)
    freqs, shapes = fr.complete_mode_shapes(frame, 30)
    singles = [c for c in fr.clusters_from_shapes(frame, freqs, shapes) if c.multiplicity == 1]
    assert len(singles) >= 8
    for c in singles:
        i = c.modes[0] - 1
        energy = fr.member_energies(frame, shapes[i])
        share, arm_share = energy.sum(axis=0) / energy.sum(), energy.sum(axis=1) / energy.sum()
        family = fr.FAMILIES[int(np.argmax(share))]
        assert (c.freq_hz, c.freq_range_hz) == (freqs[i], (freqs[i], freqs[i]))
        assert c.family == family and c.arm_pattern == fr.arm_pattern(_tip_amplitudes(frame, shapes[i], family), arm_share)
        np.testing.assert_allclose(list(c.energy_share.values()), share, atol=1e-12)
        np.testing.assert_allclose(c.arm_energy_share, arm_share, atol=1e-12)
        # its drawn shape is the mode itself, the sign fixed by arm 1's tip moving positively
        drawn = fr.cluster_shape(frame, shapes[c.indices], c.family)
        np.testing.assert_allclose(np.abs(drawn), np.abs(shapes[i]), atol=1e-12 * np.abs(shapes[i]).max())
        assert _tip_amplitudes(frame, drawn, c.family)[0] > 0


def test_the_drawn_shape_of_uncoupled_arms_is_arm_one_alone():
    """A tip load on arm 1 excites, in the 4-fold frequency of uncoupled arms, arm 1's own cantilever mode only."""
    frame = fr.build_frame(PAPER_CLAMPED)
    freqs, shapes = fr.complete_mode_shapes(frame, 4)
    assert len(freqs) == 4
    drawn = fr.cluster_shape(frame, shapes, "out-of-plane bending")
    others = [n for ids in frame.arm_nodes[1:] for n in ids]
    assert np.abs(drawn[others]).max() < 1e-9 * np.abs(drawn).max()
    assert drawn[frame.arm_nodes[0][-1], 2] > 0
    q = frame.transform.T @ drawn.ravel()       # clamped hub: the transform only selects the free nodes' DOFs
    assert q @ frame.mass @ q == pytest.approx(1.0, rel=1e-12)                # M-normalised


@pytest.mark.parametrize("spec, n_modes, returned", [
    (PAPER_CLAMPED, 4, 4), (PAPER_CLAMPED, 5, 8), (PAPER_CLAMPED, 7, 8), (F450_FREE, 3, 6), (F450_FREE, 9, 10),
    (F450_FREE, 10, 10)])
def test_a_mode_count_ending_inside_a_cluster_is_completed(spec, n_modes, returned):
    summary = fr.modal_summary(spec, n_modes)
    assert summary["n_modes_requested"] == n_modes and len(summary["freq_hz"]) == returned
    assert summary["clusters"][-1]["modes"][1] == returned
    assert sum(c["multiplicity"] for c in summary["clusters"]) == returned


def test_cluster_bounds_chain_close_frequencies_and_keep_rigid_body_modes_together():
    f = np.array([0.0, 0.003, 0.02, 10.0, 10.0 * (1 + 1e-9), 10.0 * (1 + 2e-9), 10.5, 11.0])
    assert fr.cluster_bounds(f, fr.RIGID_BODY_HZ) == [(0, 3), (3, 6), (6, 7), (7, 8)]
    assert fr.cluster_bounds(f[3:]) == [(0, 3), (3, 4), (4, 5)]
    assert fr.cluster_bounds(np.array([])) == []


def test_subspace_patterns_name_the_span_of_the_arm_amplitudes():
    rng = np.random.default_rng(5)
    share = np.full(4, 0.25)

    def mixed(vectors):                          # any basis of the same span
        return vectors @ np.linalg.qr(rng.normal(size=(vectors.shape[1],) * 2))[0]

    assert fr.subspace_pattern(mixed(np.eye(4)), share) == "each arm independently"
    assert fr.subspace_pattern(mixed(PAIR), share) == "antisymmetric"
    assert fr.subspace_pattern(mixed(np.c_[COLLECTIVE, ALTERNATING]), share) == "collective + alternating"
    assert fr.subspace_pattern(mixed(np.c_[ALTERNATING, PAIR]), share) == "alternating + antisymmetric"
    assert fr.subspace_pattern(mixed(np.eye(4)[:, [0, 2]]), share) == "arms 1, 3 independently"
    assert fr.subspace_pattern(mixed(np.c_[COLLECTIVE, [1.0, 2.0, 0.0, 0.0]]), share) == "mixed"
    # one direction: the single-mode labels, whatever its scale and sign
    assert fr.subspace_pattern(-3.0 * COLLECTIVE[:, None], share) == "collective"
    assert fr.subspace_pattern(np.c_[ALTERNATING, 1e-9 * COLLECTIVE], share) == "alternating"   # below SPAN_RTOL
    assert fr.subspace_pattern(np.array([[1.0], [0.0], [0.0], [0.0]]), np.array([1.0, 0, 0, 0])) == "single arm"


def test_the_default_damping_fits_the_first_two_distinct_frequencies_of_repeated_modes():
    """The clamped paper frame's first two frequencies are 4-fold; the Rayleigh fit must take 57.7 and 153.8 Hz
    (the first two clusters), not two copies of one."""
    frame = fr.build_frame(PAPER_CLAMPED)
    clusters = fr.frame_clusters(frame, 8)
    zeta = damping_ratios(*rsp.default_damping(frame), 2 * math.pi * np.array([c.freq_hz for c in clusters[:2]]))
    np.testing.assert_allclose(zeta, 0.02, rtol=1e-8)          # the two eigensolves differ at round-off
