"""The harvest report's Markdown for the circuit, §2.10–2.12 and the audit of the paper's numbers, one function
per part: ``(study, results, figures) → lines``."""

from __future__ import annotations

from piezonav.data import paper_values
from piezonav.harvest.inputs.presets import Study, preset
from piezonav.harvest.report.section2_tables import fmt
from piezonav.harvest.studies.section2_audit import formula_findings, section2_findings
from piezonav.reporting import md_table


def circuit_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
    """The patch's circuit: capacitance, short- and open-circuit modes, optimal loads."""
    circ = res["circuit"]
    md = [
        "## Circuit",
        "",
        f"C_p = {circ['capacitance_f'] * 1e9:.2f} nF; short-circuit modes "
        + ", ".join(f"{f:.2f}" for f in circ["short_circuit_hz"])
        + " Hz; open-circuit "
        + ", ".join(f"{f:.2f}" for f in circ["open_circuit_hz"])
        + f" Hz; k31 implied by d31, E, ε33ᵀ = "
        f"{circ['k31_implied']:.3f} (Table 1 prints {circ['k31_nominal']}).",
        "",
    ]
    md.append(
        md_table(
            ["condition", "optimal load (kΩ)", "1/(ωC_p) (kΩ)", "power at optimum (mW)"],
            [
                [k, f"{v['optimal_load_ohm'] / 1e3:.1f}", f"{v['matched_capacitor_ohm'] / 1e3:.1f}", fmt(v["power_w"] * 1e3)]
                for k, v in circ["optimal_load"].items()
            ],
        )
    )
    md.append("")
    return md


def optimise_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
    """§2.10: patch length × load optimisation."""
    pv = paper_values()
    op = res["optimise"]
    s10 = pv["section2_10"]
    md = [
        "## §2.10 — patch length × load optimisation",
        "",
        md_table(
            ["", "length (mm)", "load (kΩ)", "power (mW)"],
            [
                [
                    "baseline ours",
                    f"{op['baseline']['length_m'] * 1e3:.1f}",
                    f"{op['baseline']['load_ohm'] / 1e3:.0f}",
                    fmt(op["baseline"]["power_w"] * 1e3),
                ],
                [
                    "optimum ours",
                    f"{op['optimum']['length_m'] * 1e3:.1f}",
                    f"{op['optimum']['load_ohm'] / 1e3:.1f}",
                    fmt(op["optimum"]["power_w"] * 1e3),
                ],
                [
                    "paper",
                    "–".join(map(str, s10["optimal_length_mm"])),
                    "–".join(map(str, s10["optimal_load_kohm"])),
                    f"{s10['optimal_power_mw']} (baseline {s10['baseline_power_mw']})",
                ],
            ],
        ),
        "",
        f"![contour]({figs['contour']})",
        "",
        "The optimal load tracks 1/(ωC_p) of the chosen patch (tens of kΩ for a 0.5 mm patch). "
        + (
            "The optimum length sits on the upper bound of the grid: longer patches still gain."
            if op["optimum"]["length_m"] >= op["lengths_m"].max() - 1e-6
            else f"The optimum length is interior: {op['optimum']['length_m'] * 1e3:.1f} mm."
        ),
        "",
    ]
    return md


def sensitivity_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
    """§2.11: one-at-a-time and Sobol sensitivity."""
    oat, sob = res["oat"], res["sobol"]
    md = [
        "## §2.11 — sensitivity",
        "",
        md_table(
            ["parameter", "−10 % (%)", "+10 % (%)", "Sobol S1", "Sobol ST"],
            [
                [
                    r["label"],
                    f"{r['low_change_pct']:+.1f}",
                    f"{r['high_change_pct']:+.1f}",
                    *next((f"{s['S1']:.3f}", f"{s['ST']:.3f}") for s in sob["rows"] if s["parameter"] == r["parameter"]),
                ]
                for r in oat["rows"]
            ],
        ),
        "",
        f"Sobol indices from {sob['n_evaluations']} coupled-model evaluations (SALib). The paper reports ±18–20 % for "
        "d31 and E_pzt and ±8–12 % for the arm; in the coupled model d31 and the permittivity dominate, E_pzt matters less "
        "(it also stiffens the arm), and damping barely matters because hover is far from resonance.",
        "",
        f"![tornado]({figs['tornado']})",
        "",
    ]
    return md


def mission_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
    """§2.12: the mission energy budget."""
    pv = paper_values()
    mi = res["mission"]
    s12 = pv["section2_12"]
    md = [
        "## §2.12 — mission energy budget",
        "",
        md_table(
            ["quantity", "ours", "paper"],
            [
                [
                    f"energy per {res['lookup_patch']} patch, 10 min (mJ)",
                    f"{mi['energy_per_patch_j'] * 1e3:.2f}",
                    s12["energy_single_p3_mj"],
                ],
                [
                    "energy, 4 arms (mJ)",
                    f"{mi['energy_total_j'] * 1e3:.1f}",
                    f"{s12['energy_four_arm_mj']} (optimised: {s12['energy_optimised_four_arm_mj']})",
                ],
                ["BLE transmissions at 8 µJ", f"{mi['ble_transmissions']:.0f}", s12["ble_transmissions"]],
                ["altimeter seconds at 1 mW", f"{mi['altimeter_s']:.0f}", s12["altimeter_s"]],
                ["BLE-node hours at 16 µW", f"{mi['ble_node_h']:.2f}", s12["ble_node_h"]],
                ["share of 11.1 V × 2.8 Ah pack (%)", f"{mi['pack_share_pct']:.2e}", s12["pack_share_pct"]],
                [
                    "sensor load (5 mW) covered, mission mean (%)",
                    f"{mi['sensor_load_covered_pct']:.1f}",
                    "100 (claimed in climbs)",
                ],
                ["sensor load covered at max throttle (%)", f"{mi['sensor_load_covered_at_max_pct']:.1f}", "100 (claimed)"],
            ],
        ),
        "",
        f"![mission]({figs['mission']})",
        "",
    ]
    return md


def audit_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
    """Where the paper's numbers do not follow from its model (always on the paper preset)."""
    md = [
        "## Audit — where the paper's numbers do not follow from its model",
        "",
        "Computed on the `paper` preset (the paper's model as stated), whatever preset this report uses.",
        "",
    ]
    for f in section2_findings(preset("paper")):
        md += [f"- **{f['item']}.** Paper: {f['paper']}. Ours: {f['ours']}. {f['evidence']}"]
    md += ["", "### The printed formulas", ""]
    for f in formula_findings(preset("paper")):
        md += [f"- **{f['item']}.** Paper: {f['paper']}. Ours: {f['ours']}. {f['evidence']}"]
    md.append("")
    return md
