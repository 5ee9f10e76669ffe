"""The conditioning circuit's parameters (:class:`CircuitSpec`): which circuit, and every component value with
its source. What each kind is and does: :mod:`piezonav.harvest.circuits.optima` (its textbook optima) and
:mod:`piezonav.harvest.circuits.timedomain` (its time-domain model)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from piezonav.validation import require_choice, require_positive, require_range

CIRCUIT_KINDS = ("ac", "dc", "sshi", "ltc3588")


@dataclass(frozen=True)
class CircuitSpec:
    """Parameters of every circuit kind (SI units); ``kind`` picks the one simulated.

    Sources and assumptions:

    * ``bridge_drop_v`` 0.4 V over the two conducting diodes: assumption, the order of the LTC3588-1's
      "low-loss" integrated bridge at µA currents (Schottky bridges: 0.2–0.3 V per diode).
    * ``storage_v``: the DC storage voltage; 3.3 V, the LTC3588-1's output setting the deployment uses.
    * ``inversion_q`` 3: assumption, a typical inversion quality factor of SSHI inductors (Guyomar et al.
      2005 measure Q_I ≈ 2–4), γ = exp(−π/2Q) = 0.59.
    * ``uvlo_rising_v`` 5.05 V, ``uvlo_falling_v`` 4.04 V: LTC3588-1 datasheet (Linear Technology),
      UVLO thresholds for the 3.3 V output setting (typical values; the falling one ≈ 1 V below the
      rising one, "a wide hysteresis window").
    * ``input_capacitance_f`` 10 µF: assumption, the datasheet's typical-application VIN capacitor order.
    * ``buck_efficiency`` 0.85: assumption, read off the LTC3588-1 datasheet's efficiency curves
      (≈ 80–90 % for 10 µA–10 mA loads).
    * ``quiescent_uvlo_a`` 450 nA and ``quiescent_active_a`` 950 nA: LTC3588-1 datasheet, input
      quiescent current in UVLO and in regulation with no load.
    * ``output_v`` 3.3 V: the regulation voltage of the supercapacitor (the LTC3588-1's D1/D0 setting).
    * ``supercap_f`` 0.47 F: the paper's §6.5 / Table 14.
    * ``supercap_leakage_a`` 2 µA at ``output_v``: assumption, the order of a 0.47 F 5.5 V coin
      supercapacitor's specified leakage after 30 min; modelled as a resistor output_v / leakage.
    """

    kind: str = "ac"
    load_ohm: float = 100e3
    bridge_drop_v: float = 0.4
    storage_v: float = 3.3
    inversion_q: float = 3.0
    uvlo_rising_v: float = 5.05
    uvlo_falling_v: float = 4.04
    input_capacitance_f: float = 10e-6
    buck_efficiency: float = 0.85
    quiescent_uvlo_a: float = 450e-9
    quiescent_active_a: float = 950e-9
    output_v: float = 3.3
    supercap_f: float = 0.47
    supercap_leakage_a: float = 2e-6

    def __post_init__(self) -> None:
        require_choice("circuit.kind", self.kind, CIRCUIT_KINDS)
        require_positive("circuit.load_ohm", self.load_ohm)
        require_range("circuit.bridge_drop_v", self.bridge_drop_v, 0.0, 5.0)
        require_positive("circuit.storage_v", self.storage_v)
        require_range("circuit.inversion_q", self.inversion_q, 0.0, 1e3, closed=False)
        require_positive("circuit.uvlo_falling_v", self.uvlo_falling_v)
        if not self.uvlo_rising_v > self.uvlo_falling_v:
            raise ValueError(f"circuit.uvlo_rising_v ({self.uvlo_rising_v}) must be > circuit.uvlo_falling_v "
                             f"({self.uvlo_falling_v})")
        require_positive("circuit.input_capacitance_f", self.input_capacitance_f)
        require_range("circuit.buck_efficiency", self.buck_efficiency, 0.0, 1.0, closed=False)
        require_range("circuit.quiescent_uvlo_a", self.quiescent_uvlo_a, 0.0, 1.0)
        require_range("circuit.quiescent_active_a", self.quiescent_active_a, 0.0, 1.0)
        require_positive("circuit.output_v", self.output_v)
        require_positive("circuit.supercap_f", self.supercap_f)
        require_range("circuit.supercap_leakage_a", self.supercap_leakage_a, 0.0, 1.0)

    @property
    def inversion_factor(self) -> float:
        """γ = exp(−π/(2·Q_I)) of the SSHI inversion (the kept fraction of the voltage)."""
        return math.exp(-math.pi / (2.0 * self.inversion_q))
