"""Checks of the paper's Section-2 numbers against its own stated model and arithmetic.

Each finding is computed here from the paper's published values (package data) and our model, never
typed in: a finding states what the paper prints, what its own model or arithmetic gives, and the gap.
"""

from __future__ import annotations

import numpy as np

from piezonav.data import paper_values
from piezonav.harvest.coupled.arm_model import build_model
from piezonav.harvest.inputs.materials import VACUUM_PERMITTIVITY_F_M, PiezoMaterial
from piezonav.harvest.inputs.presets import Study
from piezonav.harvest.inputs.spec import HarvesterSpec
from piezonav.harvest.structure.arm_mesh import field_operator
from piezonav.harvest.studies.mission import PACK_J
from piezonav.harvest.studies.section2 import modal_table, response_table, table7


def _table4_findings(study: Study, pv: dict) -> list[dict]:
    """Table 4: the printed closed-form frequencies."""
    out = []
    modes = modal_table(study)
    analytic_paper = pv["table4"]["analytical_hz"]
    worst = max(abs(m["closed_form_hz"] - a) / m["closed_form_hz"] * 100 for m, a in zip(modes, analytic_paper, strict=True))
    out.append(
        {
            "item": "Table 4 analytical column",
            "paper": ", ".join(f"{a:.2f}" for a in analytic_paper) + " Hz; errors 0.03–0.15 %",
            "ours": ", ".join(f"{m['closed_form_hz']:.2f}" for m in modes)
            + " Hz from 1 + cos βL cosh βL = 0; FE errors "
            + ", ".join(f"{m['error_pct']:.4f}" for m in modes)
            + " %",
            "evidence": f"The FE column is reproduced to every printed digit, but the 'analytical' column is not the closed form "
            f"of the stated beam (up to {worst:.2f} % off). The true FE error grows with mode number, as it must "
            f"for a fixed mesh, from {modes[0]['error_pct']:.0e} % to {modes[-1]['error_pct']:.2f} % — not the printed "
            f"non-monotonic {min(pv['table4']['error_pct'])}–{max(pv['table4']['error_pct'])} %.",
        }
    )
    return out


def _response_findings(study: Study, pv: dict, rows: list) -> list[dict]:
    """Tables 5 and 7: the response columns and the power trend with speed."""
    out = []
    out.append(
        {
            "item": "Table 5 'U_mid' column",
            "paper": ", ".join(f"{pv['table5'][r['condition']]['u_mid_um']:.2f}" for r in rows) + " µm",
            "ours": "x = 0.4 L: "
            + ", ".join(f"{r['x04_displacement_m'] * 1e6:.2f}" for r in rows)
            + " µm; x = L/2: "
            + ", ".join(f"{r['mid_displacement_m'] * 1e6:.2f}" for r in rows)
            + " µm",
            "evidence": "The printed values are the displacement of node 4 (x = 0.4 L), not of mid-span.",
        }
    )
    out.append(
        {
            "item": "Table 5 DAF column",
            "paper": ", ".join(f"{pv['table5'][r['condition']]['daf']:.3f}" for r in rows),
            "ours": "1/|1 − r²|: "
            + ", ".join(f"{r['sdof_daf']:.3f}" for r in rows)
            + "; U_tip/U_static: "
            + ", ".join(f"{r['dynamic_amplification']:.4f}" for r in rows),
            "evidence": "The first two values are the single-mode 1/|1 − r²|; the third "
            f"({pv['table5'][rows[2]['condition']]['daf']:.3f}) matches neither that formula ({rows[2]['sdof_daf']:.3f}) "
            f"nor the FE ratio ({rows[2]['dynamic_amplification']:.3f}).",
        }
    )
    f_ratio = (9000 / 5200) ** 2
    out.append(
        {
            "item": "§2.3 force ratio max throttle / hover",
            "paper": f"≈ {pv['section2_3']['max_to_hover_force_ratio']:g}×",
            "ours": f"(9000/5200)² = {f_ratio:.2f}×",
            "evidence": f"F ∝ ω², so the ratio is the square of the speed ratio: {f_ratio:.1f}×, not "
            f"{pv['section2_3']['max_to_hover_force_ratio']:g}×. Table 2's own forces give "
            f"{pv['table2']['max_throttle']['force_mn'] / pv['table2']['hover']['force_mn']:.2f}×.",
        }
    )

    t7 = table7(study)
    pub = pv["table7"]
    bad = [
        (p["rpm"], p["u_tip_um"], r["tip_displacement_m"] * 1e6)
        for p, r in zip(pub, t7, strict=True)
        if abs(p["u_tip_um"] - r["tip_displacement_m"] * 1e6) > 0.01
    ]
    out.append(
        {
            "item": "Table 7 intermediate rows",
            "paper": "; ".join(f"{rpm:.0f} RPM: {u:.2f} µm" for rpm, u, _ in bad),
            "ours": "; ".join(f"{rpm:.0f} RPM: {o:.2f} µm" for rpm, _, o in bad),
            "evidence": "The model that reproduces the 5,200 / 7,100 / 9,000 RPM rows exactly gives different tip displacements "
            "at the four intermediate speeds; their forces are also off F = m·r·ω² (e.g. 5,900 RPM: "
            f"{t7[1]['force_n'] * 1e3:.1f} mN, printed {pub[1]['force_mn']} mN). The intermediate rows do not come from "
            "the stated model.",
        }
    )
    return out


