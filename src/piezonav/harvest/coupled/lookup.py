"""``get_harvested_power(rpm)``: the arm's harvest as a :class:`~piezonav.harvest.coupled.power_table.PowerTable`.

The coupled model's power at one patch, tabulated once on a dense RPM grid, one tone per excitation harmonic, and
linearly interpolated (vectorised). On the default 601-point grid (10 RPM spacing) interpolation departs from
the exact model by well under 1 % (tested). ``arms`` identical arms each carry their own patch and motor (clamped
at the hub, so no arm feels another's motor).
"""

from __future__ import annotations

import numpy as np

from piezonav.harvest.coupled.model import build_model
from piezonav.harvest.coupled.power_table import PowerTable
from piezonav.harvest.coupled.response import speed_response
from piezonav.harvest.inputs.excitation import harmonic_names
from piezonav.harvest.inputs.presets import RpmGrid, Study, preset
from piezonav.util import require_int_range


def build_lookup(
    study: Study | None = None,
    patch: str | None = "P3",
    rpm_grid: RpmGrid | None = None,
    arms: int = 1,
    extrapolate: str = "error",
) -> PowerTable:
    """Tabulate the coupled power of ``patch`` on ``arms`` identical arms (default: paper preset, P3)."""
    require_int_range("arms", arms, 1, 16)
    study = preset("paper") if study is None else study
    spec = study.spec_for(patch) if patch is not None else study.base
    if spec.patch is None:
        raise ValueError("the harvest lookup needs a patch")
    grid = (rpm_grid or study.rpm_grid).values()
    per_tone = speed_response(build_model(spec), grid).power_per_harmonic_w.T            # (n_tones, n_rpm)
    power = np.zeros((arms, arms) + per_tone.shape)
    for a in range(arms):
        power[a, a] = per_tone
    patches = (spec.patch.name,) if arms == 1 else tuple(f"{spec.patch.name} arm {a + 1}" for a in range(arms))
    return PowerTable(grid, power, patches, harmonic_names(spec.excitation), study.name, extrapolate)


def get_harvested_power(
    rpm: np.ndarray, *, lookup: PowerTable | None = None, arms: int = 1, extrapolate: str = "error"
) -> np.ndarray:
    """Harvested power [W] at motor speed(s) ``rpm`` (vectorised), every motor at that speed.

    Default table: the ``paper`` preset's P3 patch (arm root, 50 × 15 × 0.5 mm PZT-5A, 100 kΩ) on
    ``arms`` arms, tabulated on 4,000–10,000 RPM. Pass a prebuilt ``lookup`` to avoid rebuilding it.
    """
    table = lookup if lookup is not None else build_lookup(arms=arms, extrapolate=extrapolate)
    return table(rpm)
