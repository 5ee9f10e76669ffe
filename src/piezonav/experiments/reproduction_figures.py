"""The reproduction report's figures (Figures 1–5 of the paper, from the finished runs): :func:`draw_figures`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.patches import Circle

from piezonav.agents.plots import seed_band
from piezonav.experiments import stats
from piezonav.experiments.summary import (
    ONE_SEED,
    algo_label,
    curves,
    experiment_cells,
    harvest_twin,
    main_algorithms,
    sample_efficiency,
    seed_values,
)
from piezonav.reporting import new_figure, save_figure


def _band(ax, results, cell, key, label, scale=1.0):
    steps, v = curves(results, cell, key)
    if v.size == 0:
        return
    seed_band(ax, steps, v, label, scale=scale)


def _ci(values: list[float], clip=(0.0, 100.0)) -> tuple[float, float, float]:
    """(mean, low, high) of per-seed values: the bootstrap 95 % CI of the mean, clipped to ``clip``; for one
    seed the value itself and no interval (NaN bounds; all NaN for no seed)."""
    nan = float("nan")
    if not values:
        return nan, nan, nan
    ci = stats.bootstrap_mean_ci(values, n_boot=1000, clip=clip)
    return ci if ci is not None else (values[0], nan, nan)


def _ci_bars(ax, labels: list[str], per_seed: list[list[float]], clip=(0.0, 100.0)) -> None:
    """Bars of the seed means with bootstrap 95 % CIs (clipped to ``clip``); one-seed bars are hatched,
    have no interval and carry the :data:`ONE_SEED` mark."""
    cis = [_ci(v, clip) for v in per_seed]
    means = np.array([c[0] for c in cis])
    err = np.array([[c[0] - c[1] for c in cis], [c[2] - c[0] for c in cis]])
    bars = ax.bar(labels, means, yerr=err, capsize=4)
    for bar, v in zip(bars, per_seed, strict=True):
        if len(v) == 1:
            bar.set_hatch("//")
            bar.set_alpha(0.5)
            ax.text(bar.get_x() + bar.get_width() / 2, 2, ONE_SEED, rotation=90, ha="center", va="bottom", fontsize=7,
                    bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1})
    ax.set_ylim(0, 105)


def _seeds_note(sums: dict, cells: list[str]) -> str:
    """"N seeds per point", or the :data:`ONE_SEED` mark where a cell has a single seed."""
    n = min((len(seed_values(sums.get(c, {}))) for c in cells), default=0)
    return ONE_SEED if n == 1 else f"{n} seeds per point"


def _place_labels(ax, points: list[tuple[float, float]], labels: list[str], fontsize: int = 8) -> None:
    """Annotate ``points`` with ``labels`` so that no two labels overlap: each label takes the first of a
    ring of offsets around its point whose box is clear of the labels already placed and of the markers."""
    fig = ax.figure
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    offsets = [(6, 4), (6, -12), (-6, 4), (-6, -12), (6, 14), (-6, 14), (6, -22), (-6, -22), (16, -4), (-16, -4),
               (6, 26), (-6, 26), (6, -34), (-6, -34)]
    marks = [ax.transData.transform(p) for p in points]
    placed = []
    for (x, y), text in sorted(zip(points, labels, strict=True), key=lambda t: -t[0][1]):
        for dx, dy in offsets:
            ann = ax.annotate(text, (x, y), xytext=(dx, dy), textcoords="offset points", fontsize=fontsize,
                              ha="left" if dx > 0 else "right", va="bottom")
            box = ann.get_window_extent(renderer).expanded(1.05, 1.1)
            if not any(box.overlaps(b) for b in placed) and not any(box.contains(*m) for m in marks):
                placed.append(box)
                break
            ann.remove()
        else:                                                        # nowhere clear: the first offset
            ann = ax.annotate(text, (x, y), xytext=offsets[0], textcoords="offset points", fontsize=fontsize)
            placed.append(ann.get_window_extent(renderer))


def draw_figures(results: dict, fig_dir: Path, sums: dict, budget_sums: dict) -> dict[str, str]:
    """Draw Figures 1–5 into ``fig_dir``; returns their paths relative to the report, by key fig1 … fig5."""
    fig_dir.mkdir(parents=True, exist_ok=True)
    cells = results["manifest"]["cells"]
    algos = main_algorithms(cells)
    main = [f"main/{a}" for a in algos] + [harvest_twin(a) for a in algos if harvest_twin(a) in cells]
    out = {}
    for k, (draw, name) in enumerate(_FIGURES, start=1):
        save_figure(draw(results, sums, budget_sums, main), fig_dir / name)
        out[f"fig{k}"] = f"figures/{name}"
    return out


def _figure_training(results: dict, sums: dict, budget_sums: dict, main: list[str]):
    """Figure 1: training curves of the main cells and their final success."""

    fig, axes = new_figure(2, 2, figsize=(10, 7))
    for c in main:
        label = algo_label(results["manifest"]["cells"][c]["algo"]) + ("+harvest" if c.endswith("_harvest") else "")
        _band(axes[0, 0], results, c, "episode_return", label)
        _band(axes[0, 1], results, c, "success", label, 100)
        _band(axes[1, 0], results, c, "battery_used_pct", label)
    axes[0, 0].set(title="(a) episode return ± 1 std over seeds", xlabel="steps")
    axes[0, 1].set(title="(b) success rate (%)", xlabel="steps")
    axes[1, 0].set(title="(c) battery used per episode (%)", xlabel="steps")
    names = [c.split("/")[1] for c in main] + ["astar"]
    _ci_bars(axes[1, 1], names, [seed_values(sums.get(c, {})) for c in main + ["astar"]])
    axes[1, 1].set(title="(d) final evaluation success (%), bootstrap 95 % CI over seeds")
    for ax in axes.flat[:3]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _figure_ablation(results: dict, sums: dict, budget_sums: dict, main: list[str]):
    """Figure 2: the reward ablation's curves and final success."""

    fig, axes = new_figure(1, 3, figsize=(12, 3.6))
    for c in experiment_cells(results, "ablation"):
        _band(axes[0], results, c, "success", c.split("/")[1], 100)
        _band(axes[1], results, c, "battery_used_pct", c.split("/")[1])
    abl = experiment_cells(results, "ablation")
    _ci_bars(axes[2], [c.split("/")[1] for c in abl], [seed_values(sums[c]) for c in abl])
    axes[0].set(title=f"(a) success (%), {_seeds_note(sums, abl)}", xlabel="steps")
    axes[1].set(title="(b) battery used (%)", xlabel="steps")
    axes[2].set(title="(c) final success (%), 95 % CI")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def _figure_trajectories_robustness(results: dict, sums: dict, budget_sums: dict, main: list[str]):
    """Figure 3: trajectories, robustness, and success against battery."""

    fig, axes = new_figure(1, 3, figsize=(13, 4))
    _trajectories(axes[0], results)
    rob = experiment_cells(results, "robustness")
    _ci_bars(axes[1], [c.split("/")[1] for c in rob], [seed_values(sums[c]) for c in rob])
    axes[1].set(title="(b) robustness: SAC success (%), 95 % CI")
    axes[1].tick_params(axis="x", rotation=30)
    comp = [c for c in main + ["astar"] if seed_values(sums.get(c, {}))]
    sr = [_ci(seed_values(sums[c])) for c in comp]
    bat = [_ci(seed_values(sums[c], "battery_pct")) for c in comp]
    for c, b, s in zip(comp, bat, sr, strict=True):
        one = len(seed_values(sums[c])) == 1
        axes[2].errorbar([b[0]], [s[0]], xerr=[[b[0] - b[1]], [b[2] - b[0]]], yerr=[[s[0] - s[1]], [s[2] - s[0]]],
                         fmt="o", mfc="none" if one else None, color="C0", capsize=3)
    axes[2].set(title="(c) success vs battery (95 % CI), incl. A*+PID", xlabel="battery used (%)", ylabel="success (%)",
                ylim=(-5, 112))
    fig.tight_layout()
    _place_labels(axes[2], [(b[0], s[0]) for b, s in zip(bat, sr, strict=True)],
                  [c.split("/")[-1] + (f" ({ONE_SEED})" if len(seed_values(sums[c])) == 1 else "") for c in comp])
    return fig


