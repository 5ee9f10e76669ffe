"""Cross-sections of the arm, bare or with bonded layers: one composite computation for both beam models.

A section is a stack of rectangular :class:`Layer` s centred at (y, z) from the bare arm's centroid (z through
the thickness, + up; y across the width, + towards ŷ = ẑ × x̂). :func:`composite_sums` forms the modulus- and
density-weighted area integrals once, each layer's own second moment plus its parallel-axis term (the
transformed-section method; Gere & Goodno, *Mechanics of Materials*, 8th ed., §6.2):

    EA = Σ E·A,  ES_z = Σ E·A·z,  EI_out = Σ E·(b·t³/12 + A·z²),  EI_yz = Σ E·A·y·z,  ρA = Σ ρ·A, …

Both beam models derive their section from these sums: the frame's :class:`BeamSection` keeps them about the
arm's centroid (its axial DOF carries the coupling through ES_z); the one-arm :class:`ArmSection` bends about the
composite neutral axis z̄ = ES_z/EA, with EI_NA = EI_out − ES_z²/EA (the parallel-axis theorem moved to z̄).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from piezonav.harvest.inputs.spec import OUTWARD_NORMAL, ArmSpec, PatchSpec


@dataclass(frozen=True)
class Layer:
    """A rectangular layer: Young's modulus [Pa], density [kg/m³], width b and thickness t [m], centred at
    (``y_m``, ``z_m``) from the bare arm's centroid [m]."""

    e_pa: float
    rho_kg_m3: float
    width_m: float
    thickness_m: float
    y_m: float = 0.0
    z_m: float = 0.0


def arm_layer(arm: ArmSpec) -> Layer:
    """The bare arm, centred on its own centroid."""
    return Layer(arm.material.youngs_modulus_pa, arm.material.density_kg_m3, arm.width_m, arm.thickness_m)


def patch_layer(patch: PatchSpec, arm: ArmSpec, surface: str, offset_m: float = 0.0) -> Layer:
    """``patch``'s layer on the arm's ``surface``, centred ``offset_m`` across the width."""
    return Layer(patch.material.youngs_modulus_pa, patch.material.density_kg_m3, patch.width_m, patch.thickness_m,
                 offset_m, patch.layer_z_m(arm.thickness_m, surface))


@dataclass(frozen=True)
class CompositeSums:
    """The area integrals of a layer stack about the bare arm's centroid (SI units; see the module docstring)."""

    ea_n: float                 # ∫E dA [N]
    es_z_n_m: float             # ∫E·z dA [N·m]
    es_y_n_m: float             # ∫E·y dA [N·m]
    ei_out_n_m2: float          # ∫E·z² dA [N·m²]
    ei_in_n_m2: float           # ∫E·y² dA [N·m²]
    ei_yz_n_m2: float           # ∫E·y·z dA [N·m²]
    rho_a_kg_m: float           # ∫ρ dA [kg/m]
    rho_i_out_kg_m: float       # ∫ρ·z² dA [kg·m]
    rho_i_in_kg_m: float        # ∫ρ·y² dA [kg·m]


def composite_sums(layers: Sequence[Layer]) -> CompositeSums:
    """:class:`CompositeSums` of ``layers`` (in order: the bare arm first)."""
    sums = [0.0] * 9
    for la in layers:
        a = la.width_m * la.thickness_m
        i_zz = la.width_m * la.thickness_m**3 / 12.0 + a * la.z_m**2
        i_yy = la.thickness_m * la.width_m**3 / 12.0 + a * la.y_m**2
        terms = (la.e_pa * a, la.e_pa * a * la.z_m, la.e_pa * a * la.y_m, la.e_pa * i_zz, la.e_pa * i_yy,
                 la.e_pa * a * la.y_m * la.z_m, la.rho_kg_m3 * a, la.rho_kg_m3 * i_zz, la.rho_kg_m3 * i_yy)
        sums = [s + t for s, t in zip(sums, terms, strict=True)]
    return CompositeSums(*sums)


# ── the one-arm model: bending about the composite neutral axis ──


@dataclass(frozen=True)
class ArmSection:
    """Bending properties of one segment of the one-arm model.

    ``flexural_rigidity_n_m2`` EI [N·m²] about the neutral axis, ``mass_per_length_kg_m`` ρA [kg/m],
    ``neutral_axis_m`` position of the neutral axis from the arm mid-plane [m],
    ``piezo_offsets_m`` distances from the neutral axis to the mid-plane of each piezo layer [m] with
    their poling sign (+1 / −1, :data:`~piezonav.harvest.inputs.spec.OUTWARD_NORMAL`) — empty for a bare arm.
    """

    flexural_rigidity_n_m2: float
    mass_per_length_kg_m: float
    neutral_axis_m: float
    piezo_offsets_m: tuple[tuple[float, float], ...] = ()


