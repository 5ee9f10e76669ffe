"""``get_harvested_power(rpm)``: the arm's harvest as a :class:`~piezonav.harvest.coupled.power_table.PowerTable`.

The coupled model's power at one patch, tabulated once on a dense RPM grid by the one table builder
(:func:`~piezonav.harvest.coupled.power_table.tabulate`, as the frame's; in the clamped arm's modal basis), one tone
per excitation harmonic, and
linearly interpolated (vectorised). On the default 601-point grid (10 RPM spacing) interpolation departs from
the exact model by well under 1 % (tested). ``arms`` identical arms each carry their own patch and motor (clamped
at the hub, so no arm feels another's motor).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from piezonav.harvest.coupled.arm_model import build_model
from piezonav.harvest.coupled.arm_solvers import tip_load_vectors
from piezonav.harvest.coupled.power_table import PowerTable, ToneLoad, tabulate
from piezonav.harvest.inputs.excitation import harmonic_names, harmonics
from piezonav.harvest.inputs.presets import RpmGrid, Study, preset
from piezonav.validation import require_int_range


def build_lookup(
    study: Study | None = None,
    patch: str | None = "P3",
    rpm_grid: RpmGrid | None = None,
    arms: int = 1,
    extrapolate: str = "error",
    solver: str = "modal",
) -> PowerTable:
    """Tabulate the coupled power of ``patch`` on ``arms`` identical arms (default: paper preset, P3), solved in the
    clamped arm's modal basis (``solver="direct"``: the frame's solve, for comparison; :data:`~piezonav.harvest.
    coupled.power_table.SOLVERS`)."""
    require_int_range("arms", arms, 1, 16)
    study = preset("paper") if study is None else study
    spec = study.spec_for(patch) if patch is not None else study.base
    if spec.patch is None:
        raise ValueError("the harvest lookup needs a patch")
    model = build_model(spec)

    grid = (rpm_grid or study.rpm_grid).values()
    freqs, forces, moments = harmonics(spec.excitation, grid)                     # (n_rpm, n_harmonics)
    loads = tip_load_vectors(model, forces, moments)
    tone_loads = [ToneLoad(r, float(f), 0, k, loads[r, k]) for r, row in enumerate(freqs) for k, f in enumerate(row)]
    one = tabulate(model.system, grid, tone_loads, (spec.patch.name,), harmonic_names(spec.excitation), 1,
                   spec.load_ohm, study.name, extrapolate, solver)
    if arms == 1:
        return one
    power = np.zeros((arms, arms) + one.power_w.shape[2:])
    for a in range(arms):
        power[a, a] = one.power_w[0, 0]
    return replace(one, power_w=power, patches=tuple(f"{spec.patch.name} arm {a + 1}" for a in range(arms)))


def get_harvested_power(
    rpm: np.ndarray, *, lookup: PowerTable | None = None, arms: int = 1, extrapolate: str = "error"
) -> np.ndarray:
    """Harvested power [W] at motor speed(s) ``rpm`` (vectorised), every motor at that speed.

    Default table: the ``paper`` preset's P3 patch (arm root, 50 × 15 × 0.5 mm PZT-5A, 100 kΩ) on
    ``arms`` arms, tabulated on 4,000–10,000 RPM. Pass a prebuilt ``lookup`` to avoid rebuilding it.
    """
    table = lookup if lookup is not None else build_lookup(arms=arms, extrapolate=extrapolate)
    return table(rpm)
