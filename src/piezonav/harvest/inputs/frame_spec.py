"""The four-arm X-frame's specification (:class:`FrameSpec`, its patches :class:`FramePatch`) and the named frames
(``paper-frame``, ``f450-frame``); the assembly is :func:`piezonav.harvest.structure.frame.build_frame`."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field, replace

from piezonav.harvest.inputs.spec import ArmSpec, PatchSpec
from piezonav.validation import require_choice, require_int_range, require_numbers, require_range

HUB_MODES = ("clamped", "free")
HUB_MODELS = ("rigid", "members")
BEAM_THEORIES = ("euler-bernoulli", "timoshenko")


@dataclass(frozen=True)
class FramePatch(PatchSpec):
    """A :class:`~piezonav.harvest.inputs.spec.PatchSpec` (span from the arm root, size, material; ``upper`` or
    ``lower`` surface, poled through its thickness) on arm ``arm``, centred ``offset_m`` across the width
    (+ towards ŷ = ẑ × x̂). A bimorph is two patches, one per surface."""

    arm: int = 0
    offset_m: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        require_choice(f"patch {self.name}: surface", self.surface, ("upper", "lower"))
        require_range(f"patch {self.name}: offset_m", self.offset_m, -1.0, 1.0)     # the frame checks it fits its arm


@dataclass(frozen=True)
class FrameSpec:
    """An X-frame: ``n_arms`` identical arms at ``arm_angles_deg`` around a rigid hub, motors at the tips.

    Masses and inertias: kg and kg·m² about the body's own centre, global axes. The arm's Poisson ratio
    sets its shear modulus (torsion only).
    """

    arm: ArmSpec = field(default_factory=ArmSpec)
    arm_angles_deg: tuple[float, ...] = (45.0, 135.0, 225.0, 315.0)
    hub_radius_m: float = 0.0
    hub_mass_kg: float = 0.0
    hub_inertia_kg_m2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    motor_mass_kg: float = 0.0
    motor_inertia_kg_m2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    hub: str = "clamped"
    hub_model: str = "rigid"
    #: ``hub_model = "members"``: the members' section (arm material). Assumption: the F450's two 1.6 mm
    #: PCB centre plates, which clamp the arm roots between them, as one 40 × 4 mm member (no datasheet
    #: gives the plates' stiffness; the rigid hub is the stiff limit, tested).
    hub_member_width_m: float = 0.04
    hub_member_thickness_m: float = 0.004
    beam: str = "euler-bernoulli"       # or "timoshenko" (shear deformation and rotary inertia)
    n_elements: int = 10                # per arm, uniform ...
    stations_m: tuple[float, ...] = ()  # ... plus a node at each of these spans (m from the root)
    patches: tuple[FramePatch, ...] = ()   # bonded patches (their edges get nodes; their span a composite section)
    #: Assumption: glass-fibre reinforced polyamide (the F450 arm's GFRN) datasheets give 0.33–0.40;
    #: it enters the torsion modes only.
    poisson_ratio: float = 0.35

    def __post_init__(self) -> None:
        require_choice("frame.hub", self.hub, HUB_MODES)
        require_choice("frame.beam", self.beam, BEAM_THEORIES)
        require_choice("frame.hub_model", self.hub_model, HUB_MODELS)
        require_range("frame.hub_member_width_m", self.hub_member_width_m, 0.0, 1.0, closed=False)
        require_range("frame.hub_member_thickness_m", self.hub_member_thickness_m, 0.0, 1.0, closed=False)
        if self.hub_model == "members" and self.hub_radius_m <= 0.0:
            raise ValueError("frame.hub_radius_m must be > 0 for hub_model = members (the members span it)")
        require_int_range("frame.n_elements", self.n_elements, 1, 2000)
        require_range("frame.hub_radius_m", self.hub_radius_m, 0.0, 10.0)
        require_range("frame.hub_mass_kg", self.hub_mass_kg, 0.0, 1e3)
        require_range("frame.motor_mass_kg", self.motor_mass_kg, 0.0, 1e3)
        require_range("frame.poisson_ratio", self.poisson_ratio, -1.0, 0.5, closed=False)
        require_numbers("frame.arm_angles_deg", self.arm_angles_deg, -360.0, 360.0, min_count=1)
        require_numbers("frame.hub_inertia_kg_m2", self.hub_inertia_kg_m2, 0.0, 1e3, count=3)
        require_numbers("frame.motor_inertia_kg_m2", self.motor_inertia_kg_m2, 0.0, 1e3, count=3)
        require_numbers("frame.stations_m", self.stations_m, 0.0, self.arm.length_m)
        for p in self.patches:
            require_int_range(f"patch {p.name}: arm", p.arm, 0, self.n_arms - 1)
            if p.end_m > self.arm.length_m + 1e-12:
                raise ValueError(f"patch {p.name}: ends at {p.end_m * 1e3:.2f} mm, past the arm tip; allowed "
                                 f"start_m + length_m ≤ {self.arm.length_m * 1e3:g} mm")
            if abs(p.offset_m) + 0.5 * p.width_m > 0.5 * self.arm.width_m + 1e-12:
                raise ValueError(f"patch {p.name}: offset_m {p.offset_m} with width {p.width_m} overhangs the "
                                 f"{self.arm.width_m * 1e3:g} mm arm; allowed |offset_m| ≤ "
                                 f"{0.5 * (self.arm.width_m - p.width_m):.4g}")
        for p, q in itertools.combinations(self.patches, 2):
            if (p.arm == q.arm and p.surface == q.surface and p.start_m < q.end_m - 1e-12 and q.start_m < p.end_m - 1e-12
                    and abs(p.offset_m - q.offset_m) < 0.5 * (p.width_m + q.width_m) - 1e-12):
                raise ValueError(f"frame.patches: {p.name} and {q.name} overlap on arm {p.arm}'s {p.surface} surface")

    @property
    def n_arms(self) -> int:
        return len(self.arm_angles_deg)

    def with_hub(self, hub: str) -> FrameSpec:
        return replace(self, hub=hub)


def _paper_frame() -> FrameSpec:
    """Four of the paper's arms (Table 1) joined at one point, no hub, motor or propeller mass."""
    return FrameSpec()


