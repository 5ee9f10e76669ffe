"""The one-arm harvester model: FE mesh → coupled system (K, M, Rayleigh damping, Θ, C_p, modal basis).

Build once with :func:`build_model`; solvers in :mod:`piezonav.harvest.coupled.arm_solvers` reuse its modal basis, so
frequency sweeps cost O(n_freq · n_modes) after one eigen-decomposition.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from piezonav.harvest.coupled.piezo import capacitance_f, coupling_vector
from piezonav.harvest.coupled.system import CoupledSystem, modal_basis
from piezonav.harvest.inputs.spec import HarvesterSpec
from piezonav.harvest.structure.arm_mesh import Mesh, assemble, build_mesh
from piezonav.harvest.structure.damping import damping_ratios, rayleigh_coefficients


@dataclass(frozen=True)
class HarvesterModel:
    """One arm (+ optional patch): its mesh and the :class:`~piezonav.harvest.coupled.system.CoupledSystem` it
    assembles to (one patch, or none), with the arm's names for the system's parts.

    ``omegas_rad_s`` short-circuit natural frequencies; ``modes`` mass-normalised (Φᵀ M Φ = I);
    ``zetas`` modal damping ratios implied by the Rayleigh fit; ``theta`` coupling vector [N/V] (zero
    without a patch); ``capacitance_f`` C_p [F] (nan without a patch).
    """

    spec: HarvesterSpec
    mesh: Mesh
    system: CoupledSystem

    @property
    def stiffness(self) -> np.ndarray:
        return self.system.stiffness

    @property
    def mass(self) -> np.ndarray:
        return self.system.mass

    @property
    def omegas_rad_s(self) -> np.ndarray:
        return self.system.modal[0]

    @property
    def modes(self) -> np.ndarray:
        return self.system.modal[1]

    @property
    def alpha(self) -> float:
        return self.system.alpha

    @property
    def beta(self) -> float:
        return self.system.beta

    @property
    def theta(self) -> np.ndarray:
        return self.system.theta[:, 0] if self.has_patch else np.zeros(self.mesh.n_free_dofs)

    @property
    def capacitance_f(self) -> float:
        return float(self.system.capacitance_f[0]) if self.has_patch else float("nan")

    @property
    def freqs_hz(self) -> np.ndarray:
        return self.omegas_rad_s / (2 * np.pi)

    @property
    def zetas(self) -> np.ndarray:
        return damping_ratios(self.alpha, self.beta, self.omegas_rad_s)

    @property
    def damping(self) -> np.ndarray:
        """Rayleigh damping matrix C = αM + βK [N·s/m]."""
        return self.system.damping

    @property
    def has_patch(self) -> bool:
        return self.spec.patch is not None

    @property
    def tip_dof(self) -> int:
        return self.mesh.free_dof(len(self.mesh.nodes_m) - 1)


def build_model(spec: HarvesterSpec) -> HarvesterModel:
    """Mesh, assemble, solve the eigenproblem K φ = ω² M φ and fit Rayleigh damping."""
    mesh = build_mesh(spec.arm, spec.patch, spec.n_elements)
    k, m = assemble(mesh)
    if max(spec.damping.modes) > k.shape[0]:
        raise ValueError(
            f"damping.modes {spec.damping.modes} exceed the {k.shape[0]} modes of a "
            f"{mesh.n_elements}-element mesh; allowed modes ≤ {k.shape[0]}"
        )
    omegas, modes = modal_basis(k, m)
    i, j = (mode - 1 for mode in spec.damping.modes)
    alpha, beta = rayleigh_coefficients(spec.damping.zeta, omegas[i] / (2 * np.pi), omegas[j] / (2 * np.pi))
    if spec.patch is None:
        theta, cp = np.zeros((mesh.n_free_dofs, 0)), np.zeros(0)
    else:
        theta, cp = coupling_vector(mesh, spec.patch)[:, None], np.array([capacitance_f(spec.patch)])
    return HarvesterModel(spec, mesh, CoupledSystem(k, m, alpha, beta, theta, cp, basis=(omegas, modes)))
