"""The report's "Deployment circuit" section: what the §6.5 chain (patches → LTC3588 → 0.47 F → sensors)
makes of the harvest, and §2.12 / §4.3 recomputed through it.

Everything is computed here from :mod:`piezonav.harvest.circuits.sensor_chain`; :data:`SECTION` is the report's
:class:`~piezonav.reporting.Section` (``compute`` → plain data, ``figures`` draws, ``markdown`` only formats). About a
minute: three circuit optima per condition, and three 10-minute missions in the time domain.
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from piezonav.data import paper_values
from piezonav.harvest.circuits.reduced_model import reduce_arm, reduce_frame
from piezonav.harvest.circuits.sensor_chain import (
    HISTORY_INTERVAL_S,
    MOTOR_SPREAD,
    N_SENSORS,
    VL53L1X_MIN_V,
    VL53L1X_POWER_W,
    circuit_comparison,
    fly_through_circuit,
    mission_history,
    spread_motors,
)
from piezonav.harvest.coupled import frame_coupled as rsp
from piezonav.harvest.coupled.arm_model import build_model
from piezonav.harvest.inputs.frame_spec import frame_preset
from piezonav.harvest.inputs.presets import Study, preset
from piezonav.harvest.inputs.rotors import four_root_patches
from piezonav.harvest.inputs.spec import ExcitationSpec
from piezonav.harvest.structure import frame as fr
from piezonav.reporting import Section, map_threads, md_table, new_figure, save_figure
from piezonav.xla import usable_cores

#: (label, frame preset or None for the study's one-arm model × 4, hub, forcing) of the missions.
MISSIONS = ((None, None, "clamped", None), ("paper-frame, free hub", "paper-frame", "free", "paper"),
            ("f450-frame, free hub", "f450-frame", "free", "physical"))


def _frame_flight(preset_name, hub, forcing, rpm, circuit):
    spec = replace(frame_preset(preset_name), hub=hub, patches=four_root_patches())
    frame = fr.build_frame(spec)
    red = reduce_frame(frame, spec.patches, ExcitationSpec(convention=forcing), rsp.default_damping(frame))
    motors, phases = spread_motors(rpm, frame.n_arms)       # as `harvest frame mission` flies them
    return fly_through_circuit(red, motors, HISTORY_INTERVAL_S, circuit, phases_rad=phases)


def _mission(study: Study, case: tuple, rpm: np.ndarray, circuit) -> dict:
    """One of :data:`MISSIONS` flown through ``circuit``: its label and what :func:`fly_through_circuit` says."""
    label, frame_name, hub, forcing = case
    if frame_name is None:
        label = f"{study.name} {study.base.patch.name}, one arm × 4 (clamped)"
        red = reduce_arm(build_model(study.base)).replicated(4)
        out = fly_through_circuit(red, np.repeat(rpm[:, None], 4, axis=1), HISTORY_INTERVAL_S, circuit)
    else:
        out = _frame_flight(frame_name, hub, forcing, rpm, circuit)
    return {"label": label} | {k: v for k, v in out.items() if k != "energy_j"} | {"energy_j": out["energy_j"]}


def compute(study: Study | None = None) -> dict:
    """``{"deployment": …}``: the circuits at the study's conditions (its default patch; ``paper``'s P3 by default)
    and the chain over §2.12's mission. The comparison and the missions are independent: they run in threads, one
    per core (:func:`~piezonav.reporting.map_threads`), the frames' missions, the longest, first."""
    study = preset("paper") if study is None else study
    circuit = replace(study.circuit, kind="ltc3588")
    rpm = mission_history()
    frames_first = sorted(range(len(MISSIONS)), key=lambda i: MISSIONS[i][1] is None)
    tasks = [functools.partial(_mission, study, MISSIONS[i], rpm, circuit) for i in frames_first]
    tasks.append(functools.partial(circuit_comparison, study.base, study.conditions, study.circuit))
    *flown, rows = map_threads(lambda task: task(), tasks, usable_cores())
    missions = [flown[frames_first.index(i)] for i in range(len(MISSIONS))]
    return {"deployment": {"study": study.name, "circuit": {k: getattr(circuit, k) for k in circuit.__dataclass_fields__},
                           "conditions": rows, "missions": missions, "mission_rpm": rpm[::100].tolist()}}


def figures(study: Study | None, results: dict, fig_dir: Path) -> dict[str, str]:
    """``{"deployment": figures/NAME}``: the supercapacitor over the mission for each case, the RPM profile behind."""
    res = results["deployment"]
    fig, ax = new_figure(figsize=(9, 4.0))
    for i, m in enumerate(res["missions"]):
        ax.plot(m["curve"]["t_s"], m["curve"]["supercap_v"], color=f"C{i}", label=m["label"])
    ax.axhline(VL53L1X_MIN_V, color="k", ls="--", lw=0.8, label=f"VL53L1X minimum {VL53L1X_MIN_V} V")
    ax.set(xlabel="time (s)", ylabel="0.47 F supercapacitor (V)",
           title="§6.5 chain over §2.12's 10-minute mission (four LTC3588-like harvesters, one supercapacitor)")
    ax.title.set_fontsize(9)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=4, frameon=False)
    a2 = ax.twinx()
    a2.plot(np.arange(len(res["mission_rpm"])) * 100 * HISTORY_INTERVAL_S, res["mission_rpm"], color="0.75", lw=0.7)
    a2.set_ylabel("motor speed (RPM)", color="0.5")
    fig.tight_layout()
    save_figure(fig, fig_dir / "deployment_supercap.png")
    return {"deployment": "figures/deployment_supercap.png"}