def section_properties(arm: ArmSpec, patch: PatchSpec | None = None) -> ArmSection:
    """Composite section of the arm with ``patch`` bonded (``None``: bare arm), from :func:`composite_sums`."""
    surfaces = patch.surfaces if patch is not None else ()
    layers = [patch_layer(patch, arm, s) for s in surfaces]
    sums = composite_sums([arm_layer(arm), *layers])
    neutral = sums.es_z_n_m / sums.ea_n
    offsets = tuple((la.z_m - neutral, OUTWARD_NORMAL[s]) for la, s in zip(layers, surfaces, strict=True))
    return ArmSection(sums.ei_out_n_m2 - sums.es_z_n_m**2 / sums.ea_n, sums.rho_a_kg_m, neutral, offsets)


# ── the frame: every rigidity about the arm's centroid ──


def rectangle_torsion_constant(b_m: float, h_m: float) -> float:
    """Saint-Venant torsion constant J of a b × h rectangle [m⁴] (Roark's Formulas, 8th ed., Table 10.7:
    J = a·c³·(1/3 − 0.21·(c/a)·(1 − c⁴/(12·a⁴))), a ≥ c the long and short sides; error < 0.5 %)."""
    a, c = max(b_m, h_m), min(b_m, h_m)
    return a * c**3 * (1.0 / 3.0 - 0.21 * (c / a) * (1.0 - c**4 / (12.0 * a**4)))


@dataclass(frozen=True)
class BeamSection:
    """Stiffnesses and inertias of one prismatic frame member about the arm's centroidal axis (SI units).

    With the axial strain ε = u′ − z·w″ − y·v″ (z out of plane, y across the width), a composite section
    (arm + bonded patch) couples stretching and both bendings through the first moments ∫E·z dA, ∫E·y dA
    and the product ∫E·y·z dA; a bare arm has them zero. ``kga_n`` (shear rigidity κ·G·A) and the rotary
    inertias enter the Timoshenko element only.
    """

    ea_n: float                 # axial rigidity EA [N]
    gj_n_m2: float              # torsional rigidity GJ [N·m²]
    ei_out_n_m2: float          # out-of-plane bending rigidity ∫E·z² dA [N·m²]
    ei_in_n_m2: float           # in-plane bending rigidity ∫E·y² dA [N·m²]
    rho_a_kg_m: float           # mass per length ρA [kg/m]
    rho_i_out_kg_m: float       # rotary inertia per length of out-of-plane bending ∫ρ·z² dA [kg·m]
    rho_i_in_kg_m: float        # ... of in-plane bending ∫ρ·y² dA [kg·m]
    kga_n: float                # shear rigidity κ·G·A [N] (the arm's; a thin patch's is neglected)
    width_m: float              # the arm's width b and thickness h (surface positions for strain recovery)
    thickness_m: float
    es_z_n_m: float = 0.0       # ∫E·z dA [N·m]
    es_y_n_m: float = 0.0       # ∫E·y dA [N·m]
    ei_yz_n_m2: float = 0.0     # ∫E·y·z dA [N·m²]

    @property
    def rho_ip_kg_m(self) -> float:
        """Torsional (polar) mass moment per length ∫ρ(y² + z²) dA [kg·m]."""
        return self.rho_i_out_kg_m + self.rho_i_in_kg_m

    @classmethod
    def of_arm(cls, arm: ArmSpec, poisson_ratio: float, layers: Sequence[Layer] = ()) -> BeamSection:
        """The arm with bonded ``layers`` (none: bare), from :func:`composite_sums`. Torsion and shear are the
        arm's alone (a 0.5 mm patch on a 6 mm arm): G = E/(2(1 + ν)), J of the rectangle, and Cowper's shear
        coefficient for a rectangle, κ = 10(1 + ν)/(12 + 11ν) (J. Appl. Mech. 33, 1966)."""
        s = composite_sums([arm_layer(arm), *layers])
        b, h = arm.width_m, arm.thickness_m
        g = arm.material.youngs_modulus_pa / (2.0 * (1.0 + poisson_ratio))
        kappa = 10.0 * (1.0 + poisson_ratio) / (12.0 + 11.0 * poisson_ratio)
        return cls(s.ea_n, g * rectangle_torsion_constant(b, h), s.ei_out_n_m2, s.ei_in_n_m2, s.rho_a_kg_m,
                   s.rho_i_out_kg_m, s.rho_i_in_kg_m, kappa * g * b * h, b, h, s.es_z_n_m, s.es_y_n_m, s.ei_yz_n_m2)
