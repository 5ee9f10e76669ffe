"""Cross-section properties of the arm, bare or with a bonded patch (composite section).

Layers are stacked through the thickness with y measured from the arm's mid-plane (upper surface at
+h/2). The composite neutral axis is the modulus-weighted centroid; EI is taken about it.
"""

from __future__ import annotations

from dataclasses import dataclass

from piezonav.harvest.inputs.spec import ArmSpec, PatchSpec


@dataclass(frozen=True)
class Section:
    """Bending properties of one beam segment.

    ``flexural_rigidity_n_m2`` EI [N·m²] about the neutral axis, ``mass_per_length_kg_m`` ρA [kg/m],
    ``neutral_axis_m`` position of the neutral axis from the arm mid-plane [m],
    ``piezo_offsets_m`` distances from the neutral axis to the mid-plane of each piezo layer [m] with
    their poling sign (+1 / −1) — empty for a bare arm.
    """

    flexural_rigidity_n_m2: float
    mass_per_length_kg_m: float
    neutral_axis_m: float
    piezo_offsets_m: tuple[tuple[float, float], ...] = ()


def _layers(arm: ArmSpec, patch: PatchSpec | None) -> list[tuple[float, float, float, float, float]]:
    """Layers as (E, ρ, width, y_bottom, y_top)."""
    h = arm.thickness_m
    layers = [(arm.material.youngs_modulus_pa, arm.material.density_kg_m3, arm.width_m, -h / 2, h / 2)]
    if patch is not None:
        e, rho, b, t = patch.material.youngs_modulus_pa, patch.material.density_kg_m3, patch.width_m, patch.thickness_m
        if patch.surface in ("upper", "both"):
            layers.append((e, rho, b, h / 2, h / 2 + t))
        if patch.surface in ("lower", "both"):
            layers.append((e, rho, b, -h / 2 - t, -h / 2))
    return layers


def section_properties(arm: ArmSpec, patch: PatchSpec | None = None) -> Section:
    """Composite section of the arm with ``patch`` bonded (``None``: bare arm)."""
    layers = _layers(arm, patch)
    ea = sum(e * b * (y1 - y0) for e, _, b, y0, y1 in layers)
    neutral = sum(e * b * (y1 - y0) * 0.5 * (y0 + y1) for e, _, b, y0, y1 in layers) / ea
    ei = sum(e * b * ((y1 - neutral) ** 3 - (y0 - neutral) ** 3) / 3.0 for e, _, b, y0, y1 in layers)
    rho_a = sum(rho * b * (y1 - y0) for _, rho, b, y0, y1 in layers)
    offsets: tuple[tuple[float, float], ...] = ()
    if patch is not None:
        # Bimorph: the lower layer is poled opposite, so in parallel wiring both layers' charges add.
        offsets = tuple((0.5 * (y0 + y1) - neutral, 1.0 if y0 >= 0 else -1.0) for *_, y0, y1 in layers[1:])
        if patch.surface == "lower":
            offsets = tuple((y, 1.0) for y, _ in offsets)
    return Section(ei, rho_a, neutral, offsets)
