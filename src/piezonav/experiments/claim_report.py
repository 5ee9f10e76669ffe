"""The report's answer to the paper's central claim (issue 35): does the harvest bonus harvest more, at what cost.

Per vehicle, from the harvest-bonus cells pooled with their stage-2 seeds (:mod:`piezonav.experiments.sequential`):
the design (pilot, power analysis, seeds added or why not), the effect on harvest per arm per episode with its 95 %
intervals (Welch, bootstrap), the relative effect (ratio of means) and the TOST against the paper's gain
(:func:`piezonav.experiments.stats.effect_verdict`); the cost (pack energy per episode on the quadrotor, battery %
on the point mass, which has no joules; success; path length) and the quadrotor's joules of extra propulsion per
joule of extra harvest (bootstrap over seeds); on the point mass the harvest bound no flight can beat
(:mod:`piezonav.experiments.harvest_bound`) beside what the policies collect; and the paper's sensor-autonomy claim
(§6.5: the eight proximity sensors run on the harvest during climbs) on the same runs (:func:`sensor_autonomy`).
Every sentence is computed.
"""

from __future__ import annotations

import numpy as np

from piezonav.experiments import sequential, stats
from piezonav.experiments.dynamics_report import paper_harvest_gain
from piezonav.experiments.sequential import BONUS, NO_BONUS, VEHICLES, pooled_seeds
from piezonav.harvest.circuits.sensor_chain import N_SENSORS, VL53L1X_POWER_W
from piezonav.harvest.inputs.mission_profile import SENSOR_LOAD_W
from piezonav.reporting import md_table

TITLE = "The harvest-bonus claim"
LABEL = {"point-mass": "Point mass", "quadrotor": "Quadrotor"}
CONFIDENCE = 0.95
OUTCOME_TEXT = {"equivalent": "no effect as large as the paper's: the TOST puts the effect inside ±{m:.1f} %",
                "small_effect": "a real effect, but smaller than the paper's: inside ±{m:.1f} % (TOST) and its "
                                "interval excludes 0",
                "effect": "an effect of {r:+.1f} % [{lo:+.1f}, {hi:+.1f}] (its Welch interval excludes 0; not within "
                          "±{m:.1f} %)",
                "inconclusive": "inconclusive: the interval includes both 0 and the paper's ±{m:.1f} %"}


def cost_ratio_ci(energy, harvest, seed: int = 0, n_boot: int = stats.N_RESAMPLES) -> tuple[float, float, float] | None:
    """(ratio, low, high): (Δ mean pack energy, J) / (Δ mean harvest, J) of the bonus, ``energy`` and ``harvest`` each a
    pair (no bonus, bonus) of per-seed arrays (J; a seed's energy and harvest resampled together), percentile bootstrap
    (95 %). None below two seeds a side or where the extra harvest is not positive (no cost per joule)."""
    (e0, e1), (h0, h1) = ((np.asarray(x, float) for x in pair) for pair in (energy, harvest))
    if min(e0.size, e1.size) < 2 or e0.size != h0.size or e1.size != h1.size or not h1.mean() > h0.mean():
        return None
    rng = np.random.default_rng(seed)
    i0, i1 = rng.integers(0, e0.size, (n_boot, e0.size)), rng.integers(0, e1.size, (n_boot, e1.size))
    dh = h1[i1].mean(1) - h0[i0].mean(1)
    ratio = np.where(dh > 0, (e1[i1].mean(1) - e0[i0].mean(1)) / np.where(dh > 0, dh, 1.0), np.inf)
    lo, hi = np.quantile(ratio, [(1 - CONFIDENCE) / 2, (1 + CONFIDENCE) / 2])
    return float((e1.mean() - e0.mean()) / (h1.mean() - h0.mean())), float(lo), float(hi)


def _design(manifest: dict, vehicle: str) -> str:
    prefix = VEHICLES[vehicle]
    pilot = len(manifest["cells"][prefix + NO_BONUS]["seeds"])
    plan = manifest.get("stage2", {}).get("plans", {}).get(vehicle)
    if plan is None:
        why = ("the quick scale stops at the pilot" if manifest.get("scale") == "quick"
               else "stage 2 is not planned yet (the pilot has not finished)")
        return f"pilot of {pilot} seeds a side; {why}"
    need = f"more than the cap of {plan['max_seeds']}" if plan["capped"] else f"{plan['seeds_needed']}"
    return (f"pilot of {plan['pilot_seeds']} seeds a side (spread {plan['sd_mj']:.4f} mJ against the paper's "
            f"{plan['diff_mj']:+.4f} mJ): {100 * sequential.POWER:.0f} % power at α = {sequential.ALPHA} needs {need} a side; "
            f"{len(plan['extra_seeds'])} seeds added (power {100 * plan['power_after']:.0f} %)")