def _figure_hyperparameters(results: dict, sums: dict, budget_sums: dict, main: list[str]):
    """Figure 4: success against learning rate, batch and buffer size, at the trained and the paper's budget."""

    hyp = experiment_cells(results, "hyperparameters")
    budget = results["manifest"]["paper_budget_steps"]
    side_steps = {c.split("/")[1]: results["manifest"]["cells"][c]["steps"] for c in hyp}
    fig, axes = new_figure(1, 3, figsize=(12, 3.6))
    for ax, name in zip(axes, ("lr", "batch_size", "buffer_size"), strict=True):
        for k, algo in enumerate(main_algorithms(results["manifest"]["cells"])):
            pts = []
            for c in hyp:
                _, a, spec = c.split("/")
                if a == algo and spec.startswith(name + "="):
                    pts.append((float(spec.split("=")[1]), sums[c].get("success_pct", (np.nan, 0))[0],
                                budget_sums[c].get("success_pct", (np.nan, 0))[0]))
            if pts:
                pts.sort()
                color = f"C{k}"
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", color=color,
                        label=f"{algo_label(algo)} {side_steps[algo] // 1000}k")
                ax.plot([p[0] for p in pts], [p[2] for p in pts], "s--", color=color, alpha=0.6,
                        label=f"{algo_label(algo)} {budget // 1000}k (paper budget)")
        ax.set_xscale("log")
        ax.set(title=name, ylabel="success (%)", ylim=(-5, 105))
        ax.legend(fontsize=6)
    fig.suptitle(f"Hyperparameter sensitivity: trained budget (solid) and the paper's "
                 f"{budget // 1000}k (dashed), {_seeds_note(sums, hyp)}", fontsize=9)
    fig.tight_layout()
    return fig


