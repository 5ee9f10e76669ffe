"""``piezonav harvest report``: Markdown report with PNG figures, the paper's values beside ours.

The report is a list of :class:`~piezonav.reporting.Section` s (:func:`sections`), one per table or study of the
paper's Section 2, each computing its results, drawing its figures and rendering its Markdown. Writes
``harvest_report.md``, ``harvest_results.json`` and ``figures/*.png`` into the output directory (each file
written to a temporary name and renamed, so an interrupted run never leaves a half file).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from piezonav.data import paper_values
from piezonav.harvest.coupled.lookup import build_lookup
from piezonav.harvest.coupled.model import build_model
from piezonav.harvest.inputs.presets import Study, preset
from piezonav.harvest.report import deployment as deployment_report
from piezonav.harvest.report import frame as frame_report
from piezonav.harvest.structure.closed_form import cantilever_mode_shapes
from piezonav.harvest.structure.fe import field_operator
from piezonav.harvest.studies import section2 as studies
from piezonav.harvest.studies.audit import formula_findings, paper_formula_fit_gap, section2_findings
from piezonav.harvest.studies.mission import mission_budget
from piezonav.harvest.studies.optimise import optimise_patch
from piezonav.harvest.studies.sensitivity import one_at_a_time, sobol_indices
from piezonav.reporting import Section, compute_sections, draw_sections, render_sections
from piezonav.util import atomic_write_text, jsonable, md_table, new_figure, save_figure


def _fmt(v: float, digits: int = 4) -> str:
    return f"{v:.{digits}f}"


# ── figures ──────────────────────────────────────────────────────────────────────────────────────────

def _mode_shapes_figure(study: Study, res: dict, fig_dir: Path) -> dict[str, str]:
    """Mode shapes: FE interpolation vs closed form."""
    model = build_model(study.base.with_patch(None))
    arm = study.base.arm
    x = np.linspace(0, arm.length_m, 200)
    fe_shapes = field_operator(model.mesh, x, 0) @ model.modes[:, :4]
    exact = cantilever_mode_shapes(x, arm.mass_per_length_kg_m, arm.length_m, 4)
    fig, ax = new_figure(figsize=(7, 4))
    for r in range(4):
        sign = np.sign(fe_shapes[-1, r] * exact[-1, r]) or 1.0
        ax.plot(x * 1e3, sign * fe_shapes[:, r], lw=2, label=f"mode {r + 1} FE {model.freqs_hz[r]:.1f} Hz")
        ax.plot(x * 1e3, exact[:, r], "k--", lw=0.8)
    ax.set(xlabel="x (mm from hub)", ylabel="mass-normalised φ (1/√kg)", title="Mode shapes (dashed: closed form)")
    ax.legend(fontsize=8)
    save_figure(fig, fig_dir / "mode_shapes.png")
    return {"mode_shapes": "figures/mode_shapes.png"}


def _frf_figure(study: Study, res: dict, fig_dir: Path) -> dict[str, str]:
    """FRFs with the excitation lines."""
    conds = study.conditions
    fig, (a1, a2, a3) = new_figure(3, 1, figsize=(7, 8), sharex=True)
    frf, bare = res["frf"], res["frf_bare"]
    a1.semilogy(bare["freq_hz"], bare["tip_receptance_m_per_n"] * 1e6, label="bare arm")
    a1.semilogy(frf["freq_hz"], frf["tip_receptance_m_per_n"] * 1e6, label=f"with {study.base.patch.name}")
    a2.semilogy(frf["freq_hz"], frf["power_w_per_n2"] * 1e3, color="C1")
    for name, rpm in conds.items():
        f = rpm * study.base.excitation.n_blades / 60
        for a in (a1, a2, a3):
            a.axvline(f, color="gray", ls=":", lw=1)
        a1.text(f, bare["tip_receptance_m_per_n"].max() * 1e6, name, rotation=90, va="top", fontsize=7)
    a1.set(ylabel="tip receptance (µm/N)", title="Frequency response to a unit tip force (dotted: blade-pass lines)")
    a1.legend(fontsize=8)
    a2.set(ylabel=f"power at {study.base.load_ohm / 1e3:g} kΩ (mW/N²)")
    ol = res["circuit"]["optimal_load_vs_frequency"]
    a3.semilogy(ol["freq_hz"], ol["optimal_load_ohm"] / 1e3, label="optimal load (coupled)")
    a3.semilogy(ol["freq_hz"], ol["matched_capacitor_ohm"] / 1e3, "k--", lw=0.8, label="1/(ωC_p)")
    a3.set(xlabel="frequency (Hz)", ylabel="load (kΩ)")
    a3.legend(fontsize=8)
    save_figure(fig, fig_dir / "frf.png")
    return {"frf": "figures/frf.png"}


def _strain_figure(study: Study, res: dict, fig_dir: Path) -> dict[str, str]:
    """Strain along the arm."""
    st = res["strain"]
    fig, ax = new_figure(figsize=(7, 4))
    for i, c in enumerate(st["conditions"]):
        ax.plot(st["x_m"] * 1e3, st["surface_strain"][i] * 1e6, label=c)
    for p in study.patches:
        ax.axvspan(p.start_m * 1e3, p.end_m * 1e3, alpha=0.05, color="k")
    ax.set(xlabel="x (mm from hub)", ylabel="surface strain amplitude (µε)", title="Bending strain along the bare arm")
    ax.legend()
    save_figure(fig, fig_dir / "strain_along_arm.png")
    return {"strain": "figures/strain_along_arm.png"}


def _power_rpm_figure(study: Study, res: dict, fig_dir: Path) -> dict[str, str]:
    """Power vs RPM."""
    sw = res["sweep"]
    fig, ax = new_figure(figsize=(7, 4))
    ax.semilogy(sw["rpm"], sw["power_w"] * 1e3, label=f"{sw['patch']} coupled")
    if res["table7"]:
        t7 = res["table7"]
        ax.semilogy([r["rpm"] for r in t7], [r["power_w"] * 1e3 for r in t7], "o-", ms=4, label="P1 coupled")
        ax.semilogy([r["rpm"] for r in t7], [r["paper_formula_power_w"] * 1e3 for r in t7], "s--", ms=4, label="P1 paper formula")
        pub = paper_values()["table7"]
        ax.semilogy([r["rpm"] for r in pub], [r["power_p1_mw"] for r in pub], "k^", label="P1 paper Table 7")
    ax.set(xlabel="motor speed (RPM)", ylabel="harvested power (mW)", title="Power vs motor speed")
    ax.legend(fontsize=8)
    save_figure(fig, fig_dir / "power_vs_rpm.png")
    return {"power_rpm": "figures/power_vs_rpm.png"}


def _patches_figure(study: Study, res: dict, fig_dir: Path) -> dict[str, str]:
    """Patch comparison."""
    rows = res["patches"]
    pub6 = paper_values()["table6_mw"]
    fig, ax = new_figure(figsize=(7, 4))
    xs = np.arange(len(rows))
    ax.bar(xs - 0.2, [r["average_power_w"] * 1e3 for r in rows], 0.4, label="coupled model")
    ax.bar(xs + 0.2, [pub6.get(r["patch"], {}).get("average", np.nan) for r in rows], 0.4, label="paper Table 6")
    ax.set_yscale("log")
    ax.set_xticks(xs, [r["patch"] for r in rows])
    ax.set(ylabel="average power over 3 conditions (mW)", title="Patch locations")
    ax.legend()
    save_figure(fig, fig_dir / "patches.png")
    return {"patches": "figures/patches.png"}


def _contour_figure(study: Study, res: dict, fig_dir: Path) -> dict[str, str]:
    """Contour."""
    op = res["optimise"]
    fig, ax = new_figure(figsize=(7, 4))
    cs = ax.contourf(op["loads_ohm"] / 1e3, op["lengths_m"] * 1e3, op["power_w"] * 1e3, levels=20)
    fig.colorbar(cs, label="power (mW)")
    ax.plot(op["optimum"]["load_ohm"] / 1e3, op["optimum"]["length_m"] * 1e3, "r*", ms=12, label="optimum")
    ax.plot(op["baseline"]["load_ohm"] / 1e3, op["baseline"]["length_m"] * 1e3, "wo", label="baseline")
    ax.set_xscale("log")
    ax.set(xlabel="load (kΩ)", ylabel="patch length (mm)", title=f"{op['patch']} at {op['condition']}: length × load")
    ax.legend()
    save_figure(fig, fig_dir / "optimise_contour.png")
    return {"contour": "figures/optimise_contour.png"}


def _tornado_figure(study: Study, res: dict, fig_dir: Path) -> dict[str, str]:
    """Tornado."""
    oat = res["oat"]["rows"]
    fig, ax = new_figure(figsize=(7, 4))
    ys = np.arange(len(oat))[::-1]
    ax.barh(ys, [r["low_change_pct"] for r in oat], color="C0", label="−10 %")
    ax.barh(ys, [r["high_change_pct"] for r in oat], color="C3", label="+10 %")
    ax.set_yticks(ys, [r["label"] for r in oat])
    ax.axvline(0, color="k", lw=0.8)
    ax.set(xlabel="change in power (%)", title="One-at-a-time sensitivity (P3, hover)")
    ax.legend()
    save_figure(fig, fig_dir / "tornado.png")
    return {"tornado": "figures/tornado.png"}


def _mission_figure(study: Study, res: dict, fig_dir: Path) -> dict[str, str]:
    """Mission timeline."""
    tl = res["mission"]["timeline"]
    fig, a1 = new_figure(figsize=(7, 3.5))
    a1.plot(tl["t_s"], tl["power_per_patch_w"] * 1e3, color="C2")
    a1.set(xlabel="time (s)", ylabel="power per patch (mW)", title="Mission timeline")
    a2 = a1.twinx()
    a2.plot(tl["t_s"], tl["rpm"], color="gray", lw=0.8)
    a2.set_ylabel("RPM")
    save_figure(fig, fig_dir / "mission.png")
    return {"mission": "figures/mission.png"}


# ── Markdown ─────────────────────────────────────────────────────────────────────────────────────────

def _intro_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
    """Title and the model in one paragraph."""
    md = [f"# piezonav — harvesting model report (`{study.name}` preset)", ""]
    spec = study.base
    patch = spec.patch
    md += [
        "Coupled electromechanical Euler-Bernoulli FE of the DJI F450 arm "
        f"(L = {spec.arm.length_m * 1e3:g} mm, b = {spec.arm.width_m * 1e3:g} mm, h = {spec.arm.thickness_m * 1e3:g} mm, "
        f"{spec.arm.material.name}), {spec.n_elements} elements, Rayleigh damping ζ = {spec.damping.zeta} on modes "
        f"{spec.damping.modes}, `{spec.excitation.convention}` excitation, load {spec.load_ohm / 1e3:g} kΩ. "
        + (
            f"Patch: {patch.length_m * 1e3:g} × {patch.width_m * 1e3:g} × {patch.thickness_m * 1e3:g} mm "
            f"{patch.material.name} (thickness unstated in the paper; our choice)."
            if patch
            else ""
        ),
        "",
        '"paper" columns are the published values (package data, tagged by table); "ours" are computed by this run.',
        "",
    ]
    return md


def _table4_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
    """Table 4: natural frequencies, mesh convergence, mode shapes."""
    pv = paper_values()
    md = ["## Table 4 — natural frequencies", ""]
    t4 = pv["table4"]
    md.append(
        md_table(
            [
                "mode",
                "FE ours (Hz)",
                "FE paper (Hz)",
                "closed form ours (Hz)",
                "'analytical' paper (Hz)",
                "error ours (%)",
                "error paper (%)",
            ],
            [
                [
                    m["mode"],
                    f"{m['fe_hz']:.2f}",
                    t4["fe_hz"][i],
                    f"{m['closed_form_hz']:.2f}",
                    t4["analytical_hz"][i],
                    f"{m['error_pct']:.4f}",
                    t4["error_pct"][i],
                ]
                for i, m in enumerate(res["modal"])
            ],
        )
    )
    md += ["", "Mesh convergence (error % of modes 1–4; FE converges to the closed form from above):", ""]
    conv = res["convergence"]
    md.append(
        md_table(
            ["elements", *[f"mode {i + 1}" for i in range(conv["n_modes"])]],
            [[r["n_elements"], *[f"{e:.2e}" for e in r["error_pct"]]] for r in conv["rows"]],
        )
    )
    md += ["", f"![mode shapes]({figs['mode_shapes']})", ""]
    return md


def _table5_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
    """Table 5: displacement response of the bare arm, FRF and strain figures."""
    pv = paper_values()
    md = ["## Table 5 — displacement response (bare arm)", ""]
    t5 = pv["table5"]
    md.append(
        md_table(
            [
                "condition",
                "f_exc (Hz)",
                "F ours (mN)",
                "F paper (mN)",
                "U_tip ours (µm)",
                "U_tip paper (µm)",
                "U(0.4L) ours (µm)",
                "U_mid paper (µm)",
                "U(L/2) ours (µm)",
                "U_tip/U_static ours",
                "DAF paper",
            ],
            [
                [
                    r["condition"],
                    f"{r['f_exc_hz']:.1f}",
                    f"{r['force_n'] * 1e3:.1f}",
                    t5.get(r["condition"], {}).get("force_mn", "—"),
                    f"{r['tip_displacement_m'] * 1e6:.2f}",
                    t5.get(r["condition"], {}).get("u_tip_um", "—"),
                    f"{r['x04_displacement_m'] * 1e6:.2f}",
                    t5.get(r["condition"], {}).get("u_mid_um", "—"),
                    f"{r['mid_displacement_m'] * 1e6:.2f}",
                    f"{r['dynamic_amplification']:.4f}",
                    t5.get(r["condition"], {}).get("daf", "—"),
                ]
                for r in res["response"]
            ],
        )
    )
    md += ["", f"![FRF]({figs['frf']})", "", f"![strain]({figs['strain']})", ""]
    return md


def _table6_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
    """Table 6: power at the six patch locations, and why ours differ from the paper's."""
    pv = paper_values()
    spec = study.base
    md = [
        "## Table 6 — harvested power at six patch locations (mW)",
        "",
        f"Coupled two-way model at {spec.load_ohm / 1e3:g} kΩ; the paper's decoupled formula evaluated with the same patch "
        "and load beside it; energy-balance residual of each coupled solve in the last column.",
        "",
    ]
    conds = list(study.conditions)
    t6 = pv["table6_mw"]
    md.append(
        md_table(
            [
                "patch",
                "location",
                *[f"{c} ours" for c in conds],
                "avg ours",
                "avg paper formula",
                "avg paper Table 6",
                "energy balance",
            ],
            [
                [
                    r["patch"],
                    f"{r['start_m'] * 1e3:.1f}–{r['end_m'] * 1e3:.1f} mm, {r['surface']}",
                    *[_fmt(r["power_w"][c] * 1e3) for c in conds],
                    _fmt(r["average_power_w"] * 1e3),
                    _fmt(r["paper_formula_average_w"] * 1e3),
                    t6.get(r["patch"], {}).get("average", "—"),
                    f"{r['energy_balance_error_max']:.1e}",
                ]
                for r in res["patches"]
            ],
        )
    )
    gap = paper_formula_fit_gap(preset("paper"))
    md += [
        "",
        f"![patches]({figs['patches']})",
        "",
        "Why ours differ: the three conditions lie between modes 1 and 2, where the dynamic strain field is not the "
        "static cantilever one the paper's formula assumes, the patch stiffens the root and shifts mode 1 "
        f"({res['circuit']['short_circuit_hz'][0]:.1f} Hz with P3 vs {res['modal'][0]['fe_hz']:.2f} Hz bare), and power "
        "depends on load and frequency through the coupled circuit. Even the paper's own formula cannot reproduce its "
        f"P3 row: the best patch thickness and load for it ({gap['thickness_m'] * 1e3:.2f} mm, {gap['load_ohm'] / 1e3:.0f} kΩ) "
        f"still miss one of the three values by {gap['worst_error_pct']:.0f} %.",
        "",
    ]
    return md


