"""The reproduction report: every table of the paper with its numbers beside ours, tests, figures, audit.

Writes ``report.md`` and a self-contained ``report.html`` (figures embedded as base64 PNG) into the
results directory, with figures under ``figures/``. Section 2 comes from the harvesting model's own
report; Sections 4–5 from the finished runs of the experiment matrix.
"""

from __future__ import annotations

import base64
import html
import json
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from piezonav.data import paper_values  # noqa: E402
from piezonav.experiments import stats  # noqa: E402
from piezonav.experiments.runner import load_results  # noqa: E402
from piezonav.experiments.summary import astar_summary, cell_summary, curves, sample_efficiency  # noqa: E402
from piezonav.harvest.report import atomic_write_text, md_table, render_markdown, save_figure  # noqa: E402
from piezonav.harvest.report import compute as harvest_compute  # noqa: E402
from piezonav.harvest.report import draw_figures as harvest_figures  # noqa: E402

ALGO_NAMES = {"sac": "SAC", "ppo": "PPO", "dqn": "DQN"}


def _pm(ms, digits: int = 1) -> str:
    if ms is None:
        return "—"
    m, s = ms
    return f"{m:.{digits}f} ± {s:.{digits}f}"


def _paper_pm(v, digits: int = 1) -> str:
    return f"{v[0]:.{digits}f} ± {v[1]:.{digits}f}" if isinstance(v, list) else str(v)


def _cells(results: dict, experiment: str) -> list[str]:
    return [c for c in results["manifest"]["cells"] if c.startswith(experiment + "/")]


# ── figures ──────────────────────────────────────────────────────────────────────────────────────────

def _band(ax, results, cell, key, label, scale=1.0):
    steps, v = curves(results, cell, key)
    if v.size == 0:
        return
    m, s = np.nanmean(v, 0) * scale, np.nanstd(v, 0) * scale
    ax.plot(steps, m, label=label)
    ax.fill_between(steps, m - s, m + s, alpha=0.2)


