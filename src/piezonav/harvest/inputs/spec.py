"""Validated input specifications of the harvester: arm, patch, damping, excitation, full model.

All lengths in metres, forces in newtons, resistances in ohms. Every dataclass is frozen and checks
itself when built; a bad value raises ``ValueError`` naming the field, the value and the allowed range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from piezonav.harvest.inputs.materials import GFRN, PZT_5A, Material, PiezoMaterial
from piezonav.validation import require_choice, require_int_range, require_name, require_positive, require_range

SURFACES = ("upper", "lower", "both")
#: The outward normal of each arm surface along z (up): +1 upper, −1 lower. A piezo layer is poled along its
#: surface's outward normal, so a bimorph's two layers, bent in opposite senses, add their charges when wired
#: in parallel (Erturk & Inman, *Piezoelectric Energy Harvesting* (2011), §6.1, the parallel bimorph).
OUTWARD_NORMAL = {"upper": 1.0, "lower": -1.0}
CONVENTIONS = ("paper", "physical")


@dataclass(frozen=True)
class ArmSpec:
    """Uniform rectangular cantilever arm, clamped at the hub (x = 0), free at the motor (x = L)."""

    length_m: float = 0.245
    width_m: float = 0.016
    thickness_m: float = 0.006
    material: Material = GFRN

    def __post_init__(self) -> None:
        # metres: a multirotor's arm, with room to spare (past it the FE's matrices overflow)
        require_range("arm.length_m", self.length_m, 0.0, 10.0, closed=False)
        require_range("arm.width_m", self.width_m, 0.0, 1.0, closed=False)
        require_range("arm.thickness_m", self.thickness_m, 0.0, 1.0, closed=False)
        if self.thickness_m >= self.length_m:
            raise ValueError(f"arm.thickness_m must be < arm.length_m ({self.length_m}) for a beam, got {self.thickness_m}")
        if self.width_m > 0.5 * self.length_m:      # wider, a plate: the frame's solves lose their energy balance
            raise ValueError(f"arm.width_m must be ≤ arm.length_m / 2 ({0.5 * self.length_m:g}) for a beam, got {self.width_m}")

    @property
    def second_moment_m4(self) -> float:
        """I = b·h³/12 [m⁴]."""
        return self.width_m * self.thickness_m**3 / 12.0

    @property
    def flexural_rigidity_n_m2(self) -> float:
        """EI [N·m²]."""
        return self.material.youngs_modulus_pa * self.second_moment_m4

    @property
    def mass_per_length_kg_m(self) -> float:
        """ρA [kg/m]."""
        return self.material.density_kg_m3 * self.width_m * self.thickness_m


@dataclass(frozen=True)
class PatchSpec:
    """A piezoelectric patch bonded to the arm, spanning ``start_m`` … ``start_m + length_m``.

    ``surface``: ``upper`` or ``lower`` (unimorph) or ``both`` (bimorph: identical patches on both
    surfaces, opposite poling, wired in parallel so their charges add).
    """

    name: str = "patch"
    start_m: float = 0.01175
    length_m: float = 0.050
    width_m: float = 0.015
    thickness_m: float = 0.0005
    surface: str = "upper"
    material: PiezoMaterial = PZT_5A
    description: str = ""

    def __post_init__(self) -> None:
        require_name("patch.name", self.name)
        require_range(f"patch {self.name}: start_m", self.start_m, 0.0, math.inf)
        require_positive(f"patch {self.name}: length_m", self.length_m)
        require_range(f"patch {self.name}: width_m", self.width_m, 0.0, 1.0, closed=False)
        require_range(f"patch {self.name}: thickness_m", self.thickness_m, 0.0, 1.0, closed=False)
        require_choice(f"patch {self.name}: surface", self.surface, SURFACES)

    @property
    def end_m(self) -> float:
        return self.start_m + self.length_m

    @property
    def center_m(self) -> float:
        return self.start_m + 0.5 * self.length_m

    @property
    def surfaces(self) -> tuple[str, ...]:
        """The surfaces its layers are bonded to: its own, or ``upper`` then ``lower`` for a bimorph."""
        return ("upper", "lower") if self.surface == "both" else (self.surface,)

    def layer_z_m(self, arm_thickness_m: float, surface: str) -> float:
        """Height of its layer's mid-plane on ``surface`` above the arm's mid-plane, ±(h + t_p)/2 [m]."""
        return OUTWARD_NORMAL[surface] * 0.5 * (arm_thickness_m + self.thickness_m)

    @classmethod
    def centred(cls, name: str, center_fraction: float, arm_length_m: float, **kwargs) -> PatchSpec:
        """A patch whose centre sits at ``center_fraction`` of the span (0 = hub, 1 = tip)."""
        require_name("patch.name", name)
        require_range(f"patch {name}: center_fraction", center_fraction, 0.0, 1.0)
        length = kwargs.get("length_m", cls.length_m)
        require_positive(f"patch {name}: length_m", length)
        start = center_fraction * arm_length_m - 0.5 * length
        if start < 0.0:
            raise ValueError(
                f"patch {name}: a {length * 1e3:g} mm patch centred at x/L = {center_fraction} starts "
                f"{-start * 1e3:.2f} mm past the clamp; allowed center_fraction ≥ {0.5 * length / arm_length_m:.4f}"
            )
        return cls(name=name, start_m=start, **kwargs)

    def check_fits(self, arm: ArmSpec) -> None:
        """Raise ``ValueError`` if the patch is not wholly on the arm (clamp to tip, narrower than it)."""
        tol = 1e-12
        if self.end_m > arm.length_m + tol:
            raise ValueError(
                f"patch {self.name}: ends at {self.end_m * 1e3:.2f} mm, past the arm tip; allowed "
                f"start_m + length_m ≤ {arm.length_m * 1e3:g} mm"
            )
        if self.width_m > arm.width_m + tol:
            raise ValueError(f"patch {self.name}: width_m {self.width_m} is wider than the arm; allowed ≤ {arm.width_m}")


@dataclass(frozen=True)
class DampingSpec:
    """Rayleigh damping C = αM + βK fitted to ``zeta`` at two modes (1-based mode numbers)."""

    zeta: float = 0.02
    modes: tuple[int, int] = (1, 2)

    def __post_init__(self) -> None:
        require_range("damping.zeta", self.zeta, 0.0, 1.0, closed=False)
        if not isinstance(self.modes, tuple | list) or len(self.modes) != 2:
            raise ValueError(f"damping.modes must be two mode numbers, got {self.modes!r}")
        for m in self.modes:
            require_int_range("damping.modes", m, 1, 1000)
        if self.modes[0] == self.modes[1]:
            raise ValueError(f"damping.modes must be two different modes, got {self.modes!r}")


@dataclass(frozen=True)
class ExcitationSpec:
    """What one motor does to its arm tip: the arm's and the frame's forcing, generated by
    :func:`piezonav.harvest.inputs.excitation.motor_tones` (the one-arm model takes its out-of-plane part).

    ``physical`` convention: the static imbalance U = m·r is a force U·Ω² rotating in the rotor plane at the
    shaft frequency Ω (it bends the arm in plane and pulls it axially: only the frame carries that); the same
    imbalance ``imbalance_height_m`` out of the rotor plane is a dynamic imbalance U_d = m·r·h whose moment
    U_d·Ω² rotates about the in-plane axes (its component about the arm's bending axis bends it out of plane);
    thrust ripple adds vertical forces at k·f_bp, f_bp = RPM·n_blades/60 the blade-pass frequency, with
    amplitude ``blade_pass_coefficients[k-1]`` times the rotor thrust T(RPM) = ``hover_thrust_n``·(RPM/``hover_rpm``)².

    ``paper`` convention (Table 2, kept to reproduce it): one tone at f_bp with the imbalance force
    F = m·r·(2π f_bp)² as a *vertical* tip force.

    Sources and assumptions: m = 0.1 g at r = 5 mm is the paper's (§2.3, "DJI 9450 propeller
    manufacturing tolerance"); h = 10 mm is an assumption (about half a 9450 propeller's hub height, where
    an imbalance of the blades sits above the arm); c₁ = 2 % and c₂ = 0.5 % of thrust are assumptions (the
    order of blade-pass thrust ripple of a two-blade rotor in a non-uniform inflow); hover 5,200 RPM is the
    paper's (Table 2) and 3.43 N per rotor is a 1.4 kg take-off mass on four rotors (assumption, the F450's
    typical all-up weight).
    """

    convention: str = "paper"
    imbalance_mass_kg: float = 1e-4
    imbalance_radius_m: float = 5e-3
    imbalance_height_m: float = 0.01
    n_blades: int = 2
    blade_pass_coefficients: tuple[float, ...] = (0.02, 0.005)
    hover_rpm: float = 5200.0
    hover_thrust_n: float = 3.43

    def __post_init__(self) -> None:
        require_choice("excitation.convention", self.convention, CONVENTIONS)
        require_positive("excitation.imbalance_mass_kg", self.imbalance_mass_kg)
        require_positive("excitation.imbalance_radius_m", self.imbalance_radius_m)
        require_range("excitation.imbalance_height_m", self.imbalance_height_m, 0.0, 1.0)
        require_int_range("excitation.n_blades", self.n_blades, 1, 12)
        if not isinstance(self.blade_pass_coefficients, tuple | list):
            raise ValueError(
                f"excitation.blade_pass_coefficients must be a list of numbers in [0, 1], got {self.blade_pass_coefficients!r}"
            )
        for c in self.blade_pass_coefficients:
            require_range("excitation.blade_pass_coefficients", c, 0.0, 1.0)
        require_positive("excitation.hover_rpm", self.hover_rpm)
        require_positive("excitation.hover_thrust_n", self.hover_thrust_n)

    @property
    def imbalance_kg_m(self) -> float:
        """Static imbalance U = m·r [kg·m]."""
        return self.imbalance_mass_kg * self.imbalance_radius_m

    @property
    def dynamic_imbalance_kg_m2(self) -> float:
        """Dynamic imbalance U_d = m·r·h [kg·m²]."""
        return self.imbalance_mass_kg * self.imbalance_radius_m * self.imbalance_height_m


@dataclass(frozen=True)
class HarvesterSpec:
    """Everything that defines one harvester model: arm, optional patch, damping, load, excitation, mesh.

    ``load_ohm`` may be ``math.inf`` (open circuit). ``n_elements`` is the number of equal elements of
    the bare arm; patch edges add nodes.
    """

    arm: ArmSpec = field(default_factory=ArmSpec)
    patch: PatchSpec | None = None
    damping: DampingSpec = field(default_factory=DampingSpec)
    excitation: ExcitationSpec = field(default_factory=ExcitationSpec)
    load_ohm: float = 100e3
    n_elements: int = 10

    def __post_init__(self) -> None:
        require_int_range("n_elements", self.n_elements, 1, 2000)
        valid = isinstance(self.load_ohm, int | float) and not isinstance(self.load_ohm, bool)
        if not (valid and self.load_ohm > 0 and not math.isnan(self.load_ohm)):
            raise ValueError(f"load_ohm must be > 0 (inf for open circuit), got {self.load_ohm!r}")
        if self.patch is not None:
            self.patch.check_fits(self.arm)

    def with_patch(self, patch: PatchSpec | None) -> HarvesterSpec:
        return replace(self, patch=patch)

    def with_load(self, load_ohm: float) -> HarvesterSpec:
        return replace(self, load_ohm=load_ohm)