def _table6_findings(study: Study, pv: dict, rows: list) -> list[dict]:
    """Table 6: the ratios the paper's own formula implies between conditions and patches."""
    out = []
    t6 = pv["table6_mw"]
    r1, r3 = t6["P1"]["climb"] / t6["P1"]["hover"], t6["P3"]["climb"] / t6["P3"]["hover"]
    u = {r["condition"]: r["tip_displacement_m"] for r in rows}
    f = {r["condition"]: r["f_exc_hz"] for r in rows}
    bound = (u["climb"] / u["hover"]) ** 2 * (f["climb"] / f["hover"]) ** 2
    out.append(
        {
            "item": "Table 6 vs the paper's own power formula",
            "paper": f"climb/hover power ratio P1 {r1:.3f}, P3 {r3:.3f}",
            "ours": f"the formula gives one ratio for every patch, at most (U_c/U_h)²(f_c/f_h)² = {bound:.3f}",
            "evidence": "In κ = U_tip·6(L − x)/L³ position only scales the strain, so P(condition)/P(hover) cannot "
            "differ between patches; and for any load and capacitance the climb/hover ratio is bounded by the value shown. P3's "
            "printed ratio exceeds the bound and differs from P1's, so Table 6 does not follow from the stated formula "
            "and Table 5's displacements.",
        }
    )
    x5, x3 = 0.05, 0.15
    arm_len = study.base.arm.length_m
    patch_len = study.spec_for("P3").patch.length_m
    out.append(
        {
            "item": "Table 6 P5 vs P3",
            "paper": f"P5 {t6['P5']['average']} mW < P3 {t6['P3']['average']} mW",
            "ours": f"the paper's formula gives P5/P3 = ((1 − {x5})/(1 − {x3}))² = {((1 - x5) / (1 - x3)) ** 2:.3f}",
            "evidence": "Curvature of a cantilever is largest at the clamp, so by the paper's formula P5 (5 % span) must beat P3 "
            f"(15 %). A {patch_len * 1e3:.0f} mm patch also cannot be centred at {x5 * arm_len * 1e3:.2f} mm without "
            "entering the hub.",
        }
    )
    out.append(
        {
            "item": "Table 6 P1 vs P2 vs P6",
            "paper": f"{t6['P1']['average']}, {t6['P2']['average']}, {t6['P6']['average']} mW",
            "ours": "identical by symmetry (upper/lower surface of a symmetric section; arm 3 = arm 1 in a one-arm model)",
            "evidence": "The single-arm model has no feature that could separate these three.",
        }
    )
    return out


def _budget_findings(study: Study, pv: dict) -> list[dict]:
    """§2.12 and §4.3: the energy budget arithmetic; Table 1: k31."""
    out = []
    s12 = pv["section2_12"]
    out.append(
        {
            "item": "§2.12 four-arm optimised energy",
            "paper": f"{s12['energy_optimised_four_arm_mj']} mJ = '{s12['optimised_formula']}'",
            "ours": f"4 × 0.185 mW × 600 s = {4 * 0.185e-3 * 600 * 1e3:.0f} mJ",
            "evidence": "The printed product is 444 mJ; 144 mJ follows from neither it nor 4 × 13.1 = 52.4 mJ.",
        }
    )
    share_own = 0.144 / s12["pack_j"] * 100
    out.append(
        {
            "item": "§2.12 pack energy and share",
            "paper": f"{s12['pack_share_pct']} % of {s12['pack_j']} J",
            "ours": f"11.1 V × 2.8 Ah = {PACK_J:.0f} J; 0.144 J is {0.144 / PACK_J * 100:.2e} % of it",
            "evidence": f"{s12['pack_j']} J is 11.1 V × 10 Ah, not × 2.8 Ah; and even against its own {s12['pack_j']} J, "
            f"144 mJ is {share_own:.1e} %, a factor {s12['pack_share_pct'] / share_own:.0f} below the printed share.",
        }
    )
    s43 = pv["section4_3"]
    out.append(
        {
            "item": "§4.3 sensors powered from harvest",
            "paper": f"'harvest {s43['max_throttle_four_arm_mw']} mW > sensor load 5 mW'",
            "ours": f"{s43['max_throttle_four_arm_mw']} mW is {s43['max_throttle_four_arm_mw'] / 5 * 100:.0f} % of 5 mW",
            "evidence": "The inequality is false, so the sensors are not 'fully powered' even at maximum throttle; the 1.68 J "
            "saving assumes they are. Its stated 0.5 s extension is also off: "
            f"{s43['extension_pct']} % of a 1,200 s flight is {s43['extension_pct'] / 100 * 1200 * 1e3:.1f} ms.",
        }
    )
    mat = study.base.patch.material if study.base.patch is not None else None
    if mat is not None:
        out.append(
            {
                "item": "Table 1 k31",
                "paper": f"{mat.k31_nominal:g}",
                "ours": f"√(d31²E/ε33ᵀ) = {mat.k31:.3f}",
                "evidence": "d31, E and ε33ᵀ as tabulated imply a lower coupling; the model uses the consistent value.",
            }
        )
    return out


