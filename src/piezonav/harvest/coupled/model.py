"""The assembled harvester model: FE matrices, modal basis, Rayleigh damping, coupling, load.

Build once with :func:`build_model`; solvers in :mod:`piezonav.harvest.coupled.solvers` reuse its modal basis, so
frequency sweeps cost O(n_freq · n_modes) after one eigen-decomposition.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from piezonav.harvest.coupled.piezo import capacitance_f, coupling_vector
from piezonav.harvest.inputs.spec import HarvesterSpec
from piezonav.harvest.structure.damping import damping_ratios, rayleigh_coefficients
from piezonav.harvest.structure.fe import Mesh, assemble, build_mesh


@dataclass(frozen=True)
class HarvesterModel:
    """Assembled model of one arm (+ optional patch).

    ``omegas_rad_s`` short-circuit natural frequencies; ``modes`` mass-normalised (Φᵀ M Φ = I);
    ``zetas`` modal damping ratios implied by the Rayleigh fit; ``theta`` coupling vector [N/V] (zero
    without a patch); ``capacitance_f`` C_p [F] (nan without a patch).
    """

    spec: HarvesterSpec
    mesh: Mesh
    stiffness: np.ndarray
    mass: np.ndarray
    omegas_rad_s: np.ndarray
    modes: np.ndarray
    alpha: float
    beta: float
    theta: np.ndarray
    capacitance_f: float

    @property
    def freqs_hz(self) -> np.ndarray:
        return self.omegas_rad_s / (2 * np.pi)

    @property
    def zetas(self) -> np.ndarray:
        return damping_ratios(self.alpha, self.beta, self.omegas_rad_s)

    @property
    def damping(self) -> np.ndarray:
        """Rayleigh damping matrix C = αM + βK [N·s/m]."""
        return self.alpha * self.mass + self.beta * self.stiffness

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
    eigvals, modes = scipy.linalg.eigh(k, m)
    omegas = np.sqrt(np.clip(eigvals, 0.0, None))
    i, j = (mode - 1 for mode in spec.damping.modes)
    alpha, beta = rayleigh_coefficients(spec.damping.zeta, omegas[i] / (2 * np.pi), omegas[j] / (2 * np.pi))
    if spec.patch is None:
        theta, cp = np.zeros(mesh.n_free_dofs), float("nan")
    else:
        theta, cp = coupling_vector(mesh, spec.patch), capacitance_f(spec.patch)
    return HarvesterModel(spec, mesh, k, m, omegas, modes, alpha, beta, theta, cp)