def markdown(study: Study | None, results: dict, figs: dict[str, str]) -> list[str]:
    res = results["deployment"]
    c = res["circuit"]
    demand_w = N_SENSORS * VL53L1X_POWER_W
    md = ["## Deployment circuit", "",
          "The paper's §6.5 chain in the time domain (`piezonav harvest circuit`, `piezonav harvest [frame] mission "
          "--circuit ltc3588`): the patch's AC into a full-wave bridge (ideal diodes, or a "
          f"{c['bridge_drop_v']:g} V drop), parallel SSHI (γ = {math.exp(-math.pi / (2 * c['inversion_q'])):.2f}), and "
          f"an LTC3588-1-like chain — bridge into {c['input_capacitance_f'] * 1e6:g} µF, UVLO {c['uvlo_rising_v']:g} / "
          f"{c['uvlo_falling_v']:g} V, buck at η = {c['buck_efficiency']:g} into {c['supercap_f']:g} F with "
          f"{c['supercap_leakage_a'] * 1e6:g} µA leakage. Storage voltages are optimised per condition; the resistor "
          "column is the frequency-domain optimum.", "",
          md_table(["condition", "RPM", "resistor opt (µW)", "bridge, ideal (µW)", "ideal / resistor", "bridge (µW)",
                    "SSHI (µW)", "LTC3588 chain (µW)", "open-circuit V"],
                   [[r["condition"], f"{r['rpm']:.0f}", f"{r['ac_power_w'] * 1e6:.2f}", f"{r['dc_ideal_power_w'] * 1e6:.2f}",
                     f"{r['dc_ideal_over_ac']:.3f}", f"{r['dc_power_w'] * 1e6:.2f}", f"{r['sshi_power_w'] * 1e6:.2f}",
                     f"{r['ltc3588_power_w'] * 1e6:.2f}", f"{r['open_circuit_v']:.2f}"] for r in res["conditions"]]), ""]
    ratios = [r["dc_ideal_over_ac"] for r in res["conditions"]]
    md += [f"With ideal diodes the bridge delivers {min(ratios):.3f}–{max(ratios):.3f} of the resistive optimum "
           f"(textbook 2/π = {2 / math.pi:.3f}, Guyomar et al. 2005, Shu & Lien 2006)."]
    dead = [r["condition"] for r in res["conditions"] if r["ltc3588_power_w"] == 0.0]
    if dead:
        md += [f"The chain delivers nothing at {', '.join(dead)}: the patch's open-circuit swing stays below the UVLO "
               f"threshold plus the bridge drop ({c['uvlo_rising_v'] + c['bridge_drop_v']:.2f} V), so the buck never starts."]
    md += ["", f"![supercapacitor over the mission]({figs['deployment']})", ""]
    pv = paper_values()
    rows = []
    for m in res["missions"]:
        t = m["time_to_sensor_v_s"]
        ext = m["time_to_sensor_v_extrapolated_s"]
        reach = f"{t:.0f} s" if t is not None else (f"no (≈ {ext / 60:.0f} min at its mean power)" if math.isfinite(ext)
                                                   else "never: the patches never reach the UVLO")
        rows.append([m["label"], f"{m['delivered_j'] * 1e3:.1f}", f"{m['stored_j'] * 1e3:.1f}", f"{m['final_supercap_v']:.3f}",
                     reach, f"{m['mean_power_w'] * 1e6:.1f}", f"{m['sensor_share_pct']:.3f}"])
    md += ["§2.12's 10-minute mission through the chain, four root patches into one supercapacitor (frames: motors "
           f"±{MOTOR_SPREAD / 2:.1%} apart, so their phases drift):", "",
           md_table(["case", "into the supercap (mJ)", "left in it (mJ)", "final V", f"reaches {VL53L1X_MIN_V} V",
                     "mean power (µW)", f"of 8 × VL53L1X ({demand_w * 1e3:.0f} mW) %"], rows), ""]
    best = max(res["missions"], key=lambda m: m["delivered_j"])
    s212, s43 = pv["section2_12"], pv["section4_3"]
    top = res["conditions"][-1]
    md += [f"- **§2.12** (paper: {s212['energy_four_arm_mj']:g} mJ at the patches, {s212['energy_optimised_four_arm_mj']:g} mJ "
           "optimised): left in the supercapacitor after the mission, "
           + "; ".join(f"{m['label']}: {m['stored_j'] * 1e3:.1f} mJ" for m in res["missions"]) + ".",
           f"- **§4.3** (paper: the 8 sensors, \"{s212['sensor_load_mw']:g} mW total\", fully powered from harvest during "
           f"climbs): each VL53L1X draws ≈ {VL53L1X_POWER_W * 1e3:g} mW ranging, {demand_w * 1e3:.0f} mW for eight. "
           f"At a steady {top['rpm']:.0f} RPM the chain gives {top['ltc3588_power_w'] * 1e6:.0f} µW per patch, "
           f"{4 * top['ltc3588_power_w'] / demand_w:.2%} of that demand with four patches; over the mission the best case "
           f"covers {best['sensor_share_pct']:.3f} %. The paper's saving of {s43['sensor_saving_j']:g} J per 20-minute "
           "mission assumes all of the demand is met."]
    md.append("")
    return md


SECTION = Section("deployment", compute, figures, markdown)
