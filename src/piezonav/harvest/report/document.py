"""``piezonav harvest report``: Markdown report with PNG figures, the paper's values beside ours.

The report is a list of :class:`~piezonav.reporting.Section` s (:func:`sections`), one per table or study of the
paper's Section 2, each computing its results, drawing its figures and rendering its Markdown. Writes
``harvest_report.md``, ``harvest_results.json`` and ``figures/*.png`` into the output directory (each file
written to a temporary name and renamed, so an interrupted run never leaves a half file).
"""

from __future__ import annotations

import json
from pathlib import Path

from piezonav.files import atomic_write_text, jsonable
from piezonav.harvest.coupled.arm_table import build_lookup
from piezonav.harvest.inputs.presets import Study
from piezonav.harvest.report import frame_report, sensor_chain_report
from piezonav.harvest.report.figures import (
    contour_figure,
    frf_figure,
    mission_figure,
    mode_shapes_figure,
    patches_figure,
    power_rpm_figure,
    strain_figure,
    tornado_figure,
)
from piezonav.harvest.report.section2_studies import (
    audit_markdown,
    circuit_markdown,
    mission_markdown,
    optimise_markdown,
    sensitivity_markdown,
)
from piezonav.harvest.report.section2_tables import (
    intro_markdown,
    table4_markdown,
    table5_markdown,
    table6_markdown,
    table7_markdown,
)
from piezonav.harvest.studies import section2 as studies
from piezonav.harvest.studies.mission import mission_budget
from piezonav.harvest.studies.optimise import optimise_patch
from piezonav.harvest.studies.sensitivity import one_at_a_time, sobol_indices
from piezonav.reporting import Section, compute_sections, draw_sections, render_sections
from piezonav.xla import usable_cores

# ── the report ───────────────────────────────────────────────────────────────────────────────────────

def _mission_results(study: Study) -> dict:
    lookup = build_lookup(study, "P3" if "P3" in [p.name for p in study.patches] else None)
    return {"mission": mission_budget(lookup), "lookup_patch": lookup.patches[0]}


def _table7_results(study: Study) -> dict:
    has_p1 = "P1" in [p.name for p in study.patches]
    return {"table7": studies.table7(study, "P1") if has_p1 else None, "sweep": studies.rpm_sweep(study)}


def _figures(*fns):
    """One section's figure functions as one."""
    return lambda study, res, fig_dir: {k: v for fn in fns for k, v in fn(study, res, fig_dir).items()}


def sections(sobol_n: int = 128, frame: bool = False, circuit: bool = False) -> list[Section]:
    """The report's sections in order (``frame``: the four-arm frame; ``circuit``: the deployment circuit)."""
    out = [
        Section("intro", lambda s: {"study": s.name}, None, intro_markdown),
        Section("table4", lambda s: {"modal": studies.modal_table(s), "convergence": studies.convergence_study(s)},
                mode_shapes_figure, table4_markdown),
        Section("table5", lambda s: {"response": studies.response_table(s), "frf": studies.frf(s, with_patch=True),
                                     "frf_bare": studies.frf(s, with_patch=False), "strain": studies.strain_along_arm(s)},
                _figures(frf_figure, strain_figure), table5_markdown),
        Section("table6", lambda s: {"patches": studies.patch_table(s)}, patches_figure, table6_markdown),
        Section("table7", _table7_results, power_rpm_figure, table7_markdown),
        Section("circuit", lambda s: {"circuit": studies.circuit_summary(s)}, None, circuit_markdown),
        Section("optimise", lambda s: {"optimise": optimise_patch(s)}, contour_figure, optimise_markdown),
        Section("sensitivity", lambda s: {"oat": one_at_a_time(s), "sobol": sobol_indices(s, n_base=sobol_n)},
                tornado_figure, sensitivity_markdown),
        Section("mission", _mission_results, mission_figure, mission_markdown),
    ]
    if frame:
        out.append(frame_report.SECTION)
    if circuit:
        out.append(sensor_chain_report.SECTION)
    return [*out, Section("audit", None, None, audit_markdown)]


def _sections_of(res: dict) -> list[Section]:
    return sections(frame="frame" in res, circuit="deployment" in res)


def compute(study: Study, sobol_n: int = 128, frame: bool = False, circuit: bool = False) -> dict:
    """Every Section-2 result the report needs, as plain data (``frame``: also the four-arm frame section;
    ``circuit``: also the deployment-circuit section), the sections computing in threads, one per core."""
    return compute_sections(sections(sobol_n, frame, circuit), study, workers=usable_cores())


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
