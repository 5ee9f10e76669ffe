"""Learning-curve figures of training runs (``piezonav plot RUN_DIR [...]``).

Reads each run directory's ``progress.csv`` (one row per seed and curve point, see
:mod:`piezonav.agents.rundir`) and draws success rate and episode return against env steps: the mean
over seeds as a line and ±1 sample standard deviation across seeds as a band, several runs on one figure.
Windows in which a seed finished no episode are left out of that window's statistics.
"""

from __future__ import annotations

import csv
import os
import warnings
from collections.abc import Sequence

import numpy as np

from piezonav.agents.registry import get_algorithm
from piezonav.agents.rundir import PROGRESS, read_config
from piezonav.reporting import new_figure, save_figure


def read_progress(run_dir: str) -> dict:
    """``{"env_steps": (W,), "seeds": [...], key: (n_seeds, W)}`` from a run's progress.csv (NaN where empty)."""
    read_config(run_dir)                            # a clear error for anything that is not a run directory
    path = os.path.join(run_dir, PROGRESS)
    if not os.path.exists(path):
        raise ValueError(f"{run_dir}: no {PROGRESS} yet (the run has not finished a chunk)")
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ValueError(f"{path}: unreadable progress file ({exc})") from None
    if not rows or "env_steps" not in rows[0] or "seed" not in rows[0]:
        raise ValueError(f"{path}: not a piezonav progress file (needs columns seed, env_steps)")
    seeds = sorted({int(r["seed"]) for r in rows})
    steps = sorted({int(r["env_steps"]) for r in rows})
    col = {s: i for i, s in enumerate(steps)}
    out = {"env_steps": np.asarray(steps, float), "seeds": seeds}
    for key in ("success", "episode_return", "battery_used_pct"):
        a = np.full((len(seeds), len(steps)), np.nan)
        for r in rows:
            if r.get(key, "") not in ("", None):
                a[seeds.index(int(r["seed"])), col[int(r["env_steps"])]] = float(r[key])
        out[key] = a
    return out


def seed_band(ax, x, values, label, color=None, scale=1.0, clip=None):
    """Mean over seeds (rows of ``values``) against ``x`` with a ± 1 sample-std band (ddof 1; none for one seed)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)     # all-NaN windows (no episode finished)
        mean = np.nanmean(values, axis=0) * scale
        std = (np.nanstd(values, axis=0, ddof=1) if values.shape[0] > 1 else np.zeros_like(mean)) * scale
    std = np.nan_to_num(std)
    lo, hi = mean - std, mean + std
    if clip is not None:
        lo, hi = np.clip(lo, *clip), np.clip(hi, *clip)
    (line,) = ax.plot(x, mean, color=color, label=label)
    ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.2, linewidth=0)


def plot_runs(run_dirs: Sequence[str], out_png: str) -> str:
    """Success and return vs env steps of ``run_dirs`` on one figure, written to ``out_png``; returns its path."""
    if not run_dirs:
        raise ValueError("plot needs at least one run directory")
    data = [(d, read_config(d), read_progress(d)) for d in run_dirs]
    fig, (a1, a2) = new_figure(1, 2, figsize=(11, 4))
    for k, (d, conf, p) in enumerate(data):
        label = f"{os.path.basename(os.path.normpath(d))} ({get_algorithm(conf['algo']).LABEL}, {conf.get('preset', '?')}, " \
                f"{len(p['seeds'])} seed{'s' if len(p['seeds']) > 1 else ''})"
        seed_band(a1, p["env_steps"], p["success"], label, f"C{k}", scale=100.0, clip=(0, 100))
        seed_band(a2, p["env_steps"], p["episode_return"], label, f"C{k}")
    a1.set(xlabel="env steps per seed", ylabel="training success (%)", ylim=(-2, 102),
           title="success of finished training episodes")
    a2.set(xlabel="env steps per seed", ylabel="episode return", title="episode return")
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    a1.legend(fontsize=7, loc="lower right")
    fig.suptitle("mean over seeds, band ±1 sample std", fontsize=9)
    fig.tight_layout()
    save_figure(fig, out_png)
    return out_png
