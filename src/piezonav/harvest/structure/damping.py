"""Rayleigh damping C = αM + βK, the one fit used by the arm and the frame.

A mode at ω has the damping ratio ζ(ω) = α/(2ω) + βω/2; the fit makes it ``zeta`` at two chosen frequencies
(Chopra, *Dynamics of Structures*, 4th ed. 2012, §11.4.1), and between them ζ(ω) < zeta.
"""

from __future__ import annotations

import math

import numpy as np

from piezonav.validation import require_range


def rayleigh_coefficients(zeta: float, f1_hz: float, f2_hz: float) -> tuple[float, float]:
    """(α [1/s], β [s]) giving damping ratio ``zeta`` at f1 and f2 [Hz] (equal f: the single-mode fit)."""
    require_range("damping.zeta", zeta, 0.0, 1.0, closed=False)
    w1, w2 = 2 * math.pi * f1_hz, 2 * math.pi * f2_hz
    return 2 * zeta * w1 * w2 / (w1 + w2), 2 * zeta / (w1 + w2)


def damping_ratios(alpha: float, beta: float, omegas_rad_s: np.ndarray) -> np.ndarray:
    """ζ_r = α/(2ω_r) + βω_r/2 of modes at ``omegas_rad_s`` under C = αM + βK."""
    return alpha / (2 * omegas_rad_s) + beta * omegas_rad_s / 2