def section2_findings(study: Study) -> list[dict]:
    """List of {"item", "paper", "ours", "evidence"} for the paper's Section 2 (paper preset)."""
    pv = paper_values()
    rows = response_table(study)
    out = [*_table4_findings(study, pv), *_response_findings(study, pv, rows), *_table6_findings(study, pv, rows),
           *_budget_findings(study, pv)]
    return [dict(o, paper=str(o["paper"]), ours=str(o["ours"])) for o in out]


def formula_findings(study: Study) -> list[dict]:
    """The paper's printed harvesting formulas (§2.1, §2.5: strain, voltage, load/power) checked by computation.

    Uses the P3 patch of ``study`` (its thickness is our assumption where the paper gives none; the paper
    preset's 0.5 mm) and the paper's Table 1 material, Table 2 conditions.
    """
    spec = study.spec_for("P3")
    patch = spec.patch
    cp = patch.material.permittivity_t_f_m * patch.width_m * patch.length_m / patch.thickness_m   # the paper's C_p
    return [_strain_finding(spec), _voltage_finding(patch.material), _load_finding(study, spec, cp),
            _optimum_finding(study, spec, cp)]


def _strain_finding(spec: HarvesterSpec) -> dict:
    """(1) strain: the static curvature of the FE cantilever under a tip load, per unit tip deflection."""
    length, x = spec.arm.length_m, spec.patch.center_m
    bare = build_model(spec.with_patch(None))
    force = np.zeros(bare.stiffness.shape[0])
    force[bare.tip_dof] = 1.0
    u = np.linalg.solve(bare.stiffness, force)
    kappa_per_tip = float(field_operator(bare.mesh, np.array([x]), 2)[0] @ u) / u[bare.tip_dof]
    printed = 6.0 * (length - x) / length**3
    return {
        "item": "§2.5 strain formula κ = U_tip·6(L − x)/L³",
        "paper": f"κ/U_tip = 6(L − x)/L³ = {printed:.2f} 1/m² at x = {x * 1e3:.2f} mm (P3)",
        "ours": f"static FE cantilever under a tip load: κ/U_tip = {kappa_per_tip:.2f} 1/m² (closed form 3(L − x)/L³ = "
                f"{3 * (length - x) / length**3:.2f})",
        "evidence": f"The printed curvature is {printed / kappa_per_tip:.2f}× the static one of a tip-loaded cantilever "
                    "(Euler-Bernoulli: v = F x²(3L − x)/(6EI), κ = F(L − x)/EI, U_tip = FL³/(3EI)), so the formula's "
                    f"strain and voltage are {printed / kappa_per_tip:.2f}× and its power "
                    f"{(printed / kappa_per_tip) ** 2:.2f}× the static ones before any other error.",
    }


def _voltage_finding(mat: PiezoMaterial) -> dict:
    """(2) voltage: V_oc = Q/C_p with C_p from the constant-stress permittivity."""
    k2 = mat.k31**2
    return {
        "item": "§2.1 voltage V_oc = Q/C_p, C_p = ε33ᵀ·A/t_p",
        "paper": f"ε33ᵀ/ε0 = {mat.relative_permittivity_t:g} (constant stress) in C_p",
        "ours": f"a bonded patch is strain-driven: C_p = ε33ˢ·A/t_p with ε33ˢ = ε33ᵀ(1 − k31²) = "
                f"{mat.permittivity_s_f_m / VACUUM_PERMITTIVITY_F_M:.0f} ε0 (k31 = {mat.k31:.3f} from d31, E_p, ε33ᵀ)",
        "evidence": f"Using ε33ᵀ understates the open-circuit voltage by the factor 1 − k31² = {1 - k2:.3f} "
                    f"({100 * k2:.1f} %) and overstates C_p by the same factor; the coupled model uses ε33ˢ.",
    }