def vehicle_claim(sums: dict, manifest: dict, vehicle: str) -> dict | None:
    """The claim's numbers on one vehicle (None without its harvest-bonus cells)."""
    prefix = VEHICLES[vehicle]
    if prefix + NO_BONUS not in manifest["cells"]:
        return None
    side = {k: [pooled_seeds(sums, prefix + c, k) for c in (NO_BONUS, BONUS)]
            for k in ("harvest_per_arm_mj", "harvest_mj", "energy_j", "battery_pct", "success_pct", "path_length_m")}
    out = {"vehicle": vehicle, "design": _design(manifest, vehicle), "side": side,
           "verdict": stats.effect_verdict(*side["harvest_per_arm_mj"], paper_harvest_gain(), CONFIDENCE)}
    if all(side["energy_j"]) and all(side["harvest_mj"]):
        out["cost_ratio"] = cost_ratio_ci(side["energy_j"], [np.asarray(h) * 1e-3 for h in side["harvest_mj"]])
    return out


def _verdict_line(v: dict | None) -> str:
    if v is None:
        return f"none (fewer than {stats.MIN_EFFECT_SEEDS} seeds a side)"
    r, lo, hi, _ = v["relative_pct"]
    d, wlo, whi = v["welch_ci"]
    _, blo, bhi, method = v["bootstrap_ci"]
    text = OUTCOME_TEXT[v["outcome"]].format(m=v["margin_pct"], r=r, lo=lo, hi=hi)
    return (f"{text}. Harvest per arm {v['means'][0]:.4f} → {v['means'][1]:.4f} mJ per episode ({v['seeds'][0]} / "
            f"{v['seeds'][1]} seeds): Δ {d:+.4f} mJ, 95 % CI Welch [{wlo:+.4f}, {whi:+.4f}], bootstrap ({method}) "
            f"[{blo:+.4f}, {bhi:+.4f}]; relative {r:+.1f} % [{lo:+.1f}, {hi:+.1f}] (ratio of means, percentile "
            f"bootstrap); TOST against ±{v['margin_pct']:.1f} % p = {v['tost']['p']:.2g}")


def bound_vs_policies(sums: dict) -> dict | None:
    """The point mass's harvest bound (:func:`~piezonav.experiments.harvest_bound.harvest_bound` at the matrix's env
    settings, the defaults) beside the mean harvest per episode (mJ) of the harvest-bonus cells and A*+PID; None
    without the point-mass cells."""
    from piezonav.experiments.harvest_bound import harvest_bound
    from piezonav.nav.env import make_env

    cells = {"energy-aware": pooled_seeds(sums, NO_BONUS, "harvest_mj"),
             "+ harvest bonus": pooled_seeds(sums, BONUS, "harvest_mj"),
             "A*+PID": [p["harvest_mj"] for p in sums.get("astar", {}).get("per_seed", [])]}
    if not cells["energy-aware"]:
        return None
    b = harvest_bound(make_env()[1])
    means = {k: float(np.mean(v)) for k, v in cells.items() if v}
    return {"bound": b, "means_mj": means, "headroom_pct": 100 * (1e3 * b["lp_j"] / means["energy-aware"] - 1)}


def _bound_md(bp: dict) -> list[str]:
    b, gain = bp["bound"], 100 * paper_harvest_gain()
    a_star, n = max(b["steps_at"].items(), key=lambda kv: kv[1], default=(0.0, 0.0))
    rows = [[k, f"{v:.3f}", f"{100 * v / (1e3 * b['lp_j']):.1f}"] for k, v in bp["means_mj"].items()]
    verdict = (f"so no reward shaping can give the paper's {gain:+.1f} %" if bp["headroom_pct"] < gain else
               f"so the bound does not rule out the paper's {gain:+.1f} %: what limits the harvest is how long an "
               "episode lasts (a policy harvests more by flying longer or harder), not the table")
    return ["", f"Upper bound on the point mass (no flight from any start to any goal can beat it): "
                f"{1e3 * b['lp_j']:.3f} mJ per episode — {b['max_steps']} steps of {b['dt_s']:g} s limited by the "
                f"battery ({'binding' if b['battery_binds'] else 'not binding'}; the linear programme's optimum spends "
                f"{n:.0f} steps at ‖a‖ = {a_star:.2f} m/s²); the looser {1e3 * b['loose_j']:.3f} mJ ignores the "
                f"battery. Both are bounds, not flights. The energy-aware policy collects "
                f"{100 / (1 + bp['headroom_pct'] / 100):.1f} % of it, leaving {bp['headroom_pct']:+.0f} %, {verdict}.", "",
            md_table(["flight", "harvest/ep mJ", "% of the bound"], rows)]


