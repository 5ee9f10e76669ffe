"""The reproduction report: a one-screen summary, every table of the paper beside ours, tests, figures, audit.

Writes ``report.md`` and a self-contained ``report.html`` (figures embedded as base64 PNG, headings with
anchors for the table of contents) into the results directory, with figures under ``figures/``.
Section 2 comes from the harvesting model's own report; Sections 4–5 from the finished runs of the
experiment matrix. Every statement that compares or concludes is computed from the numbers beside it.
"""

from __future__ import annotations

import json
import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from piezonav.agents.precision import AUTO
from piezonav.agents.registry import ALGORITHMS
from piezonav.data import paper_algorithms, paper_values
from piezonav.experiments import claim_report, dynamics_report, sensors_report, stats
from piezonav.experiments.execution import load_results
from piezonav.experiments.paper_audit import appendix_findings, section45_findings
from piezonav.experiments.report_harvest import FIG_SUBDIR, harvest_section
from piezonav.experiments.reproduction_figures import draw_figures
from piezonav.experiments.summary import (
    ONE_SEED,
    algo_label,
    astar_summary,
    cell_summary,
    experiment_cells,
    harvest_twin,
    main_algorithms,
    pm,
    sample_efficiency,
    seed_values,
)
from piezonav.files import atomic_write_text
from piezonav.reporting import Section, markdown_to_html, md_table, render_sections, slug


def _paper_pm(v, digits: int = 1) -> str:
    """A paper value as printed: ``mean ± std`` of a pair, the value itself, ``—`` where the paper has none."""
    if v is None:
        return "—"
    return f"{v[0]:.{digits}f} ± {v[1]:.{digits}f}" if isinstance(v, list) else str(v)


def _methods(cells, twin_first: bool = False) -> list[tuple[str, str, str]]:
    """(name, cell, paper key) of the main comparison's rows: each algorithm the matrix ran (registry order), and
    beside one with a harvest-bonus twin (:func:`harvest_twin`: the paper's SAC + harvest bonus) that twin — after
    it, or before it with ``twin_first`` (Table 13's order). The paper key is the cell's label."""
    rows = []
    for a in main_algorithms(cells):
        label, twin = algo_label(a), harvest_twin(a)
        if twin not in cells:
            rows.append((label, f"main/{a}", a))
            continue
        pair = [(f"{label} (energy-aware)", f"main/{a}", a), (f"{label} + harvest bonus", twin, twin.split("/")[1])]
        rows += pair[::-1] if twin_first else pair
    return rows


def _main_groups(sums: dict) -> dict[str, list[float]]:
    """Per-seed success of each main-comparison algorithm, keyed by its label (registry order)."""
    return {algo_label(a): seed_values(sums.get(f"main/{a}", {})) for a in main_algorithms(sums)}


def _paper_anova(sums: dict) -> float | None:
    """The paper's ANOVA F (Table 12) where the main comparison is over the paper's algorithms; else None."""
    same = set(main_algorithms(sums)) == set(paper_algorithms())
    return paper_values()["table12"]["anova_f"] if same else None


# ── markdown ─────────────────────────────────────────────────────────────────────────────────────────

def summaries(results: dict, which: str = "eval") -> dict:
    """Cell name → :func:`cell_summary` of evaluation ``which`` (``eval`` or ``eval_paper_budget``), plus ``astar``."""
    sums = {c: cell_summary(results, c, which) for c in results["manifest"]["cells"]}
    sums["astar"] = astar_summary(results)
    if results.get("astar_quadrotor"):
        sums["astar_quadrotor"] = astar_summary(results, "astar_quadrotor")
    return sums


def t_test_cells(r: dict) -> tuple[str, str, str]:
    """(t, p, d) as printed; two constant groups have no t-statistic."""
    if r["identical"]:
        return "— (identical groups)", "1", "0"
    return f"{r['t']:.3f}", f"{r['p']:.2g}", f"{r['cohens_d']:.2f}"


