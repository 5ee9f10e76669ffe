"""Euler-Bernoulli beam finite elements: mesh, element matrices, assembly, field recovery.

Two DOF per node (transverse displacement v [m], rotation θ = dv/dx [rad]); cubic Hermite shape
functions; consistent mass. The arm is clamped at node 0, so the free DOFs are all but the first two.
Nodes are placed at patch edges so each element is either wholly bare or wholly covered.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from piezonav.harvest.inputs.spec import ArmSpec, PatchSpec
from piezonav.harvest.structure.section import Section, section_properties

N_CLAMPED_DOFS = 2


def element_stiffness(ei: float, le: float) -> np.ndarray:
    """4×4 Euler-Bernoulli element stiffness [N/m, N, N·m] for DOFs (v₁, θ₁, v₂, θ₂)."""
    return (ei / le**3) * np.array(
        [
            [12.0, 6 * le, -12.0, 6 * le],
            [6 * le, 4 * le**2, -6 * le, 2 * le**2],
            [-12.0, -6 * le, 12.0, -6 * le],
            [6 * le, 2 * le**2, -6 * le, 4 * le**2],
        ]
    )


def element_mass(rho_a: float, le: float) -> np.ndarray:
    """4×4 consistent element mass [kg, kg·m, kg·m²] for DOFs (v₁, θ₁, v₂, θ₂)."""
    return (rho_a * le / 420.0) * np.array(
        [
            [156.0, 22 * le, 54.0, -13 * le],
            [22 * le, 4 * le**2, 13 * le, -3 * le**2],
            [54.0, 13 * le, 156.0, -22 * le],
            [-13 * le, -3 * le**2, -22 * le, 4 * le**2],
        ]
    )


def timoshenko_element(ei: float, kga: float, rho_a: float, rho_i: float, le: float) -> tuple[np.ndarray, np.ndarray]:
    """4×4 shear-deformable (Timoshenko) element stiffness and consistent mass for DOFs (v₁, θ₁, v₂, θ₂).

    θ is the section rotation (no longer v′: the shear strain is v′ − θ). With Φ = 12·EI/(κGA·ℓ²) the
    interpolation solves the static Timoshenko equations exactly, so a tip-loaded cantilever deflects
    PL³/3EI + PL/κGA on any mesh. The mass has the translational part ρA (shear-dependent cubic shape
    functions) and the rotary inertia ρI. Przemieniecki, *Theory of Matrix Structural Analysis* (1968),
    §5.6 and §11.7; Φ → 0 and ρI = 0 give :func:`element_stiffness` and :func:`element_mass`.
    """
    phi = 12.0 * ei / (kga * le**2)
    k = (ei / ((1 + phi) * le**3)) * np.array(
        [
            [12.0, 6 * le, -12.0, 6 * le],
            [6 * le, (4 + phi) * le**2, -6 * le, (2 - phi) * le**2],
            [-12.0, -6 * le, 12.0, -6 * le],
            [6 * le, (2 - phi) * le**2, -6 * le, (4 + phi) * le**2],
        ]
    )
    a = 13 / 35 + 7 * phi / 10 + phi**2 / 3
    b = (11 / 210 + 11 * phi / 120 + phi**2 / 24) * le
    c = 9 / 70 + 3 * phi / 10 + phi**2 / 6
    d = (13 / 420 + 3 * phi / 40 + phi**2 / 24) * le
    e = (1 / 105 + phi / 60 + phi**2 / 120) * le**2
    f = (1 / 140 + phi / 60 + phi**2 / 120) * le**2
    m_t = (rho_a * le / (1 + phi) ** 2) * np.array([[a, b, c, -d], [b, e, d, -f], [c, d, a, -b], [-d, -f, -b, e]])
    g = (1 / 10 - phi / 2) * le
    h = (2 / 15 + phi / 6 + phi**2 / 3) * le**2
    r = (1 / 30 + phi / 6 - phi**2 / 6) * le**2
    m_r = (rho_i / ((1 + phi) ** 2 * le)) * np.array(
        [[6 / 5, g, -6 / 5, g], [g, h, -g, -r], [-6 / 5, -g, 6 / 5, -g], [g, -r, -g, h]]
    )
    return k, m_t + m_r


@dataclass(frozen=True)
class Mesh:
    """Node positions ``nodes_m`` (hub at 0) and one :class:`Section` per element."""

    nodes_m: np.ndarray
    sections: tuple[Section, ...]
    patch_elements: np.ndarray  # bool, element covered by the patch

    @property
    def n_elements(self) -> int:
        return len(self.nodes_m) - 1

    @property
    def n_free_dofs(self) -> int:
        return 2 * len(self.nodes_m) - N_CLAMPED_DOFS

    def node_index(self, x_m: float) -> int:
        """Index of the node at ``x_m`` (exact up to 1e-9 m), else ``ValueError``."""
        i = int(np.argmin(np.abs(self.nodes_m - x_m)))
        if abs(self.nodes_m[i] - x_m) > 1e-9:
            raise ValueError(f"no mesh node at x = {x_m} m")
        return i

    def free_dof(self, node: int, rotation: bool = False) -> int:
        """Index into the free-DOF vector of node ``node``'s displacement (or rotation)."""
        if node == 0:
            raise ValueError("node 0 is clamped and has no free DOF")
        return 2 * node + int(rotation) - N_CLAMPED_DOFS


