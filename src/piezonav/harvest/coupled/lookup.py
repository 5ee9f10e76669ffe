"""``get_harvested_power(rpm)``: the harvest table the navigation environment consumes.

A :class:`HarvestLookup` is the coupled model's power at one patch, tabulated once on a dense RPM grid
and linearly interpolated (vectorised). Outside the tabulated range the lookup does not guess:
``extrapolate="error"`` (default) raises ``ValueError`` naming the range, ``"clamp"`` holds the end
values. On the default 601-point grid (10 RPM spacing) interpolation departs from the exact model by
well under 1 % (tested).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from piezonav.harvest.coupled.model import build_model
from piezonav.harvest.coupled.response import speed_response
from piezonav.harvest.inputs.excitation import check_rpm
from piezonav.harvest.inputs.presets import RpmGrid, Study, preset
from piezonav.util import require_choice, require_int_range

EXTRAPOLATION = ("error", "clamp")


@dataclass(frozen=True)
class HarvestLookup:
    """Tabulated harvested power ``power_w`` [W] (per arm × ``arms``) at ``rpm`` [RPM]."""

    rpm: np.ndarray
    power_w: np.ndarray
    patch: str
    study: str
    extrapolate: str = "error"

    def __post_init__(self) -> None:
        require_choice("extrapolate", self.extrapolate, EXTRAPOLATION)

    def __call__(self, rpm: np.ndarray) -> np.ndarray:
        r = check_rpm(rpm)
        lo, hi = self.rpm[0], self.rpm[-1]
        if self.extrapolate == "error" and (r.min() < lo or r.max() > hi):
            raise ValueError(
                f"rpm must be in the tabulated range [{lo:g}, {hi:g}], got {r.min():g}–{r.max():g}; "
                "widen rpm_grid or pass extrapolate='clamp'"
            )
        out = np.interp(r, self.rpm, self.power_w).reshape(np.shape(rpm))
        return out if out.ndim else float(out)


def build_lookup(
    study: Study | None = None,
    patch: str | None = "P3",
    rpm_grid: RpmGrid | None = None,
    arms: int = 1,
    extrapolate: str = "error",
) -> HarvestLookup:
    """Tabulate the coupled power of ``patch`` on ``arms`` identical arms (default: paper preset, P3)."""
    require_int_range("arms", arms, 1, 16)
    study = preset("paper") if study is None else study
    spec = study.spec_for(patch) if patch is not None else study.base
    if spec.patch is None:
        raise ValueError("the harvest lookup needs a patch")
    grid = (rpm_grid or study.rpm_grid).values()
    power = speed_response(build_model(spec), grid).power_w * arms
    return HarvestLookup(grid, power, spec.patch.name, study.name, extrapolate)


def get_harvested_power(
    rpm: np.ndarray, *, lookup: HarvestLookup | None = None, arms: int = 1, extrapolate: str = "error"
) -> np.ndarray:
    """Harvested power [W] at motor speed(s) ``rpm`` (vectorised).

    Default table: the ``paper`` preset's P3 patch (arm root, 50 × 15 × 0.5 mm PZT-5A, 100 kΩ) on
    ``arms`` arms, tabulated on 4,000–10,000 RPM. Pass a prebuilt ``lookup`` to avoid rebuilding it.
    """
    table = lookup if lookup is not None else build_lookup(arms=arms, extrapolate=extrapolate)
    return table(rpm)