def _headline(results: dict, sums: dict, hres: dict) -> list[str]:
    """The one-screen summary: headline numbers beside the paper's, the audit, the scale."""
    pv = paper_values()
    m = results["manifest"]
    t13 = pv["table13"]
    rows = []
    for name, cell, paper in [*_methods(m["cells"]), ("A*+PID", "astar", "astar_pid")]:
        s, p = sums.get(cell, {}), t13.get(paper, {})
        rows.append([name, pm(s.get("success_pct")), _paper_pm(p.get("sr_pct")), pm(s.get("battery_pct")),
                     _paper_pm(p.get("battery_pct"))])
    groups = _main_groups(sums)
    lines = [md_table(["method", "success % ours", "paper", "battery used % ours", "paper"], rows), ""]
    if all(len(v) >= 2 for v in groups.values()):
        an = stats.anova(groups)
        f_txt = "undefined (all groups constant)" if not np.isfinite(an["f"]) else f"{an['f']:.2f} (p = {an['p']:.2g})"
        lines.append(f"- One-way ANOVA on per-seed success: F = {f_txt}; paper F = {_paper_pm(_paper_anova(sums))}.")
    lines.append("- " + best_agent_sentence(sums))
    t10 = pv["table10"]
    eb, en = sums.get("harvest/energy_bonus", {}), sums.get("harvest/energy_no_bonus", {})
    if "climb_pct" in eb and "climb_pct" in en:
        c0, c1 = t10["energy_no_harvest"]["climb_pct"], t10["energy_harvest"]["climb_pct"]
        lines.append(f"- Harvest bonus: climb share {en['climb_pct'][0]:.1f} → {eb['climb_pct'][0]:.1f} % "
                     f"({eb['climb_pct'][0] - en['climb_pct'][0]:+.1f} pp), harvest per episode "
                     f"{en['harvest_mj'][0]:.3f} → {eb['harvest_mj'][0]:.3f} mJ; paper {c0} → {c1} % ({c1 - c0:+d} pp).")
    p3 = next(p for p in hres["patches"] if p["patch"] == "P3")
    t6 = pv["table6_mw"]["P3"]
    hover_mw, max_mw = p3["power_w"]["hover"] * 1e3, p3["power_w"]["max_throttle"] * 1e3
    lines.append(f"- Harvesting (coupled FE, P3, 100 kΩ): {hover_mw:.4f} / {max_mw:.4f} mW "
                 f"at hover / max throttle (paper {t6['hover']} / {t6['max_throttle']}); first mode "
                 f"{hres['modal'][0]['fe_hz']:.2f} Hz (paper {pv['table4']['fe_hz'][0]}); 10-min mission "
                 f"{hres['mission']['energy_per_patch_j'] * 1e3:.1f} mJ per P3 patch "
                 f"(paper {pv['section2_12']['energy_single_p3_mj']}).")
    n_audit = hres["audit_count"] + len(section45_findings(sums)) + len(appendix_findings())
    lines.append(f"- Audit: {n_audit} findings where the paper's numbers, formulas and code are checked against its own "
                 "model, text and stated method, each with computed evidence ([§2](#section-2-harvesting-model), "
                 "[§4–5](#audit-sections-4-5), [code appendix](#audit-the-code-appendix)).")
    for extra in (claim_report.headline(sums, m), dynamics_report.headline(sums), sensors_report.headline(sums)):
        if extra:
            lines.append(extra)
    main = {a: m["cells"][f"main/{a}"] for a in main_algorithms(m["cells"])}
    budgets = " / ".join(f"{algo_label(a)} {c['steps']:,}" for a, c in main.items())
    seeds = len(next(iter(main.values()))["seeds"]) if main else 0
    lines.append(f"- Scale: **{m['scale']}** — main cells {budgets} steps × {seeds} seeds, "
                 f"{len(m['cells'])} cells, {len(results['runs'])} finished runs"
                 + (f", {len(results['missing'])} missing" if results["missing"] else "")
                 + f"; agents: `{m['agent_preset']}` preset"
                 + ("; dynamics: point mass and quadrotor." if m.get("dynamics") == "quadrotor" else "; dynamics: point mass."))
    return lines


def best_agent(sums: dict) -> dict:
    """:func:`stats.best_of` on the main cells' per-seed success (keys: the algorithms' labels), or an
    empty dict while a main cell has no finished run."""
    groups = _main_groups(sums)
    return stats.best_of(groups) if all(groups.values()) else {}


