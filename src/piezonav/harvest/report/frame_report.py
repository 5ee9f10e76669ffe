"""The report's "four-arm frame" section: modes, what reaches a root patch, and the four-arm budget.

Everything is computed here from :mod:`piezonav.harvest.structure.frame` and :mod:`piezonav.harvest.coupled.frame_coupled`;
:data:`SECTION` is the report's :class:`~piezonav.reporting.Section`: ``compute`` returns plain data, ``figures``
draws, ``markdown`` formats. The frame's own presets are used whatever the study (the section is about the frame).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from piezonav.data import paper_values
from piezonav.harvest.coupled import frame_coupled as rsp
from piezonav.harvest.coupled.arm_table import build_lookup
from piezonav.harvest.inputs.frame_spec import BEAM_THEORIES, FramePatch, FrameSpec, frame_preset
from piezonav.harvest.inputs.presets import Study
from piezonav.harvest.inputs.rotors import four_root_patches
from piezonav.harvest.inputs.spec import ExcitationSpec
from piezonav.harvest.structure import frame as fr
from piezonav.harvest.studies.mission import MISSION_RPM, frame_mission, mission_budget
from piezonav.reporting import Section, md_table, new_figure, save_figure

#: (preset, hub, forcing) of the budget table.
BUDGET_CASES = (("paper-frame", "clamped", "paper"), ("paper-frame", "free", "paper"),
                ("f450-frame", "clamped", "physical"), ("f450-frame", "free", "physical"))
HOVER_RPM = 5200.0


def compute(study: Study | None = None) -> dict:
    """``{"frame": …}``: mode clusters of three frame cases, beam theories, the root patch's sources, the four-arm
    budget."""
    modes = {f"{p} / {h}": fr.modal_summary(frame_preset(p).with_hub(h), 10)
             for p, h in (("paper-frame", "clamped"), ("paper-frame", "free"), ("f450-frame", "free"))}
    f450 = frame_preset("f450-frame")
    beam_theory = beam_theory_clusters(f450, 18)
    contributions = {}
    for label, patch in (("centred P3", FramePatch(name="root1")),
                         ("6 mm patch offset 5 mm", FramePatch(name="root1", width_m=0.006, offset_m=0.005))):
        spec = replace(f450, patches=(patch,))
        table = rsp.power_table(fr.build_frame(spec), spec.patches, [HOVER_RPM])
        contributions[label] = dict(zip(table.tones, table.power_w[0, :, :, 0].sum(axis=0).tolist(), strict=True))
    budget = []
    for preset, hub, forcing in BUDGET_CASES:
        spec = replace(frame_preset(preset), hub=hub, patches=four_root_patches())
        table = rsp.power_table(fr.build_frame(spec), spec.patches, MISSION_RPM, ExcitationSpec(convention=forcing))
        m = frame_mission(table)
        budget.append({"preset": preset, "hub": hub, "forcing": forcing, "mean_j": m["mean"]["energy_total_j"],
                       "envelope_j": m["envelope"]["energy_total_j"]})
    return {"frame": {"modes": modes, "beam_theory": beam_theory, "contributions_w": contributions, "budget": budget,
                      "single_arm_times_four_j": mission_budget(build_lookup(), arms=4)["energy_total_j"]}}


def beam_theory_clusters(spec: FrameSpec, n_modes: int) -> list[dict]:
    """The elastic clusters of ``spec``'s lowest ``n_modes`` modes (completed) under both beam theories, paired in
    order: the same family, arm pattern and multiplicity, or a ValueError (the pairing would compare unlike
    clusters)."""
    theories = [[c for c in fr.frame_clusters(fr.build_frame(replace(spec, beam=beam)), n_modes) if c.family != "rigid body"]
                for beam in BEAM_THEORIES]
    rows = []
    for e, t in zip(*theories, strict=True):
        if (e.family, e.arm_pattern, e.multiplicity) != (t.family, t.arm_pattern, t.multiplicity):
            raise ValueError(f"modes {fr.mode_numbers(e.modes)}: Euler-Bernoulli's {e.family}, {e.arm_pattern} ×"
                             f"{e.multiplicity} against Timoshenko's {t.family}, {t.arm_pattern} ×{t.multiplicity}")
        rows.append({"modes": list(e.modes), "multiplicity": e.multiplicity, "family": e.family,
                     "arm_pattern": e.arm_pattern, "euler_bernoulli_hz": e.freq_hz, "timoshenko_hz": t.freq_hz})
    return rows


def figures(study: Study | None, res: dict, fig_dir: Path) -> dict[str, str]:
    """``{"frame_modes": figures/NAME}``: 3-D shapes of the f450 frame's first elastic clusters (free hub), one per
    family and arm pattern; a repeated frequency drawn as the shape of its eigenspace that a tip load on arm 1
    excites (:func:`~piezonav.harvest.structure.frame.cluster_shape`), which no choice of eigenvectors changes."""
    frame = fr.build_frame(frame_preset("f450-frame"))
    freqs, shapes = fr.complete_mode_shapes(frame, 14)
    picks, seen = [], set()
    for c in fr.clusters_from_shapes(frame, freqs, shapes):
        if c.family != "rigid body" and (c.family, c.arm_pattern) not in seen:
            seen.add((c.family, c.arm_pattern))
            picks.append(c)
    picks = picks[:4]
    fig, _ = new_figure(0, figsize=(14, 3.8))
    x = frame.nodes_m
    for k, c in enumerate(picks):
        ax = fig.add_subplot(1, len(picks), k + 1, projection="3d")
        u = fr.cluster_shape(frame, shapes[c.indices], c.family)[:, :3]
        scale = 0.04 / np.abs(u).max()
        for ids in frame.arm_nodes:
            line = [0, *ids]
            ax.plot(x[line, 0], x[line, 1], x[line, 2], color="0.7", lw=1)
            d = x[line] + scale * u[line]
            ax.plot(d[:, 0], d[:, 1], d[:, 2], color="C0", lw=2)
        repeated = f" (×{c.multiplicity}: as a tip load on arm 1 excites it)" if c.multiplicity > 1 else ""
        ax.set(title=f"{c.freq_hz:.1f} Hz: {c.family}\n{c.arm_pattern}{repeated}", xlabel="x (m)", ylabel="y (m)")
        ax.set_zlim(-0.05, 0.05)
        ax.title.set_fontsize(8)
    fig.suptitle("f450-frame, free hub: first elastic modes (grey: undeformed)", fontsize=9)
    save_figure(fig, fig_dir / "frame_modes.png")
    return {"frame_modes": "figures/frame_modes.png"}


def markdown(study: Study | None, results: dict, figs: dict[str, str]) -> list[str]:
    res = results["frame"]
    md = ["## Four-arm frame", "",
          "3-D beam model of the X-frame (`piezonav harvest frame modal|response|mission`): four arms on a rigid "
          "hub, clamped (bench) or free (flight), motor masses at the tips; rotor forces per motor in their real "
          "directions (`physical`: the imbalance as a force rotating in the rotor plane at the shaft frequency, "
          "a dynamic-imbalance moment, thrust ripple at the blade-pass harmonics) or as the paper applies them "
          "(`paper`: a vertical tip force at the blade pass).", ""]
    md += ["Identical arms repeat frequencies; the modes of one frequency are reported together, by what their "
           "eigenspace fixes whatever eigenvectors the solver picks: its summed strain energy (family) and the arm "
           "motions it spans (`each arm independently`: any arm can move alone; `antisymmetric`: the pitch/roll-like "
           "pair).", ""]
    for case, summary in res["modes"].items():
        md += [f"Modes, {case}:", "", md_table(["modes", "f (Hz)", "family", "arms"],
               [[fr.mode_numbers(c["modes"]), f"{c['freq_hz']:.2f}", c["family"], c["arm_pattern"]]
                for c in summary["clusters"]]), ""]
    theory = res["beam_theory"]
    shift = [100 * (b["timoshenko_hz"] / b["euler_bernoulli_hz"] - 1) for b in theory]
    worst = int(np.argmax(np.abs(shift)))
    md += [f"Beam theory (f450-frame, free hub, first {sum(b['multiplicity'] for b in theory)} elastic modes): shear "
           f"deformation and rotary inertia (`--beam timoshenko`) change them by at most {abs(shift[worst]):.2f} % (a "
           f"{theory[worst]['family']} mode), so Euler-Bernoulli is the default:", "",
           md_table(["modes", "family", "arms", "Euler-Bernoulli (Hz)", "Timoshenko (Hz)", "Δ (%)"],
                    [[fr.mode_numbers(b["modes"]), b["family"], b["arm_pattern"], f"{b['euler_bernoulli_hz']:.2f}",
                      f"{b['timoshenko_hz']:.2f}", f"{d:+.2f}"] for b, d in zip(theory, shift, strict=True)]), ""]
    md += [f"![frame modes]({figs['frame_modes']})", "", f"What reaches a root patch of arm 1 on the flying f450 frame at "
           f"{HOVER_RPM:.0f} RPM (µW, all four motors, random phases), by source:", ""]
    sources = list(next(iter(res["contributions_w"].values())))
    heads = [f"{s} (force + dynamic moment)" if s == "imbalance" else s for s in sources]
    md += [md_table(["patch", *heads], [[label, *[f"{v[s] * 1e6:.3f}" for s in sources]]
                                        for label, v in res["contributions_w"].items()]), "",
           "The imbalance bends the arm in its own plane, whose strain changes sign across the width: a centred "
           "patch collects almost none of it, a patch off the centre line does. Out of plane, only the thrust "
           "ripple and the dynamic-imbalance moment drive the arm.", ""]
    pv = paper_values()["section2_12"]
    rows = [[f"{b['preset']}, hub {b['hub']}, {b['forcing']} forcing", f"{b['mean_j'] * 1e3:.2f}",
             f"{b['envelope_j'] * 1e3:.2f}"] for b in res["budget"]]
    rows += [["one arm × 4 (paper preset, P3)", f"{res['single_arm_times_four_j'] * 1e3:.2f}", "—"],
             [f"paper §2.12 ({pv['energy_single_p3_mj']:g} mJ × 4)", f"{pv['energy_four_arm_mj']:g}", "—"]]
    md += ["Four-arm mission budget (a P3 patch at each arm root, 100 kΩ each, the 10-minute profile), mJ:", "",
           md_table(["model", "motors at random phases", "motors in phase"], rows), ""]
    return md


SECTION = Section("frame", compute, figures, markdown)
