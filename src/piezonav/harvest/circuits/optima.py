"""Conditioning circuits between a patch and what it powers: their parameters and textbook optima.

``CircuitSpec.kind`` (the time-domain model of each is in :mod:`piezonav.harvest.circuits.timedomain`):

* ``ac`` — a resistive load R (the frequency-domain model's circuit);
* ``dc`` — the standard DC interface: a full-wave bridge (total forward drop V_b of the two conducting
  diodes) into a storage held at V_dc (a battery, or a capacitor large enough not to ripple);
* ``sshi`` — parallel SSHI: the same bridge, plus an inductor switch that inverts the patch voltage at
  each extremum of the displacement, V → −γ·V, with γ = exp(−π/(2·Q_I)) for an inversion quality
  factor Q_I (Guyomar et al., IEEE TUFFC 52, 2005);
* ``ltc3588`` — an LTC3588-1-like chain: the bridge into an input capacitor C_in; an under-voltage
  lockout with hysteresis enables a buck converter (efficiency η) that moves the charge above the falling
  threshold into a supercapacitor (0.47 F, the paper's §6.5) with leakage; quiescent currents drain C_in;
  the buck sleeps once the supercapacitor reaches its regulation voltage.

Analytic optima under weak coupling (the displacement amplitude u₀ does not depend on the circuit; Guyomar
et al. 2005, Shu & Lien, Smart Mater. Struct. 15, 2006). With I₀ = ω·Θ·u₀ the short-circuit current
amplitude and C_p the patch capacitance, a resistor takes at most

    P_ac = I₀² / (4·ω·C_p)                                   at R = 1/(ω·C_p),

and a bridge into V_dc, the patch swinging between ±(V_dc + V_b) and inverted to ∓γ(V_dc + V_b) at each
extremum (γ = −1: no inversion, the standard interface), delivers per half period the charge
2·I₀/ω − (1 − γ)·C_p·(V_dc + V_b), so

    P_dc(V_dc) = (ω/π)·V_dc·[2·I₀/ω − (1 − γ)·C_p·(V_dc + V_b)],

maximal at V_dc* = [2·I₀/ω − (1 − γ)·C_p·V_b] / (2·(1 − γ)·C_p). Without diode drop the standard optimum is
I₀²/(2π·ω·C_p) = (2/π)·P_ac, and SSHI multiplies it by 2/(1 − γ).
"""

from __future__ import annotations

import math


def ac_optimum(current_a: float, omega_rad_s: float, cp_f: float) -> dict:
    """Resistive optimum of a current source I₀ (amplitude, A) beside C_p at ω: R* = 1/(ωC_p), P [W]."""
    return {"load_ohm": 1.0 / (omega_rad_s * cp_f), "power_w": current_a**2 / (4.0 * omega_rad_s * cp_f)}


def rectified_power_w(v_dc: float, current_a: float, omega_rad_s: float, cp_f: float, bridge_drop_v: float = 0.0,
                      gamma: float = -1.0) -> float:
    """DC power [W] into a storage at ``v_dc`` through a bridge (γ = −1) or parallel SSHI (γ > −1); zero
    where the patch cannot reach the conduction voltage."""
    charge = 2.0 * current_a / omega_rad_s - (1.0 - gamma) * cp_f * (v_dc + bridge_drop_v)
    return max(0.0, omega_rad_s / math.pi * v_dc * charge)


def rectified_optimum(current_a: float, omega_rad_s: float, cp_f: float, bridge_drop_v: float = 0.0,
                      gamma: float = -1.0) -> dict:
    """The storage voltage maximising :func:`rectified_power_w` and that power."""
    v = (2.0 * current_a / omega_rad_s - (1.0 - gamma) * cp_f * bridge_drop_v) / (2.0 * (1.0 - gamma) * cp_f)
    v = max(v, 0.0)
    return {"storage_v": v, "power_w": rectified_power_w(v, current_a, omega_rad_s, cp_f, bridge_drop_v, gamma)}