def best_agent_sentence(sums: dict) -> str:
    """The summary's ranking: a best agent only where the test on per-seed success says so."""
    pv = paper_values()
    b = best_agent(sums)
    paper_lead = pv["table13"]["sac"]["sr_pct"][0] - pv["table13"]["astar_pid"]["sr_pct"][0]
    paper = f"the paper ranks SAC first with {paper_lead:+.1f} pp over A*+PID."
    if not b:
        return "Best agent: — (a main cell has no finished run); " + paper
    r = b["test"]
    if r is None:
        return (f"Best agent: none named — a main cell has fewer than two seeds, so no test is possible "
                f"({ONE_SEED}); " + paper)
    pair = f"{r['a']} vs {r['b']}: Student's t p = {r['p']:.2g}, Bonferroni α = {r['alpha_corrected']:.3g}"
    if b["best"] is None:
        return f"Best agent: no significant difference at this scale ({pair}); " + paper
    astar = sums.get("astar", {}).get("success_pct")
    lead = f", {b['means'][b['best']] - astar[0]:+.1f} pp against A*+PID ({astar[0]:.1f} %)" if astar else ""
    return (f"Best agent: {b['best']} ({b['means'][b['best']]:.1f} % success; significantly above the others, "
            f"closest {pair}){lead}; " + paper)


SECTIONS = ("Summary", "Setting", "Table 11 — per-seed evaluation", "Table 12 — pairwise tests on per-seed success",
            "Table 13 — all methods vs A*+PID", "Table 10 — harvest-aware comparison (SAC)", claim_report.TITLE,
            "Sample efficiency (main runs)",
            "Reward ablation (Figure 2)", "Robustness (Figure 3b)", "Hyperparameter sensitivity (Figure 4)",
            "Obstacle density (Figure 5)", dynamics_report.TITLE, sensors_report.TITLE,
            "Compute", "Audit — Sections 4–5", "Audit — the code appendix",
            "Section 2 — harvesting model")


@dataclass(frozen=True)
class _Context:
    """What the reproduction report is about: the results, their summaries and the Section-2 report."""

    results: dict
    sums: dict
    budget_sums: dict
    timings: dict | None
    harvest: dict
    figs: dict
    quad_md: list


def _summary_md(c: _Context, res: dict, fig_paths: dict) -> list[str]:
    """Title, the one-screen summary and the contents."""
    results = c.results
    sums = c.sums
    timings = c.timings
    harvest = c.harvest
    quad_md = c.quad_md
    md = ["# piezonav — reproduction report", "", "## Summary", ""]
    md += _headline(results, sums, harvest["res"])
    optional = {"Compute": timings, dynamics_report.TITLE: quad_md, sensors_report.TITLE: sensors_report.section(sums)}
    shown = [s for s in SECTIONS if s not in optional or optional[s]]
    md += ["", "Contents: " + " · ".join(f"[{s}](#{slug(s)})" for s in shown), ""]
    return md


def _setting_md(c: _Context, res: dict, fig_paths: dict) -> list[str]:
    """How everything was evaluated; what a reduced matrix cuts."""
    m = c.results["manifest"]
    results = c.results
    md = []
    md += ["## Setting", ""]
    md += ["Evaluation: deterministic policy on the evaluation episodes of each seed (env keys from seed + 9999, the same "
           "episodes for every method, A*+PID included); success and battery are per-seed means over the evaluation "
           f"episodes ({_eval_episodes(results)} per seed), then mean ± sample std (ddof 1) across seeds. \"Energy-aware\" = "
           "reward mode `full` without the harvest bonus.", ""]
    md += [f"Agents: the `{m['agent_preset']}` preset "
           + ("(the configuration measured best on this env by the 5-seed studies of `benchmarks/studies/study_agents.py` "
              "and `benchmarks/studies/learning_speed.py`, tables in `benchmarks/studies/README.md`; `piezonav reproduce "
              "--agent-preset paper` uses the paper's Table 9 instead)" if m["agent_preset"] == "default" else
              "(the paper's Table 9)") + ". Main-comparison settings that differ from Table 9: "
           + "; ".join(f"{algo_label(a)} `{json.dumps(_vs_paper(a, m['cells'][f'main/{a}']['config']), sort_keys=True)}`"
                       for a in main_algorithms(m["cells"])) + ".", ""]
    md += [_precision_md(results), ""]
    if m["reduced"]:
        md += ["**This is a reduced matrix** (same code paths, every table and figure). What it cuts:", ""]
        md += [f"- {r}" for r in m["reduced"]]
        md += ["", "Run `piezonav reproduce` for the paper's scale.", ""]
    return md