def _table7_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
    """Table 7: power at P1 vs motor speed (only where the study has a P1 patch)."""
    if not res["table7"]:
        return []
    pv = paper_values()
    md = ["## Table 7 — power at P1 vs motor speed", ""]
    pub = pv["table7"]
    md.append(
        md_table(
            [
                "RPM",
                "F ours (mN)",
                "F paper (mN)",
                "U_tip ours (µm)",
                "U_tip paper (µm)",
                "P1 coupled (mW)",
                "P1 paper formula (mW)",
                "P1 paper (mW)",
            ],
            [
                [
                    f"{r['rpm']:.0f}",
                    f"{r['force_n'] * 1e3:.1f}",
                    p["force_mn"],
                    f"{r['tip_displacement_m'] * 1e6:.2f}",
                    p["u_tip_um"],
                    _fmt(r["power_w"] * 1e3),
                    _fmt(r["paper_formula_power_w"] * 1e3),
                    p["power_p1_mw"],
                ]
                for r, p in zip(res["table7"], pub, strict=True)
            ],
        )
    )
    sw = res["sweep"]
    monotonic = bool(np.all(np.diff(sw["power_w"]) > 0))
    trend = ("rises monotonically" if monotonic else "is not monotonic") + (
        f" over {sw['rpm'][0]:.0f}–{sw['rpm'][-1]:.0f} RPM at {sw['patch']}"
    )
    md += [
        "",
        f"![power vs rpm]({figs['power_rpm']})",
        "",
        f"In the coupled model the power {trend} (force ∝ RPM² while the blade-pass line moves toward mode 2). The "
        "paper's dip at 7,800 RPM follows the bare-arm tip-displacement minimum, which the power of a strain-driven "
        "patch need not inherit: the strain near the root and the tip displacement have different node patterns "
        "between modes 1 and 2.",
        "",
    ]
    return md


