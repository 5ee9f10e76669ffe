"""The report's "Point mass vs quadrotor" section (``piezonav reproduce --dynamics quadrotor``).

Each quadrotor cell (``quadrotor-main/sac``, …) is set beside the point-mass cell it repeats: success,
energy used (% of the battery; the quadrotor's also in J drawn from its 111,888 J pack — the point mass's
battery is the paper's per-step model, which has no joules), harvest per episode per arm, the spread of the
four arms' harvest and the climb share. Then the paper's harvest-aware claim is tested on both: does the
harvest bonus raise the harvest (Welch's t on per-seed means), and what does the extra harvest cost in
pack energy, and how many seeds a side would detect the paper's claimed harvest gain (Table 10: 5.1 → 6.4 mJ)
with 80 % power given the spread between seeds measured here. The quadrotor's robustness pair (SAC without and with
domain randomisation and gusts) closes the section. Every sentence is computed from the numbers in the table.
"""

from __future__ import annotations

import numpy as np

from piezonav.data import paper_values
from piezonav.experiments import stats
from piezonav.experiments.matrix import QUADROTOR_PREFIX, QUADROTOR_RANDOMISED, QUADROTOR_ROBUSTNESS, point_mass_twin
from piezonav.experiments.sequential import pooled_seeds
from piezonav.experiments.summary import pm
from piezonav.reporting import md_table

TITLE = "Point mass vs quadrotor"
NO_BONUS, BONUS = "harvest/energy_no_bonus", "harvest/energy_bonus"


POWER, ALPHA = 0.8, 0.05
NOMINAL, RANDOMISED = (f"{QUADROTOR_PREFIX}{QUADROTOR_ROBUSTNESS}/{label}" for label in ("nominal", "randomised"))


def quadrotor_cells(sums: dict) -> list[str]:
    """The finished quadrotor cells that repeat a point-mass cell, in matrix order."""
    return [c for c in sums if c.startswith(QUADROTOR_PREFIX) and sums[c]["per_seed"] and point_mass_twin(c)]


def paper_harvest_gain() -> float:
    """The paper's relative harvest gain of the bonus (Table 10: harvest per episode with / without − 1)."""
    t10 = paper_values()["table10"]
    return t10["energy_harvest"]["harvest_mj"] / t10["energy_no_harvest"]["harvest_mj"] - 1.0


def harvest_power(sums: dict, prefix: str = "", power: float = POWER, alpha: float = ALPHA) -> dict | None:
    """Seeds a side that a two-sample t-test needs to detect the paper's relative harvest gain on this run's
    no-bonus mean with ``power`` at ``alpha``, given the pooled per-seed standard deviation of both sides; and
    the power the run had with its own seeds. None below two seeds a side or without spread between seeds."""
    a, b = _per_seed(sums, prefix + NO_BONUS, "harvest_per_arm_mj"), _per_seed(sums, prefix + BONUS, "harvest_per_arm_mj")
    if len(a) < 2 or len(b) < 2:
        return None
    sd = stats.pooled_sd(a, b)
    diff = paper_harvest_gain() * float(np.mean(a))
    if not sd > 0 or not diff > 0:
        return None
    seeds_run = min(len(a), len(b))
    needed = stats.runs_for_power(diff, sd, power, alpha)
    return {"gain_pct": 100 * paper_harvest_gain(), "diff_mj": diff, "sd_mj": sd, "seeds_needed": needed,
            "seeds_run": seeds_run, "power_of_run": stats.t_test_power(diff, sd, seeds_run, alpha),
            "enough": needed is not None and seeds_run >= needed}


def _describe_power(name: str, pw: dict) -> str:
    needed = "more than 1,000" if pw["seeds_needed"] is None else f"{pw['seeds_needed']:,}"
    had = "enough" if pw["enough"] else "too few"
    return (f"{name}: the paper's {pw['gain_pct']:+.1f} % is {pw['diff_mj']:+.4f} mJ per arm here, against a per-seed "
            f"standard deviation of {pw['sd_mj']:.4f} mJ; Student's t at α = {ALPHA} needs {needed} seeds a side for "
            f"{100 * POWER:.0f} % power. This run had {pw['seeds_run']} ({had}; power {100 * pw['power_of_run']:.0f} %)")


def robustness_pair(sums: dict) -> dict | None:
    """SAC's success on the quadrotor without and with domain randomisation and gusts, per seed and mean (%),
    and Welch's p (None below two seeds a side or for two identical groups)."""
    a = _per_seed(sums, NOMINAL, "success_pct")
    b = _per_seed(sums, RANDOMISED, "success_pct")
    if not a or not b:
        return None
    return {"per_seed": (a, b), "success_pct": (float(np.mean(a)), float(np.mean(b))), "p": stats.welch_p(a, b)}


