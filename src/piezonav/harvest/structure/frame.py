"""3-D beam finite elements of a multirotor X-frame: four arms joined to a hub, motors at the tips.

Each node has six DOFs (u, v, w, θx, θy, θz) in the global frame: x, y in the rotor plane, z up. An arm
element is a 2-node Euler-Bernoulli frame element (axial, torsion, bending in the rotor plane, bending out
of it; cubic Hermite bending, linear axial and torsion, consistent mass with the section's torsional
inertia). ``beam = "timoshenko"`` adds shear deformation and rotary inertia to both bendings
(:func:`piezonav.harvest.structure.beam_elements.timoshenko_element`). Local element axes: x̂ along the arm, ẑ = global z
(out of plane), ŷ = ẑ × x̂ (in plane); the rectangular arm bends out of plane about ŷ with I = b·h³/12
and in plane about ẑ with I = h·b³/12.

The **hub** carries its mass and principal inertias at the origin. ``hub_model = "rigid"``: each arm's root
node is slaved to it by a rigid link of length ``hub_radius_m`` (u_root = u_hub + θ_hub × r,
θ_root = θ_hub). ``"members"``: the hub is elastic, beam members of its own section from the centre to
each root (spokes) and between neighbouring roots (a ring), standing for the centre plates. ``clamped``
fixes the hub's centre (the bench test, and the paper's one-arm model four times); ``free`` leaves it
flying, which adds the six rigid-body modes at 0 Hz. A motor + propeller is a lumped mass and inertia at
each tip.

The out-of-plane bending of one arm uses the same Hermite matrices as the one-arm mesh
(:mod:`piezonav.harvest.structure.beam_elements`), its nodes the same stations
(:func:`~piezonav.harvest.structure.stations.node_stations`) and its sections the same composite sums
(:mod:`piezonav.harvest.structure.section`), so a clamped frame without motor masses has each arm's out-of-plane
frequencies equal to the 1-D cantilever's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from piezonav.harvest.inputs.frame_spec import FrameSpec
from piezonav.harvest.inputs.spec import ArmSpec
from piezonav.harvest.structure.beam_elements import element_mass, element_stiffness, timoshenko_element
from piezonav.harvest.structure.section import BeamSection, patch_layer
from piezonav.harvest.structure.stations import node_stations
from piezonav.validation import require_int_range

#: Arm index of the hub's own members (``hub_model = "members"``).
HUB_MEMBER = -1
DOFS_PER_NODE = 6
#: A free frame's modes below this are rigid-body modes [Hz] (elastic modes of an F450 arm start near 50 Hz).
RIGID_BODY_HZ = 1.0
#: Mode families by the strain energy that dominates the mode.
FAMILIES = ("out-of-plane bending", "in-plane bending", "torsion", "axial")


_GAUSS2 = (0.5 - 0.5 / math.sqrt(3.0), 0.5 + 0.5 / math.sqrt(3.0))


def generalised_strains(le: float, s: float) -> np.ndarray:
    """3×12 operator from local element DOFs to (u′, w″, v″) at the fraction ``s`` of the element."""
    b = np.zeros((3, 12))
    b[0, [0, 6]] = [-1.0 / le, 1.0 / le]
    n2 = np.array([(-6 + 12 * s) / le**2, (-4 + 6 * s) / le, (6 - 12 * s) / le**2, (6 * s - 2) / le])
    b[1, [2, 4, 8, 10]] = n2 * np.array([1.0, -1.0, 1.0, -1.0])      # Hermite DOFs (w, w′ = −θy)
    b[2, [1, 5, 7, 11]] = n2                                          # Hermite DOFs (v, v′ = θz)
    return b


def _bending(ei: float, rho_i: float, sec: BeamSection, le: float, timoshenko: bool) -> tuple[np.ndarray, np.ndarray]:
    if timoshenko:
        return timoshenko_element(ei, sec.kga_n, sec.rho_a_kg_m, rho_i, le)
    return element_stiffness(ei, le), element_mass(sec.rho_a_kg_m, le)


def element_matrices(sec: BeamSection, le: float, timoshenko: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """12×12 local stiffness and consistent mass for DOFs (u, v, w, θx, θy, θz) at node 1 then node 2.

    ``timoshenko``: shear-deformable bending with rotary inertia. A composite section's couplings keep the
    Hermite curvature (an approximation of the shear-deformable shape functions, exact as Φ → 0)."""
    k = np.zeros((12, 12))
    m = np.zeros((12, 12))
    bar = np.array([[1.0, -1.0], [-1.0, 1.0]])
    bar_mass = np.array([[2.0, 1.0], [1.0, 2.0]]) * le / 6.0
    for dof, stiff, inertia in ((0, sec.ea_n, sec.rho_a_kg_m), (3, sec.gj_n_m2, sec.rho_ip_kg_m)):
        idx = [dof, dof + 6]
        k[np.ix_(idx, idx)] += stiff / le * bar
        m[np.ix_(idx, idx)] += inertia * bar_mass
    # in plane: (v, θz) — θz = dv/dx, the 1-D element's convention
    idx = [1, 5, 7, 11]
    kb, mb = _bending(sec.ei_in_n_m2, sec.rho_i_in_kg_m, sec, le, timoshenko)
    k[np.ix_(idx, idx)] += kb
    m[np.ix_(idx, idx)] += mb
    # out of plane: (w, θy) — θy = −dw/dx for a right-handed frame, hence the sign flips
    idx = [2, 4, 8, 10]
    flip = np.diag([1.0, -1.0, 1.0, -1.0])
    kb, mb = _bending(sec.ei_out_n_m2, sec.rho_i_out_kg_m, sec, le, timoshenko)
    k[np.ix_(idx, idx)] += flip @ kb @ flip
    m[np.ix_(idx, idx)] += flip @ mb @ flip
    if sec.es_z_n_m or sec.es_y_n_m or sec.ei_yz_n_m2:
        # couplings of the composite section, ½∫(−2·ES_z·u′w″ − 2·ES_y·u′v″ + 2·EI_yz·w″v″) dx: exact with
        # two Gauss points (the integrands are at most quadratic)
        d = np.array([[0.0, -sec.es_z_n_m, -sec.es_y_n_m], [-sec.es_z_n_m, 0.0, sec.ei_yz_n_m2],
                      [-sec.es_y_n_m, sec.ei_yz_n_m2, 0.0]])
        for s in _GAUSS2:
            b = generalised_strains(le, s)
            k += 0.5 * le * b.T @ d @ b
    return k, m


def local_axes(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Rows x̂ (along the member), ŷ = ẑ × x̂, ẑ (global z, or global y for a vertical member)."""
    ex = (end - start) / np.linalg.norm(end - start)
    up = np.array([0.0, 0.0, 1.0]) if abs(ex[2]) < 0.999 else np.array([0.0, 1.0, 0.0])
    ey = np.cross(up, ex)
    ey /= np.linalg.norm(ey)
    return np.stack([ex, ey, np.cross(ex, ey)])


