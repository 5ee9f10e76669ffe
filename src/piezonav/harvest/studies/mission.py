"""§2.12: mission energy budget from a flight profile of phases (duration, motor speed).

A phase holds its RPM, or ramps linearly from ``rpm`` to ``rpm_end``. Energy is ∫P(RPM(t)) dt by the
trapezoidal rule on a 0.1 s grid. The equivalents are the paper's: BLE transmissions at 8 µJ, seconds of a
1 mW barometric altimeter, hours of a 16 µW BLE node, share of an 11.1 V × 2.8 Ah pack, and the share of
the 8 × VL53L1X proximity-sensor load (5 mW total, as the paper states) that harvest covers.
"""

from __future__ import annotations

import numpy as np

from piezonav.harvest.coupled.power_table import PowerTable
from piezonav.harvest.inputs.mission_profile import SENSOR_LOAD_W, FlightPhase, default_mission
from piezonav.validation import require_int_range, require_positive

BLE_TRANSMISSION_J = 8e-6
ALTIMETER_W = 1e-3
BLE_NODE_W = 16e-6
PACK_J = 11.1 * 2.8 * 3600.0


def mission_budget(
    lookup: PowerTable, phases: tuple[FlightPhase, ...] | None = None, arms: int = 4, dt_s: float = 0.1
) -> dict:
    """Energy per patch and for ``arms`` arms, the paper's equivalents, and the power timeline; ``lookup(rpm)`` is
    the power [W] of what counts as one patch (a one-arm table, or a frame's patches summed, ``arms=1``)."""
    require_int_range("arms", arms, 1, 16)
    require_positive("dt_s", dt_s)
    phases = default_mission() if phases is None else tuple(phases)
    if not phases:
        raise ValueError("phases must hold at least one flight phase")
    t_parts, rpm_parts, t0 = [], [], 0.0
    for ph in phases:
        n = max(2, int(np.ceil(ph.duration_s / dt_s)) + 1)
        t = np.linspace(0.0, ph.duration_s, n)
        rpm_end = ph.rpm if ph.rpm_end is None else ph.rpm_end
        t_parts.append(t0 + t)
        rpm_parts.append(ph.rpm + (rpm_end - ph.rpm) * t / ph.duration_s)
        t0 += ph.duration_s
    power_per_phase = [lookup(r) for r in rpm_parts]
    energy_phase = [float(np.trapezoid(p, t)) for p, t in zip(power_per_phase, t_parts, strict=True)]
    e_patch = float(sum(energy_phase))
    e_total = arms * e_patch
    duration = t0
    mean_power = e_total / duration
    return {
        "duration_s": duration,
        "phases": [
            {"name": ph.name, "duration_s": ph.duration_s, "rpm": ph.rpm, "rpm_end": ph.rpm_end, "energy_per_patch_j": e}
            for ph, e in zip(phases, energy_phase, strict=True)
        ],
        "energy_per_patch_j": e_patch,
        "arms": arms,
        "energy_total_j": e_total,
        "mean_power_total_w": mean_power,
        "ble_transmissions": e_total / BLE_TRANSMISSION_J,
        "altimeter_s": e_total / ALTIMETER_W,
        "ble_node_h": e_total / BLE_NODE_W / 3600.0,
        "pack_share_pct": 100.0 * e_total / PACK_J,
        "sensor_load_covered_pct": 100.0 * mean_power / SENSOR_LOAD_W,
        "sensor_load_covered_at_max_pct": 100.0 * arms * float(lookup(9000.0)) / SENSOR_LOAD_W,
        "timeline": {
            "t_s": np.concatenate(t_parts),
            "rpm": np.concatenate(rpm_parts),
            "power_per_patch_w": np.concatenate(power_per_phase),
        },
    }


#: Speeds [RPM] on which :func:`frame_mission`'s table is built: the default mission's 4,600–9,000 RPM at
#: 100 RPM spacing, every steady phase speed (4,600, 5,200, 7,100, 9,000) on the grid. A frame's
#: resonances make linear interpolation between coarser points costly: at 200 RPM spacing (7,100 off the
#: grid) the free paper-frame's mission came out 6 % high.
MISSION_RPM = np.arange(4400.0, 9201.0, 100.0)


def frame_mission(table: PowerTable, phases=None) -> dict:
    """§2.12's mission budget on the frame: every motor on the profile's speed, each patch on its own load.

    ``mean``: motors at independent random phases (the expected harvest); ``envelope``: all in phase (the
    upper bound). Each is :func:`piezonav.harvest.studies.mission.mission_budget` of the patches' summed power
    (``energy_total_j`` = all patches); ``per_patch_j`` splits the mean by patch.
    """
    def budget(t: PowerTable):
        return mission_budget(t, phases, arms=1)

    return {"mean": budget(table), "envelope": budget(table.in_phase()),
            "per_patch_j": {p: budget(table.patch(p))["energy_total_j"] for p in table.patches}}
