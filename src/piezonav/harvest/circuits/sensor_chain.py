"""The §6.5 deployment chain along a flight: RPM histories, the circuits side by side at steady speed, and
§2.12 / §4.3 recomputed through the LTC3588-like chain into the 0.47 F supercapacitor.

The sensors: 8 × VL53L1X (paper §6.5). Each draws 20 mW ranging at 10 Hz and needs 2.6–3.5 V (SparkFun,
"Qwiic Distance Sensor (VL53L1X) Hookup Guide", characteristics table) — the paper's "5 mW total" for all
eight is 32 × less than that.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import minimize_scalar

from piezonav.harvest.circuits.optima import ac_optimum, rectified_optimum
from piezonav.harvest.circuits.reduced_model import reduce_arm
from piezonav.harvest.circuits.timedomain import simulate
from piezonav.harvest.coupled.arm_model import build_model
from piezonav.harvest.coupled.arm_response import speed_response
from piezonav.harvest.coupled.arm_solvers import solve_harmonic, tip_load_vectors
from piezonav.harvest.coupled.optimal_load import optimal_load_ohm
from piezonav.harvest.coupled.system import ReducedModel
from piezonav.harvest.inputs.circuit_spec import CircuitSpec
from piezonav.harvest.inputs.excitation import harmonics
from piezonav.harvest.inputs.mission_profile import SENSOR_LOAD_W, FlightPhase, default_mission
from piezonav.harvest.inputs.spec import HarvesterSpec
from piezonav.validation import MAX_MOTOR_RPM

N_SENSORS = 8
VL53L1X_POWER_W = 20e-3
VL53L1X_MIN_V = 2.6
#: Record interval of flight histories [s] (the RPM between records is linear).
HISTORY_INTERVAL_S = 0.01
#: Most points of a resampled profile (≈ 14 h at :data:`HISTORY_INTERVAL_S`; 160 MB for four motors).
MAX_PROFILE_POINTS = 5_000_000
#: Motors flown at one commanded speed never hold it exactly: motor j runs at RPM·(1 + spread·(j/(n−1) − ½)).
#: Assumption: ±0.5 % (ESC speed-control mismatch); it lets the motors' phases drift (beats every few
#: seconds), so a mission averages over them instead of freezing one phase pattern — on the free
#: paper-frame, frozen phases give anywhere from ≈ 0.1 to ≈ 0.5 J.
MOTOR_SPREAD = 0.01
#: Seed of the motors' random starting shaft phases in a frame flight (the same numbers every run).
PHASE_SEED = 0


def spread_motors(rpm: np.ndarray, n_motors: int, spread: float = MOTOR_SPREAD) -> tuple[np.ndarray, np.ndarray]:
    """(RPM (n, n_motors), starting phases [rad] (n_motors,)) of ``n_motors`` flying one RPM history ``rpm``
    (n,) with the :data:`MOTOR_SPREAD` convention and :data:`PHASE_SEED` phases."""
    factor = 1.0 + spread * (np.arange(n_motors) / max(n_motors - 1, 1) - 0.5)
    phases = np.random.default_rng(PHASE_SEED).uniform(0.0, 2 * math.pi, n_motors)
    return np.asarray(rpm, float).reshape(-1, 1) * factor[None, :], phases


def mission_history(phases: tuple[FlightPhase, ...] | None = None, interval_s: float = HISTORY_INTERVAL_S) -> np.ndarray:
    """RPM every ``interval_s`` along a flight profile of phases (default: §2.12's 10-minute mission)."""
    phases = default_mission() if phases is None else tuple(phases)
    t_end = np.cumsum([p.duration_s for p in phases])
    t = np.arange(0.0, t_end[-1] + 0.5 * interval_s, interval_s)
    rpm = np.empty_like(t)
    start = 0.0
    for ph, end in zip(phases, t_end, strict=True):
        sel = (t >= start) & (t <= end)
        frac = (t[sel] - start) / ph.duration_s
        rpm[sel] = ph.rpm + ((ph.rpm_end if ph.rpm_end is not None else ph.rpm) - ph.rpm) * frac
        start = end
    return rpm


def read_profile_csv(path: str | Path) -> tuple[float, np.ndarray]:
    """(interval [s], RPM (n, n_motors)) from a CSV with ``time_s`` and ``rpm`` (every motor) or ``rpm_1`` …
    ``rpm_N`` columns (``#`` lines are comments), resampled linearly to a uniform interval (the median
    spacing of its times, at most :data:`HISTORY_INTERVAL_S`; at most :data:`MAX_PROFILE_POINTS` points)."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"profile {str(p)!r} does not exist")
    lines = [ln.strip() for ln in p.read_text(errors="replace").splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if len(lines) < 3:
        raise ValueError(f"profile {p.name}: needs a header and at least 2 rows")
    header = [h.strip() for h in lines[0].split(",")]
    numbered = [h for h in header if h.startswith("rpm_") and h[4:].isdigit()]
    motors = ["rpm"] if "rpm" in header else sorted(numbered, key=lambda h: int(h[4:]))
    if "time_s" not in header or not motors:
        raise ValueError(f"profile {p.name}: needs columns time_s and rpm (or rpm_1 … rpm_N), got {', '.join(header)}")
    cols = [header.index("time_s")] + [header.index(m) for m in motors]
    rows = []
    for n, line in enumerate(lines[1:], start=2):
        cells = line.split(",")
        try:
            rows.append([float(cells[c]) for c in cols])
        except (ValueError, IndexError):
            raise ValueError(f"profile {p.name}: row {n} is not numeric in time_s / rpm: {line[:60]!r}") from None
    data = np.array(rows)
    t, rpm = data[:, 0], data[:, 1:]
    if not np.all(np.isfinite(data)):
        raise ValueError(f"profile {p.name}: time_s and rpm must be finite")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"profile {p.name}: time_s must increase strictly (row {int(np.argmax(np.diff(t) <= 0)) + 3})")
    if rpm.min() < 0 or rpm.max() > MAX_MOTOR_RPM:
        raise ValueError(f"profile {p.name}: rpm must be ≥ 0 and ≤ {MAX_MOTOR_RPM:g}, got {rpm.min():g} … {rpm.max():g}")
    interval = min(float(np.median(np.diff(t))), HISTORY_INTERVAL_S)
    points = math.floor((t[-1] - t[0]) / interval) + 1
    if points > MAX_PROFILE_POINTS:
        raise ValueError(f"profile {p.name}: time_s spans {t[-1] - t[0]:g} s, {points:,} points at its {interval:g} s "
                         f"spacing; allowed: ≤ {MAX_PROFILE_POINTS:,} points (a shorter flight or coarser time_s)")
    grid = np.arange(t[0], t[-1] + 0.5 * interval, interval)
    return interval, np.stack([np.interp(grid, t, rpm[:, j]) for j in range(rpm.shape[1])], axis=1)


def short_circuit_current(spec: HarvesterSpec, rpm: float) -> list[tuple[float, float]]:
    """(ω [rad/s], I₀ [A]) of each excitation tone of the short-circuited patch (the current source of the
    textbook circuit analyses)."""
    sc = build_model(replace(spec, load_ohm=1e-9))
    f, force, moment = harmonics(spec.excitation, [rpm])
    u = solve_harmonic(sc, f[0], tip_load_vectors(sc, force[0], moment[0])).displacement
    return [(2 * math.pi * fk, 2 * math.pi * fk * abs(sc.theta @ uk)) for fk, uk in zip(f[0], u, strict=True)]


def steady_power_w(red: ReducedModel, circuit: CircuitSpec, rpm: float, settle_s: float = 1.0, window_s: float = 0.5,
                   samples_per_period: int = 40) -> float:
    """Mean power [W] the circuit delivers at a steady ``rpm``, after ``settle_s`` of transient."""
    n = int(round((settle_s + window_s) / HISTORY_INTERVAL_S)) + 1
    res = simulate(red, circuit, np.full(n, rpm), HISTORY_INTERVAL_S, samples_per_period)
    return res.mean_power_w(window_s)


def _best_storage(red, circuit, rpm, v_guess):
    """The storage voltage of most power: a log grid around ``v_guess`` (the power is zero past the
    patch's reach, so a bracketing search alone can miss the peak), refined between the best point's
    neighbours."""
    grid = v_guess * np.logspace(-1.5, 0.7, 12)
    power = [steady_power_w(red, replace(circuit, storage_v=float(v)), rpm) for v in grid]
    k = int(np.argmax(power))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    res = minimize_scalar(lambda v: -steady_power_w(red, replace(circuit, storage_v=float(v)), rpm), bounds=(lo, hi),
                          method="bounded", options={"xatol": 0.005 * grid[k]})
    return (float(res.x), float(-res.fun)) if -res.fun > power[k] else (float(grid[k]), float(power[k]))


def circuit_comparison(spec: HarvesterSpec, conditions: dict[str, float], circuit: CircuitSpec | None = None) -> list[dict]:
    """Per condition: the resistive optimum (frequency domain), the bridge (DC; with ideal diodes and with
    the circuit's drop) and parallel-SSHI optima (time domain, searched over the storage voltage, and the
    weak-coupling analytic value where the excitation is one tone), and the LTC3588-like chain's mean
    power into the supercapacitor."""
    circuit = CircuitSpec() if circuit is None else circuit
    model = build_model(spec)
    red = reduce_arm(model)
    sshi = replace(circuit, kind="sshi")
    rows = []
    for name, rpm in conditions.items():
        tones = short_circuit_current(spec, rpm)
        ac = optimal_load_ohm(spec, rpm)
        v_oc = sum(i / (w * model.capacitance_f) for w, i in tones)        # open-circuit amplitude, tones in phase
        row = {"condition": name, "rpm": rpm, "ac_load_ohm": ac["optimal_load_ohm"], "ac_power_w": ac["power_w"],
               "ac_at_spec_load_w": float(speed_response(model, [rpm]).power_w[0])}
        for key, c in (("dc_ideal", replace(circuit, kind="dc", bridge_drop_v=0.0)), ("dc", replace(circuit, kind="dc")),
                       ("sshi", sshi)):
            gamma = c.inversion_factor if key == "sshi" else -1.0
            guess = max(0.5 * v_oc * (2.0 / (1.0 - gamma)) - 0.5 * c.bridge_drop_v, 0.1)
            v, p = _best_storage(red, c, rpm, guess)
            row[f"{key}_storage_v"], row[f"{key}_power_w"] = v, p
            if len(tones) == 1:
                w, i0 = tones[0]
                opt = rectified_optimum(i0, w, model.capacitance_f, c.bridge_drop_v, gamma)
                row[f"{key}_analytic_storage_v"], row[f"{key}_analytic_power_w"] = opt["storage_v"], opt["power_w"]
        if len(tones) == 1:
            w, i0 = tones[0]
            row["ac_analytic_power_w"] = ac_optimum(i0, w, model.capacitance_f)["power_w"]
        row["dc_ideal_over_ac"] = row["dc_ideal_power_w"] / row["ac_power_w"]
        row["dc_over_ac"] = row["dc_power_w"] / row["ac_power_w"]
        row["ltc3588_power_w"] = steady_power_w(red, replace(circuit, kind="ltc3588"), rpm, settle_s=3.0, window_s=2.0)
        row["open_circuit_v"] = v_oc
        rows.append(row)
    return rows


def fly_through_circuit(red: ReducedModel, rpm: np.ndarray, interval_s: float, circuit: CircuitSpec | None = None,
                        phases_rad=None, samples_per_period: int = 20) -> dict:
    """Fly ``rpm`` (n, n_motors) through ``circuit`` (default: the LTC3588-like chain) and say what it
    delivered — into the resistors, the DC storage, or the supercapacitor. For the chain, also what the
    sensors get: the energy left in the supercapacitor, its voltage curve, when it reaches the VL53L1X's
    2.6 V (or, if it does not, how long the mean charging power would take), and the share of the 8
    sensors' demand that mean power covers."""
    circuit = CircuitSpec(kind="ltc3588") if circuit is None else circuit
    res = simulate(red, circuit, rpm, interval_s, samples_per_period, phases_rad)
    duration = float(res.t_s[-1])
    mean_w = res.energy_j["delivered"] / duration
    out = {"circuit": circuit.kind, "duration_s": duration, "delivered_j": res.energy_j["delivered"],
           "mean_power_w": mean_w, "sensor_share_pct": 100.0 * mean_w / (N_SENSORS * VL53L1X_POWER_W),
           "paper_sensor_share_pct": 100.0 * mean_w / SENSOR_LOAD_W, "energy_j": res.energy_j,
           "balance_error": res.balance_error}
    if circuit.kind == "ltc3588":
        needed = 0.5 * circuit.supercap_f * VL53L1X_MIN_V**2
        reached = np.nonzero(res.supercap_v >= VL53L1X_MIN_V)[0]
        step = max(1, len(res.t_s) // 600)
        out.update({"stored_j": 0.5 * circuit.supercap_f * float(res.supercap_v[-1]) ** 2,
                    "final_supercap_v": float(res.supercap_v[-1]),
                    "time_to_sensor_v_s": float(res.t_s[reached[0]]) if len(reached) else None,
                    "time_to_sensor_v_extrapolated_s": needed / mean_w if mean_w > 0 else math.inf,
                    "curve": {"t_s": res.t_s[::step].tolist(), "supercap_v": res.supercap_v[::step].tolist(),
                              "input_cap_v": res.storage_v[::step].max(axis=1).tolist()}})
    return out