def _rotation12(axes: np.ndarray) -> np.ndarray:
    return scipy.linalg.block_diag(*([axes] * 4))


@dataclass(frozen=True)
class Frame:
    """Assembled frame: node positions, members, lumped inertias, and the map to the independent DOFs.

    ``transform`` (n_full × n_dof) maps the independent DOFs (hub and arm nodes other than the roots, or
    only the arm nodes when the hub is clamped) to every node's six DOFs; ``stiffness`` and ``mass`` are
    on the independent DOFs.
    """

    nodes_m: np.ndarray                  # (n_nodes, 3)
    members: tuple[tuple[int, int, int, int], ...]   # (node i, node j, arm index or HUB_MEMBER, section index)
    arm_nodes: tuple[tuple[int, ...], ...]      # node indices of each arm, root first
    transform: np.ndarray
    stiffness: np.ndarray
    mass: np.ndarray
    sections: tuple[BeamSection, ...]    # index 0..n_arms−1: each arm's bare section; then composites, hub
    free_hub: bool
    timoshenko: bool = False

    @property
    def n_arms(self) -> int:
        return len(self.arm_nodes)

    def full(self, q: np.ndarray) -> np.ndarray:
        """Every node's six DOFs, shape (n_nodes, 6), from independent DOFs ``q``."""
        return (self.transform @ q).reshape(-1, DOFS_PER_NODE)


