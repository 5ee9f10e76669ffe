"""Solvers on an assembled :class:`~piezonav.harvest.coupled.arm_model.HarvesterModel`: the arm's loads, its coupled
response (the :class:`~piezonav.harvest.coupled.system.CoupledSystem`'s modal solve, O(n_freq · n_modes) after one
eigen-decomposition), fields along the arm, open-circuit frequencies and power against load. Every result carries
its energy balance: ½·Re(jω Fᴴ U) = ½ω² Uᴴ C U + |V|²/(2R_L).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from piezonav.harvest.coupled.arm_model import HarvesterModel
from piezonav.harvest.coupled.system import balance_error
from piezonav.harvest.structure.arm_mesh import field_operator, translational_influence


@dataclass(frozen=True)
class HarmonicResult:
    """Steady-state complex amplitudes at ``freqs_hz`` (shape (n,)).

    ``displacement`` (n, n_dof) [m, rad], ``voltage_v`` (n,) [V] (amplitude), ``force`` (n, n_dof) [N].
    Powers are time averages [W].
    """

    freqs_hz: np.ndarray
    displacement: np.ndarray
    voltage_v: np.ndarray
    force: np.ndarray
    load_ohm: float
    input_power_w: np.ndarray
    damping_power_w: np.ndarray

    @property
    def omega_rad_s(self) -> np.ndarray:
        return 2 * np.pi * self.freqs_hz

    @property
    def power_w(self) -> np.ndarray:
        """Time-averaged electrical power into the load, |V|²/(2R_L) [W]."""
        if np.isinf(self.load_ohm):
            return np.zeros_like(self.freqs_hz)
        return np.abs(self.voltage_v) ** 2 / (2 * self.load_ohm)

    @property
    def current_a(self) -> np.ndarray:
        """Load current amplitude V/R_L [A]."""
        return self.voltage_v / self.load_ohm

    @property
    def energy_balance_error(self) -> np.ndarray:
        """|P_in − P_damping − P_electrical| / P_in (:func:`~piezonav.harvest.coupled.system.balance_error`)."""
        return balance_error(self.input_power_w, self.damping_power_w, self.power_w)


def solve_harmonic(model: HarvesterModel, freqs_hz: np.ndarray, force: np.ndarray) -> HarmonicResult:
    """Coupled steady-state response (the system's modal solve, the patch on ``spec.load_ohm``).

    ``force``: (n_dof,) amplitude vector used at every frequency, or (n_freq, n_dof) one per frequency.
    """
    freqs = np.atleast_1d(np.asarray(freqs_hz, float))
    f = np.broadcast_to(np.asarray(force, float), (len(freqs), model.mesh.n_free_dofs))
    sol = model.system.solve_modal(freqs, f, model.spec.load_ohm)
    v = sol.voltages_v[:, 0] if model.has_patch else np.zeros(len(freqs), complex)
    return HarmonicResult(sol.freqs_hz, sol.displacement, v, np.array(f), model.spec.load_ohm, sol.input_power_w,
                          sol.damping_power_w)


def tip_force_vector(model: HarvesterModel, amplitude_n: float = 1.0) -> np.ndarray:
    """Transverse point force at the tip [N] as a free-DOF vector."""
    f = np.zeros(model.mesh.n_free_dofs)
    f[model.tip_dof] = amplitude_n
    return f


def tip_load_vectors(model: HarvesterModel, forces_n: np.ndarray, moments_n_m: np.ndarray) -> np.ndarray:
    """Free-DOF load vectors (…, n_dof) of tip forces [N] and tip bending moments [N·m] (same shapes)."""
    f = np.zeros(np.shape(forces_n) + (model.mesh.n_free_dofs,))
    f[..., model.tip_dof] = forces_n
    f[..., model.tip_dof + 1] = moments_n_m
    return f


def base_force_vector(model: HarvesterModel, base_accel_m_s2: float = 1.0) -> np.ndarray:
    """Effective load −M·r·a_b [N] of a hub translation with acceleration amplitude a_b (relative coords)."""
    return -model.mass @ translational_influence(model.mesh) * base_accel_m_s2


@dataclass(frozen=True)
class AlongArm:
    """Fields along the arm at ``x_m`` for each frequency (arrays (n_freq, n_x), complex amplitudes).

    ``surface_strain`` is the bending strain at the arm's upper surface, −(h/2 − ȳ)·κ [-].
    """

    x_m: np.ndarray
    displacement_m: np.ndarray
    slope_rad: np.ndarray
    curvature_1_m: np.ndarray
    surface_strain: np.ndarray


def along_arm(model: HarvesterModel, result: HarmonicResult, x_m: np.ndarray) -> AlongArm:
    """Displacement, slope, curvature and surface strain from the FE solution's own interpolation."""
    x = np.atleast_1d(np.asarray(x_m, float))
    mesh = model.mesh
    v, s, k = (result.displacement @ field_operator(mesh, x, n).T for n in (0, 1, 2))
    element = np.clip(np.searchsorted(mesh.nodes_m, x, side="right") - 1, 0, mesh.n_elements - 1)
    neutral = np.array([mesh.sections[e].neutral_axis_m for e in element])
    strain = -(0.5 * model.spec.arm.thickness_m - neutral) * k
    return AlongArm(x, v, s, k, strain)


def open_circuit_frequencies_hz(model: HarvesterModel, n_modes: int = 6) -> np.ndarray:
    """Natural frequencies with the electrodes open (R → ∞): K + ΘΘᵀ/C_p stiffens the covered modes."""
    if not model.has_patch:
        return model.freqs_hz[:n_modes]
    k_oc = model.stiffness + np.outer(model.theta, model.theta) / model.capacitance_f
    w2 = scipy.linalg.eigh(k_oc, model.mass, eigvals_only=True, subset_by_index=[0, n_modes - 1])
    return np.sqrt(w2) / (2 * np.pi)


def power_vs_load(model: HarvesterModel, freqs_hz: np.ndarray, force: np.ndarray, loads_ohm: np.ndarray) -> np.ndarray:
    """Time-averaged power [W], shape (n_freq, n_loads), for many loads at once (one modal solve)."""
    if not model.has_patch:
        raise ValueError("power_vs_load needs a patch")
    loads = np.atleast_1d(np.asarray(loads_ohm, float))
    if np.any(~(loads > 0)) or np.any(np.isinf(loads)):
        raise ValueError("loads_ohm must be finite and > 0")
    freqs = np.atleast_1d(np.asarray(freqs_hz, float))
    f = np.broadcast_to(np.asarray(force, float), (len(freqs), model.mesh.n_free_dofs))
    w, d, th_r, f_r = model.system.modal_terms(freqs, f)
    th = th_r[:, 0]
    a = np.sum(th * f_r / d, axis=1)[:, None]                     # Θ_rᵀ D⁻¹ f_r
    g = np.sum(th**2 / d, axis=1)[:, None]                        # Θ_rᵀ D⁻¹ Θ_r
    v = -1j * w * a / (1j * w * model.capacitance_f + 1.0 / loads[None, :] + 1j * w * g)
    return np.abs(v) ** 2 / (2 * loads[None, :])