def _table11_md(c: _Context, res: dict, fig_paths: dict) -> list[str]:
    """Table 11: per-seed evaluation of the main comparison, the paper's beside it (``—`` where it has none)."""
    sums = c.sums
    t11 = paper_values()["table11"]
    algos = main_algorithms(sums)
    per = {a: {p["seed"]: p for p in sums[f"main/{a}"]["per_seed"]} for a in algos}

    def paper_sr(seed):
        i = t11["seeds"].index(seed)
        return " / ".join(str(t11[f"{a}_sr"][i]) if f"{a}_sr" in t11 else "—" for a in algos)

    rows = []
    for s in sorted({s for a in per for s in per[a]}):
        row = [s]
        for a in algos:
            p = per[a].get(s)
            row += [f"{p['success_pct']:.1f}" if p else "—", f"{p['battery_pct']:.1f}" if p else "—"]
        rows.append([*row, paper_sr(s) if s in t11["seeds"] else "—"])
    rows.append(["mean ± std", *[pm(sums[f"main/{a}"].get(k)) for a in algos for k in ("success_pct", "battery_pct")],
                 " / ".join(_paper_pm(t11["mean_std"].get(f"{a}_sr")) for a in algos)])
    head = ["seed", *[f"{algo_label(a)} {q} %" for a in algos for q in ("SR", "bat")],
            "paper SR % " + " / ".join(algo_label(a) for a in algos)]
    return ["## Table 11 — per-seed evaluation", "", md_table(head, rows)]


def _table12_md(c: _Context, res: dict, fig_paths: dict) -> list[str]:
    """Table 12: pairwise tests, IQM with bootstrap CIs, Welch's test."""
    groups = _main_groups(c.sums)
    pairs = len(groups) * (len(groups) - 1) // 2
    md = ["", "## Table 12 — pairwise tests on per-seed success", "",
          f"Student's t (as the paper), Bonferroni α = 0.05/{pairs}; Cohen's d on the pooled sample std.", ""]
    if all(len(v) >= 2 for v in groups.values()):
        return md + _tests_md(c.sums, groups)
    return md + ["Needs at least two seeds per algorithm."]


def _tests_md(sums: dict, groups: dict[str, list[float]]) -> list[str]:
    """Table 12's rows (the paper's beside each pair it has), the IQM table and Welch's tests of ``groups``."""
    t12 = paper_values()["table12"]
    algo_of = {algo_label(a): a for a in main_algorithms(sums)}
    rows = []
    for r in stats.pairwise_tests(groups):
        p_ = t12.get(f"{algo_of[r['a']]}_vs_{algo_of[r['b']]}")
        poi = stats.probability_of_improvement_ci(groups[r["a"]], groups[r["b"]], n_boot=1000)
        t_s, p_s, d_s = t_test_cells(r)
        rows.append([f"{r['a']} vs {r['b']}", f"{r['delta']:.1f}", t_s, p_s, d_s, "yes" if r["significant"] else "no",
                     f"{poi[0]:.2f} [{poi[1]:.2f}, {poi[2]:.2f}]",
                     f"Δ {p_.get('delta_pp')} t {p_.get('t')} d {p_.get('d')}" if p_ else "—"])
    an, paper_f = stats.anova(groups), _paper_anova(sums)
    rows.append([f"ANOVA (all {len(groups)})", "—", f"F = {an['f']:.2f}" if np.isfinite(an["f"]) else "— (constant groups)",
                 f"{an['p']:.2g}" if np.isfinite(an["p"]) else "—", "—",
                 "yes" if an["p"] < 0.05 else "no", "—", "—" if paper_f is None else f"F {paper_f}"])
    md = [md_table(["comparison", "Δ SR (pp)", "t", "p", "Cohen's d", "significant", "P(improvement) [95 % CI]",
                    "paper"], rows)]
    md += ["", "Interquartile mean of per-seed success with stratified-bootstrap 95 % CIs (Agarwal et al. 2021):", ""]
    md.append(md_table(["algorithm", "IQM success % [95 % CI]", "mean"],
                       [[a, "{:.1f} [{:.1f}, {:.1f}]".format(*stats.stratified_bootstrap_ci(v, n_boot=1000)),
                         f"{np.mean(v):.1f}"] for a, v in groups.items()]))
    welch = stats.pairwise_tests(groups, equal_var=False)
    md += ["", "Welch's test (unequal variances): " + ", ".join(
        f"{r['a']}–{r['b']} " + ("identical groups" if r["identical"] else f"p = {r['p']:.2g}") for r in welch) + "."]
    return md


