"""Motor excitation: the harmonic tip loads (vertical force, bending moment) at a given motor speed.

``paper`` convention (Table 2): one vertical tip force at the blade-passing frequency
f_bp = RPM·n_blades/60, F = m·r·(2π f_bp)². A real static imbalance, however, rotates in the rotor plane at
the shaft frequency and does not bend the arm out of plane; the ``physical`` convention therefore puts
the dynamic-imbalance moment M₁ = m·r·h·(2π·RPM/60)² at 1× shaft and the thrust ripple c_k·T(RPM),
T = T_hover·(RPM/RPM_hover)², at k·f_bp (see :class:`~piezonav.harvest.inputs.spec.ExcitationSpec`).
"""

from __future__ import annotations

import numpy as np

from piezonav.harvest.inputs.spec import ExcitationSpec


def blade_pass_hz(rpm: np.ndarray, n_blades: int) -> np.ndarray:
    """Blade-passing frequency RPM·n_blades/60 [Hz]."""
    return np.asarray(rpm, float) * n_blades / 60.0


def imbalance_force_n(spec: ExcitationSpec, freq_hz: np.ndarray) -> np.ndarray:
    """Rotating-imbalance force m·r·(2πf)² [N] at frequency ``freq_hz``."""
    return spec.imbalance_mass_kg * spec.imbalance_radius_m * (2 * np.pi * np.asarray(freq_hz, float)) ** 2


def check_rpm(rpm: np.ndarray) -> np.ndarray:
    """RPM as a flat float array; ``ValueError`` unless every value is finite and > 0."""
    r = np.asarray(rpm, float).ravel()
    if r.size == 0 or np.any(~np.isfinite(r)) or np.any(r <= 0):
        raise ValueError(f"rpm must be finite and > 0, got {np.asarray(rpm).tolist()!r}")
    return r


def harmonic_names(spec: ExcitationSpec) -> tuple[str, ...]:
    """The names of :func:`harmonics`' columns, as the frame's rotor tones name them."""
    if spec.convention == "paper":
        return ("paper imbalance (vertical, blade pass)",)
    return ("imbalance", *(f"thrust ripple ×{k}" for k in range(1, len(spec.blade_pass_coefficients) + 1)))


def harmonics(spec: ExcitationSpec, rpm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frequencies [Hz], vertical tip-force amplitudes [N] and tip bending-moment amplitudes [N·m] of every
    harmonic, each shape (n_rpm, n_harmonics)."""
    r = check_rpm(rpm)
    f_bp = blade_pass_hz(r, spec.n_blades)
    if spec.convention == "paper":
        force = imbalance_force_n(spec, f_bp)[:, None]
        return f_bp[:, None], force, np.zeros_like(force)
    f_shaft = r / 60.0
    thrust = spec.hover_thrust_n * (r / spec.hover_rpm) ** 2
    k = np.arange(1, len(spec.blade_pass_coefficients) + 1)
    freqs = np.column_stack([f_shaft, f_bp[:, None] * k])
    forces = np.column_stack([np.zeros_like(r), thrust[:, None] * np.asarray(spec.blade_pass_coefficients)])
    moments = np.zeros_like(forces)
    moments[:, 0] = imbalance_force_n(spec, f_shaft) * spec.imbalance_height_m
    return freqs, forces, moments
