"""3-D beam finite elements of a multirotor X-frame: four arms joined to a hub, motors at the tips.

Each node has six DOFs (u, v, w, θx, θy, θz) in the global frame: x, y in the rotor plane, z up. An arm
element is a 2-node Euler-Bernoulli frame element (axial, torsion, bending in the rotor plane, bending out
of it; cubic Hermite bending, linear axial and torsion, consistent mass with the section's torsional
inertia). ``beam = "timoshenko"`` adds shear deformation and rotary inertia to both bendings
(:func:`piezonav.harvest.structure.fe.timoshenko_element`). Local element axes: x̂ along the arm, ẑ = global z
(out of plane), ŷ = ẑ × x̂ (in plane); the rectangular arm bends out of plane about ŷ with I = b·h³/12
and in plane about ẑ with I = h·b³/12.

The **hub** carries its mass and principal inertias at the origin. ``hub_model = "rigid"``: each arm's root
node is slaved to it by a rigid link of length ``hub_radius_m`` (u_root = u_hub + θ_hub × r,
θ_root = θ_hub). ``"members"``: the hub is elastic, beam members of its own section from the centre to
each root (spokes) and between neighbouring roots (a ring), standing for the centre plates. ``clamped``
fixes the hub's centre (the bench test, and the paper's one-arm model four times); ``free`` leaves it
flying, which adds the six rigid-body modes at 0 Hz. A motor + propeller is a lumped mass and inertia at
each tip.

The out-of-plane bending of one arm uses the same Hermite matrices as :mod:`piezonav.harvest.structure.fe`, so a
clamped frame without motor masses has each arm's out-of-plane frequencies equal to the 1-D cantilever's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg

from piezonav.harvest.inputs.frame_spec import FrameSpec
from piezonav.harvest.inputs.spec import ArmSpec
from piezonav.harvest.structure.fe import element_mass, element_stiffness, timoshenko_element
from piezonav.util import require_int_range

#: Arm index of the hub's own members (``hub_model = "members"``).
HUB_MEMBER = -1
DOFS_PER_NODE = 6
#: A free frame's modes below this are rigid-body modes [Hz] (elastic modes of an F450 arm start near 50 Hz).
RIGID_BODY_HZ = 1.0
#: Mode families by the strain energy that dominates the mode.
FAMILIES = ("out-of-plane bending", "in-plane bending", "torsion", "axial")


def rectangle_torsion_constant(b_m: float, h_m: float) -> float:
    """Saint-Venant torsion constant J of a b × h rectangle [m⁴] (Roark's Formulas, 8th ed., Table 10.7:
    J = a·c³·(1/3 − 0.21·(c/a)·(1 − c⁴/(12·a⁴))), a ≥ c the long and short sides; error < 0.5 %)."""
    a, c = max(b_m, h_m), min(b_m, h_m)
    return a * c**3 * (1.0 / 3.0 - 0.21 * (c / a) * (1.0 - c**4 / (12.0 * a**4)))


@dataclass(frozen=True)
class BeamSection:
    """Stiffnesses and inertias of one prismatic member about the arm's centroidal axis (SI units).

    With the axial strain ε = u′ − z·w″ − y·v″ (z out of plane, y across the width), a composite section
    (arm + bonded patch) couples stretching and both bendings through the first moments ∫E·z dA, ∫E·y dA
    and the product ∫E·y·z dA; a bare arm has them zero. ``kga_n`` (shear rigidity κ·G·A) and the rotary
    inertias enter the Timoshenko element only.
    """

    ea_n: float                 # axial rigidity EA [N]
    gj_n_m2: float              # torsional rigidity GJ [N·m²]
    ei_out_n_m2: float          # out-of-plane bending rigidity ∫E·z² dA [N·m²]
    ei_in_n_m2: float           # in-plane bending rigidity ∫E·y² dA [N·m²]
    rho_a_kg_m: float           # mass per length ρA [kg/m]
    rho_i_out_kg_m: float       # rotary inertia per length of out-of-plane bending ∫ρ·z² dA [kg·m]
    rho_i_in_kg_m: float        # ... of in-plane bending ∫ρ·y² dA [kg·m]
    kga_n: float                # shear rigidity κ·G·A [N] (the arm's; a thin patch's is neglected)
    width_m: float              # the arm's width b and thickness h (surface positions for strain recovery)
    thickness_m: float
    es_z_n_m: float = 0.0       # ∫E·z dA [N·m]
    es_y_n_m: float = 0.0       # ∫E·y dA [N·m]
    ei_yz_n_m2: float = 0.0     # ∫E·y·z dA [N·m²]

    @property
    def rho_ip_kg_m(self) -> float:
        """Torsional (polar) mass moment per length ∫ρ(y² + z²) dA [kg·m]."""
        return self.rho_i_out_kg_m + self.rho_i_in_kg_m

    @classmethod
    def of_arm(cls, arm: ArmSpec, poisson_ratio: float) -> BeamSection:
        """The bare arm; the shear coefficient is Cowper's for a rectangle, κ = 10(1 + ν)/(12 + 11ν)
        (J. Appl. Mech. 33, 1966)."""
        b, h = arm.width_m, arm.thickness_m
        e, rho = arm.material.youngs_modulus_pa, arm.material.density_kg_m3
        g = e / (2.0 * (1.0 + poisson_ratio))
        kappa = 10.0 * (1.0 + poisson_ratio) / (12.0 + 11.0 * poisson_ratio)
        i_out, i_in = b * h**3 / 12.0, h * b**3 / 12.0
        return cls(e * b * h, g * rectangle_torsion_constant(b, h), e * i_out, e * i_in, rho * b * h, rho * i_out,
                   rho * i_in, kappa * g * b * h, b, h)

    def with_layer(self, e_pa: float, rho_kg_m3: float, width_m: float, thickness_m: float, y_m: float,
                   z_m: float) -> BeamSection:
        """This section plus a bonded rectangular layer centred at (y, z); its torsional stiffness is
        neglected (a 0.5 mm patch on a 6 mm arm), its mass adds to ρA and to the polar inertia."""
        a = width_m * thickness_m
        i_zz = width_m * thickness_m**3 / 12.0 + a * z_m**2
        i_yy = thickness_m * width_m**3 / 12.0 + a * y_m**2
        return replace(self, ea_n=self.ea_n + e_pa * a, ei_out_n_m2=self.ei_out_n_m2 + e_pa * i_zz,
                       ei_in_n_m2=self.ei_in_n_m2 + e_pa * i_yy, rho_a_kg_m=self.rho_a_kg_m + rho_kg_m3 * a,
                       rho_i_out_kg_m=self.rho_i_out_kg_m + rho_kg_m3 * i_zz,
                       rho_i_in_kg_m=self.rho_i_in_kg_m + rho_kg_m3 * i_yy, es_z_n_m=self.es_z_n_m + e_pa * a * z_m,
                       es_y_n_m=self.es_y_n_m + e_pa * a * y_m, ei_yz_n_m2=self.ei_yz_n_m2 + e_pa * a * y_m * z_m)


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
    span = np.linspace(0.0, spec.arm.length_m, spec.n_elements + 1)
    stations = list(spec.stations_m) + [x for p in spec.patches for x in (p.start_m, p.end_m)]
    for x in stations:                        # a node at each station (snapped when within 1e-9·L of one)
        if np.min(np.abs(span - x)) > 1e-9 * spec.arm.length_m:
            span = np.sort(np.append(span, x))
        else:
            span[int(np.argmin(np.abs(span - x)))] = x
    for a, angle in enumerate(spec.arm_angles_deg):
        direction = np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle)), 0.0])
        ids = []
        for s in span:
            ids.append(len(nodes))
            nodes.append((spec.hub_radius_m + s) * direction)
        for e in range(len(span) - 1):
            mid = 0.5 * (span[e] + span[e + 1])
            covering = [p for p in spec.patches if p.arm == a and p.start_m < mid < p.end_m]
            sec = bare
            for p in covering:
                sec = sec.with_layer(p.material.youngs_modulus_pa, p.material.density_kg_m3, p.width_m, p.thickness_m,
                                     p.offset_m, p.z_m(spec.arm.thickness_m))
            if covering:
                sections.append(sec)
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


@dataclass(frozen=True)
class FrameMode:
    """One mode: frequency [Hz], its family, the share of strain energy per family, and the arm pattern."""

    freq_hz: float
    family: str                 # one of FAMILIES, or "rigid body"
    energy_share: dict          # family → fraction of the mode's strain energy
    arm_pattern: str            # how the arms move together (see :func:`arm_pattern`)
    arm_energy_share: tuple[float, ...]


def member_energies(frame: Frame, shape_full: np.ndarray) -> np.ndarray:
    """Strain energy per arm and family (n_arms × 4, FAMILIES order) of a full-DOF shape (n_nodes, 6), from
    each family's diagonal block (a composite section's small coupling energy is left out of the split;
    an elastic hub's members are not an arm's and are left out too)."""
    out = np.zeros((frame.n_arms, len(FAMILIES)))
    groups = {"out-of-plane bending": [2, 4, 8, 10], "in-plane bending": [1, 5, 7, 11], "torsion": [3, 9], "axial": [0, 6]}
    for i, j, arm, sec in frame.members:
        if arm == HUB_MEMBER:
            continue
        axes = local_axes(frame.nodes_m[i], frame.nodes_m[j])
        q = _rotation12(axes) @ np.r_[shape_full[i], shape_full[j]]
        ke, _ = element_matrices(frame.sections[sec], float(np.linalg.norm(frame.nodes_m[j] - frame.nodes_m[i])),
                                 frame.timoshenko)
        for f, name in enumerate(FAMILIES):
            idx = groups[name]
            out[arm, f] += 0.5 * q[idx] @ ke[np.ix_(idx, idx)] @ q[idx]
    return out


def arm_pattern(amplitudes: np.ndarray, energy_share: np.ndarray) -> str:
    """How four arms move together from one signed amplitude per arm (e.g. tip deflection).

    ``collective`` (all in phase), ``alternating`` (+ − + −), ``antisymmetric`` (one diagonal pair in
    opposition, + 0 − 0: the pitch/roll-like pair), ``single arm`` (one arm holds ≥ 90 % of the energy,
    which the degenerate modes of identical uncoupled arms are free to do), or ``mixed``.
    """
    if energy_share.max() >= 0.9:
        return "single arm"
    if len(amplitudes) != 4:
        return "mixed"
    a = amplitudes / (np.linalg.norm(amplitudes) or 1.0)
    patterns = {"collective": np.array([1, 1, 1, 1]) / 2, "alternating": np.array([1, -1, 1, -1]) / 2}
    scores = {name: abs(a @ p) for name, p in patterns.items()}
    pair = np.array([[1, 0, -1, 0], [0, 1, 0, -1]]) / math.sqrt(2)
    scores["antisymmetric"] = float(np.linalg.norm(pair @ a))
    best = max(scores, key=scores.get)
    return best if scores[best] ** 2 >= 0.8 else "mixed"


def natural_frequencies_hz(frame: Frame, n_modes: int = 12) -> np.ndarray:
    """The lowest ``n_modes`` natural frequencies [Hz], unclassified (cheap)."""
    require_int_range("n_modes", n_modes, 1, frame.stiffness.shape[0])
    w2 = scipy.linalg.eigh(frame.stiffness, frame.mass, eigvals_only=True, subset_by_index=(0, n_modes - 1))
    return np.sqrt(np.clip(w2, 0.0, None)) / (2 * math.pi)


def frame_mode_shapes(frame: Frame, n_modes: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies [Hz] (n,), mass-normalised shapes on every node's six DOFs (n, n_nodes, 6))."""
    require_int_range("n_modes", n_modes, 1, frame.stiffness.shape[0])
    w2, vecs = scipy.linalg.eigh(frame.stiffness, frame.mass, subset_by_index=(0, n_modes - 1))
    return np.sqrt(np.clip(w2, 0.0, None)) / (2 * math.pi), np.stack([frame.full(v) for v in vecs.T])


