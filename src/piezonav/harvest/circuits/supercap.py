"""The deployment chain's supercapacitor, averaged over the LTC3588's bursts: its charge at the rate a flight
controller reports it (20 Hz), from the harvested power.

The time-domain solver (:mod:`piezonav.harvest.circuits.timedomain`) resolves the bridge, the input capacitor's
UVLO hysteresis and every buck burst at microseconds; a vehicle's telemetry needs only the stored energy along a
flight. Averaged over many bursts, the buck delivers ``buck_efficiency`` of the power it takes in, less its
quiescent draw, and the supercapacitor loses its leakage:

    dE/dt = η·max(P_in − I_q·V_in, 0) − V²/R_leak,   E = ½·C·V²,   V ≤ V_out (the LTC3588's regulation)

with I_q the quiescent current in regulation, V_in the middle of the UVLO window (where the input capacitor
sits while the buck runs) and R_leak = V_out / I_leak (:class:`~piezonav.harvest.inputs.circuit_spec.CircuitSpec`
gives every constant and its source). Assumption: the input power ``P_in`` is what the patches deliver into the
bridge; the averaged model ignores the time to charge the input capacitor to the UVLO rising threshold (≈ 0.1 s
at 1 mW into 10 µF), short against a flight.
"""

from __future__ import annotations

import math

from piezonav.harvest.inputs.circuit_spec import CircuitSpec


def supercap_power_w(v: float, p_in_w: float, spec: CircuitSpec) -> float:
    """Net power into the supercapacitor [W] at voltage ``v`` [V] with ``p_in_w`` [W] harvested."""
    v_in = 0.5 * (spec.uvlo_rising_v + spec.uvlo_falling_v)
    delivered = spec.buck_efficiency * max(p_in_w - spec.quiescent_active_a * v_in, 0.0)
    r_leak = spec.output_v / spec.supercap_leakage_a
    return delivered - v * v / r_leak


def supercap_step(v: float, p_in_w: float, dt_s: float, spec: CircuitSpec) -> float:
    """The supercapacitor's voltage [V] after ``dt_s`` [s] at ``p_in_w`` [W] harvested, from ``v`` [V]: its energy
    advanced by the net power (explicit; the leakage time constant R_leak·C is ≈ 9 days, the step 50 ms), held
    within [0, V_out]."""
    if not (math.isfinite(v) and math.isfinite(p_in_w) and dt_s > 0):
        raise ValueError(f"supercap_step: v = {v}, p_in_w = {p_in_w}, dt_s = {dt_s}; need finite values, dt_s > 0")
    energy = 0.5 * spec.supercap_f * v * v + supercap_power_w(v, p_in_w, spec) * dt_s
    return min(math.sqrt(2.0 * max(energy, 0.0) / spec.supercap_f), spec.output_v)


def supercap_charge_pct(v: float, spec: CircuitSpec) -> float:
    """Stored energy as a share of the full charge at V_out [%]."""
    return 100.0 * (v / spec.output_v) ** 2
