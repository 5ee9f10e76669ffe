"""The motors that load the frame: each :class:`Rotor`'s speed, phase and spin, the shared :class:`RotorForcing`
coefficients (imbalance, thrust ripple; sources in :class:`~piezonav.harvest.inputs.spec.ExcitationSpec`), the
F450's spin layout, and the §6.5 deployment's four root patches."""

from __future__ import annotations

from dataclasses import dataclass

from piezonav.harvest.inputs.frame_spec import FramePatch
from piezonav.harvest.inputs.spec import ExcitationSpec
from piezonav.util import require_choice, require_positive, require_range

_DEFAULT = ExcitationSpec(convention="physical")


@dataclass(frozen=True)
class Rotor:
    """One motor: speed [RPM], phase of its imbalance [rad], spin (+1 counter-clockwise seen from above)."""

    rpm: float
    phase_rad: float = 0.0
    spin: int = 1

    def __post_init__(self) -> None:
        require_positive("rotor.rpm", self.rpm)
        if self.spin not in (1, -1):
            raise ValueError(f"rotor.spin must be +1 (counter-clockwise) or -1 (clockwise), got {self.spin!r}")


@dataclass(frozen=True)
class RotorForcing:
    """Excitation coefficients shared by the motors (see the module docstring for sources).

    ``convention``: ``physical`` (the module docstring's forces), or ``paper`` — the paper's Table 2 as the
    one-arm ``paper`` preset applies it: the imbalance force m·r·(2π f_bp)² as one *vertical* tip force at
    the blade-pass frequency (direction and frequency both as stated there, kept to reproduce it).
    """

    convention: str = "physical"
    imbalance_kg_m: float = _DEFAULT.imbalance_mass_kg * _DEFAULT.imbalance_radius_m
    dynamic_imbalance_kg_m2: float = _DEFAULT.imbalance_mass_kg * _DEFAULT.imbalance_radius_m * _DEFAULT.imbalance_height_m
    n_blades: int = _DEFAULT.n_blades
    thrust_ripple: tuple[float, ...] = _DEFAULT.blade_pass_coefficients
    hover_rpm: float = _DEFAULT.hover_rpm
    hover_thrust_n: float = _DEFAULT.hover_thrust_n

    def __post_init__(self) -> None:
        require_choice("forcing.convention", self.convention, ("physical", "paper"))
        require_range("forcing.imbalance_kg_m", self.imbalance_kg_m, 0.0, 1.0)
        require_range("forcing.dynamic_imbalance_kg_m2", self.dynamic_imbalance_kg_m2, 0.0, 1.0)
        for c in self.thrust_ripple:
            require_range("forcing.thrust_ripple", c, 0.0, 1.0)
        require_positive("forcing.hover_rpm", self.hover_rpm)
        require_positive("forcing.hover_thrust_n", self.hover_thrust_n)


F450_SPINS = (1, -1, 1, -1)


def four_root_patches(n_arms: int = 4, **kwargs) -> tuple[FramePatch, ...]:
    """The deployment of the paper's §6.5: one P3 patch (50 × 15 × 0.5 mm at x/L = 0.15, upper) per arm root."""
    return tuple(FramePatch(arm=a, name=f"root{a + 1}", **kwargs) for a in range(n_arms))