def frame_modes(frame: Frame, n_modes: int = 12) -> list[FrameMode]:
    """The lowest ``n_modes`` modes (rigid-body modes first when the hub is free), each classified."""
    freqs, shapes = frame_mode_shapes(frame, n_modes)
    out = []
    for f, shape in zip(freqs.tolist(), shapes, strict=True):
        energy = member_energies(frame, shape)
        total = energy.sum()
        share = energy.sum(axis=0) / total if total > 0 else np.zeros(len(FAMILIES))
        arm_share = energy.sum(axis=1) / total if total > 0 else np.zeros(frame.n_arms)
        if frame.free_hub and f < RIGID_BODY_HZ:        # no strain energy to share out
            out.append(FrameMode(f, "rigid body", dict.fromkeys(FAMILIES, 0.0), "rigid", (0.0,) * frame.n_arms))
            continue
        family = FAMILIES[int(np.argmax(share))]
        comp = {"out-of-plane bending": 2, "in-plane bending": None, "torsion": 3, "axial": None}[family]
        tips = [ids[-1] for ids in frame.arm_nodes]
        if comp is None:        # in-plane / axial: tip displacement in the rotor plane, across / along the arm
            amps = []
            for a, tip in enumerate(tips):
                axes = local_axes(frame.nodes_m[frame.arm_nodes[a][0]], frame.nodes_m[tip])
                amps.append(axes[1 if family == "in-plane bending" else 0] @ shape[tip, :3])
            amps = np.array(amps)
        else:
            amps = shape[tips, comp] if family != "torsion" else np.array(
                [local_axes(frame.nodes_m[frame.arm_nodes[a][0]], frame.nodes_m[t])[0] @ shape[t, 3:]
                 for a, t in enumerate(tips)])
        out.append(FrameMode(f, family, dict(zip(FAMILIES, share.tolist(), strict=True)),
                             arm_pattern(amps, arm_share), tuple(arm_share.tolist())))
    return out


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
    """JSON-ready modal analysis of ``spec``: frequencies, families, arm patterns, energy shares."""
    modes = frame_modes(build_frame(spec), n_modes)
    return {"hub": spec.hub, "beam": spec.beam, "n_arms": spec.n_arms, "n_elements_per_arm": spec.n_elements,
            "modes": [{"mode": i + 1, "freq_hz": m.freq_hz, "family": m.family, "arm_pattern": m.arm_pattern,
                       "energy_share": m.energy_share, "arm_energy_share": list(m.arm_energy_share)}
                      for i, m in enumerate(modes)]}