#: The four arms of the F450 (§6.5's "four-arm P3"): the point mass instruments one arm with all motors at one speed,
#: so its four arms harvest four times its one.
FRAME_ARMS = 4
#: The two sensor loads the claim is held against [W]: the paper's "8 × VL53L1X, 5 mW total" (§4.3, §6.5) and the
#: datasheet's 8 × 20 mW while ranging (:mod:`piezonav.harvest.circuits.sensor_chain`).
SENSOR_LOADS_W = {"paper": SENSOR_LOAD_W, "datasheet": N_SENSORS * VL53L1X_POWER_W}


def sensor_autonomy(sums: dict, vehicle: str) -> list[dict]:
    """The paper's sensor-autonomy claim on one vehicle's harvest-bonus cells (no bonus, bonus; pilot and stage 2
    pooled), per cell from its per-seed means: the climb share (%), the four arms' harvest per episode (mJ), the
    flight time (s), the mean four-arm power over the flight (mW), and an upper bound on the mean four-arm power
    while climbing (mW): a seed's harvest over its climbing time (as if every millijoule were harvested while
    climbing), capped at the four arms' largest power in the vehicle's table (the env's defaults, as the matrix's
    cells fly); ``climb_bound_mw`` is the seeds' mean, ``climb_bound_max_mw`` their largest (NaN where no seed
    climbs). Empty without the cells."""
    from piezonav.nav.env import make_env

    env, params = make_env(vehicle)
    dt, scale = float(params.world.dt_s), FRAME_ARMS / float(params.common.harvest_arms)
    p_max_mw = 1e3 * scale * float(env.vehicle.max_power_w(params))
    rows = []
    for label, cell in (("energy-aware", NO_BONUS), ("+ harvest bonus", BONUS)):
        e, steps, climb, share = (np.asarray(pooled_seeds(sums, VEHICLES[vehicle] + cell, k), float)
                                  for k in ("harvest_mj", "steps", "climb_steps", "climb_pct"))
        if not e.size or climb.size != e.size:
            continue
        e4, tc = scale * e, climb * dt
        bound = np.minimum(e4[tc > 0] / tc[tc > 0], p_max_mw)
        rows.append({"vehicle": vehicle, "cell": label, "seeds": int(e.size), "climb_pct": float(share.mean()),
                     "harvest_4arm_mj": float(e4.mean()), "flight_s": float(np.mean(steps * dt)),
                     "mean_power_mw": float(np.mean(e4 / (steps * dt))), "table_max_mw": p_max_mw,
                     "climb_bound_mw": float(bound.mean()) if bound.size else float("nan"),
                     "climb_bound_max_mw": float(bound.max()) if bound.size else float("nan")})
    return rows


def _autonomy_md(rows: list[dict]) -> list[str]:
    paper_mw, sheet_mw = (1e3 * SENSOR_LOADS_W[k] for k in ("paper", "datasheet"))
    bounds = [r["climb_bound_max_mw"] for r in rows if np.isfinite(r["climb_bound_max_mw"])]
    if not bounds:
        return []
    worst = max(bounds)
    verdict = ("so the harvest cannot carry the sensors through a climb, even at the paper's load: the claim is not "
               "supported" if worst < paper_mw else "so these runs do not rule out the paper's load during climbs"
               + ("; the datasheet's is out of reach" if worst < sheet_mw else ""))
    rows_md = [[LABEL[r["vehicle"]], r["cell"], str(r["seeds"]), f"{r['climb_pct']:.1f}", f"{r['harvest_4arm_mj']:.3f}",
                f"{r['flight_s']:.2f}", f"{r['mean_power_mw']:.3f}", f"{r['climb_bound_mw']:.3f}",
                f"{100 * r['climb_bound_mw'] / paper_mw:.1f}", f"{100 * r['climb_bound_mw'] / sheet_mw:.2f}"] for r in rows]
    header = ["vehicle", "cell", "seeds", "climb share %", "four-arm harvest/ep mJ", "flight s", "mean power mW",
              "while climbing ≤ mW (seeds' mean)", f"% of {paper_mw:g} mW", f"% of {sheet_mw:g} mW"]
    return ["", f"The paper's sensor-autonomy claim (§6.5): the {N_SENSORS} proximity sensors ({paper_mw:g} mW in the "
                f"paper; {sheet_mw:g} mW by the VL53L1X datasheet) run on the harvest during climbs. On these runs the "
                f"four arms deliver at most {worst:.3f} mW while climbing (the largest seed's bound), "
                f"{100 * worst / paper_mw:.1f} % of {paper_mw:g} mW, {verdict}. The bound credits every millijoule of "
                "an episode to its climbing steps and is capped at the table's four-arm maximum; the point mass's four "
                "arms harvest four times its one instrumented arm (all its motors turn at one speed).", "",
            md_table(header, rows_md)]