def _figures(results: dict, fig_dir: Path, sums: dict) -> dict[str, str]:
    fig_dir.mkdir(parents=True, exist_ok=True)
    out = {}
    main = [f"main/{a}" for a in ("sac", "ppo", "dqn")] + ["main/sac_harvest"]

    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    for c in main:
        label = c.split("/")[1].upper().replace("_HARVEST", "+harvest")
        _band(axes[0, 0], results, c, "episode_return", label)
        _band(axes[0, 1], results, c, "success", label, 100)
        _band(axes[1, 0], results, c, "battery_used_pct", label)
    axes[0, 0].set(title="(a) episode return ± 1 std over seeds", xlabel="steps")
    axes[0, 1].set(title="(b) success rate (%)", xlabel="steps")
    axes[1, 0].set(title="(c) battery used per episode (%)", xlabel="steps")
    names = [c.split("/")[1] for c in main] + ["astar"]
    srs = [sums[c]["success_pct"] if "success_pct" in sums.get(c, {}) else (np.nan, 0) for c in main]
    srs.append(sums["astar"].get("success_pct", (np.nan, 0)))
    axes[1, 1].bar(names, [m for m, _ in srs], yerr=[s for _, s in srs], capsize=4)
    axes[1, 1].set(title="(d) final evaluation success (%)")
    for ax in axes.flat[:3]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, fig_dir / "fig1_training.png")
    out["fig1"] = "figures/fig1_training.png"

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for c in _cells(results, "ablation"):
        _band(axes[0], results, c, "success", c.split("/")[1], 100)
        _band(axes[1], results, c, "battery_used_pct", c.split("/")[1])
    abl = _cells(results, "ablation")
    vals = [sums[c].get("success_pct", (np.nan, 0)) for c in abl]
    axes[2].bar([c.split("/")[1] for c in abl], [m for m, _ in vals], yerr=[s for _, s in vals], capsize=4)
    axes[0].set(title="(a) success (%)", xlabel="steps")
    axes[1].set(title="(b) battery used (%)", xlabel="steps")
    axes[2].set(title="(c) final success (%)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, fig_dir / "fig2_ablation.png")
    out["fig2"] = "figures/fig2_ablation.png"

    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    _trajectories(axes[0], results)
    rob = _cells(results, "robustness")
    vals = [sums[c].get("success_pct", (np.nan, 0)) for c in rob]
    axes[1].bar([c.split("/")[1] for c in rob], [m for m, _ in vals], yerr=[s for _, s in vals], capsize=4)
    axes[1].set(title="(b) robustness: SAC success (%)")
    axes[1].tick_params(axis="x", rotation=30)
    comp = main + ["astar"]
    sr = [sums[c].get("success_pct", (np.nan, 0)) for c in comp]
    bat = [sums[c].get("battery_pct", (np.nan, 0)) for c in comp]
    axes[2].errorbar([b[0] for b in bat], [s[0] for s in sr], xerr=[b[1] for b in bat], yerr=[s[1] for s in sr], fmt="o")
    for c, b, s in zip(comp, bat, sr, strict=True):
        axes[2].annotate(c.split("/")[-1], (b[0], s[0]), fontsize=8)
    axes[2].set(title="(c) success vs battery, incl. A*+PID", xlabel="battery used (%)", ylabel="success (%)")
    fig.tight_layout()
    save_figure(fig, fig_dir / "fig3_trajectories_robustness.png")
    out["fig3"] = "figures/fig3_trajectories_robustness.png"

    hyp = _cells(results, "hyperparameters")
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for ax, name in zip(axes, ("lr", "batch_size", "buffer_size"), strict=True):
        for algo in ("sac", "ppo", "dqn"):
            pts = []
            for c in hyp:
                _, a, spec = c.split("/")
                if a == algo and spec.startswith(name + "="):
                    pts.append((float(spec.split("=")[1]), sums[c].get("success_pct", (np.nan, 0))[0]))
            if pts:
                pts.sort()
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=ALGO_NAMES[algo])
        ax.set_xscale("log")
        ax.set(title=name, ylabel="success (%)")
        ax.legend(fontsize=7)
    fig.suptitle("Hyperparameter sensitivity (side seeds and steps, illustrative)", fontsize=9)
    fig.tight_layout()
    save_figure(fig, fig_dir / "fig4_hyperparameters.png")
    out["fig4"] = "figures/fig4_hyperparameters.png"

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    eff = [sample_efficiency(results, c) for c in main]
    axes[0].bar([e["cell"].split("/")[1] for e in eff], [e["steps_to_threshold"] or np.nan for e in eff])
    axes[0].set(title="steps to 50 % success (seed-mean curve)")
    for algo in ("sac", "ppo", "dqn"):
        pts = sorted((int(c.split("/")[-1]), sums[c].get("success_pct", (np.nan, 0))[0])
                     for c in _cells(results, "density") if c.split("/")[1] == algo)
        if pts:
            axes[1].plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=ALGO_NAMES[algo])
    axes[1].set(title="obstacle density", xlabel="obstacles", ylabel="success (%)")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, fig_dir / "fig5_efficiency_density.png")
    out["fig5"] = "figures/fig5_efficiency_density.png"
    return out


def _trajectories(ax, results: dict) -> None:
    """XY paths of one SAC success and one DQN failure on the evaluation episodes (first found)."""
    from piezonav.experiments.trajectories import record_episode

    ax.set(title="(a) XY trajectories", xlabel="x (m)", ylabel="y (m)", aspect="equal")
    drawn = False
    for cell, want, style in (("main/sac", True, "g-"), ("main/dqn", False, "r-")):
        runs = results["manifest"]["cells"].get(cell, {}).get("runs", [])
        for key in runs:
            run = results["runs"].get(key)
            if run is None:
                continue
            succ = np.asarray(run["eval"]["success"])
            idx = np.flatnonzero(succ == (1.0 if want else 0.0))
            if idx.size == 0:
                continue
            path = results["dir"] / "runs" / key / "policy.npz"
            if not path.exists():
                continue
            ep = record_episode(str(path), run["run"]["env"], run["run"]["seed"], int(idx[0]))
            p = ep["positions_m"]
            ax.plot(p[:, 0], p[:, 1], style, label=f"{cell.split('/')[1].upper()} {'success' if ep['success'] else 'failure'}")
            ax.plot(*p[0, :2], "ko", ms=4)
            ax.plot(*ep["goal_m"][:2], "k*", ms=10)
            if not drawn:
                for o in ep["obstacles_m"]:
                    ax.add_patch(plt.Circle(o[:2], ep["obstacle_radius_m"], color="gray", alpha=0.3))
                drawn = True
            break
    ax.set_xlim(-5, 5)
    ax.set_ylim(-5, 5)
    ax.legend(fontsize=7)