def _table13_md(c: _Context, res: dict, fig_paths: dict) -> list[str]:
    """Table 13: every method beside A*+PID (the paper's values, ``—`` where it has none)."""
    sums = c.sums
    t13 = paper_values()["table13"]
    comp = [*_methods(sums, twin_first=True), ("A*+PID (knows obstacles)", "astar", "astar_pid")]
    rows = [[n, pm(sums[cell].get("success_pct")), _paper_pm(t13.get(p, {}).get("sr_pct")), pm(sums[cell].get("battery_pct")),
             _paper_pm(t13.get(p, {}).get("battery_pct")), pm(sums[cell].get("reward")), _paper_pm(t13.get(p, {}).get("reward"))]
            for n, cell, p in comp]
    return ["", "## Table 13 — all methods vs A*+PID", "",
            md_table(["method", "SR % ours", "SR % paper", "battery % ours", "battery % paper", "reward ours", "reward paper"],
                     rows)]


def _table10_md(c: _Context, res: dict, fig_paths: dict) -> list[str]:
    """Table 10: the harvest-aware comparison of SAC."""
    sums = c.sums
    pv = paper_values()
    md = []
    t10 = pv["table10"]
    md += ["", "## Table 10 — harvest-aware comparison (SAC)", ""]
    rows = []
    for n, c, p in (("Standard reward (no energy terms)", "harvest/standard", "standard"),
                    ("Energy-aware (no harvest bonus)", "harvest/energy_no_bonus", "energy_no_harvest"),
                    ("Energy-aware + harvest bonus", "harvest/energy_bonus", "energy_harvest")):
        s = sums[c]
        rows.append([n, pm(s.get("success_pct")), _paper_pm(t10[p]["sr_pct"]), pm(s.get("battery_pct")),
                     _paper_pm(t10[p]["battery_pct"]), pm(s.get("harvest_mj"), 3), f"~{t10[p]['harvest_mj']}",
                     pm(s.get("climb_pct")), f"{t10[p]['climb_pct']}"])
    md.append(md_table(["configuration", "SR % ours", "SR % paper", "battery % ours", "battery % paper",
                        "harvest/ep mJ ours", "paper", "climb % ours", "paper"], rows))
    md += ["", "Climb share = fraction of steps at or above the climb speed (7,100 RPM, ‖a‖ ≥ 1.73 m/s²). Harvest per "
           "episode is the P3 coupled-model power integrated over the episode (one arm)."]
    return md


#: The paper's sample-efficiency reference: "vs DQN" is its steps to 50 % success over each method's.
EFFICIENCY_REFERENCE = "dqn"


def _claim_md(c: _Context, res: dict, fig_paths: dict) -> list[str]:
    """The harvest-bonus claim: the effect, its verdict, its cost and the point mass's harvest bound (issue 35)."""
    return claim_report.section(c.sums, c.results["manifest"])