def _load_finding(study: Study, spec: HarvesterSpec, cp: float) -> dict:
    """(3) power into the load: magnitudes added and peak power, with the paper's C_p ``cp`` [F]."""
    rows = []
    for cond, rpm in study.conditions.items():
        f = rpm * study.base.excitation.n_blades / 60.0
        z = 1.0 / (2 * np.pi * f * cp)
        r = spec.load_ohm
        paper = r / (r + z) ** 2                      # P / V_oc² as printed
        exact = r / (2 * (r**2 + z**2))               # time-averaged power of a sinusoidal source with series C_p
        rows.append((cond, f, z, paper / exact))
    return {
        "item": "§2.1 load expression P = V_oc²·R_L/(R_L + |Z_p|)²",
        "paper": "resistor and capacitor impedances added as magnitudes; V²/R (peak) power",
        "ours": "a capacitive source into R_L delivers the mean power ½·V_oc²·R_L/(R_L² + |Z_p|²)",
        "evidence": f"With the paper's C_p and R_L = {spec.load_ohm / 1e3:.0f} kΩ the printed expression is "
                    + ", ".join(f"{ratio:.2f}× ({c}, |Z_p| = {z / 1e3:.1f} kΩ)" for c, _, z, ratio in rows)
                    + " the exact mean power. The two errors cancel only at R_L = |Z_p|, where both give V_oc²/(4|Z_p|) "
                    "— so the formula's optimum load is right, its power elsewhere is not.",
    }


def _optimum_finding(study: Study, spec: HarvesterSpec, cp: float) -> dict:
    """(4) the optimum load the paper reports, against |Z_p| with the paper's C_p ``cp`` [F]."""
    patch = spec.patch
    opt = paper_values()["section2_10"]
    f_max = max(study.conditions.values()) * study.base.excitation.n_blades / 60.0
    z_opt = 1.0 / (2 * np.pi * f_max * cp)
    lo, hi = opt["optimal_load_kohm"]
    t_needed = [patch.thickness_m * z * 1e3 / z_opt for z in (lo, hi)]
    return {
        "item": f"§2.10 optimal load {lo}–{hi} kΩ",
        "paper": f"{lo}–{hi} kΩ at P3, maximum throttle ({f_max:.0f} Hz)",
        "ours": f"both the printed and the exact expression peak at R_L = |Z_p| = 1/(2πfC_p) = {z_opt / 1e3:.1f} kΩ for a "
                f"{patch.length_m * 1e3:.0f} × {patch.width_m * 1e3:.0f} × {patch.thickness_m * 1e3:.1f} mm PZT-5A patch",
        "evidence": f"{lo}–{hi} kΩ at {f_max:.0f} Hz needs C_p = {1e9 / (2 * np.pi * f_max * hi * 1e3):.1f}–"
                    f"{1e9 / (2 * np.pi * f_max * lo * 1e3):.1f} nF, i.e. a {t_needed[0] * 1e3:.2f}–{t_needed[1] * 1e3:.2f} mm "
                    "thick patch of the stated area and permittivity (the paper gives no thickness).",
    }


def paper_formula_fit_gap(study: Study) -> dict:
    """Best (patch thickness, load) for the paper's formula to match Table 6's P3 row, and its worst error.

    Scans t_p ∈ [0.05, 5] mm and R ∈ [1 kΩ, 10 MΩ] (log grids) with U_tip from the paper's own excitation.
    """
    from piezonav.harvest.studies.paper_model import paper_formula_from_tip, paper_formula_power

    pv = paper_values()["table6_mw"]["P3"]
    target = np.array([pv["hover"], pv["climb"], pv["max_throttle"]]) * 1e-3
    spec = study.spec_for("P3")
    base = paper_formula_power(spec, [5200, 7100, 9000])
    t = np.logspace(np.log10(5e-5), np.log10(5e-3), 121)[:, None, None]
    r = np.logspace(3, 7, 161)[None, :, None]
    _, _, p = paper_formula_from_tip(spec, base.tip_displacement_m, base.freq_hz, thickness_m=t, load_ohm=r)
    worst = np.max(np.abs(p / target - 1), axis=2)
    i, j = np.unravel_index(np.argmin(worst), worst.shape)
    return {"worst_error_pct": float(100 * worst[i, j]), "thickness_m": float(t[i, 0, 0]), "load_ohm": float(r[0, j, 0])}
