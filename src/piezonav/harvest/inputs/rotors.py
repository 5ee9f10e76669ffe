"""The motors that load the frame: each :class:`Rotor`'s speed, phase and spin (the forcing they share is one
:class:`~piezonav.harvest.inputs.spec.ExcitationSpec`), the F450's spin layout, and the §6.5 deployment's four
root patches."""

from __future__ import annotations

from dataclasses import dataclass

from piezonav.harvest.inputs.frame_spec import FramePatch
from piezonav.validation import require_rpm


@dataclass(frozen=True)
class Rotor:
    """One motor: speed [RPM], phase of its imbalance [rad], spin (+1 counter-clockwise seen from above)."""

    rpm: float
    phase_rad: float = 0.0
    spin: int = 1

    def __post_init__(self) -> None:
        require_rpm("rotor.rpm", self.rpm)
        if self.spin not in (1, -1):
            raise ValueError(f"rotor.spin must be +1 (counter-clockwise) or -1 (clockwise), got {self.spin!r}")


F450_SPINS = (1, -1, 1, -1)


def four_root_patches(n_arms: int = 4, **kwargs) -> tuple[FramePatch, ...]:
    """The deployment of the paper's §6.5: one P3 patch (50 × 15 × 0.5 mm at x/L = 0.15, upper) per arm root."""
    return tuple(FramePatch(arm=a, name=f"root{a + 1}", **kwargs) for a in range(n_arms))
