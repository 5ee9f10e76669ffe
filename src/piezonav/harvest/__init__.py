"""Harvesting model: coupled electromechanical FE of a quadcopter arm with bonded PZT patches.

Start from a named configuration and its studies::

    from piezonav.harvest import preset, build_model, speed_response, get_harvested_power
    study = preset("paper")                     # Section 2 of the paper as stated
    model = build_model(study.spec_for("P3"))   # arm + arm-root patch, 100 kΩ load
    speed_response(model, [5200, 9000]).power_w # W, coupled two-way solve
    get_harvested_power([6000, 7000])           # W, the table the navigation env consumes
"""

from piezonav.harvest.coupled.arm_model import HarvesterModel, build_model
from piezonav.harvest.coupled.arm_response import speed_response
from piezonav.harvest.coupled.arm_solvers import solve_harmonic
from piezonav.harvest.coupled.arm_table import build_lookup, get_harvested_power
from piezonav.harvest.coupled.power_table import PowerTable
from piezonav.harvest.inputs.presets import Study, preset
from piezonav.harvest.inputs.spec import ArmSpec, DampingSpec, ExcitationSpec, HarvesterSpec, PatchSpec

__all__ = [
    "ArmSpec",
    "DampingSpec",
    "ExcitationSpec",
    "HarvesterModel",
    "HarvesterSpec",
    "PatchSpec",
    "PowerTable",
    "Study",
    "build_lookup",
    "build_model",
    "get_harvested_power",
    "preset",
    "solve_harmonic",
    "speed_response",
]