def _f450_frame() -> FrameSpec:
    """A flying DJI F450: the paper's arm section from a hub of radius 40 mm, motors at a 225 mm radius.

    Sources: DJI Flame Wheel F450 user manual (wheelbase 450 mm → motor axis 225 mm from the centre;
    frame 282 g), DJI 2212/920KV motor 56 g and 9450 propeller 13 g (DJI E300 specification). Assumptions,
    marked as such: the arm's free span is 185 mm past a 40 mm-radius hub clamp (so the motor sits at
    225 mm); the hub carries the centre plates (282 g less four 27 g arms), a 3S 2200 mAh battery (185 g),
    flight controller, ESCs and wiring (100 g): 0.44 kg, as a 0.18 × 0.18 × 0.05 m uniform box for its
    inertias; motor + propeller 69 g as a 28 mm × 30 mm cylinder (I_z = ½ m r², I_x = I_y = m(3r² + h²)/12).
    """
    arm = ArmSpec(length_m=0.185)
    hub_kg = 0.282 - 4 * 0.027 + 0.185 + 0.100
    a, b, c = 0.18, 0.18, 0.05
    hub_i = (hub_kg * (b**2 + c**2) / 12, hub_kg * (a**2 + c**2) / 12, hub_kg * (a**2 + b**2) / 12)
    motor_kg, r, h = 0.056 + 0.013, 0.014, 0.030
    motor_i = (motor_kg * (3 * r**2 + h**2) / 12,) * 2 + (0.5 * motor_kg * r**2,)
    return FrameSpec(arm=arm, hub_radius_m=0.040, hub_mass_kg=hub_kg, hub_inertia_kg_m2=hub_i,
                     motor_mass_kg=motor_kg, motor_inertia_kg_m2=motor_i, hub="free", n_elements=20)


FRAME_PRESETS = {"paper-frame": _paper_frame, "f450-frame": _f450_frame}


def frame_preset(name: str) -> FrameSpec:
    """The named frame (``paper-frame`` or ``f450-frame``)."""
    require_choice("preset", name, tuple(FRAME_PRESETS))
    return FRAME_PRESETS[name]()
