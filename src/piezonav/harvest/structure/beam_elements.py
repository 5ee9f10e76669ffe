"""Two-node beam elements for one bending plane, shared by the one-arm mesh and the frame.

Two DOFs per node (transverse displacement v [m], rotation θ [rad]) in the order (v₁, θ₁, v₂, θ₂): the
Euler-Bernoulli element (cubic Hermite shape functions, θ = dv/dx, consistent mass) and the shear-deformable
Timoshenko element. :mod:`piezonav.harvest.structure.arm_mesh` assembles them along the arm, and
:mod:`piezonav.harvest.structure.frame` places them in each plane of its 3-D elements.
"""

from __future__ import annotations

import numpy as np


def element_stiffness(ei: float, le: float) -> np.ndarray:
    """4×4 Euler-Bernoulli element stiffness [N/m, N, N·m] for DOFs (v₁, θ₁, v₂, θ₂)."""
    return (ei / le**3) * np.array(
        [
            [12.0, 6 * le, -12.0, 6 * le],
            [6 * le, 4 * le**2, -6 * le, 2 * le**2],
            [-12.0, -6 * le, 12.0, -6 * le],
            [6 * le, 2 * le**2, -6 * le, 4 * le**2],
        ]
    )


def element_mass(rho_a: float, le: float) -> np.ndarray:
    """4×4 consistent element mass [kg, kg·m, kg·m²] for DOFs (v₁, θ₁, v₂, θ₂)."""
    return (rho_a * le / 420.0) * np.array(
        [
            [156.0, 22 * le, 54.0, -13 * le],
            [22 * le, 4 * le**2, 13 * le, -3 * le**2],
            [54.0, 13 * le, 156.0, -22 * le],
            [-13 * le, -3 * le**2, -22 * le, 4 * le**2],
        ]
    )


def timoshenko_element(ei: float, kga: float, rho_a: float, rho_i: float, le: float) -> tuple[np.ndarray, np.ndarray]:
    """4×4 shear-deformable (Timoshenko) element stiffness and consistent mass for DOFs (v₁, θ₁, v₂, θ₂).

    θ is the section rotation (no longer v′: the shear strain is v′ − θ). With Φ = 12·EI/(κGA·ℓ²) the
    interpolation solves the static Timoshenko equations exactly, so a tip-loaded cantilever deflects
    PL³/3EI + PL/κGA on any mesh. The mass has the translational part ρA (shear-dependent cubic shape
    functions) and the rotary inertia ρI. Przemieniecki, *Theory of Matrix Structural Analysis* (1968),
    §5.6 and §11.7; Φ → 0 and ρI = 0 give :func:`element_stiffness` and :func:`element_mass`.
    """
    phi = 12.0 * ei / (kga * le**2)
    k = (ei / ((1 + phi) * le**3)) * np.array(
        [
            [12.0, 6 * le, -12.0, 6 * le],
            [6 * le, (4 + phi) * le**2, -6 * le, (2 - phi) * le**2],
            [-12.0, -6 * le, 12.0, -6 * le],
            [6 * le, (2 - phi) * le**2, -6 * le, (4 + phi) * le**2],
        ]
    )
    a = 13 / 35 + 7 * phi / 10 + phi**2 / 3
    b = (11 / 210 + 11 * phi / 120 + phi**2 / 24) * le
    c = 9 / 70 + 3 * phi / 10 + phi**2 / 6
    d = (13 / 420 + 3 * phi / 40 + phi**2 / 24) * le
    e = (1 / 105 + phi / 60 + phi**2 / 120) * le**2
    f = (1 / 140 + phi / 60 + phi**2 / 120) * le**2
    m_t = (rho_a * le / (1 + phi) ** 2) * np.array([[a, b, c, -d], [b, e, d, -f], [c, d, a, -b], [-d, -f, -b, e]])
    g = (1 / 10 - phi / 2) * le
    h = (2 / 15 + phi / 6 + phi**2 / 3) * le**2
    r = (1 / 30 + phi / 6 - phi**2 / 6) * le**2
    m_r = (rho_i / ((1 + phi) ** 2 * le)) * np.array(
        [[6 / 5, g, -6 / 5, g], [g, h, -g, -r], [-6 / 5, -g, 6 / 5, -g], [g, -r, -g, h]]
    )
    return k, m_t + m_r