def _efficiency_md(c: _Context, res: dict, fig_paths: dict) -> list[str]:
    """Sample efficiency of the main runs and Figure 1."""
    se = paper_values()["sample_efficiency"]
    methods = _methods(c.sums, twin_first=True)
    effs = {cell: sample_efficiency(c.results, cell) for _, cell, _ in methods}
    ref_steps = effs.get(f"main/{EFFICIENCY_REFERENCE}", {}).get("steps_to_threshold")
    rows = []
    for _, cell, p in methods:
        e, q = effs[cell], se.get(p)
        ratio = (f"{ref_steps / e['steps_to_threshold']:.2f}×" if ref_steps and e["steps_to_threshold"] else "—")
        paper = [f"{q['steps_to_50']:,}", q["auc"], q["vs_dqn"] or "—"] if q else ["—"] * 3
        rows.append([cell.split("/")[1], f"{e['steps_to_threshold']:,.0f}" if e["steps_to_threshold"] else "not reached",
                     paper[0], f"{e['auc']:.3f}" if e["auc"] is not None else "—", paper[1], ratio, paper[2]])
    md = ["", "## Sample efficiency (main runs)", ""]
    md.append(md_table(["algorithm", "steps to 50 % SR ours", "paper", "AUC ours", "paper", "vs DQN ours", "paper"], rows))
    md += ["", "Steps to 50 % and AUC come from the seed-mean training success curve (stochastic policy, exploration "
           "included); AUC = its mean over training (0–1). \"vs DQN\" = DQN's steps to 50 % divided by the algorithm's.",
           "", f"![Figure 1]({c.figs['fig1']})", ""]
    return md


def _side_md(c: _Context, res: dict, fig_paths: dict) -> list[str]:
    """The side experiments (Figures 2–5) and Figure 5 beside the paper."""
    m = c.results["manifest"]
    results = c.results
    sums = c.sums
    budget_sums = c.budget_sums
    figs = c.figs
    pv = paper_values()
    md = []
    budget = m["paper_budget_steps"]
    for title, exp in (("Reward ablation (Figure 2)", "ablation"), ("Robustness (Figure 3b)", "robustness"),
                       ("Hyperparameter sensitivity (Figure 4)", "hyperparameters"), ("Obstacle density (Figure 5)", "density")):
        md += [f"## {title}", ""]
        side = exp in ("hyperparameters", "density")
        head = ["cell", "seeds", "steps", "SR %", "battery %", "reward"]
        if side:
            head.insert(3, f"SR % at {budget // 1000}k (paper's budget)")
        rows = []
        for c in experiment_cells(results, exp):
            n = len(sums[c]["per_seed"])
            row = [c.split("/", 1)[1], ONE_SEED if n == 1 else n, f"{m['cells'][c]['steps']:,}",
                   *(pm(sums[c].get(k), mark=False) for k in ("success_pct", "battery_pct", "reward"))]
            if side:
                row.insert(3, pm(budget_sums[c].get("success_pct"), mark=False))
            rows.append(row)
        md.append(md_table(head, rows))
        md.append("")
        if side:
            md += [f"Each run is also evaluated at {budget:,} steps (a snapshot of the same run: nothing in training "
                   "depends on the total budget, so it is what a run of that length ends with)."
                   + _budget_gap(budget_sums, sums, experiment_cells(results, exp)), ""]
        md.append({"ablation": f"![Figure 2]({figs['fig2']})", "robustness": f"![Figure 3]({figs['fig3']})",
                   "hyperparameters": f"![Figure 4]({figs['fig4']})", "density": f"![Figure 5]({figs['fig5']})"}[exp])
        md.append("")
    if pv["figure5"]:
        sac16, dqn16 = sums.get("density/sac/16", {}), sums.get("density/dqn/16", {})
        if "success_pct" in sac16 and "success_pct" in dqn16:
            md += [f"Paper (Figure 5, 50k steps): SAC above {pv['figure5']['sac_sr_16_obstacles_pct']} % at 16 obstacles, DQN "
                   f"{pv['figure5']['dqn_sr_16_obstacles_pct']} %. Ours at 16 obstacles: SAC {pm(sac16['success_pct'])} %, "
                   f"DQN {pm(dqn16['success_pct'])} % ({m['cells']['density/sac/16']['steps'] // 1000}k steps); "
                   f"at {budget // 1000}k: SAC {pm(budget_sums['density/sac/16'].get('success_pct'))} %, DQN "
                   f"{pm(budget_sums['density/dqn/16'].get('success_pct'))} %.", ""]
    return md


def _quadrotor_md(c: _Context, res: dict, fig_paths: dict) -> list[str]:
    """The point mass beside the quadrotor (only with its cells)."""
    quad_md = c.quad_md
    md = []
    md += quad_md
    return md


