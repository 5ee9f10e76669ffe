"""A motor's tones: every harmonic load it puts on its arm tip at given speeds, from one
:class:`~piezonav.harvest.inputs.spec.ExcitationSpec` (sources and conventions there).

:func:`motor_tones` is the one generator: the whole load (force and moment, three components each) in the
motor's axes — 1 and 2 in the rotor plane, 3 up along the rotor axis. A tone is Re{F̂ e^{iωt}}; a vector
rotating at +Ω with spin s (+1 counter-clockwise seen from above) is (1, −i·s, 0): axis 1 leads and is the
phase reference. The four-arm frame applies the whole load at each tip with each rotor's phase and spin
(:func:`piezonav.harvest.coupled.frame_coupled.rotor_tones`); the one-arm model takes the out-of-plane part
(:func:`harmonics`): the vertical force and the moment about its bending axis, an in-plane axis taken as axis 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from piezonav.harvest.inputs.spec import ExcitationSpec

#: The name of the ``paper`` convention's one tone.
PAPER_TONE = "paper imbalance (vertical, blade pass)"


def blade_pass_hz(rpm: np.ndarray, n_blades: int) -> np.ndarray:
    """Blade-passing frequency RPM·n_blades/60 [Hz]."""
    return np.asarray(rpm, float) * n_blades / 60.0


def check_rpm(rpm: np.ndarray) -> np.ndarray:
    """RPM as a flat float array; ``ValueError`` unless every value is finite and > 0."""
    r = np.asarray(rpm, float).ravel()
    if r.size == 0 or np.any(~np.isfinite(r)) or np.any(r <= 0):
        raise ValueError(f"rpm must be finite and > 0, got {np.asarray(rpm).tolist()!r}")
    return r


def harmonic_names(spec: ExcitationSpec) -> tuple[str, ...]:
    """The names of the tones :func:`motor_tones` generates, in its order."""
    if spec.convention == "paper":
        return (PAPER_TONE,)
    return ("imbalance", *(f"thrust ripple ×{k}" for k in range(1, len(spec.blade_pass_coefficients) + 1)))


@dataclass(frozen=True)
class MotorTones:
    """One motor's tones at each of n_rpm speeds: ``names`` (n_tones,), ``freq_hz`` (n_rpm, n_tones) [Hz],
    ``force_n`` [N] and ``moment_n_m`` [N·m] (n_rpm, n_tones, 3), complex amplitudes in the motor's axes."""

    names: tuple[str, ...]
    freq_hz: np.ndarray
    force_n: np.ndarray
    moment_n_m: np.ndarray


def motor_tones(spec: ExcitationSpec, rpm, phase_rad: float = 0.0, spin: int = 1) -> MotorTones:
    """Every tone of a motor at speeds ``rpm`` with imbalance phase ``phase_rad`` [rad] and ``spin`` (±1).

    ``physical``: the imbalance U·Ω² (force) and U_d·Ω² (moment) rotating at the shaft frequency with phase φ,
    and thrust ripple c_k·T(RPM) along axis 3 at k·f_bp with phase k·n_blades·φ. ``paper``: U·(2π f_bp)²
    along axis 3 at f_bp with phase φ.
    """
    r = check_rpm(rpm)
    f_bp = blade_pass_hz(r, spec.n_blades)
    names = harmonic_names(spec)
    force = np.zeros((len(r), len(names), 3), complex)
    moment = np.zeros_like(force)
    if spec.convention == "paper":
        force[:, 0, 2] = spec.imbalance_kg_m * (2 * np.pi * f_bp) ** 2 * np.exp(1j * phase_rad)
        return MotorTones(names, f_bp[:, None], force, moment)
    w2 = (2 * np.pi * r / 60.0) ** 2
    rotating = np.array([1.0, -1j * spin, 0.0]) * np.exp(1j * phase_rad)
    force[:, 0] = (spec.imbalance_kg_m * w2)[:, None] * rotating
    moment[:, 0] = (spec.dynamic_imbalance_kg_m2 * w2)[:, None] * rotating
    k = np.arange(1, len(spec.blade_pass_coefficients) + 1)
    thrust = spec.hover_thrust_n * (r / spec.hover_rpm) ** 2
    force[:, 1:, 2] = thrust[:, None] * np.asarray(spec.blade_pass_coefficients) * np.exp(1j * k * spec.n_blades * phase_rad)
    return MotorTones(names, np.column_stack([r / 60.0, f_bp[:, None] * k]), force, moment)


def harmonics(spec: ExcitationSpec, rpm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The one-arm model's part of :func:`motor_tones` (phase 0, where it is real): frequencies [Hz], vertical
    tip-force amplitudes [N] and tip bending-moment amplitudes [N·m] (about axis 1), each (n_rpm, n_tones)."""
    tones = motor_tones(spec, rpm)
    return tones.freq_hz, tones.force_n[..., 2].real, tones.moment_n_m[..., 0].real
