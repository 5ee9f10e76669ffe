"""Electromechanical coupling of a bonded piezo layer: the one formula both models place on their DOFs.

The 31-mode enthalpy term ∫ e31·ε·E₃ dV with E₃ = −V/t_p uniform through a layer of width b_p poled along its
surface's outward normal (sign p = ±1, :data:`~piezonav.harvest.inputs.spec.OUTWARD_NORMAL`; the section
carries it, :attr:`~piezonav.harvest.structure.section.ArmSection.piezo_offsets_m`) gives the charge
per unit length and unit mean strain of its mid-plane, p·e31·b_p [C/m = N/V per unit strain and length]
(:func:`strain_coupling`). Bending alone at distance z from the neutral axis strains it by z·κ, so per unit
curvature ϑ = p·e31·b_p·z [N·m/V]; the layer's capacitance at constant strain is C_p = ε33ˢ·b_p·L_p/t_p
(:func:`layer_capacitance_f`). Erturk & Inman, *Piezoelectric Energy Harvesting* (2011), §3.2 and §6.1:

    (K − ω²M + jωC) U − Θ V = F
    jω Θᵀ U + (jω C_p + 1/R_L) V = 0

The one-arm model (:func:`coupling_vector`): the curvature integrated over the patch is the slope difference at
its ends, so Θ has +ϑ on the rotation DOF of the patch's end node and −ϑ on its start node; a bimorph's two
layers, poled oppositely and wired in parallel, add their ϑ and their C_p. The frame places p·e31·b_p·L_p on its
mid-plane strain operator (:func:`piezonav.harvest.coupled.frame_coupled.patch_coupling`).
"""

from __future__ import annotations

import numpy as np

from piezonav.harvest.inputs.materials import PiezoMaterial
from piezonav.harvest.inputs.spec import PatchSpec
from piezonav.harvest.structure.arm_mesh import Mesh


def strain_coupling(material: PiezoMaterial, width_m: float, poling: float) -> float:
    """p·e31·b_p [N/V per unit mean strain and unit length] of a layer with poling sign ``poling`` (±1, its
    surface's outward normal); × z [m] it is ϑ per unit curvature [N·m/V]."""
    if poling not in (1.0, -1.0):
        raise ValueError(f"poling must be +1 or -1 (the surface's outward normal), got {poling!r}")
    return poling * material.e31_c_m2 * width_m


def layer_capacitance_f(material: PiezoMaterial, width_m: float, length_m: float, thickness_m: float) -> float:
    """C_p = ε33ˢ·b_p·L_p/t_p [F]: one layer at constant strain."""
    return material.permittivity_s_f_m * width_m * length_m / thickness_m


def coupling_vector(mesh: Mesh, patch: PatchSpec) -> np.ndarray:
    """Θ on the one-arm model's free DOFs [N/V]."""
    covered = np.flatnonzero(mesh.patch_elements)
    start_node, end_node = covered[0], covered[-1] + 1
    section = mesh.sections[covered[0]]
    theta_per_curvature = sum(strain_coupling(patch.material, patch.width_m, poling) * z
                              for z, poling in section.piezo_offsets_m)
    theta = np.zeros(mesh.n_free_dofs)
    theta[mesh.free_dof(end_node, rotation=True)] += theta_per_curvature
    if start_node > 0:  # a patch flush with the clamp: θ(0) = 0 is not a DOF
        theta[mesh.free_dof(start_node, rotation=True)] -= theta_per_curvature
    return theta


def capacitance_f(patch: PatchSpec) -> float:
    """Patch capacitance at constant strain [F] (both layers of a bimorph, in parallel)."""
    layer = layer_capacitance_f(patch.material, patch.width_m, patch.length_m, patch.thickness_m)
    return len(patch.surfaces) * layer
