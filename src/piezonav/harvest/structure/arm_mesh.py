"""The one-arm model's mesh: node stations, sections, assembly of the Euler-Bernoulli elements, field recovery.

Two DOF per node (transverse displacement v [m], rotation θ = dv/dx [rad]) of
:mod:`piezonav.harvest.structure.beam_elements`. The arm is clamped at node 0, so the free DOFs are all but the
first two. Nodes are placed at patch edges (:func:`~piezonav.harvest.structure.stations.node_stations`) so each
element is either wholly bare or wholly covered.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from piezonav.harvest.inputs.spec import ArmSpec, PatchSpec
from piezonav.harvest.structure.beam_elements import element_mass, element_stiffness
from piezonav.harvest.structure.section import ArmSection, section_properties
from piezonav.harvest.structure.stations import node_stations

N_CLAMPED_DOFS = 2


@dataclass(frozen=True)
class Mesh:
    """Node positions ``nodes_m`` (hub at 0) and one :class:`ArmSection` per element."""

    nodes_m: np.ndarray
    sections: tuple[ArmSection, ...]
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
    """Uniform mesh of ``n_elements`` plus nodes at the patch edges (:func:`node_stations`)."""
    nodes = node_stations(arm.length_m, n_elements, () if patch is None else (patch.start_m, patch.end_m))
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