def assemble_frame(nodes_m: np.ndarray, members, sections, lumped: dict[int, np.ndarray], transform: np.ndarray,
                   arm_nodes, free_hub: bool, timoshenko: bool = False) -> Frame:
    """Assemble members (i, j, arm, section) and 6×6 lumped inertias per node, reduce by ``transform``
    (full DOFs = transform · independent DOFs)."""
    n = DOFS_PER_NODE * len(nodes_m)
    k, m = np.zeros((n, n)), np.zeros((n, n))
    for i, j, _, sec in members:
        t = _rotation12(local_axes(nodes_m[i], nodes_m[j]))
        ke, me = element_matrices(sections[sec], float(np.linalg.norm(nodes_m[j] - nodes_m[i])), timoshenko)
        dofs = np.r_[DOFS_PER_NODE * i:DOFS_PER_NODE * (i + 1), DOFS_PER_NODE * j:DOFS_PER_NODE * (j + 1)]
        k[np.ix_(dofs, dofs)] += t.T @ ke @ t
        m[np.ix_(dofs, dofs)] += t.T @ me @ t
    for node, inertia in lumped.items():
        dofs = slice(DOFS_PER_NODE * node, DOFS_PER_NODE * (node + 1))
        m[dofs, dofs] += inertia
    kr, mr = transform.T @ k @ transform, transform.T @ m @ transform
    return Frame(np.asarray(nodes_m), tuple(members), tuple(arm_nodes), transform, 0.5 * (kr + kr.T),
                 0.5 * (mr + mr.T), tuple(sections), free_hub, timoshenko)


def rigid_link(r_m: np.ndarray) -> np.ndarray:
    """6×6 map from a reference node's DOFs to those of a point rigidly attached at offset ``r_m``."""
    skew = np.array([[0.0, -r_m[2], r_m[1]], [r_m[2], 0.0, -r_m[0]], [-r_m[1], r_m[0], 0.0]])
    out = np.eye(6)
    out[:3, 3:] = -skew          # u = u_ref + θ × r = u_ref − r × θ
    return out


def inertia_block(mass_kg: float, inertia_kg_m2=(0.0, 0.0, 0.0)) -> np.ndarray:
    """6×6 lumped inertia: ``mass_kg`` on the translations, principal inertias (global axes) on the rotations."""
    return np.diag([mass_kg] * 3 + list(inertia_kg_m2))