def _figure_efficiency_density(results: dict, sums: dict, budget_sums: dict, main: list[str]):
    """Figure 5: steps to 50 % success, and success against obstacle density."""
    budget = results["manifest"]["paper_budget_steps"]

    fig, axes = new_figure(1, 2, figsize=(10, 3.6))
    eff = [sample_efficiency(results, c) for c in main]
    axes[0].bar([e["cell"].split("/")[1] for e in eff], [e["steps_to_threshold"] or 0 for e in eff])
    for i, e in enumerate(eff):
        if not e["steps_to_threshold"]:
            axes[0].text(i, 0, "not\nreached", ha="center", va="bottom", fontsize=7)
    axes[0].set(title="steps to 50 % success (seed-mean training curve)")
    for k, algo in enumerate(main_algorithms(results["manifest"]["cells"])):
        pts = sorted((int(c.split("/")[-1]), sums[c].get("success_pct", (np.nan, 0))[0],
                      budget_sums[c].get("success_pct", (np.nan, 0))[0])
                     for c in experiment_cells(results, "density") if c.split("/")[1] == algo)
        if pts:
            axes[1].plot([p[0] for p in pts], [p[1] for p in pts], "o-", color=f"C{k}", label=algo_label(algo))
            axes[1].plot([p[0] for p in pts], [p[2] for p in pts], "s--", color=f"C{k}", alpha=0.6,
                         label=f"{algo_label(algo)} at {budget // 1000}k")
    axes[1].set(title=f"obstacle density (dashed: paper budget), {_seeds_note(sums, experiment_cells(results, 'density'))}",
                xlabel="obstacles", ylabel="success (%)", ylim=(-5, 105))
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    return fig


#: Figures 1–5 of the report: the function that draws each, and its file name.
_FIGURES = ((_figure_training, "fig1_training.png"), (_figure_ablation, "fig2_ablation.png"),
            (_figure_trajectories_robustness, "fig3_trajectories_robustness.png"),
            (_figure_hyperparameters, "fig4_hyperparameters.png"),
            (_figure_efficiency_density, "fig5_efficiency_density.png"))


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
                    ax.add_patch(Circle(o[:2], ep["obstacle_radius_m"], color="gray", alpha=0.3))
                drawn = True
            break
    ax.set_xlim(-5, 5)
    ax.set_ylim(-5, 5)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    else:                                          # e.g. a run without DQN, or no SAC success to show
        ax.text(0.0, 0.0, "no SAC success or DQN failure\namong the evaluation episodes", ha="center", va="center",
                fontsize=8)