def _circuit_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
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
                [k, f"{v['optimal_load_ohm'] / 1e3:.1f}", f"{v['matched_capacitor_ohm'] / 1e3:.1f}", _fmt(v["power_w"] * 1e3)]
                for k, v in circ["optimal_load"].items()
            ],
        )
    )
    md.append("")
    return md


def _optimise_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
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
                    _fmt(op["baseline"]["power_w"] * 1e3),
                ],
                [
                    "optimum ours",
                    f"{op['optimum']['length_m'] * 1e3:.1f}",
                    f"{op['optimum']['load_ohm'] / 1e3:.1f}",
                    _fmt(op["optimum"]["power_w"] * 1e3),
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


def _sensitivity_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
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


def _mission_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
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


def _audit_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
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


# ── the report ───────────────────────────────────────────────────────────────────────────────────────

def _mission_results(study: Study) -> dict:
    lookup = build_lookup(study, "P3" if "P3" in [p.name for p in study.patches] else None)
    return {"mission": mission_budget(lookup), "lookup_patch": lookup.patch}


def _table7_results(study: Study) -> dict:
    has_p1 = "P1" in [p.name for p in study.patches]
    return {"table7": studies.table7(study, "P1") if has_p1 else None, "sweep": studies.rpm_sweep(study)}


def _figures(*fns):
    """One section's figure functions as one."""
    return lambda study, res, fig_dir: {k: v for fn in fns for k, v in fn(study, res, fig_dir).items()}


def sections(sobol_n: int = 128, frame: bool = False, circuit: bool = False) -> list[Section]:
    """The report's sections in order (``frame``: the four-arm frame; ``circuit``: the deployment circuit)."""
    out = [
        Section("intro", lambda s: {"study": s.name}, None, _intro_markdown),
        Section("table4", lambda s: {"modal": studies.modal_table(s), "convergence": studies.convergence_study(s)},
                _mode_shapes_figure, _table4_markdown),
        Section("table5", lambda s: {"response": studies.response_table(s), "frf": studies.frf(s, with_patch=True),
                                     "frf_bare": studies.frf(s, with_patch=False), "strain": studies.strain_along_arm(s)},
                _figures(_frf_figure, _strain_figure), _table5_markdown),
        Section("table6", lambda s: {"patches": studies.patch_table(s)}, _patches_figure, _table6_markdown),
        Section("table7", _table7_results, _power_rpm_figure, _table7_markdown),
        Section("circuit", lambda s: {"circuit": studies.circuit_summary(s)}, None, _circuit_markdown),
        Section("optimise", lambda s: {"optimise": optimise_patch(s)}, _contour_figure, _optimise_markdown),
        Section("sensitivity", lambda s: {"oat": one_at_a_time(s), "sobol": sobol_indices(s, n_base=sobol_n)},
                _tornado_figure, _sensitivity_markdown),
        Section("mission", _mission_results, _mission_figure, _mission_markdown),
    ]
    if frame:
        out.append(Section("frame", lambda s: {"frame": frame_report.compute()},
                           lambda s, res, d: {"frame_modes": frame_report.draw(d)},
                           lambda s, res, figs: frame_report.render(res["frame"], figs["frame_modes"])))
    if circuit:
        out.append(Section("deployment", lambda s: {"deployment": deployment_report.compute(s)},
                           lambda s, res, d: {"deployment": deployment_report.draw(res["deployment"], d)},
                           lambda s, res, figs: deployment_report.render(res["deployment"], figs["deployment"])))
    return [*out, Section("audit", None, None, _audit_markdown)]


def _sections_of(res: dict) -> list[Section]:
    return sections(frame="frame" in res, circuit="deployment" in res)


def compute(study: Study, sobol_n: int = 128, frame: bool = False, circuit: bool = False) -> dict:
    """Every Section-2 result the report needs, as plain data (``frame``: also the four-arm frame section;
    ``circuit``: also the deployment-circuit section)."""
    return compute_sections(sections(sobol_n, frame, circuit), study)


def draw_figures(study: Study, res: dict, fig_dir: Path) -> dict[str, str]:
    """The report's figures for the results ``res`` of :func:`compute`, drawn into ``fig_dir``."""
    return draw_sections(_sections_of(res), study, res, fig_dir)


def render_markdown(study: Study, res: dict, figs: dict[str, str]) -> str:
    """The report's Markdown for the results ``res`` of :func:`compute` and the figures ``figs``."""
    return render_sections(_sections_of(res), study, res, figs)


def write_report(study: Study, out_dir: str | Path, sobol_n: int = 128, frame: bool = False, circuit: bool = False) -> Path:
    """Compute everything, draw the figures and write the Markdown + JSON into ``out_dir`` (``frame``: with
    the four-arm frame section, ≈ 10 s more; ``circuit``: with the deployment-circuit section, ≈ 1 min more)."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} exists and is not a directory")
    res = compute(study, sobol_n=sobol_n, frame=frame, circuit=circuit)
    figs = draw_figures(study, res, out / "figures")
    atomic_write_text(out / "harvest_results.json", json.dumps(jsonable(res), indent=1))
    path = out / "harvest_report.md"
    atomic_write_text(path, render_markdown(study, res, figs))
    return path
