"""The episode contract the navigation env, its A*+PID baseline and the agents share: what an episode reports,
which episodes an evaluation plays, and how a seed's episodes are summarised. The env (``nav``) and the agents
(``agents``) are siblings that never import each other, so their contract lives below both.

**What an episode reports.** The episode statistics the navigation env reports in ``info``
(valid where ``info["done"]``): one list that
the env, the A*+PID baseline, the agents' logs and evaluation, and the experiment summaries all read.

=========================  ========  ==============================================================
key                        unit      meaning
=========================  ========  ==============================================================
success, crash,            bool      the episode's outcome (mutually exclusive, in this priority:
out_of_bounds, depleted              crash, out_of_bounds, success, depleted)
battery_used_pct           %         initial − final battery
harvested_energy_j         J         Σ harvested power × Δt
climb_fraction             1         share of steps at or above the climb RPM
path_length_m              m         flown path length
steps                      1         episode length
episode_return             1         Σ reward, terminal reward included
energy_used_j              J         quadrotor only: energy drawn from the pack
arm_harvested_energy_j     J, (4,)   quadrotor only: harvest per arm
=========================  ========  ==============================================================

Every step also carries ``done``, ``final_obs`` and ``rpm``, the step's mean motor speed [RPM] (the point
mass's RPM proxy); the quadrotor adds ``motor_rpm`` (4,), each motor's.

**Evaluation episodes.** Seed s evaluates on the episodes of seed s + :data:`EVAL_SEED_OFFSET` (:func:`eval_episode_keys`,
:func:`eval_step_key`).

**Summaries.** Per-episode statistics keep the env's ``info`` names and units (``success``, ``crash``, ``out_of_bounds``,
``depleted`` as 0/1; ``battery_used_pct`` in %; ``harvested_energy_j`` in J; ``episode_return``;
``climb_fraction`` in 0–1; ``steps``; ``path_length_m``). A seed's summary is the mean of each over its
evaluation episodes, under the same name (so ``success`` is the success *rate*, 0–1). Across seeds:
``{"per_seed": [...], "mean": {name: …}, "std": {name: …}}`` with the sample standard deviation (ddof 1;
NaN, JSON null, for a single seed). Percent and mJ appear only in printed tables and the reports.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

OUTCOMES = ("success", "crash", "out_of_bounds", "depleted")
#: Scalar statistics of every dynamics, in the env's order.
SCALARS = (*OUTCOMES, "battery_used_pct", "harvested_energy_j", "climb_fraction", "path_length_m", "steps",
           "episode_return")
#: What the quadrotor adds: a scalar, then a per-arm vector.
QUADROTOR_SCALARS = ("energy_used_j",)
QUADROTOR_VECTORS = ("arm_harvested_energy_j",)
QUADROTOR = (*QUADROTOR_SCALARS, *QUADROTOR_VECTORS)
#: Per-step (not per-episode) info of every vehicle.
PER_STEP = ("done", "final_obs", "rpm")


#: The paper's evaluation convention (§3.5): the evaluation episodes of seed s come from seed s + 9999.
EVAL_SEED_OFFSET = 9_999


def eval_episode_keys(seed: int, episodes: int, offset: int = EVAL_SEED_OFFSET):
    """Reset keys of the evaluation episodes of ``seed``: ``split(PRNGKey(seed + offset), episodes)``.

    Episode ``i`` starts from ``env.reset(keys[i])``; its step ``t`` is ``env.step(eval_step_key(keys[i], t))``.
    The agents' evaluation, the trajectory recorder and the A*+PID baseline all use these two helpers,
    so the same seed gives the same episodes, sensor noise and wind included.
    """
    import jax

    return jax.random.split(jax.random.PRNGKey(seed + offset), int(episodes))


def eval_step_key(episode_key, t):
    """Key of step ``t`` (0-based) of the evaluation episode that started from ``episode_key``."""
    import jax

    return jax.random.fold_in(episode_key, t)


def episode_means(per_episode: dict, seed: int) -> dict:
    """One seed's summary: ``seed``, ``episodes`` and the mean over episodes of every per-episode statistic
    (a list for one with an axis of its own, e.g. per arm)."""
    arrays = {k: np.asarray(v, float) for k, v in per_episode.items()}
    n = len(next(iter(arrays.values())))
    means = {k: np.mean(v, axis=0) for k, v in arrays.items()}
    return {"seed": int(seed), "episodes": int(n), **{k: float(m) if m.ndim == 0 else m.tolist() for k, m in means.items()}}


def across_seeds(per_seed: Sequence[dict]) -> dict:
    """``{"per_seed", "mean", "std"}`` over seed summaries (sample std, ddof 1; NaN entries ignored)."""
    keys = [k for k in per_seed[0] if k not in ("seed", "episodes")]
    mean, std = {}, {}
    for k in keys:
        v = np.asarray([r[k] for r in per_seed], float)
        if v.ndim > 1:      # a statistic with an axis of its own (per arm): per component
            mean[k] = np.mean(v, axis=0).tolist()
            std[k] = (np.std(v, axis=0, ddof=1) if len(v) > 1 else np.full(v.shape[1:], np.nan)).tolist()
            continue
        v = v[np.isfinite(v)]
        mean[k] = float(np.mean(v)) if v.size else float("nan")
        std[k] = float(np.std(v, ddof=1)) if v.size > 1 else float("nan")
    return {"per_seed": list(per_seed), "mean": mean, "std": std}