def build_frame(spec: FrameSpec) -> Frame:
    """Mesh and assemble ``spec``: node 0 is the hub, then each arm's nodes from root to tip."""
    bare = BeamSection.of_arm(spec.arm, spec.poisson_ratio)
    sections = [bare] * spec.n_arms
    nodes = [np.zeros(3)]
    members, arm_nodes = [], []
    span = node_stations(spec.arm.length_m, spec.n_elements,
                         list(spec.stations_m) + [x for p in spec.patches for x in (p.start_m, p.end_m)])
    for a, angle in enumerate(spec.arm_angles_deg):
        direction = np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle)), 0.0])
        ids = list(range(len(nodes), len(nodes) + len(span)))
        nodes += [(spec.hub_radius_m + s) * direction for s in span]
        for e in range(len(span) - 1):
            mid = 0.5 * (span[e] + span[e + 1])
            covering = [p for p in spec.patches if p.arm == a and p.start_m < mid < p.end_m]
            if covering:
                sections.append(BeamSection.of_arm(spec.arm, spec.poisson_ratio,
                                                   [patch_layer(p, spec.arm, p.surface, p.offset_m) for p in covering]))
            members.append((ids[e], ids[e + 1], a, len(sections) - 1 if covering else a))
        arm_nodes.append(tuple(ids))
    nodes_m = np.array(nodes)
    n_nodes = len(nodes_m)
    roots = [ids[0] for ids in arm_nodes]
    free_hub = spec.hub == "free"
    elastic_hub = spec.hub_model == "members"
    if elastic_hub:
        plate = ArmSpec(length_m=1.0, width_m=spec.hub_member_width_m, thickness_m=spec.hub_member_thickness_m,
                        material=spec.arm.material)
        sections.append(BeamSection.of_arm(plate, spec.poisson_ratio))
        ring = [(roots[a], roots[(a + 1) % len(roots)]) for a in range(len(roots))] if len(roots) > 2 else \
            [(roots[a], roots[a + 1]) for a in range(len(roots) - 1)]
        members += [(0, r, HUB_MEMBER, len(sections) - 1) for r in roots]
        members += [(i, j, HUB_MEMBER, len(sections) - 1) for i, j in ring]
    slaved = set() if elastic_hub else set(roots)
    independent = ([0] if free_hub else []) + [i for i in range(1, n_nodes) if i not in slaved]
    column = {node: c for c, node in enumerate(independent)}
    t = np.zeros((DOFS_PER_NODE * n_nodes, DOFS_PER_NODE * len(independent)))
    for node in range(n_nodes):
        rows = slice(DOFS_PER_NODE * node, DOFS_PER_NODE * (node + 1))
        if node in column:
            c = column[node]
            t[rows, DOFS_PER_NODE * c:DOFS_PER_NODE * (c + 1)] = np.eye(DOFS_PER_NODE)
        elif free_hub:                      # a root slaved to the free rigid hub (node 0 is independent)
            t[rows, 0:DOFS_PER_NODE] = rigid_link(nodes_m[node])
    lumped = {0: inertia_block(spec.hub_mass_kg, spec.hub_inertia_kg_m2)}
    for ids in arm_nodes:
        lumped[ids[-1]] = inertia_block(spec.motor_mass_kg, spec.motor_inertia_kg_m2)
    return assemble_frame(nodes_m, members, sections, lumped, t, arm_nodes, free_hub, spec.beam == "timoshenko")


#: Consecutive modes whose frequencies differ by at most this fraction form one cluster (:func:`cluster_bounds`).
#: Measured on ``paper-frame`` and ``f450-frame``, hub clamped and free, Euler-Bernoulli and Timoshenko, first 60
#: modes: a repeated eigenvalue's computed frequencies spread by ≤ 3.1e-9 (f450-frame clamped, Timoshenko; the
#: paper frame's ≤ 8e-11); another LAPACK driver (all eigenvalues instead of a subset; gv, gvd, gvx) moves a
#: frequency by ≤ 8e-8 and a relative 1e-12 on E by ≤ 1.6e-8 (an eigenvalue's round-off grows as ε·(f_max/f)²,
#: ≤ 6.1e-7 at f450-frame's 29 Hz mode, f_max = 1.5 MHz its stiffest mesh mode); distinct modes are ≥ 9.6e-5
#: apart (f450-frame free, modes 48/49 at 3.6 kHz; ≥ 4.6e-4 below 1 kHz). 1e-5 sits 16× above that round-off
#: bound and 10× below the smallest gap. Far above any rotor tone (f450-frame free past mode 82, 14.7 kHz;
#: paper-frame free past mode 217, 98 kHz) the hub couples some arm modes so weakly that they split by less than
#: 1e-5: they are reported as one cluster of 3–4 modes, still basis-invariant (merging is the safe side;
#: splitting a repeated eigenvalue is not).
CLUSTER_RTOL = 1e-5
#: Directions of a cluster's arm amplitudes weaker than this fraction of its strongest are not in its span (a
#: direction that symmetry excludes comes out at round-off, ~1e-12 of the others).
SPAN_RTOL = 1e-3
#: Motion patterns of four arms (in the order of ``arm_angles_deg`` around the hub), each an orthonormal basis
#: of its subspace of arm amplitudes; together they span all four arms' motions (the X-frame's symmetry types).
ARM_PATTERNS = {"collective": np.array([[1.0, 1.0, 1.0, 1.0]]) / 2,
                "alternating": np.array([[1.0, -1.0, 1.0, -1.0]]) / 2,
                "antisymmetric": np.array([[1.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, -1.0]]) / math.sqrt(2)}