def _cost_rows(c: dict) -> list[list[str]]:
    def delta(key, digits):
        a, b = c["side"][key]
        if not a or not b:
            return "—"
        if min(len(a), len(b)) < 2:
            return f"{np.mean(a):.{digits}f} → {np.mean(b):.{digits}f}"
        d, lo, hi = stats.welch_ci(a, b, CONFIDENCE)
        return f"{np.mean(a):.{digits}f} → {np.mean(b):.{digits}f} (Δ {d:+.{digits}f} [{lo:+.{digits}f}, {hi:+.{digits}f}])"
    energy = delta("energy_j", 1) if c["side"]["energy_j"][0] else delta("battery_pct", 2) + " % (no joules)"
    return [[LABEL[c["vehicle"]], energy, delta("success_pct", 1), delta("path_length_m", 2)]]


def section(sums: dict, manifest: dict) -> list[str]:
    """The section's Markdown lines (empty without the harvest-bonus cells)."""
    claims = [c for v in VEHICLES if (c := vehicle_claim(sums, manifest, v))]
    if not claims:
        return []
    md = [f"## {TITLE}", "", f"The paper's headline: the harvest bonus raises the harvest per episode by "
          f"{100 * paper_harvest_gain():+.1f} % (Table 10). Tested here on per-seed means (pilot and stage-2 seeds "
          f"pooled), {100 * CONFIDENCE:.0f} % intervals, TOST against the paper's gain as the margin.", ""]
    for c in claims:
        md += [f"- {LABEL[c['vehicle']]}: {c['design']}. Verdict: {_verdict_line(c['verdict'])}."]
        if c.get("cost_ratio"):
            r, lo, hi = c["cost_ratio"]
            md.append(f"  - Each extra joule harvested costs {r:,.0f} J of pack energy [{lo:,.0f}, {hi:,.0f}] "
                      "(ratio of mean differences, percentile bootstrap over seeds).")
        elif c["side"]["energy_j"][0]:
            md.append("  - No cost per harvested joule: the bonus harvested no more on average (or too few seeds).")
    md += ["", "What the bonus costs (no bonus → bonus, Δ with its Welch 95 % CI; the point mass's battery is the "
           "paper's per-step %, it has no joules):", "",
           md_table(["vehicle", "energy per episode (J, or battery %)", "success %", "path length m"],
                    [r for c in claims for r in _cost_rows(c)])]
    bp = bound_vs_policies(sums)
    autonomy = [r for c in claims for r in sensor_autonomy(sums, c["vehicle"])]
    return md + (_bound_md(bp) if bp else []) + _autonomy_md(autonomy) + [""]


SHORT = {"equivalent": "no effect as large as the paper's (TOST)",
         "small_effect": "an effect smaller than the paper's",
         "effect": "an effect of {r:+.1f} % [{lo:+.1f}, {hi:+.1f}]",
         "inconclusive": "inconclusive ({r:+.1f} % [{lo:+.1f}, {hi:+.1f}])"}


def headline(sums: dict, manifest: dict) -> str | None:
    """One line for the report's summary: each vehicle's verdict on the harvest bonus, or None without its cells."""
    parts = []
    for v in VEHICLES:
        c = vehicle_claim(sums, manifest, v)
        if c is None:
            continue
        if c["verdict"] is None:
            parts.append(f"{LABEL[v].lower()}: no verdict (fewer than {stats.MIN_EFFECT_SEEDS} seeds a side)")
            continue
        r, lo, hi, _ = c["verdict"]["relative_pct"]
        parts.append(f"{LABEL[v].lower()}: " + SHORT[c["verdict"]["outcome"]].format(r=r, lo=lo, hi=hi))
    if not parts:
        return None
    return f"- Harvest-bonus claim (paper {100 * paper_harvest_gain():+.1f} %): " + "; ".join(parts) + \
        f" ([details](#{TITLE.lower().replace(' ', '-')}))."
