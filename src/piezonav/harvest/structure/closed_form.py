"""Closed-form references: uniform Euler-Bernoulli cantilever and Erturk & Inman's harvester FRF.

- Cantilever eigenvalues βᵣL are the roots of 1 + cos βL·cosh βL = 0, found numerically (Brent) in the
  brackets ((r − ½)π ± ½); ω_r = (βᵣL)²·√(EI / (ρA L⁴)).
- Mode shapes (mass-normalised, ∫ρA φ² dx = 1):
  φ_r(x) = [cosh βx − cos βx − σ_r(sinh βx − sin βx)] / √(ρA L),  σ_r = (sinh βL − sin βL)/(cosh βL + cos βL).
- Erturk & Inman (2008, J. Vib. Acoust. 130:041002; 2009, Smart Mater. Struct. 18:025009): for a
  uniform cantilever fully covered by a piezo layer under base acceleration a_b e^{jωt}, the steady
  voltage is

      V = Σ_r (−jω κ_r γ_r a_b / D_r) / (1/R + jωC_p + Σ_r jω κ_r χ_r / D_r),
      D_r = ω_r² − ω² + 2jζ_r ω_r ω,  γ_r = −ρA ∫φ_r dx,  κ_r = χ_r = ϑ φ_r'(L),

  with ϑ the coupling per unit curvature (e31·b_p·y_c) and C_p the patch capacitance.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from piezonav.validation import require_int_range


def cantilever_eigenvalues(n_modes: int) -> np.ndarray:
    """βᵣL for r = 1…n_modes, roots of 1 + cos x · cosh x = 0 (dimensionless)."""
    require_int_range("n_modes", n_modes, 1, 200)

    def char(x: float) -> float:  # scaled by 1/cosh to stay finite for large x
        return 1.0 / np.cosh(x) + np.cos(x)

    return np.array([brentq(char, (r - 0.5) * np.pi - 0.5, (r - 0.5) * np.pi + 0.5, xtol=1e-14) for r in range(1, n_modes + 1)])


def cantilever_frequencies_hz(
    flexural_rigidity_n_m2: float, mass_per_length_kg_m: float, length_m: float, n_modes: int
) -> np.ndarray:
    """Natural frequencies f_r = (βᵣL)²/(2π)·√(EI/(ρA L⁴)) [Hz] of a uniform clamped-free beam."""
    beta_l = cantilever_eigenvalues(n_modes)
    return beta_l**2 / (2 * np.pi) * np.sqrt(flexural_rigidity_n_m2 / (mass_per_length_kg_m * length_m**4))


def cantilever_mode_shapes(
    x_m: np.ndarray, mass_per_length_kg_m: float, length_m: float, n_modes: int, derivative: int = 0
) -> np.ndarray:
    """Mass-normalised mode shapes (or their ``derivative``-th x-derivative) at ``x_m``, shape (n_x, n_modes)."""
    beta_l = cantilever_eigenvalues(n_modes)
    beta = beta_l / length_m
    sigma = (np.sinh(beta_l) - np.sin(beta_l)) / (np.cosh(beta_l) + np.cos(beta_l))
    bx = np.outer(np.atleast_1d(x_m), beta)
    # Derivatives cycle: d/dx cosh = β sinh, cos → −β sin, sinh → β cosh, sin → β cos.
    ch, c, sh, s = np.cosh(bx), np.cos(bx), np.sinh(bx), np.sin(bx)
    table = {
        0: (ch - c) - sigma * (sh - s),
        1: (sh + s) - sigma * (ch - c),
        2: (ch + c) - sigma * (sh + s),
        3: (sh - s) - sigma * (ch + c),
    }
    if derivative not in table:
        raise ValueError(f"derivative must be 0..3, got {derivative!r}")
    return table[derivative] * beta**derivative / np.sqrt(mass_per_length_kg_m * length_m)


def erturk_inman_voltage_frf(
    freqs_hz: np.ndarray,
    *,
    flexural_rigidity_n_m2: float,
    mass_per_length_kg_m: float,
    length_m: float,
    coupling_n_per_v: float,
    capacitance_f: float,
    load_ohm: float,
    zetas: np.ndarray,
    base_accel_m_s2: float = 1.0,
) -> np.ndarray:
    """Complex voltage amplitude [V] of a fully covered uniform cantilever under base acceleration.

    ``coupling_n_per_v`` is ϑ = e31·b_p·y_c; ``zetas`` one modal damping ratio per retained mode.
    """
    zetas = np.asarray(zetas, float)
    n = len(zetas)
    beta_l = cantilever_eigenvalues(n)
    wr = beta_l**2 * np.sqrt(flexural_rigidity_n_m2 / (mass_per_length_kg_m * length_m**4))
    sigma = (np.sinh(beta_l) - np.sin(beta_l)) / (np.cosh(beta_l) + np.cos(beta_l))
    norm = 1.0 / np.sqrt(mass_per_length_kg_m * length_m)
    # ∫₀ᴸ φ_r dx in closed form, and φ_r'(L).
    integral = norm * length_m / beta_l * (np.sinh(beta_l) - np.sin(beta_l) - sigma * (np.cosh(beta_l) + np.cos(beta_l) - 2))
    slope_tip = cantilever_mode_shapes(np.array([length_m]), mass_per_length_kg_m, length_m, n, derivative=1)[0]
    gamma = -mass_per_length_kg_m * integral * base_accel_m_s2
    chi = coupling_n_per_v * slope_tip
    w = 2 * np.pi * np.atleast_1d(np.asarray(freqs_hz, float))[:, None]
    d = wr**2 - w**2 + 2j * zetas * wr * w
    num = np.sum(-1j * w * chi * gamma / d, axis=1)
    den = 1.0 / load_ohm + 1j * w[:, 0] * capacitance_f + np.sum(1j * w * chi**2 / d, axis=1)
    return num / den