def _per_seed(sums: dict, cell: str, key: str) -> list[float]:
    """A cell's per-seed ``key``, with its stage-2 seeds where the sequential design added some
    (:func:`piezonav.experiments.sequential.pooled_seeds`)."""
    return pooled_seeds(sums, cell, key)


def harvest_effect(sums: dict, prefix: str = "") -> dict | None:
    """The harvest bonus's effect on one dynamics (``prefix`` "" or ``quadrotor-``): harvest per arm and climb
    share without / with the bonus, the relative change, Welch's p (None below two seeds a side, or for two
    identical groups), and for the quadrotor the pack energy per episode on each side."""
    a, b = _per_seed(sums, prefix + NO_BONUS, "harvest_per_arm_mj"), _per_seed(sums, prefix + BONUS, "harvest_per_arm_mj")
    if not a or not b:
        return None
    out = {"harvest_mj": (float(np.mean(a)), float(np.mean(b))), "p": stats.welch_p(a, b), "seeds": (len(a), len(b)),
           "change_pct": 100 * (np.mean(b) - np.mean(a)) / np.mean(a) if np.mean(a) > 0 else float("nan"),
           "climb_pct": (float(np.mean(_per_seed(sums, prefix + NO_BONUS, "climb_pct"))),
                         float(np.mean(_per_seed(sums, prefix + BONUS, "climb_pct"))))}
    ea, eb = _per_seed(sums, prefix + NO_BONUS, "energy_j"), _per_seed(sums, prefix + BONUS, "energy_j")
    if ea and eb:
        out["energy_j"] = (float(np.mean(ea)), float(np.mean(eb)))
    return out


def _describe(name: str, e: dict) -> str:
    p = "— (too few seeds or identical groups)" if e["p"] is None else f"{e['p']:.2g}"
    return (f"{name}: harvest per arm {e['harvest_mj'][0]:.4f} → {e['harvest_mj'][1]:.4f} mJ per episode "
            f"({e['change_pct']:+.1f} %, Welch p = {p}, {e['seeds'][0]} / {e['seeds'][1]} seeds), climb share "
            f"{e['climb_pct'][0]:.1f} → {e['climb_pct'][1]:.1f} %")


def verdict(point: dict, quad: dict, alpha: float = 0.05) -> str:
    """Whether the point mass's harvest-bonus effect carries over to the quadrotor, from the two effects."""
    def significant(e):
        return e["p"] is not None and e["p"] < alpha
    if not significant(point):
        return ("the point mass itself shows no significant harvest-bonus effect at this scale "
                f"(α = {alpha}), so there is no effect to carry over")
    if significant(quad) and np.sign(quad["change_pct"]) == np.sign(point["change_pct"]):
        return f"the effect survives the real dynamics (same sign, significant at α = {alpha} on both)"
    if significant(quad):
        return f"the effect reverses on the quadrotor (significant at α = {alpha}, opposite sign)"
    return f"the effect does not survive at this scale: on the quadrotor the change is not significant at α = {alpha}"


def headline(sums: dict) -> str | None:
    """One line for the report's summary, or None without quadrotor results."""
    q = sums.get(QUADROTOR_PREFIX + "main/sac", {})
    if "success_pct" not in q:
        return None
    point, quad = harvest_effect(sums), harvest_effect(sums, QUADROTOR_PREFIX)
    text = (f"- Quadrotor (rigid body, per-motor RPM, battery in J): SAC {pm(q['success_pct'])} % success "
            f"(point mass {pm(sums['main/sac'].get('success_pct'))} %), {pm(q.get('energy_j'), 0)} J per episode")
    if point and quad:
        text += f"; harvest bonus: {verdict(point, quad)}"
    return text + f" ([details](#{TITLE.lower().replace(' ', '-')}))."