def _sensors_md(c: _Context, res: dict, fig_paths: dict) -> list[str]:
    """The paper's sensor layout beside the body-fixed ring (only with its cells)."""
    return sensors_report.section(c.sums)


def _compute_md(c: _Context, res: dict, fig_paths: dict) -> list[str]:
    """Seconds per batch (only with timings)."""
    timings = c.timings
    md = []
    if timings:
        md += ["## Compute", ""]
        rows = [[k, v["status"], f"{v['seconds']:.0f}"] for k, v in timings.items()]
        md.append(md_table(["batch", "status", "seconds"], rows))
        md.append("")
    return md


def _audits_md(c: _Context, res: dict, fig_paths: dict) -> list[str]:
    """The audits of Sections 4–5 and the code appendix, then the Section-2 report."""
    sums = c.sums
    harvest = c.harvest
    md = []
    md += ["## Audit — Sections 4–5", ""]
    md += [f"- **{f['item']}.** {f['text']}" for f in section45_findings(sums)]
    md += ["", "## Audit — the code appendix", ""]
    md += [f"- **{f['item']}.** {f['text']}" for f in appendix_findings()]
    md += ["", "## Section 2 — harvesting model", ""]
    md.append(re.sub(r"^(#+) ", lambda mm: "#" + mm.group(1) + " ", harvest["md"].split("\n", 1)[1], flags=re.M))
    return md


def render(results: dict, sums: dict, budget_sums: dict, timings: dict | None, harvest: dict, figs: dict) -> str:
    """The report's Markdown. ``harvest`` holds the Section-2 report's Markdown (``md``) and results (``res``)."""
    quad_md = dynamics_report.section(sums, results["manifest"]["cells"])
    ctx = _Context(results, sums, budget_sums, timings, harvest, figs, quad_md)
    return render_sections(REPORT_SECTIONS, ctx, {}, figs)


#: The report's parts in order (:mod:`piezonav.reporting`); each renders from the summaries in its context.
REPORT_SECTIONS = [Section(f.__name__[1:-3], markdown=f) for f in (
    _summary_md, _setting_md, _table11_md, _table12_md, _table13_md, _table10_md, _claim_md, _efficiency_md, _side_md,
    _quadrotor_md, _sensors_md, _compute_md, _audits_md)]


def _eval_episodes(results: dict) -> int:
    ev = next(iter(results["runs"].values()), {}).get("eval")
    return len(ev["success"]) if ev else 0


def _vs_paper(algo: str, config: dict) -> dict:
    """The entries of ``config`` that differ from the paper's Table 9 preset, both as requested (``"auto"`` is what
    the default preset asks for on every machine; the precision each cell used is :func:`_precision_md`'s)."""
    from piezonav.agents.registry import config_to_dict, make_config

    paper = config_to_dict(make_config(algo, preset="paper", resolve=False))
    return {k: v for k, v in config.items() if paper.get(k) != v}


#: What the report says of a run whose precision is not known (``"auto"`` requested, nothing recorded).
NOT_RECORDED = "not recorded"


def trained_precision(run: dict) -> str:
    """The matrix-product precision a finished run trained with, from its ``run.json``: the recorded
    ``matmul_dtype``; else the requested one where that was concrete (it is what ran); else — ``"auto"`` in results
    written before the record was kept — :data:`NOT_RECORDED`."""
    if run.get("matmul_dtype"):
        return run["matmul_dtype"]
    asked = (run.get("agent") or {}).get("matmul_dtype")
    return asked if asked not in (None, AUTO) else NOT_RECORDED


def _precision_md(results: dict) -> str:
    """Per algorithm, the precision its cells trained with (:func:`trained_precision` of their finished runs): the
    most common one, and the cells that differ (runs trained on machines whose ``auto`` picks differ)."""
    from piezonav.experiments.execution import cell_runs

    by_algo: dict[str, dict[str, str]] = {}
    for name, cell in results["manifest"]["cells"].items():
        used = sorted({trained_precision(r["run"]) for r in cell_runs(results, name)})
        if used:
            by_algo.setdefault(cell["algo"], {})[name] = " / ".join(used)
    parts = []
    for algo, cells in ((a, by_algo[a]) for a in ALGORITHMS if a in by_algo):
        common = Counter(cells.values()).most_common(1)[0][0]
        others = {c: used for c, used in cells.items() if used != common}
        share = (f"{len(cells) - len(others)} of {len(cells)} cells; " + "; ".join(f"{c}: {u}" for c, u in others.items())
                 if others else f"all {len(cells)} cells" if len(cells) > 1 else "its one cell")
        parts.append(f"{algo_label(algo)} {common} ({share})")
    return ("Matrix-product precision in training (`matmul_dtype`, as each run's `run.json` records it; `auto` is "
            "resolved by the machine that trains): " + "; ".join(parts) + ".")