# ── markdown ─────────────────────────────────────────────────────────────────────────────────────────

def summaries(results: dict) -> dict:
    """Cell name → :func:`cell_summary`, plus ``astar``."""
    sums = {c: cell_summary(results, c) for c in results["manifest"]["cells"]}
    sums["astar"] = astar_summary(results)
    return sums


def render(results: dict, sums: dict, timings: dict | None, harvest_md: str, figs: dict) -> str:
    pv = paper_values()
    m = results["manifest"]
    md = ["# piezonav — reproduction report", ""]
    main_cell = m["cells"].get("main/sac", {})
    md += [f"Scale **{m['scale']}**: main cells {main_cell.get('steps', 0):,} steps × seeds {main_cell.get('seeds')}; "
           f"{len(m['cells'])} cells, {len(results['runs'])} finished runs"
           + (f", {len(results['missing'])} missing" if results["missing"] else "") + ". Evaluation: deterministic policy "
           "on env keys from seed + 9999; success and battery are per-seed means over the evaluation episodes, then "
           "mean ± sample std (ddof 1) across seeds. \"Energy-aware\" = reward mode `full` without the harvest bonus.", ""]
    base = {a: m["cells"][f"main/{a}"]["agent"] for a in ("sac", "ppo", "dqn") if f"main/{a}" in m["cells"]}
    md += ["Agents: the paper's Table 9 hyperparameters; main-comparison overrides "
           + ", ".join(f"{ALGO_NAMES[a]} `{json.dumps(v, sort_keys=True)}`" for a, v in base.items())
           + ". `n_step` = 5 means 5-step TD targets for the value-based learners. The paper's one-step targets "
           "reach only 0–5 % (SAC) and 0–10 % (DQN) success per seed in 200k steps on this env, measured by "
           "`python benchmarks/bench_agents.py --one-step` (see `piezonav.experiments.matrix`).", ""]
    if m["scale"] != "full":
        md += ["**This is the reduced (`--quick`) matrix**: fewer seeds and steps through the same code paths. Its "
               "numbers show the pipeline works, not what the paper's protocol gives; run `piezonav reproduce` for that.", ""]

    # Table 11
    md += ["## Table 11 — per-seed evaluation", ""]
    t11 = pv["table11"]
    rows = []
    per = {a: {p["seed"]: p for p in sums[f"main/{a}"]["per_seed"]} for a in ("sac", "ppo", "dqn")}
    seeds = sorted({s for a in per for s in per[a]})
    for s in seeds:
        row = [s]
        for a in ("sac", "ppo", "dqn"):
            p = per[a].get(s)
            row += [f"{p['success_pct']:.1f}" if p else "—", f"{p['battery_pct']:.1f}" if p else "—"]
        if s in t11["seeds"]:
            i = t11["seeds"].index(s)
            row += [f"{t11['sac_sr'][i]} / {t11['ppo_sr'][i]} / {t11['dqn_sr'][i]}"]
        else:
            row += ["—"]
        rows.append(row)
    rows.append(["mean ± std", *[_pm(sums[f"main/{a}"].get(k)) for a in ("sac", "ppo", "dqn")
                                 for k in ("success_pct", "battery_pct")],
                 " / ".join(_paper_pm(t11["mean_std"][f"{a}_sr"]) for a in ("sac", "ppo", "dqn"))])
    md.append(md_table(["seed", "SAC SR %", "SAC bat %", "PPO SR %", "PPO bat %", "DQN SR %", "DQN bat %",
                         "paper SR % SAC / PPO / DQN"], rows))

    # Table 12
    groups = {ALGO_NAMES[a]: [p["success_pct"] for p in sums[f"main/{a}"]["per_seed"]] for a in ("sac", "ppo", "dqn")}
    md += ["", "## Table 12 — pairwise tests on per-seed success (Student's t, Bonferroni α = 0.05/3)", ""]
    if all(len(v) >= 2 for v in groups.values()):
        t12 = pv["table12"]
        tests = stats.pairwise_tests(groups)
        rows = []
        for r in tests:
            key = f"{r['a'].lower()}_vs_{r['b'].lower()}"
            p_ = t12.get(key, {})
            poi = stats.probability_of_improvement_ci(groups[r["a"]], groups[r["b"]], n_boot=1000)
            rows.append([f"{r['a']} vs {r['b']}", f"{r['delta']:.1f}", f"{r['t']:.3f}", f"{r['p']:.2g}",
                         f"{r['cohens_d']:.2f}", "yes" if r["significant"] else "no",
                         f"{poi[0]:.2f} [{poi[1]:.2f}, {poi[2]:.2f}]",
                         f"Δ {p_.get('delta_pp')} t {p_.get('t')} d {p_.get('d')}"])
        an = stats.anova(groups)
        rows.append(["ANOVA (all 3)", "—", f"F = {an['f']:.2f}", f"{an['p']:.2g}", "—", "yes" if an["p"] < 0.05 else "no",
                     "—", f"F {t12['anova_f']}"])
        md.append(md_table(["comparison", "Δ SR (pp)", "t", "p", "Cohen's d", "significant", "P(improvement) [95 % CI]",
                             "paper"], rows))
        md += ["", "Interquartile mean of per-seed success with stratified-bootstrap 95 % CIs (Agarwal et al. 2021):", ""]
        md.append(md_table(["algorithm", "IQM success % [95 % CI]", "mean"],
                            [[a, "{:.1f} [{:.1f}, {:.1f}]".format(*stats.stratified_bootstrap_ci(v, n_boot=1000)),
                              f"{np.mean(v):.1f}"] for a, v in groups.items()]))
        welch = stats.pairwise_tests(groups, equal_var=False)
        md += ["", "Welch's test (unequal variances) gives p = " + ", ".join(
            f"{r['a']}–{r['b']} {r['p']:.2g}" for r in welch) + "."]
    else:
        md += ["Needs at least two seeds per algorithm."]

    # Table 13
    t13 = pv["table13"]
    md += ["", "## Table 13 — all methods vs A*+PID", ""]
    comp = [("SAC + harvest bonus", "main/sac_harvest", "sac_harvest"), ("SAC (energy-aware)", "main/sac", "sac"),
            ("PPO", "main/ppo", "ppo"), ("DQN", "main/dqn", "dqn"), ("A*+PID (knows obstacles)", "astar", "astar_pid")]
    md.append(md_table(["method", "SR % ours", "SR % paper", "battery % ours", "battery % paper", "reward ours", "reward paper"],
                        [[n, _pm(sums[c].get("success_pct")), _paper_pm(t13[p]["sr_pct"]), _pm(sums[c].get("battery_pct")),
                          _paper_pm(t13[p]["battery_pct"]), _pm(sums[c].get("reward")), _paper_pm(t13[p]["reward"])]
                         for n, c, p in comp]))

    # Table 10
    t10 = pv["table10"]
    md += ["", "## Table 10 — harvest-aware comparison (SAC)", ""]
    rows = []
    for n, c, p in (("Standard reward (no energy terms)", "harvest/standard", "standard"),
                    ("Energy-aware (no harvest bonus)", "harvest/energy_no_bonus", "energy_no_harvest"),
                    ("Energy-aware + harvest bonus", "harvest/energy_bonus", "energy_harvest")):
        s = sums[c]
        rows.append([n, _pm(s.get("success_pct")), _paper_pm(t10[p]["sr_pct"]), _pm(s.get("battery_pct")),
                     _paper_pm(t10[p]["battery_pct"]), _pm(s.get("harvest_mj"), 3), f"~{t10[p]['harvest_mj']}",
                     _pm(s.get("climb_pct")), f"{t10[p]['climb_pct']}"])
    md.append(md_table(["configuration", "SR % ours", "SR % paper", "battery % ours", "battery % paper",
                         "harvest/ep mJ ours", "paper", "climb % ours", "paper"], rows))
    md += ["", "Climb share = fraction of steps at or above the climb speed (7,100 RPM, ‖a‖ ≥ 1.73 m/s²). Harvest per "
           "episode is the P3 coupled-model power integrated over the episode (one arm)."]

    # Sample efficiency
    se = pv["sample_efficiency"]
    md += ["", "## Sample efficiency (main runs)", ""]
    effs = {c: sample_efficiency(results, c) for c in ("main/sac_harvest", "main/sac", "main/ppo", "main/dqn")}
    dqn_steps = effs["main/dqn"]["steps_to_threshold"]
    rows = []
    for c, p in zip(effs, ("sac_harvest", "sac", "ppo", "dqn"), strict=True):
        e = effs[c]
        ratio = (f"{dqn_steps / e['steps_to_threshold']:.2f}×" if dqn_steps and e["steps_to_threshold"] else "—")
        rows.append([c.split("/")[1], f"{e['steps_to_threshold']:,.0f}" if e["steps_to_threshold"] else "not reached",
                     f"{se[p]['steps_to_50']:,}", f"{e['auc']:.3f}" if e["auc"] is not None else "—", se[p]["auc"], ratio,
                     se[p]["vs_dqn"] or "—"])
    md.append(md_table(["algorithm", "steps to 50 % SR ours", "paper", "AUC ours", "paper", "vs DQN ours", "paper"], rows))
    md += ["", "AUC = mean of the seed-mean success curve over training (0–1)."]

    md += ["", f"![Figure 1]({figs['fig1']})", ""]
    for title, exp in (("Reward ablation (Figure 2)", "ablation"), ("Robustness (Figure 3b)", "robustness"),
                       ("Hyperparameter sensitivity (Figure 4)", "hyperparameters"), ("Obstacle density (Figure 5)", "density")):
        md += [f"## {title}", ""]
        md.append(md_table(["cell", "seeds", "SR %", "battery %", "reward"],
                            [[c.split("/", 1)[1], len(sums[c]["per_seed"]), _pm(sums[c].get("success_pct")),
                              _pm(sums[c].get("battery_pct")), _pm(sums[c].get("reward"))] for c in _cells(results, exp)]))
        md.append("")
        md.append({"ablation": f"![Figure 2]({figs['fig2']})", "robustness": f"![Figure 3]({figs['fig3']})",
                   "hyperparameters": f"![Figure 4]({figs['fig4']})", "density": f"![Figure 5]({figs['fig5']})"}[exp])
        md.append("")
    if pv["figure5"]:
        md += [f"Paper (Figure 5): SAC above {pv['figure5']['sac_sr_16_obstacles_pct']} % at 16 obstacles, DQN "
               f"{pv['figure5']['dqn_sr_16_obstacles_pct']} %.", ""]

    if timings:
        md += ["## Compute", ""]
        rows = [[k, v["status"], f"{v['seconds']:.0f}"] for k, v in timings.items()]
        md.append(md_table(["batch", "status", "seconds"], rows))
        md.append("")

    md += ["## Audit — Sections 4–5", ""]
    md += [f"- **{f['item']}.** {f['text']}" for f in section45_findings(results, sums)]
    md += ["", "# Section 2 — harvesting model", ""]
    md.append(re.sub(r"^(#+) ", lambda mm: "#" + mm.group(1) + " ", harvest_md, flags=re.M))
    return "\n".join(md)


