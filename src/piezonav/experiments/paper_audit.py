"""Checks of the paper's Sections 3–5 and its code appendix against its own text, numbers and our results.

Every finding is computed from the paper's published values (package data, :func:`piezonav.data.paper_values`)
and, where it involves our results, from the results directory: a finding states what the paper prints,
what its own numbers, code or our measurement give, and the gap. No conclusion is typed in.
"""

from __future__ import annotations

import numpy as np

from piezonav.data import paper_algorithms, paper_values
from piezonav.experiments import stats
from piezonav.experiments.summary import pm


def section45_findings(sums: dict) -> list[dict]:
    """Sections 4–5: Table 11's lattice, Table 12 from Table 11, the A*+PID gap, the harvest credit."""
    pv = paper_values()
    out = [_lattice_finding(pv), _table12_finding(pv)]
    a = sums.get("astar", {})
    if "success_pct" in a:
        paper_sr = pv["table13"]["astar_pid"]["sr_pct"][0]
        out.append({"item": "A*+PID baseline",
                    "text": f"Ours, on the agents' evaluation episodes: {pm(a['success_pct'])} % success, "
                            f"{pm(a['battery_pct'])} % battery; paper {paper_sr} %, a gap of "
                            f"{a['success_pct'][0] - paper_sr:+.1f} pp for a planner that knows the obstacles and tracks an "
                            "inflated A* path (the paper's environment code, which would show its baseline, is not printed)."})
    out.append(_harvest_credit_finding(pv))
    return out


def _lattice_finding(pv: dict) -> dict:
    """Whether Table 11's success rates are multiples of one evaluation episode's share, as per-seed rates must be."""
    t11 = pv["table11"]
    values = [v for a in paper_algorithms() for v in t11[f"{a}_sr"]]
    n_eval = pv["appendix_code"]["eval_episodes_per_seed"]
    off = stats.off_lattice(values, n_eval)
    verdict = (f"{len(off)} of Table 11's {len(values)} values ({', '.join(f'{v:g}' for v in off[:6])}"
               f"{', …' if len(off) > 6 else ''}) are not, so they cannot be the stated per-seed evaluations." if off else
               f"all {len(values)} of Table 11's values are, as the stated per-seed evaluations must be.")
    return {"item": f"Table 11 success rates vs {n_eval} evaluation episodes",
            "text": f"With {n_eval} episodes per seed a success rate is a multiple of {100 / n_eval:g} %; {verdict}"}


def _table12_finding(pv: dict) -> dict:
    """Which test and which std reproduce Table 12 and Table 11's ± from Table 11's per-seed values."""
    t11, printed = pv["table11"], pv["table12"]
    groups = {a: t11[f"{a}_sr"] for a in paper_algorithms()}
    st = stats.pairwise_tests(groups)
    t_err = max(abs(r["t"] - printed[f"{r['a']}_vs_{r['b']}"]["t"]) for r in st)
    welch = stats.pairwise_tests(groups, equal_var=False)
    w_err = max(abs(r["t"] - printed[f"{r['a']}_vs_{r['b']}"]["t"]) for r in welch)
    sd0 = [float(np.std(v)) for v in groups.values()]
    sd1 = [float(np.std(v, ddof=1)) for v in groups.values()]
    printed_sd = [t11["mean_std"][f"{a}_sr"][1] for a in groups]
    if t_err < 0.01:
        tests = "so the tests follow from Table 11 with Student's test" + (
            " (with equal group sizes Welch's t is the same statistic)" if w_err < 0.01 else "")
    elif w_err < 0.01:
        tests = "so the tests follow from Table 11 with Welch's test, not the stated Student's"
    else:
        tests = "so neither test reproduces Table 12 from Table 11"

    def gap(sds):
        return sum(abs(p - s) for p, s in zip(printed_sd, sds, strict=True))

    ddof = 1 if gap(sd1) <= gap(sd0) else 0
    agg = pv["appendix_code"]["aggregate_std_ddof"]
    return {"item": "Table 12 from Table 11",
            "text": "Student's t on Table 11 gives t = " + ", ".join(f"{r['t']:.3f}" for r in st) + " and d = "
                    + ", ".join(f"{r['cohens_d']:.3f}" for r in st) + f", ANOVA F = {stats.anova(groups)['f']:.2f}; "
                    f"largest |t| gap to Table 12 {t_err:.3f} (Welch's test: {w_err:.3f}), {tests}. Table 11's ± "
                    f"({', '.join(f'{v:g}' for v in printed_sd)}) is closest to the std with ddof {ddof} (ddof 1: "
                    f"{', '.join(f'{v:.2f}' for v in sd1)}; ddof 0: {', '.join(f'{v:.2f}' for v in sd0)})"
                    + (f", whereas the appendix's `agg` uses np.std (ddof {agg})." if agg != ddof else
                       f", as the appendix's `agg` computes (ddof {agg}).")}