def _budget_gap(budget_sums: dict, sums: dict, cells: list[str]) -> str:
    pairs = [(budget_sums[c]["success_pct"][0], sums[c]["success_pct"][0]) for c in cells
             if "success_pct" in budget_sums.get(c, {}) and "success_pct" in sums.get(c, {})]
    if not pairs:
        return ""
    early, late = np.array(pairs).T
    one = any(len(sums[c].get("per_seed", [])) == 1 for c in cells)
    return ((f" ({ONE_SEED} per cell: the averages below describe these runs, not the methods.)" if one else "")
            + f" Across these cells, success is {np.mean(early):.1f} % on average at the paper's budget and "
            f"{np.mean(late):.1f} % at the end (range {np.min(early):.1f}–{np.max(early):.1f} % vs "
            f"{np.min(late):.1f}–{np.max(late):.1f} %).")


def write_report(out: str | Path, timings: dict | None = None, sobol_n: int = 128, cache: bool | None = None) -> Path:
    """Write report.md and report.html (and figures) into the results directory ``out``. Section 2 comes from the
    user cache where it holds this installation's (:mod:`piezonav.experiments.report_harvest`; ``cache`` False:
    computed afresh, the cache untouched; None: as ``$PIEZONAV_REPORT_CACHE`` says, on by default)."""
    out = Path(out)
    results = load_results(out)
    results["dir"] = out
    sums, budget_sums = summaries(results), summaries(results, "eval_paper_budget")
    figs = draw_figures(results, out / "figures", sums, budget_sums)
    harvest = harvest_section(out / FIG_SUBDIR, sobol_n=sobol_n, cache=cache)
    md = render(results, sums, budget_sums, timings, harvest, figs)
    atomic_write_text(out / "report.md", md)
    atomic_write_text(out / "report.html", markdown_to_html(md, out))
    return out / "report.md"


def cell_table(results: dict) -> dict:
    """Per-cell evaluation in the metric scheme of :mod:`piezonav.episodes` (``piezonav reproduce --json``).

    Cell name (and ``astar``) → ``{"algo", "steps", "per_seed": [{"seed", "success", "battery_used_pct",
    "episode_return"}], "mean": {...}, "std": {...}, "mean_at_paper_budget": {...} | None}``: ``success`` is a
    rate (0–1), ``battery_used_pct`` in %, std the sample std across seeds; ``mean_at_paper_budget`` is the
    same for the policy after the paper's budget (``paper_budget_steps`` of the manifest).
    """
    from piezonav.episodes import across_seeds, episode_means
    from piezonav.experiments.execution import cell_runs

    keys = ("success", "battery_used_pct", "episode_return")

    def table(evals: list[tuple[int, dict]]) -> dict | None:
        if not evals:
            return None
        return across_seeds([episode_means({k: ev[k] for k in keys}, seed) for seed, ev in evals])

    out = {}
    for name, cell in results["manifest"]["cells"].items():
        runs = cell_runs(results, name)
        final = table([(r["run"]["seed"], r["eval"]) for r in runs])
        if final is None:
            continue
        early = table([(r["run"]["seed"], r["eval_paper_budget"]) for r in runs if r.get("eval_paper_budget")])
        out[name] = {"algo": cell["algo"], "steps": cell["steps"], **final,
                     "mean_at_paper_budget": early["mean"] if early else None}
    for name in ("astar", "astar_quadrotor"):
        astar = table(sorted(results.get(name, {}).items()))
        if astar:
            out[name] = {"algo": "astar_pid", "steps": None, **astar, "mean_at_paper_budget": None}
    return out