def build_mesh(arm: ArmSpec, patch: PatchSpec | None, n_elements: int) -> Mesh:
    """Uniform mesh of ``n_elements`` plus nodes at the patch edges (snapped if within 1e-6·L)."""
    nodes = np.linspace(0.0, arm.length_m, n_elements + 1)
    if patch is not None:
        tol = 1e-6 * arm.length_m
        for edge in (patch.start_m, patch.end_m):
            i = int(np.argmin(np.abs(nodes - edge)))
            if abs(nodes[i] - edge) <= tol:
                nodes[i] = edge if 0 < i < len(nodes) - 1 else nodes[i]
            else:
                nodes = np.sort(np.append(nodes, edge))
    mids = 0.5 * (nodes[1:] + nodes[:-1])
    covered = np.zeros(len(mids), bool) if patch is None else (mids > patch.start_m) & (mids < patch.end_m)
    bare, composite = section_properties(arm), section_properties(arm, patch)
    sections = tuple(composite if c else bare for c in covered)
    return Mesh(nodes, sections, covered)


def assemble(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Global stiffness and consistent mass on the free DOFs (clamp removed), shape (n, n)."""
    n_dof = 2 * len(mesh.nodes_m)
    k = np.zeros((n_dof, n_dof))
    m = np.zeros((n_dof, n_dof))
    lengths = np.diff(mesh.nodes_m)
    for e, (le, sec) in enumerate(zip(lengths, mesh.sections, strict=True)):
        dofs = slice(2 * e, 2 * e + 4)
        k[dofs, dofs] += element_stiffness(sec.flexural_rigidity_n_m2, le)
        m[dofs, dofs] += element_mass(sec.mass_per_length_kg_m, le)
    free = slice(N_CLAMPED_DOFS, None)
    return k[free, free], m[free, free]


def field_operator(mesh: Mesh, x_m: np.ndarray, derivative: int) -> np.ndarray:
    """Matrix B (len(x), n_free) with B·U = d^k v/dx^k at ``x_m`` from the Hermite interpolation.

    ``derivative``: 0 displacement [m], 1 slope [rad], 2 curvature [1/m] (exact within each element:
    linear for cubic elements).
    """
    x = np.atleast_1d(np.asarray(x_m, float))
    nodes = mesh.nodes_m
    if np.any(x < nodes[0] - 1e-12) or np.any(x > nodes[-1] + 1e-12):
        raise ValueError(f"x_m must lie on the arm [0, {nodes[-1]}] m")
    e = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, len(nodes) - 2)
    le = nodes[e + 1] - nodes[e]
    s = (x - nodes[e]) / le
    if derivative == 0:
        n = np.stack([1 - 3 * s**2 + 2 * s**3, le * (s - 2 * s**2 + s**3), 3 * s**2 - 2 * s**3, le * (s**3 - s**2)], 1)
    elif derivative == 1:
        n = np.stack([(-6 * s + 6 * s**2) / le, 1 - 4 * s + 3 * s**2, (6 * s - 6 * s**2) / le, 3 * s**2 - 2 * s], 1)
    elif derivative == 2:
        n = np.stack([(-6 + 12 * s) / le**2, (-4 + 6 * s) / le, (6 - 12 * s) / le**2, (6 * s - 2) / le], 1)
    else:
        raise ValueError(f"derivative must be 0, 1 or 2, got {derivative!r}")
    b = np.zeros((len(x), 2 * len(nodes)))
    rows = np.arange(len(x))[:, None]
    b[rows, 2 * e[:, None] + np.arange(4)] = n
    return b[:, N_CLAMPED_DOFS:]


def translational_influence(mesh: Mesh) -> np.ndarray:
    """Rigid-body influence vector of a unit hub translation on the free DOFs (1 on v, 0 on θ)."""
    r = np.zeros(mesh.n_free_dofs)
    r[0::2] = 1.0
    return r