@dataclass(frozen=True)
class ModeCluster:
    """Consecutive modes at one frequency (within :data:`CLUSTER_RTOL`): a single mode, or the eigenspace of a
    repeated eigenvalue (``n_arms`` identical uncoupled arms repeat each cantilever frequency ``n_arms`` times).

    In a repeated eigenspace every orthonormal rotation of the eigenvectors is as correct as another, and which
    one LAPACK returns differs between CPUs; so only what the subspace fixes is kept: the frequencies, and the
    strain energies summed over the cluster's M-orthonormal shapes, Σ_k φ_kᵀK_eφ_k = tr(ΦᵀK_eΦ), which
    Φ → ΦQ (Q orthogonal) leaves unchanged. A single mode's values are its own.
    """

    modes: tuple[int, int]              # first and last mode number (1-based, inclusive)
    freq_hz: float                      # mean frequency [Hz]; 0 for rigid-body modes
    freq_range_hz: tuple[float, float]  # lowest and highest frequency [Hz] (a repeated one's spread is round-off)
    family: str                         # one of FAMILIES by the summed strain energy, or "rigid body"
    energy_share: dict                  # family → fraction of the cluster's strain energy
    arm_pattern: str                    # how the arms move in the cluster's subspace (:func:`subspace_pattern`)
    arm_energy_share: tuple[float, ...]  # arm → fraction of the cluster's strain energy

    @property
    def multiplicity(self) -> int:
        return self.modes[1] - self.modes[0] + 1

    @property
    def indices(self) -> slice:
        """The cluster's rows of a (modes, …) array (0-based)."""
        return slice(self.modes[0] - 1, self.modes[1])

    def to_json(self) -> dict:
        return {"modes": list(self.modes), "multiplicity": self.multiplicity, "freq_hz": self.freq_hz,
                "freq_range_hz": list(self.freq_range_hz), "family": self.family, "arm_pattern": self.arm_pattern,
                "energy_share": self.energy_share, "arm_energy_share": list(self.arm_energy_share)}


def mode_numbers(modes) -> str:
    """``"7"`` or ``"1–4"``: a cluster's (first, last) mode numbers as printed in tables."""
    return f"{modes[0]}" if modes[0] == modes[1] else f"{modes[0]}–{modes[1]}"


def member_energies(frame: Frame, shapes: np.ndarray) -> np.ndarray:
    """Strain energy per arm and family (n_arms × 4, FAMILIES order) of a full-DOF shape (n_nodes, 6), summed
    over the shapes of a stack (m, n_nodes, 6), from each family's diagonal block (a composite section's small
    coupling energy is left out of the split; an elastic hub's members are not an arm's and are left out too).
    Each block's energy is a quadratic form, so the sum over M-orthonormal shapes is a trace, the same for
    every orthonormal basis of their span."""
    return _shape_energies(frame, shapes[None] if np.ndim(shapes) == 2 else np.asarray(shapes)).sum(axis=0)


def _shape_energies(frame: Frame, stack: np.ndarray) -> np.ndarray:
    """:func:`member_energies` of each shape of ``stack`` (m, n_nodes, 6) → (m, n_arms, 4); one shape of a
    repeated frequency is basis-dependent, only sums over its cluster are reported."""
    out = np.zeros((len(stack), frame.n_arms, len(FAMILIES)))
    groups = {"out-of-plane bending": [2, 4, 8, 10], "in-plane bending": [1, 5, 7, 11], "torsion": [3, 9], "axial": [0, 6]}
    for i, j, arm, sec in frame.members:
        if arm == HUB_MEMBER:
            continue
        q = stack[:, [i, j]].reshape(len(stack), 12) @ _rotation12(local_axes(frame.nodes_m[i], frame.nodes_m[j])).T
        ke, _ = element_matrices(frame.sections[sec], float(np.linalg.norm(frame.nodes_m[j] - frame.nodes_m[i])),
                                 frame.timoshenko)
        for f, name in enumerate(FAMILIES):
            idx = groups[name]
            out[:, arm, f] += 0.5 * np.sum((q[:, idx] @ ke[np.ix_(idx, idx)]) * q[:, idx], axis=1)
    return out


