"""Named configurations: ``paper`` (the paper's Section 2 as stated) and ``f450`` (physical defaults).

A :class:`Study` bundles the base :class:`HarvesterSpec` (with its default patch, P3), the patch set of
Table 3, the operating conditions of Table 2 and the frequency grid of §2.4.

Patch size: the paper's bill of materials names 50 × 15 mm PIC255 (PZT-5A) patches and never states
their thickness; we use 0.5 mm, a standard PIC255 plate thickness. Two of Table 3's six locations cannot
hold a 50 mm patch centred where the table says: P5 (x/L = 0.05, centre 12.25 mm) would start 12.75 mm
inside the hub, and P4 (x/L = 0.90) would overhang the tip by 0.5 mm. We place P5 flush with the clamp
(0–50 mm) and P4 flush with the tip (195–245 mm) and say so in the report. P6 sits on arm 3, which in a
single-arm model is the same structure as P1's arm 1; its result equals P1's.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from piezonav.harvest.inputs.circuit_spec import CircuitSpec
from piezonav.harvest.inputs.spec import ArmSpec, DampingSpec, ExcitationSpec, HarvesterSpec, PatchSpec
from piezonav.validation import require_int_range, require_name, require_positive, require_rpm

PAPER_CONDITIONS = {"hover": 5200.0, "climb": 7100.0, "max_throttle": 9000.0}
PAPER_RPM_TABLE = (5200.0, 5900.0, 6400.0, 7100.0, 7800.0, 8400.0, 9000.0)  # Table 7


@dataclass(frozen=True)
class FrequencyGrid:
    """Linear frequency grid for FRFs [Hz] (the paper: 2,000 points, 10–400 Hz)."""

    f_min_hz: float = 10.0
    f_max_hz: float = 400.0
    n_points: int = 2000

    def __post_init__(self) -> None:
        require_positive("sweep.f_min_hz", self.f_min_hz)
        require_positive("sweep.f_max_hz", self.f_max_hz)
        if self.f_max_hz <= self.f_min_hz:
            raise ValueError(
                f"sweep.f_max_hz ({self.f_max_hz}) must be > sweep.f_min_hz ({self.f_min_hz}); "
                "an inverted frequency range is not allowed"
            )
        require_int_range("sweep.n_points", self.n_points, 2, 1_000_000)

    def values(self) -> np.ndarray:
        return np.linspace(self.f_min_hz, self.f_max_hz, self.n_points)


@dataclass(frozen=True)
class RpmGrid:
    """Dense motor-speed grid for sweeps and the harvest lookup [RPM]."""

    rpm_min: float = 4000.0
    rpm_max: float = 10000.0
    n_points: int = 601

    def __post_init__(self) -> None:
        require_rpm("rpm_sweep.rpm_min", self.rpm_min)
        require_rpm("rpm_sweep.rpm_max", self.rpm_max)
        if self.rpm_max <= self.rpm_min:
            raise ValueError(f"rpm_sweep.rpm_max ({self.rpm_max}) must be > rpm_sweep.rpm_min ({self.rpm_min})")
        require_int_range("rpm_sweep.n_points", self.n_points, 2, 1_000_000)

    def values(self) -> np.ndarray:
        return np.linspace(self.rpm_min, self.rpm_max, self.n_points)


@dataclass(frozen=True)
class Study:
    """Base model, patch set, operating conditions, grids and deployment circuit of one named configuration."""

    name: str
    base: HarvesterSpec
    patches: tuple[PatchSpec, ...]
    conditions: dict[str, float] = field(default_factory=lambda: dict(PAPER_CONDITIONS))
    frequency_grid: FrequencyGrid = field(default_factory=FrequencyGrid)
    rpm_grid: RpmGrid = field(default_factory=RpmGrid)
    circuit: CircuitSpec = field(default_factory=CircuitSpec)

    def __post_init__(self) -> None:
        if not self.conditions:
            raise ValueError("conditions must name at least one operating condition")
        for cond, rpm in self.conditions.items():
            require_name("conditions: a name", cond)
            require_rpm(f"conditions.{cond}", rpm)
        names = [p.name for p in self.patches]
        if len(set(names)) != len(names):
            raise ValueError(f"patches must have unique names, got {names}")
        for p in self.patches:
            p.check_fits(self.base.arm)

    def patch(self, name: str) -> PatchSpec:
        for p in self.patches:
            if p.name == name:
                return p
        raise ValueError(f"patch must be one of {', '.join(p.name for p in self.patches)}; got {name!r}")

    def spec_for(self, patch: PatchSpec | str | None) -> HarvesterSpec:
        """The base spec with ``patch`` bonded (a name from the patch set, a spec, or ``None``)."""
        return self.base.with_patch(self.patch(patch) if isinstance(patch, str) else patch)

    def with_base(self, **changes) -> Study:
        return replace(self, base=replace(self.base, **changes))


def paper_patches(arm: ArmSpec, **patch_kwargs) -> tuple[PatchSpec, ...]:
    """Table 3's six locations with the paper's 50 × 15 mm patch (see the module docstring)."""
    length = patch_kwargs.get("length_m", PatchSpec.length_m)
    L = arm.length_m

    def centred(name, frac, surface, desc):
        return PatchSpec.centred(name, frac, L, surface=surface, description=desc, **patch_kwargs)

    return (
        centred("P1", 0.50, "upper", "Mid-arm upper surface, arm 1"),
        centred("P2", 0.50, "lower", "Mid-arm lower surface, arm 1"),
        centred("P3", 0.15, "upper", "Arm root upper, arm 1"),
        PatchSpec(
            name="P4",
            start_m=L - length,
            surface="upper",
            description="Motor mount shoulder, arm 1 (flush with the tip; x/L = 0.90 overhangs)",
            **patch_kwargs,
        ),
        PatchSpec(
            name="P5",
            start_m=0.0,
            surface="upper",
            description="Near-hub, arm 1 (flush with the clamp; x/L = 0.05 does not fit)",
            **patch_kwargs,
        ),
        centred("P6", 0.50, "upper", "Mid-arm upper, arm 3 (same structure as P1 in a one-arm model)"),
    )


def _paper() -> Study:
    arm = ArmSpec()
    patches = paper_patches(arm)
    base = HarvesterSpec(
        arm=arm,
        patch=patches[2],
        damping=DampingSpec(0.02, (1, 2)),
        excitation=ExcitationSpec(convention="paper"),
        load_ohm=100e3,
        n_elements=10,
    )
    return Study("paper", base, patches)


def _f450() -> Study:
    arm = ArmSpec()
    patches = paper_patches(arm)
    base = HarvesterSpec(
        arm=arm,
        patch=patches[2],
        damping=DampingSpec(0.02, (1, 2)),
        excitation=ExcitationSpec(convention="physical"),
        load_ohm=100e3,
        n_elements=40,
    )
    return Study("f450", base, patches)


PRESETS = {"paper": _paper, "f450": _f450}


def preset(name: str) -> Study:
    """The named :class:`Study` (``paper`` or ``f450``)."""
    if not isinstance(name, str) or name not in PRESETS:
        raise ValueError(f"preset must be one of {', '.join(PRESETS)}; got {name!r}")
    return PRESETS[name]()
