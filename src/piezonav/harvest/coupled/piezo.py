"""Electromechanical coupling of a bonded patch: coupling vector Θ and capacitance C_p.

For a piezo layer of width b_p whose mid-plane sits at distance y_c from the composite neutral axis, the
31-mode coupling per unit curvature is ϑ = e31·b_p·y_c [C/m = N/V]. Integrated over the patch, the
curvature reduces to the slope difference at its ends, so Θ has +ϑ on the rotation DOF of the patch's
end node and −ϑ on its start node (Erturk & Inman's discretised distributed-parameter model):

    (K − ω²M + jωC) U − Θ V = F
    jω Θᵀ U + (jω C_p + 1/R_L) V = 0

C_p = ε33^S·b_p·L_p / t_p per layer; a bimorph's two layers are wired in parallel (C_p doubles).
"""

from __future__ import annotations

import numpy as np

from piezonav.harvest.inputs.spec import PatchSpec
from piezonav.harvest.structure.fe import Mesh


def coupling_vector(mesh: Mesh, patch: PatchSpec) -> np.ndarray:
    """Θ on the free DOFs [N/V]."""
    covered = np.flatnonzero(mesh.patch_elements)
    start_node, end_node = covered[0], covered[-1] + 1
    section = mesh.sections[covered[0]]
    e31 = patch.material.e31_c_m2
    theta_per_curvature = sum(e31 * patch.width_m * y * sign for y, sign in section.piezo_offsets_m)
    theta = np.zeros(mesh.n_free_dofs)
    theta[mesh.free_dof(end_node, rotation=True)] += theta_per_curvature
    if start_node > 0:  # a patch flush with the clamp: θ(0) = 0 is not a DOF
        theta[mesh.free_dof(start_node, rotation=True)] -= theta_per_curvature
    return theta


def capacitance_f(patch: PatchSpec) -> float:
    """Patch capacitance at constant strain [F] (both layers of a bimorph, in parallel)."""
    n_layers = 2 if patch.surface == "both" else 1
    return n_layers * patch.material.permittivity_s_f_m * patch.width_m * patch.length_m / patch.thickness_m