def arm_pattern(amplitudes: np.ndarray, energy_share: np.ndarray) -> str:
    """How four arms move together from one signed amplitude per arm (e.g. tip deflection).

    ``collective`` (all in phase), ``alternating`` (+ − + −), ``antisymmetric`` (one diagonal pair in
    opposition, + 0 − 0: the pitch/roll-like pair), ``single arm`` (one arm holds ≥ 90 % of the energy), or
    ``mixed``.
    """
    if energy_share.max() >= 0.9:
        return "single arm"
    if len(amplitudes) != 4:
        return "mixed"
    a = amplitudes / (np.linalg.norm(amplitudes) or 1.0)
    scores = {name: float(np.linalg.norm(p @ a)) for name, p in ARM_PATTERNS.items()}
    best = max(scores, key=scores.get)
    return best if scores[best] ** 2 >= 0.8 else "mixed"


def subspace_pattern(amplitudes: np.ndarray, energy_share: np.ndarray) -> str:
    """How the arms move in a cluster, from its arm amplitudes (n_arms, m) (:func:`arm_amplitudes`) and the
    summed energy share per arm. Φ → ΦQ maps the amplitudes A to AQ, so it is their span that is named.

    Span of one direction (a single mode): :func:`arm_pattern`. All n_arms directions: ``each arm
    independently`` (identical uncoupled arms: any one can move alone). Otherwise the :data:`ARM_PATTERNS`
    subspaces it is made of, each ≥ 80 % inside the span and their dimensions adding up to its own (e.g.
    ``antisymmetric``, the pitch/roll-like pair, or ``collective + alternating``); or ``arms 1, 3
    independently`` when single arms span it; else ``mixed``.
    """
    u, s, _ = np.linalg.svd(amplitudes, full_matrices=False)
    rank = int(np.sum(s > SPAN_RTOL * s[0])) if s.size and s[0] > 0 else 0
    if rank <= 1:
        return arm_pattern(amplitudes[:, 0] if amplitudes.shape[1] == 1 else u[:, 0] * s[0], energy_share)
    n_arms = len(amplitudes)
    if rank == n_arms:
        return "each arm independently"
    span = u[:, :rank]
    if n_arms == 4:
        held = [name for name, p in ARM_PATTERNS.items() if np.sum((p @ span) ** 2) >= 0.8 * len(p)]
        if sum(len(ARM_PATTERNS[name]) for name in held) == rank:
            return " + ".join(held)
    alone = [a for a in range(n_arms) if np.sum(span[a] ** 2) >= 0.8]
    if len(alone) == rank:
        return f"arms {', '.join(str(a + 1) for a in alone)} independently"
    return "mixed"


def _tip_direction(axes: np.ndarray, family: str) -> tuple[slice, np.ndarray]:
    """(translations or rotations, unit direction) of the tip motion that stands for ``family``."""
    if family == "torsion":
        return slice(3, 6), axes[0]
    if family in ("in-plane bending", "axial"):
        return slice(0, 3), axes[1 if family == "in-plane bending" else 0]
    return slice(0, 3), np.array([0.0, 0.0, 1.0])          # out of plane (and rigid body)


def arm_amplitudes(frame: Frame, shapes: np.ndarray, family: str) -> np.ndarray:
    """Signed tip amplitude of each arm in each shape of ``shapes`` (m, n_nodes, 6) → (n_arms, m): the deflection
    out of the plane (global z) for out-of-plane bending, across the arm in the plane (ŷ) for in-plane bending,
    along it (x̂) for axial, the twist about x̂ for torsion [m or rad]. Row a is also Φᵀf for a unit tip load
    of that kind on arm a (:func:`cluster_shape`)."""
    rows = []
    for ids in frame.arm_nodes:
        block, direction = _tip_direction(local_axes(frame.nodes_m[ids[0]], frame.nodes_m[ids[-1]]), family)
        rows.append(shapes[:, ids[-1], block] @ direction)
    return np.array(rows)