def _harvest_credit_finding(pv: dict) -> dict:
    """The battery model's harvest credit per step against its drain and float32's resolution."""
    s3 = pv["section3_2"]
    drain = s3["b_hover_pct_per_step"]
    credit_1mw = s3["k_harvest"]
    resolution = float(np.finfo(np.float32).eps) * 100.0       # % at a full (100 %) battery
    return {"item": "Harvest credit in the battery model",
            "text": f"k_harvest = {credit_1mw:g} %/mW turns 1 mW into {credit_1mw:.1e} % per step against a drain of at "
                    f"least {drain} % per step, a ratio of {credit_1mw / drain:.1e}; float32 resolves "
                    f"{resolution:.1e} % at a full battery, so "
                    + ("the harvest term cannot change the battery and any battery difference between reward "
                       "variants comes from flight behaviour." if credit_1mw < resolution else
                       "the credit is representable but negligible beside the drain.")}


def appendix_findings() -> list[dict]:
    """The paper's code appendix (A.1) against its text and tables."""
    pv = paper_values()
    code, t9 = pv["appendix_code"], pv["table9"]
    obs_text = pv["section3_1"]["obs_dim"]
    n_seeds = len(pv["table11"]["seeds"])
    out = [
        {"item": "Training budget",
         "text": f"Table 9 and §3.5 train {t9['steps']:,} steps per seed; the appendix's run script sets TRAIN_STEPS = "
                 f"{code['train_steps']:,}, {100 * (1 - code['train_steps'] / t9['steps']):.0f} % fewer."},
        {"item": "Observation size",
         "text": f"§3.1 gives a {obs_text}-dimensional observation whose last entry is P_harvest/P_max; the appendix builds "
                 f"every agent with OBS_DIM = {code['obs_dim']}, so {obs_text - code['obs_dim']} input (the harvest "
                 "observation) never reaches the networks the appendix trains."},
        {"item": "Optimiser",
         "text": f"The appendix's networks train with {code['optimizer']}; the text names no optimiser and Table 9 no "
                 "learning rate schedule, so its learning dynamics cannot be reproduced from the text."},
        {"item": "SAC batch update",
         "text": f"The appendix's SAC critic takes one SGD step per sample inside the batch loop: "
                 f"{code['sac_critic_updates_per_train_call']} critic updates per env step, "
                 f"{code['sac_critic_updates_per_train_call'] * t9['steps']:,} in a {t9['steps']:,}-step run — not the "
                 f"one minibatch update of batch {t9['sac']['batch']} that Table 9 describes; log σ is clipped to "
                 f"{code['sac_log_std_clip']}, which the text does not state."},
        {"item": "PPO entropy bonus",
         "text": f"Table 9 lists an entropy coefficient {t9['ppo']['entropy']}; the appendix's PPO loss has only "
                 f"{' and '.join(code['ppo_loss_terms'])} terms (no entropy term), updates {code['ppo_update']}, and scales "
                 f"the actor's learning rate by {code['ppo_actor_lr_factor']}."},
        *([{"item": "DQN and truncation",
            "text": "§3.4.1's target multiplies by (1 − done); the appendix stores done = terminated or truncated, so a "
                    "time-limit truncation is treated as a terminal state and never bootstraps (ours bootstraps it)."}]
          if code["dqn_stores_done_as_terminal"] else []),
        {"item": "A*+PID evaluation episodes",
         "text": f"The agents are evaluated on {code['eval_episodes_per_seed']} episodes per seed of env seed "
                 f"{code['agent_eval_env_seed']}; the appendix evaluates A*+PID on {code['astar_episodes_per_seed']} episodes "
                 f"per seed of env seed {code['astar_env_seed']} ({code['astar_episodes_per_seed'] * n_seeds} in all), so "
                 "the baseline of Table 13 did not fly the agents' worlds (ours does)."},
        {"item": "Unit tests",
         "text": f"The abstract claims {code['claimed_unit_tests']} unit tests; the only test printed, test_sac_quick.py, "
                 f"contains {code['test_sac_quick_assertions']} assertions and prints 'SAC TEST PASSED' unconditionally."},
    ]
    if not code["env_source_printed"]:
        out.append({"item": "Environment source",
                    "text": "drone_env.py (dynamics, reward, harvest coupling, A*+PID) is imported by the appendix but not "
                            "printed, so Tables 8, 10 and 13 cannot be checked against code."})
    return out
