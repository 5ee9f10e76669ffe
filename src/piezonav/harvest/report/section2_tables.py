"""The harvest report's Markdown for the paper's Tables 4–7 (the paper's values beside ours), one function per
table: ``(study, results, figures) → lines``."""

from __future__ import annotations

import numpy as np

from piezonav.data import paper_values
from piezonav.harvest.inputs.presets import Study, preset
from piezonav.harvest.studies.section2_audit import paper_formula_fit_gap
from piezonav.reporting import md_table


def fmt(v: float, digits: int = 4) -> str:
    """A power in the tables' fixed format (four decimals by default)."""
    return f"{v:.{digits}f}"


def intro_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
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


def table4_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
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
    conv = res["convergence"]
    md += ["", "Mesh convergence (error % of modes 1–4; FE converges to the closed form from above, as h⁴; "
           f"'{ROUND_OFF}': within {RESOLVED_ABOVE:g}× of the eigen solve's round-off bound ε·λ_max/2λ_r, so not "
           "the mesh's error):", ""]
    rows = [[r["n_elements"], *[f"{e:.2e}" if e > RESOLVED_ABOVE * b else ROUND_OFF
                                for e, b in zip(r["error_pct"], r["round_off_pct"], strict=True)]] for r in conv["rows"]]
    md.append(md_table(["elements", *[f"mode {i + 1}" for i in range(conv["n_modes"])]], rows))
    md += ["", f"![mode shapes]({figs['mode_shapes']})", ""]
    return md


#: A convergence error is printed only above this multiple of its round-off bound (the bound is a worst case,
#: ≈ 10× the spread a 1e-12 change of the inputs gives; benchmarks/goldens/README.md).
RESOLVED_ABOVE = 10.0
ROUND_OFF = "round-off"


def table5_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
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


def table6_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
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
                    *[fmt(r["power_w"][c] * 1e3) for c in conds],
                    fmt(r["average_power_w"] * 1e3),
                    fmt(r["paper_formula_average_w"] * 1e3),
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


def table7_markdown(study: Study, res: dict, figs: dict[str, str]) -> list[str]:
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
                    fmt(r["power_w"] * 1e3),
                    fmt(r["paper_formula_power_w"] * 1e3),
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