def cluster_shape(frame: Frame, shapes: np.ndarray, family: str) -> np.ndarray:
    """One shape (n_nodes, 6) that a cluster's subspace alone fixes, from its M-orthonormal ``shapes`` (m, n_nodes,
    6): the part Φ·Φᵀf of the subspace that a unit tip load f of the family's kind (:func:`arm_amplitudes`) on
    arm 1 excites, M-normalised (÷ ‖Φᵀf‖), so that tip moving positively. ΦΦᵀ is the same for every orthonormal
    basis Φ of the subspace; a single mode comes back as itself, its sign fixed. When arm 1's tip stays still
    in the cluster the first arm whose tip moves (≥ :data:`SPAN_RTOL` of the most) carries the load instead."""
    amps = arm_amplitudes(frame, shapes, family)
    norms = np.linalg.norm(amps, axis=1)
    if norms.max() == 0.0:
        raise ValueError(f"no arm tip moves in this {family} cluster")
    c = amps[int(np.argmax(norms >= SPAN_RTOL * norms.max()))]
    return np.tensordot(c, shapes, axes=1) / np.linalg.norm(c)


def natural_frequencies_hz(frame: Frame, n_modes: int = 12) -> np.ndarray:
    """The lowest ``n_modes`` natural frequencies [Hz], unclassified (cheap)."""
    require_int_range("n_modes", n_modes, 1, frame.stiffness.shape[0])
    w2 = scipy.linalg.eigh(frame.stiffness, frame.mass, eigvals_only=True, subset_by_index=(0, n_modes - 1))
    return np.sqrt(np.clip(w2, 0.0, None)) / (2 * math.pi)


