"""The load resistance that maximises the harvested power: at a motor speed (all its harmonics) and along
frequency (unit tip force), with the matched-capacitor estimate 1/(ωC_p) beside it."""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from piezonav.harvest.coupled.arm_model import build_model
from piezonav.harvest.coupled.arm_response import speed_response
from piezonav.harvest.coupled.arm_solvers import power_vs_load, tip_force_vector, tip_load_vectors
from piezonav.harvest.inputs.excitation import harmonics
from piezonav.harvest.inputs.spec import HarvesterSpec


def _power_for_loads(spec: HarvesterSpec, rpm: float, loads: np.ndarray) -> np.ndarray:
    """Total power over harmonics [W] at one RPM for each load, shape (n_loads,)."""
    model = build_model(spec)
    freqs, forces, moments = harmonics(spec.excitation, [rpm])
    p = power_vs_load(model, freqs[0], tip_load_vectors(model, forces[0], moments[0]), loads)
    return p.sum(axis=0)


def optimal_load_ohm(spec: HarvesterSpec, rpm: float, bounds_ohm=(1e2, 1e8)) -> dict:
    """Load maximising power at ``rpm``; also the matched-capacitor estimate 1/(2πf·C_p)."""
    loads = np.logspace(np.log10(bounds_ohm[0]), np.log10(bounds_ohm[1]), 121)
    p = _power_for_loads(spec, rpm, loads)
    i = int(np.argmax(p))
    lo, hi = np.log10(loads[max(i - 1, 0)]), np.log10(loads[min(i + 1, len(loads) - 1)])
    res = minimize_scalar(
        lambda lr: -_power_for_loads(spec, rpm, np.array([10**lr]))[0], bounds=(lo, hi), method="bounded", options={"xatol": 1e-6}
    )
    model = build_model(spec)
    resp = speed_response(model, [rpm])
    f_main = resp.harmonic_freqs_hz[0, int(np.argmax(resp.harmonic.power_w))]
    return {
        "rpm": float(rpm),
        "optimal_load_ohm": float(10**res.x),
        "power_w": float(-res.fun),
        "matched_capacitor_ohm": float(1.0 / (2 * np.pi * f_main * model.capacitance_f)),
    }


def optimal_load_curve(spec: HarvesterSpec, freqs_hz: np.ndarray, bounds_ohm=(1e2, 1e8), n_loads: int = 241) -> dict:
    """Load maximising power at each frequency (unit tip force), from one modal solve on a log load grid.

    Between grid points the optimum is refined by a parabola in log R through the best point and its
    neighbours. Returned with 1/(ωC_p), which it approaches where the coupling is weak.
    """
    model = build_model(spec)
    freqs = np.atleast_1d(np.asarray(freqs_hz, float))
    log_r = np.linspace(np.log10(bounds_ohm[0]), np.log10(bounds_ohm[1]), n_loads)
    p = power_vs_load(model, freqs, tip_force_vector(model), 10**log_r)
    i = np.clip(np.argmax(p, axis=1), 1, n_loads - 2)
    rows = np.arange(len(freqs))
    y0, y1, y2 = (np.log(p[rows, i + k]) for k in (-1, 0, 1))
    denom = y0 - 2 * y1 + y2
    shift = np.where(denom < 0, 0.5 * (y0 - y2) / np.where(denom == 0, 1, denom), 0.0)
    best = log_r[i] + np.clip(shift, -1, 1) * (log_r[1] - log_r[0])
    return {
        "freq_hz": freqs,
        "optimal_load_ohm": 10**best,
        "matched_capacitor_ohm": 1.0 / (2 * np.pi * freqs * model.capacitance_f),
    }
