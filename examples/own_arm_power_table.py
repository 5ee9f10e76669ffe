"""Your own arm and patch, from a TOML file to a power table.

Shows: :func:`piezonav.harvest.inputs.config_file.load_study` reading ``own_arm.toml`` (a carbon arm and one root
patch on top of the paper's preset), the coupled FE model of that arm with its patch, its first natural frequencies,
and the harvested power [mW] at the file's operating conditions and on a grid of motor speeds — the table the
navigation env would take (:func:`piezonav.harvest.build_lookup`).

Run: ``python examples/own_arm_power_table.py [FILE.toml]`` — about 2 s (the same as
``piezonav harvest patches --config examples/own_arm.toml``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from piezonav.harvest import build_lookup, build_model, speed_response
from piezonav.harvest.inputs.config_file import load_study
from piezonav.harvest.inputs.presets import RpmGrid
from piezonav.harvest.studies.section2 import modal_table


def main(config: Path) -> None:
    study = load_study(config)
    patch = study.base.patch
    print(f"{study.name}: {study.base.arm.length_m * 1e3:g} mm {study.base.arm.material.name} arm, patch {patch.name} "
          f"({patch.length_m * 1e3:g} mm from {patch.start_m * 1e3:.1f} mm), {study.base.load_ohm / 1e3:g} kΩ")
    modes = modal_table(study, n_modes=3)
    print("natural frequencies (Hz):", ", ".join(f"{m['fe_hz']:.1f}" for m in modes))

    model = build_model(study.base)                      # the arm with its default patch, coupled to the load
    rpm = np.array(list(study.conditions.values()), float)
    power = speed_response(model, rpm).power_w
    print("\ncondition      RPM   power (mW)")
    for (name, r), p in zip(study.conditions.items(), power, strict=True):
        print(f"{name:<12} {r:6.0f}   {p * 1e3:9.4f}")

    table = build_lookup(study, None, rpm_grid=RpmGrid(4000.0, 10000.0, 61))      # None: the default patch
    print(f"\npower table: {len(table.rpm)} speeds {table.rpm[0]:g}–{table.rpm[-1]:g} RPM, "
          f"peak {table(table.rpm).max() * 1e3:.3f} mW; at 6000 RPM {table(6000.0) * 1e3:.4f} mW")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).with_name("own_arm.toml"))