def section45_findings(results: dict, sums: dict) -> list[dict]:
    pv = paper_values()
    t11 = pv["table11"]
    out = []
    values = t11["sac_sr"] + t11["ppo_sr"] + t11["dqn_sr"]
    off = stats.off_lattice(values, 40)
    out.append({"item": "Table 11 success rates vs 40 evaluation episodes",
                "text": f"With 40 episodes per seed a success rate is a multiple of 2.5 %; {len(off)} of Table 11's "
                        f"{len(values)} values ({', '.join(f'{v:g}' for v in off[:6])}, …) are not, so they cannot be "
                        "the stated per-seed evaluations."})
    groups = {"SAC": t11["sac_sr"], "PPO": t11["ppo_sr"], "DQN": t11["dqn_sr"]}
    st = stats.pairwise_tests(groups)
    out.append({"item": "Table 12 from Table 11",
                "text": "Student's t on Table 11 gives t = " + ", ".join(f"{r['t']:.3f}" for r in st) + " and d = "
                        + ", ".join(f"{r['cohens_d']:.3f}" for r in st) + f", ANOVA F = {stats.anova(groups)['f']:.2f}: "
                        "the tests follow from Table 11 (Student's, not Welch's; d on the pooled sample std). Table 11's ± "
                        "is the sample std (ddof 1), whereas the appendix code's `agg` uses np.std (ddof 0)."})
    a = sums.get("astar", {})
    if "success_pct" in a:
        out.append({"item": "A*+PID baseline",
                    "text": f"Ours, on the agents' evaluation episodes: {_pm(a['success_pct'])} % success, "
                            f"{_pm(a['battery_pct'])} % battery. The paper's 43.5 ± 5.2 % is not reproduced: a planner that "
                            "knows the obstacles and tracks an inflated A* path with a PID controller reaches the goal "
                            "almost always in this arena."})
    s3 = pv["section3_2"]
    out.append({"item": "Harvest credit in the battery model",
                "text": f"k_harvest = {s3['k_harvest']:g} %/mW turns even 1 mW into {s3['k_harvest']:.1e} % per step "
                        f"against a drain of at least {s3['b_hover_pct_per_step']} % per step: the harvest term changes the "
                        "battery by less than float32 resolution, so any battery difference between reward variants comes "
                        "from flight behaviour, not from harvesting."})
    return out