def frame_mode_shapes(frame: Frame, n_modes: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies [Hz] (n,), mass-normalised shapes on every node's six DOFs (n, n_nodes, 6)). Inside a
    repeated frequency the shapes are one arbitrary basis of its eigenspace: classify them with
    :func:`clusters_from_shapes`, draw them with :func:`cluster_shape`."""
    require_int_range("n_modes", n_modes, 1, frame.stiffness.shape[0])
    w2, vecs = scipy.linalg.eigh(frame.stiffness, frame.mass, subset_by_index=(0, n_modes - 1))
    return np.sqrt(np.clip(w2, 0.0, None)) / (2 * math.pi), np.stack([frame.full(v) for v in vecs.T])


def rigid_below_hz(frame: Frame) -> float:
    """Modes below this are rigid-body modes [Hz]: :data:`RIGID_BODY_HZ` for a free hub, else 0."""
    return RIGID_BODY_HZ if frame.free_hub else 0.0


def cluster_bounds(freqs_hz: np.ndarray, rigid_hz: float = 0.0, rtol: float = CLUSTER_RTOL) -> list[tuple[int, int]]:
    """[start, stop) indices of the clusters of ascending ``freqs_hz`` [Hz]: mode i joins mode i − 1's cluster
    when f_i − f_{i−1} ≤ rtol·f_i (a chain, so a cluster's spread may exceed rtol when many modes crowd);
    the modes below ``rigid_hz`` (a free frame's rigid-body modes, round-off of 0 Hz) form one cluster."""
    f = np.asarray(freqs_hz, float)
    bounds, start = [], 0
    for i in range(1, len(f)):
        rigid = f[i - 1] < rigid_hz
        if (f[i] >= rigid_hz) if rigid else (f[i] - f[i - 1] > rtol * f[i]):
            bounds.append((start, i))
            start = i
    return bounds + [(start, len(f))] if len(f) else []


def complete_mode_shapes(frame: Frame, n_modes: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """:func:`frame_mode_shapes` for at least ``n_modes`` modes, ending on a cluster's boundary: when mode
    ``n_modes`` is not its cluster's last, the cluster is completed (part of an eigenspace would depend on the
    basis LAPACK picked), so up to multiplicity − 1 more modes come back."""
    n_dof = frame.stiffness.shape[0]
    require_int_range("n_modes", n_modes, 1, n_dof)
    pad = max(frame.n_arms, DOFS_PER_NODE) + 1     # room for the largest multiplicity expected, and one mode past it
    count = n_modes
    while True:
        count = min(n_dof, count + pad)
        freqs, shapes = frame_mode_shapes(frame, count)
        stop = next(b for _, b in cluster_bounds(freqs, rigid_below_hz(frame)) if b >= n_modes)
        if stop < count or count == n_dof:
            return freqs[:stop], shapes[:stop]


def _describe_cluster(frame: Frame, freqs_hz: np.ndarray, shapes: np.ndarray, modes: tuple[int, int],
                      energy: np.ndarray) -> ModeCluster:
    """The :class:`ModeCluster` of modes ``modes`` (first, last; 1-based) from their frequencies [Hz] (m,),
    M-orthonormal shapes (m, n_nodes, 6) and strain energy summed over them (:func:`member_energies`, n_arms × 4)."""
    if freqs_hz.max() < rigid_below_hz(frame):        # rigid-body modes: no strain energy to share out
        return ModeCluster(modes, 0.0, (0.0, 0.0), "rigid body", dict.fromkeys(FAMILIES, 0.0), "rigid",
                           (0.0,) * frame.n_arms)
    total = energy.sum()
    share = energy.sum(axis=0) / total if total > 0 else np.zeros(len(FAMILIES))
    arm_share = energy.sum(axis=1) / total if total > 0 else np.zeros(frame.n_arms)
    family = FAMILIES[int(np.argmax(share))]
    return ModeCluster(modes, float(np.mean(freqs_hz)), (float(freqs_hz.min()), float(freqs_hz.max())), family,
                       dict(zip(FAMILIES, share.tolist(), strict=True)),
                       subspace_pattern(arm_amplitudes(frame, shapes, family), arm_share), tuple(arm_share.tolist()))


def clusters_from_shapes(frame: Frame, freqs_hz: np.ndarray, shapes: np.ndarray) -> list[ModeCluster]:
    """The clusters (:func:`cluster_bounds`) of modes with ascending frequencies [Hz] (n,) and M-orthonormal
    shapes (n, n_nodes, 6): frequency, family and arm shares from the strain energy summed over each; a cluster
    cut by the end of the list is described as given (:func:`complete_mode_shapes` avoids that)."""
    energies = _shape_energies(frame, shapes)
    return [_describe_cluster(frame, freqs_hz[a:b], shapes[a:b], (a + 1, b), energies[a:b].sum(axis=0))
            for a, b in cluster_bounds(freqs_hz, rigid_below_hz(frame))]


def frame_clusters(frame: Frame, n_modes: int = 12) -> list[ModeCluster]:
    """The clusters of the lowest ``n_modes`` modes, the last one completed (rigid-body modes first when the
    hub is free)."""
    return clusters_from_shapes(frame, *complete_mode_shapes(frame, n_modes))


def static_deflection(frame: Frame, node: int, force_n: np.ndarray) -> np.ndarray:
    """Six DOFs of every node (n_nodes, 6) under a static ``force_n`` (3 components, global) at ``node``.

    Needs a clamped hub (a free frame has no static equilibrium under a net force).
    """
    if frame.free_hub:
        raise ValueError("static_deflection needs hub = clamped (a free frame accelerates under a net force)")
    f_full = np.zeros(frame.transform.shape[0])
    f_full[DOFS_PER_NODE * node:DOFS_PER_NODE * node + 3] = force_n
    q = np.linalg.solve(frame.stiffness, frame.transform.T @ f_full)
    return frame.full(q)


def modal_summary(spec: FrameSpec, n_modes: int = 16) -> dict:
    """JSON-ready modal analysis of ``spec``: each mode's frequency [Hz] (a free frame's rigid-body modes at
    their exact 0 Hz; the computed ones are round-off, 0–0.02 Hz) and each cluster's (:class:`ModeCluster`)
    frequency, family, arm pattern and energy shares, for at least ``n_modes`` modes: the cluster that mode
    ``n_modes`` falls in is completed (:func:`complete_mode_shapes`)."""
    frame = build_frame(spec)
    freqs, shapes = complete_mode_shapes(frame, n_modes)
    return {"hub": spec.hub, "beam": spec.beam, "n_arms": spec.n_arms, "n_elements_per_arm": spec.n_elements,
            "n_modes_requested": n_modes,
            "freq_hz": np.where(freqs < rigid_below_hz(frame), 0.0, freqs).tolist(),
            "clusters": [c.to_json() for c in clusters_from_shapes(frame, freqs, shapes)]}
