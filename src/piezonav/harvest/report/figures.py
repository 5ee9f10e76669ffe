"""The harvest report's figures, one function per figure: ``(study, results, fig_dir) → {name: path}``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from piezonav.data import paper_values
from piezonav.harvest.coupled.arm_model import build_model
from piezonav.harvest.inputs.presets import Study
from piezonav.harvest.structure.arm_mesh import field_operator
from piezonav.harvest.structure.closed_form import cantilever_mode_shapes
from piezonav.reporting import new_figure, save_figure


def mode_shapes_figure(study: Study, res: dict, fig_dir: Path) -> dict[str, str]:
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


def frf_figure(study: Study, res: dict, fig_dir: Path) -> dict[str, str]:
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


def strain_figure(study: Study, res: dict, fig_dir: Path) -> dict[str, str]:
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


def power_rpm_figure(study: Study, res: dict, fig_dir: Path) -> dict[str, str]:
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


def patches_figure(study: Study, res: dict, fig_dir: Path) -> dict[str, str]:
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


def contour_figure(study: Study, res: dict, fig_dir: Path) -> dict[str, str]:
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


def tornado_figure(study: Study, res: dict, fig_dir: Path) -> dict[str, str]:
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


def mission_figure(study: Study, res: dict, fig_dir: Path) -> dict[str, str]:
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