def section(sums: dict, cells_meta: dict) -> list[str]:
    """The section's Markdown lines (empty without quadrotor results); ``cells_meta``: the manifest's cells."""
    cells = quadrotor_cells(sums)
    if not cells:
        return []
    md = [f"## {TITLE}", "",
          "The main comparison, the reward ablation and Table 10 again on the quadrotor (6-DOF rigid body, cascaded "
          "controller behind the same acceleration action, per-motor RPM into per-arm harvest on four instrumented arms, "
          "battery = Σ shaft power / drive efficiency + avionics from an 11.1 V × 2.8 Ah pack), same seeds and evaluation "
          "episodes; steps = training budget point mass / quadrotor. Point mass | quadrotor in each pair of columns; "
          "harvest per arm = mean arm's harvest "
          "per episode (the point mass has one instrumented arm, all motors at one speed); arm spread = (max − min) "
          "of the four arms' harvest in % of their mean; climb share = steps at or above the climb speed (point mass "
          "7,100 RPM; quadrotor the mean motor speed whose thrust gives the same 1.73 m/s² upward command). The point "
          "mass's battery % is the paper's per-step model (0.10 %/step at hover), not joules.", ""]
    rows = []
    for c in cells:
        q, p = sums[c], sums.get(point_mass_twin(c), {})
        steps = f"{cells_meta[point_mass_twin(c)]['steps'] // 1000}k / {cells_meta[c]['steps'] // 1000}k"
        rows.append([c[len(QUADROTOR_PREFIX):], len(q["per_seed"]), steps, pm(p.get("success_pct")), pm(q.get("success_pct")),
                     pm(p.get("battery_pct"), 2), pm(q.get("battery_pct"), 3), pm(q.get("energy_j"), 0),
                     pm(p.get("harvest_per_arm_mj"), 4), pm(q.get("harvest_per_arm_mj"), 4), pm(q.get("arm_spread_pct")),
                     pm(p.get("climb_pct")), pm(q.get("climb_pct"))])
    a_p, a_q = sums.get("astar", {}), sums.get("astar_quadrotor", {})
    if a_q.get("per_seed"):
        rows.append(["A*+PID", len(a_q["per_seed"]), "—", pm(a_p.get("success_pct")), pm(a_q.get("success_pct")),
                     pm(a_p.get("battery_pct"), 2), pm(a_q.get("battery_pct"), 3), pm(a_q.get("energy_j"), 0),
                     pm(a_p.get("harvest_per_arm_mj"), 4), pm(a_q.get("harvest_per_arm_mj"), 4),
                     pm(a_q.get("arm_spread_pct")), pm(a_p.get("climb_pct")), pm(a_q.get("climb_pct"))])
    md.append(md_table(["cell", "seeds", "steps", "SR % point mass", "SR % quadrotor", "battery % point mass",
                        "battery % quadrotor",
                        "energy J quadrotor", "harvest/arm mJ point mass", "harvest/arm mJ quadrotor",
                        "arm spread % quadrotor", "climb % point mass", "climb % quadrotor"], rows))
    point, quad = harvest_effect(sums), harvest_effect(sums, QUADROTOR_PREFIX)
    if point and quad:
        v = verdict(point, quad)
        md += ["", "Does the paper's harvest-aware effect survive real dynamics? " + v[0].upper() + v[1:] + ".", "",
               f"- {_describe('Point mass', point)}.", f"- {_describe('Quadrotor', quad)}."]
        if "energy_j" in quad:
            d_e = quad["energy_j"][1] - quad["energy_j"][0]
            d_h = 4 * (quad["harvest_mj"][1] - quad["harvest_mj"][0]) * 1e-3     # four arms, J
            cost = (f"; each extra joule harvested costs {d_e / d_h:,.0f} J of pack energy" if d_h > 0 and d_e > 0 else "")
            md.append(f"- Quadrotor pack energy per episode: {quad['energy_j'][0]:,.1f} → {quad['energy_j'][1]:,.1f} J "
                      f"({d_e:+,.1f} J) against {d_h * 1e3:+.4f} mJ more harvest on the four arms{cost}.")
    powers = [(name, harvest_power(sums, prefix)) for name, prefix in (("Point mass", ""), ("Quadrotor", QUADROTOR_PREFIX))]
    if any(pw for _, pw in powers):
        md += ["", "Power of the harvest test:", ""] + [f"- {_describe_power(name, pw)}." for name, pw in powers if pw]
    return md + _robustness_md(sums) + [""]


def _robustness_md(sums: dict) -> list[str]:
    r = robustness_pair(sums)
    if r is None:
        return []
    dr = ", ".join(f"{k} {v:g}" for k, v in QUADROTOR_RANDOMISED.items())
    p = "— (too few seeds or identical groups)" if r["p"] is None else f"{r['p']:.2g}"
    seeds = " / ".join(f"{v:g}" for v in r["per_seed"][1])
    return ["", f"Robustness on the quadrotor (SAC, trained and evaluated with domain randomisation and gusts: {dr}): "
                f"success {r['success_pct'][0]:.1f} % nominal → {r['success_pct'][1]:.1f} % randomised (per seed "
                f"{seeds} %; Welch p = {p}, {len(r['per_seed'][0])} / {len(r['per_seed'][1])} seeds)."]
