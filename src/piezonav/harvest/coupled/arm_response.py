"""Coupled response of a harvester to motor excitation at given speeds (all harmonics of each RPM).

Harmonics at different frequencies are orthogonal over a period, so time-averaged powers add; the
reported tip amplitude of a multi-harmonic response is the equal-power single-tone amplitude
√(Σ|U_k|²) (for the ``paper`` convention, simply |U|).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from piezonav.harvest.coupled.arm_model import HarvesterModel
from piezonav.harvest.coupled.arm_solvers import HarmonicResult, solve_harmonic, tip_load_vectors
from piezonav.harvest.inputs.excitation import harmonics


@dataclass(frozen=True)
class SpeedResponse:
    """Response at each of ``rpm`` (shape (n,)); per-harmonic arrays have shape (n, n_harmonics)."""

    rpm: np.ndarray
    harmonic_freqs_hz: np.ndarray
    harmonic_forces_n: np.ndarray
    harmonic_moments_n_m: np.ndarray
    harmonic: HarmonicResult

    def _per_rpm(self, a: np.ndarray) -> np.ndarray:
        return a.reshape(self.harmonic_freqs_hz.shape)

    @property
    def power_per_harmonic_w(self) -> np.ndarray:
        """Time-averaged power into the load of each harmonic [W], shape (n, n_harmonics)."""
        return self._per_rpm(self.harmonic.power_w)

    @property
    def power_w(self) -> np.ndarray:
        """Time-averaged power into the load, summed over harmonics [W]."""
        return self.power_per_harmonic_w.sum(axis=1)

    @property
    def voltage_amplitude_v(self) -> np.ndarray:
        """Equal-power single-tone voltage amplitude √(Σ|V_k|²) [V]."""
        return np.sqrt((np.abs(self._per_rpm(self.harmonic.voltage_v)) ** 2).sum(axis=1))

    def dof_amplitude(self, dof: int) -> np.ndarray:
        """Equal-power amplitude √(Σ|U_k|²) of one free DOF [m or rad]."""
        return np.sqrt((np.abs(self._per_rpm(self.harmonic.displacement[:, dof])) ** 2).sum(axis=1))

    @property
    def energy_balance_error(self) -> np.ndarray:
        """Worst relative energy-balance residual over the harmonics of each RPM."""
        return self._per_rpm(self.harmonic.energy_balance_error).max(axis=1)


def speed_response(model: HarvesterModel, rpm: np.ndarray) -> SpeedResponse:
    """Solve the coupled model for every harmonic of every motor speed in ``rpm``."""
    freqs, forces, moments = harmonics(model.spec.excitation, rpm)
    result = solve_harmonic(model, freqs.ravel(), tip_load_vectors(model, forces.ravel(), moments.ravel()))
    return SpeedResponse(np.atleast_1d(np.asarray(rpm, float)), freqs, forces, moments, result)