# ── html ─────────────────────────────────────────────────────────────────────────────────────────────

def _inline(text: str) -> str:
    t = html.escape(text)
    t = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", t)
    return re.sub(r"`(.+?)`", r"<code>\1</code>", t)


def markdown_to_html(md: str, base: Path) -> str:
    """Self-contained HTML for the Markdown this module writes (headings, tables, lists, images)."""
    body, table, in_list = [], [], False

    def flush_table():
        if table:
            rows = [r for r in table if not re.fullmatch(r"\|(-+\|)+", r.replace(" ", ""))]
            cells = [[c.strip() for c in r.strip("|").split("|")] for r in rows]
            head = "".join(f"<th>{_inline(c)}</th>" for c in cells[0])
            rest = "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in cells[1:])
            body.append(f"<table><tr>{head}</tr>{rest}</table>")
            table.clear()

    for line in md.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        flush_table()
        if in_list and not line.startswith("- "):
            body.append("</ul>")
            in_list = False
        if m := re.match(r"^(#+) (.*)", line):
            n = min(len(m.group(1)), 6)
            body.append(f"<h{n}>{_inline(m.group(2))}</h{n}>")
        elif m := re.match(r"^!\[(.*?)\]\((.*?)\)", line):
            data = base64.b64encode((base / m.group(2)).read_bytes()).decode()
            body.append(f'<p><img alt="{html.escape(m.group(1))}" src="data:image/png;base64,{data}"></p>')
        elif line.startswith("- "):
            if not in_list:
                body.append("<ul>")
                in_list = True
            body.append(f"<li>{_inline(line[2:])}</li>")
        elif line.strip():
            body.append(f"<p>{_inline(line)}</p>")
    flush_table()
    if in_list:
        body.append("</ul>")
    style = ("body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}table{border-collapse:collapse;"
             "margin:.5em 0}td,th{border:1px solid #ccc;padding:2px 6px;font-size:13px}img{max-width:100%}")
    return f"<!doctype html><html><head><meta charset='utf-8'><title>piezonav report</title><style>{style}</style></head>" \
           f"<body>{''.join(body)}</body></html>"


def write_report(out: str | Path, timings: dict | None = None, sobol_n: int = 128) -> Path:
    """Write report.md and report.html (and figures) into the results directory ``out``."""
    from piezonav.harvest.presets import preset

    out = Path(out)
    results = load_results(out)
    results["dir"] = out
    sums = summaries(results)
    figs = _figures(results, out / "figures", sums)
    study = preset("paper")
    hres = harvest_compute(study, sobol_n=sobol_n)
    hfigs = harvest_figures(study, hres, out / "figures" / "harvest")
    hfigs = {k: "figures/harvest/" + Path(v).name for k, v in hfigs.items()}
    md = render(results, sums, timings, render_markdown(study, hres, hfigs), figs)
    atomic_write_text(out / "report.md", md)
    atomic_write_text(out / "report.html", markdown_to_html(md, out))
    return out / "report.md"
