"""Materials of the arm and of the piezoelectric patch (SI units).

The piezoelectric constants are the thin-patch (31-mode, plane-stress beam) reduced ones used in
Erturk & Inman's distributed-parameter harvester model:

- ``e31 = d31 · E_p``                     piezoelectric stress constant [C/m²]
- ``ε33^S = ε33^T − d31² · E_p``          permittivity at constant strain [F/m]
- ``k31² = d31² · E_p / ε33^T``           coupling coefficient implied by the three constants
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from piezonav.validation import require_finite, require_name, require_positive, require_range

VACUUM_PERMITTIVITY_F_M = 8.8541878128e-12


@dataclass(frozen=True)
class Material:
    """Isotropic elastic material: ``density_kg_m3`` [kg/m³], ``youngs_modulus_pa`` [Pa]."""

    name: str
    density_kg_m3: float
    youngs_modulus_pa: float

    def __post_init__(self) -> None:
        # beyond any solid's (osmium 22.6 t/m³, diamond 1.2 TPa): an input error, and the FE's modes go astray there
        require_name("material.name", self.name)
        require_range(f"{self.name}.density_kg_m3", self.density_kg_m3, 0.0, 1e5, closed=False)
        require_range(f"{self.name}.youngs_modulus_pa", self.youngs_modulus_pa, 0.0, 1e13, closed=False)


@dataclass(frozen=True)
class PiezoMaterial(Material):
    """Piezoceramic in 31 mode.

    ``d31_m_per_v`` [m/V] (negative for PZT), ``relative_permittivity_t`` = ε33^T/ε0 [-].
    ``k31_nominal`` is the datasheet coupling, kept for reporting only: the model uses the coupling that
    d31, E and ε33^T imply (:attr:`k31`), and the report says when the two disagree.
    """

    d31_m_per_v: float = -171e-12
    relative_permittivity_t: float = 1700.0
    k31_nominal: float = math.nan

    def __post_init__(self) -> None:
        super().__post_init__()
        require_finite(f"{self.name}.d31_m_per_v", self.d31_m_per_v)
        if self.d31_m_per_v == 0.0:
            raise ValueError(f"{self.name}.d31_m_per_v must be non-zero, got 0")
        require_positive(f"{self.name}.relative_permittivity_t", self.relative_permittivity_t)
        if self.permittivity_s_f_m <= 0.0:
            bound = math.sqrt(self.permittivity_t_f_m / self.youngs_modulus_pa)
            raise ValueError(f"{self.name}.d31_m_per_v = {self.d31_m_per_v!r} gives k31 = {self.k31:.3g} with "
                             f"youngs_modulus_pa = {self.youngs_modulus_pa:g} and relative_permittivity_t = "
                             f"{self.relative_permittivity_t:g}; allowed: |d31_m_per_v| < {bound:.3g} (k31 < 1)")

    @property
    def e31_c_m2(self) -> float:
        """Piezoelectric stress constant e31 = d31·E_p [C/m²]."""
        return self.d31_m_per_v * self.youngs_modulus_pa

    @property
    def permittivity_t_f_m(self) -> float:
        """ε33^T [F/m]."""
        return self.relative_permittivity_t * VACUUM_PERMITTIVITY_F_M

    @property
    def permittivity_s_f_m(self) -> float:
        """ε33^S = ε33^T − d31²·E_p [F/m]."""
        return self.permittivity_t_f_m - self.d31_m_per_v**2 * self.youngs_modulus_pa

    @property
    def k31(self) -> float:
        """Coupling coefficient implied by d31, E_p and ε33^T [-]."""
        return math.sqrt(self.d31_m_per_v**2 * self.youngs_modulus_pa / self.permittivity_t_f_m)


# Table 1 of the paper.
GFRN = Material(name="GFRN", density_kg_m3=1450.0, youngs_modulus_pa=18.5e9)
PZT_5A = PiezoMaterial(
    name="PZT-5A",
    density_kg_m3=7750.0,
    youngs_modulus_pa=66e9,
    d31_m_per_v=-171e-12,
    relative_permittivity_t=1700.0,
    k31_nominal=0.44,
)
