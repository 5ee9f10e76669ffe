"""Time-domain simulation of the harvester and its conditioning circuit along an RPM history.

The structure enters as a :class:`~piezonav.harvest.coupled.system.ReducedModel` (its lowest elastic
modes coupled to the patch voltages, the rest as a static correction).

**Stepping.** The linear part (modes + patch capacitances, and the resistor of the ``ac`` circuit) is
advanced exactly over each step dt by its matrix exponential, the forcing held at its mid-step value and
divided by sinc(h·ω·dt/2), the gain of that hold at the tone's own frequency, so a steady tone is
reproduced to O(dt²)·(aliasing) however few samples per period. The rectifying circuits act after each
linear step on the charge that has crossed their threshold (ideal diodes with a fixed forward drop):

* ``dc`` / ``sshi``: patch voltages beyond ±(V_dc + V_b) are clamped there and the charge goes to the
  storage; ``sshi`` inverts V → −γV when the patch's open-circuit current changes sign (a displacement
  extremum) and books ½C_p V²(1 − γ²) as the inductor's loss;
* ``ltc3588``: the charge is shared between C_p and the input capacitor C_in through the bridge; UVLO
  (rising / falling thresholds) gates a buck converter that moves the energy above the falling threshold
  into the supercapacitor at efficiency η until it reaches its output voltage; quiescent currents drain
  C_in and the supercapacitor leaks through output_v / leakage_a.

Clamping after the linear step lets a patch overshoot its conduction voltage within one step; the energy
of that overshoot (booked as ``clamp``) is a numerical loss of order dt — it halves when the step does
(tested) — and the charge delivered is exact whatever the step.

Every run books its energies (input, modal damping, extracted from the patches, diode, clamp, inversion,
buck, quiescent and leakage losses, stored) and reports the balance residual. Runs are compiled with JAX
in float64 (``jax.enable_x64``) and vectorised over patches; an outer scan walks the RPM history's
segments, computing the forcing of all a segment's fine steps at once, an inner scan the fine steps (the
linear step and the circuit; 1.4–1.8× faster than forcing each step inside the loop,
``benchmarks/harvest/README.md``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg

from piezonav.harvest.coupled.system import ReducedModel
from piezonav.harvest.inputs.circuit_spec import CircuitSpec
from piezonav.harvest.structure.frame import cluster_bounds
from piezonav.validation import require_int_range, require_positive

#: Default resolution: samples per period of the highest excitation tone (the issue's minimum is 20).
SAMPLES_PER_PERIOD = 20
#: Modes above this fraction of the step rate are left to the static correction: a mode near a multiple of
#: the step rate would be driven by the aliases of the held forcing (at 20 samples per period of a 173 Hz
#: tone the arm's fifth mode, 3.3 kHz, sits on the 19th alias and took 1.5 % off the power).
KEEP_BELOW_STEP_RATE = 0.25
#: ... and modes above this multiple of the highest tone too: they cost a state each, and there even the
#: harmonics a rectifier's clamping adds (3rd, 5th) are below resonance (with 3×, a bridge's power at
#: 5,200 RPM moved by 2 %: the 5th harmonic, 867 Hz, nears the arm's third mode, 1.0 kHz).
KEEP_ABOVE_TONE = 6.0
#: At most this many modes are integrated, and the rest of a repeated frequency it cuts (a state pair each; the
#: step's cost grows with their square). The flying f450-frame at 7,800–9,000 RPM (tones to 600 Hz): 12 modes
#: −12 %, 24 modes +0.5 %, 36 modes +0.3 % against the frequency domain; a 10-minute mission with 24 modes runs
#: in ≈ 20 s.
MAX_MODES = 24


@dataclass(frozen=True)
class TimeResult:
    """What a run recorded at the end of each RPM-history segment, and its energy account [J].

    ``t_s`` (n,); ``voltage_v`` (n, n_patches) patch voltages; ``storage_v`` (n, n_patches): C_in (ltc3588)
    or the DC storage; ``supercap_v`` (n,); ``displacement_m`` (n,) of ``observe``; ``delivered_j`` (n,)
    cumulative energy delivered (into the resistor, the DC storage, or the supercapacitor); ``energy_j``
    dict of totals: input, damping, extracted (out of the patches), load (ac resistor), delivered, diode,
    clamp (numerical, see the module docstring), inversion, buck, quiescent, leakage, shunt, and the stored
    ones.
    """

    t_s: np.ndarray
    voltage_v: np.ndarray
    storage_v: np.ndarray
    supercap_v: np.ndarray
    displacement_m: np.ndarray
    delivered_j: np.ndarray
    energy_j: dict

    def mean_power_w(self, last_s: float) -> float:
        """Mean delivered power [W] over the run's last ``last_s`` seconds (steady state, once transients
        have died out)."""
        k = int(round(last_s / (self.t_s[1] - self.t_s[0]))) if len(self.t_s) > 1 else 0
        if not 1 <= k < len(self.t_s):
            raise ValueError(f"last_s must span 1 … {len(self.t_s) - 1} records, got {last_s}")
        return float((self.delivered_j[-1] - self.delivered_j[-1 - k]) / (self.t_s[-1] - self.t_s[-1 - k]))

    @property
    def balance_error(self) -> float:
        """|input − damping − extracted − Δ(stored in modes and patches)| / input."""
        e = self.energy_j
        residual = e["input"] - e["damping"] - e["extracted"] - e["stored_structure"]
        return abs(residual) / max(abs(e["input"]), np.finfo(float).tiny)


def _discretise(red: ReducedModel, dt: float, load_ohm: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Exact step of x = (q, q̇, V) under inputs (u, g) held over dt: x' = A_d x + B_d (u, g)."""
    m, p = red.n_modes, red.n_patches
    n = 2 * m + p
    c_eff = red.cp_f + red.residual_cap_f
    a = np.zeros((n, n))
    a[:m, m:2 * m] = np.eye(m)
    a[m:2 * m, :m] = -np.diag(red.omega_rad_s**2)
    a[m:2 * m, m:2 * m] = -np.diag(2 * red.zeta * red.omega_rad_s)
    a[m:2 * m, 2 * m:] = red.theta
    a[2 * m:, m:2 * m] = -red.theta.T / c_eff[:, None]
    if load_ohm is not None:
        a[2 * m:, 2 * m:] = -np.diag(1.0 / (load_ohm * c_eff))
    aug = np.zeros((n + m + p, n + m + p))
    aug[:n, :n] = a
    aug[m:2 * m, n:n + m] = np.eye(m)
    aug[2 * m:n, n + m:] = -np.diag(1.0 / c_eff)
    e = scipy.linalg.expm(aug * dt)
    return e[:n, :n], e[:n, n:]


def _circuit_params(circuit: CircuitSpec) -> dict:
    return {"load_ohm": circuit.load_ohm, "drop": circuit.bridge_drop_v, "v_dc": circuit.storage_v,
            "gamma": circuit.inversion_factor if circuit.kind == "sshi" else -1.0, "c_in": circuit.input_capacitance_f,
            "v_rise": circuit.uvlo_rising_v, "v_fall": circuit.uvlo_falling_v, "eta": circuit.buck_efficiency,
            "iq_uvlo": circuit.quiescent_uvlo_a, "iq_active": circuit.quiescent_active_a, "v_out": circuit.output_v,
            "c_out": circuit.supercap_f, "r_leak": circuit.output_v / max(circuit.supercap_leakage_a, 1e-30)}


_ENERGY_KEYS = ("input", "damping", "extracted", "load", "delivered", "diode", "clamp", "inversion", "buck",
                "quiescent", "leakage", "shunt")
#: The LTC3588-1's input protective shunt clamps VIN here [V] (datasheet: "input protective shunt set at 20 V").
SHUNT_V = 20.0


def _booked(e, **terms):
    """The energy account ``e`` with each named term [J] of :data:`_ENERGY_KEYS` added, as one vector sum (one
    operation in the compiled step, not one per term)."""
    zero = jnp.zeros((), e.dtype)
    return e + jnp.stack([jnp.asarray(terms.get(k, zero), e.dtype) for k in _ENERGY_KEYS])


def _resistor(e, v0, v, cp, dt):
    """The resistive load: its Joule heat over the step (trapezoid rule) is taken from the patches, delivered
    and dissipated."""
    heat = 0.5 * dt * jnp.sum(v0**2 + v**2) / cp["load_ohm"]
    return _booked(e, extracted=heat, load=heat, delivered=heat)


def _bridge_to_rail(e, v, cp, cpf):
    """The full-wave bridge onto the DC rail V_dc: a patch voltage above V_dc + V_D is clamped there, the
    charge above it delivered to the rail (and its diode loss booked). Returns (energies, voltages)."""
    vt = cp["v_dc"] + cp["drop"]
    over = jnp.maximum(jnp.abs(v) - vt, 0.0)
    q = jnp.sum(cpf * over)
    v_new = v - jnp.sign(v) * over
    out_of_patch = jnp.sum(0.5 * cpf * (v**2 - v_new**2))
    return _booked(e, extracted=out_of_patch, delivered=q * cp["v_dc"], diode=q * cp["drop"],
                   clamp=out_of_patch - q * vt), v_new


def _sshi_switch(e, v, peak, strain, rate, cp, cpf):
    """SSHI: invert each patch voltage (v → −γ·v) at the extremum of its strain (its open-circuit charge),
    where the rate flips sign, once the strain has moved 1 % of the last swing away from the previous
    switching point (no chatter on higher-mode ripple). Returns (energies, voltages, switch state)."""
    dprev, last, swing, armed = peak
    armed = armed | (jnp.abs(strain - last) > 0.01 * swing)
    passed = armed & (rate * dprev < 0.0)
    v_inv = jnp.where(passed, -cp["gamma"] * v, v)
    swing = jnp.where(passed, jnp.abs(strain - last), swing)
    last = jnp.where(passed, strain, last)
    lost = jnp.sum(0.5 * cpf * (v**2 - v_inv**2))
    return _booked(e, extracted=lost, inversion=lost), v_inv, (rate, last, swing, armed & ~passed)


def _ltc3588(e, v, vc, on, vo, cp, cpf, dt):
    """The LTC3588 chain over one step: bridge into C_in, the buck's UVLO hysteresis (on above V_rise, off
    below V_fall), the energy it moves to the output capacitor at efficiency η, quiescent current, the
    input shunt and the output's leakage. Returns (energies, patch voltages, V_in, on, V_out)."""
    c_in = cp["c_in"]
    over = jnp.maximum(jnp.abs(v) - cp["drop"] - vc, 0.0)
    q = over / (1.0 / cpf + 1.0 / c_in)
    v_new = v - jnp.sign(v) * q / cpf
    vc_new = vc + q / c_in
    out_of_patch = jnp.sum(0.5 * cpf * (v**2 - v_new**2))
    diode = jnp.sum(q) * cp["drop"]
    clamp = out_of_patch - diode - jnp.sum(0.5 * c_in * (vc_new**2 - vc**2))
    v, vc = v_new, vc_new
    on = jnp.where(vc > cp["v_rise"], True, jnp.where(vc < cp["v_fall"], False, on))
    avail = jnp.where(on, 0.5 * c_in * jnp.maximum(vc**2 - cp["v_fall"] ** 2, 0.0), 0.0)
    need = 0.5 * cp["c_out"] * jnp.maximum(cp["v_out"] ** 2 - vo**2, 0.0) / cp["eta"]
    share = jnp.where(jnp.sum(avail) > need, need / jnp.maximum(jnp.sum(avail), 1e-300), 1.0)
    taken = avail * share
    vc = jnp.sqrt(jnp.maximum(vc**2 - 2.0 * taken / c_in, 0.0))
    on = jnp.where((taken > 0) & (share >= 1.0), False, on)          # drained to V_fall: lock out
    moved = jnp.sum(taken)
    vo = jnp.sqrt(vo**2 + 2.0 * cp["eta"] * moved / cp["c_out"])
    iq = jnp.where(on, cp["iq_active"], cp["iq_uvlo"])
    vc_q = jnp.maximum(vc - iq * dt / c_in, 0.0)
    vc_s = jnp.minimum(vc_q, SHUNT_V)
    vo_l = vo * jnp.exp(-dt / (cp["r_leak"] * cp["c_out"]))
    e = _booked(e, extracted=out_of_patch, diode=diode, clamp=clamp, delivered=cp["eta"] * moved,
                buck=(1.0 - cp["eta"]) * moved, quiescent=jnp.sum(0.5 * c_in * (vc**2 - vc_q**2)),
                shunt=jnp.sum(0.5 * c_in * (vc_q**2 - vc_s**2)), leakage=0.5 * cp["c_out"] * (vo**2 - vo_l**2))
    return e, v, vc_s, on, vo_l


@functools.cache
def _make_runner(kind: str, m: int, p: int, substeps: int):
    """A jitted run(model arrays, circuit params, rpm history) for one circuit kind and shape.

    Each RPM-history segment computes the forcing of all its fine steps at once (the tones' phases, the modal
    forces and their step inputs as one matrix product); the fine steps then run in sequence, each one linear
    step and the circuit, and the structure's energies (input, damping) are summed over the segment's steps
    afterwards."""

    def run(arr, cp, rpm_hist, dt):
        omega, zeta, theta, cpf = arr["omega"], arr["zeta"], arr["theta"], arr["cp"]
        sf, sr, smotor, smult, ad, bd = arr["sf"], arr["sr"], arr["smotor"], arr["smult"], arr["ad"], arr["bd"]
        mid = (jnp.arange(substeps) + 0.5) / substeps

        def forcing(phase, rpm):
            """Modal forces u (S, m), the static-correction currents g (S, p) and charges (S, p) at the mid-points
            of a segment's S fine steps, from the shafts' phases and speeds there (S, n_motors)."""
            w = 2 * jnp.pi * rpm[:, smotor] / 60.0
            x = 0.5 * smult * w * dt
            hold = jnp.where(x > 1e-12, x / jnp.sin(jnp.maximum(x, 1e-12)), 1.0)
            tones = jnp.exp(1j * smult * phase[:, smotor]) * rpm[:, smotor] ** 2 * hold
            return jnp.real(tones @ sf.T), jnp.real((1j * smult * w * tones) @ sr.T), jnp.real(tones @ sr.T)

        def fine(carry, inputs):
            x, vc, on, vo, peak, e = carry
            w, g, static = inputs
            v0 = x[2 * m:]
            x = ad @ x + w
            lin = x
            v = x[2 * m:]
            if kind == "ac":
                e = _resistor(e, v0, v, cp, dt)
            elif kind in ("dc", "sshi"):
                e, v = _bridge_to_rail(e, v, cp, cpf)
                if kind == "sshi":
                    e, v, peak = _sshi_switch(e, v, peak, theta.T @ x[:m] + static, theta.T @ x[m:2 * m] + g, cp, cpf)
            else:
                e, v, vc, on, vo = _ltc3588(e, v, vc, on, vo, cp, cpf, dt)
            x = x.at[2 * m:].set(v)
            return (x, vc, on, vo, peak, e), (lin[m:2 * m], lin[2 * m:], v)

        def segment(carry, rr):
            r0, r1 = rr
            x, phase, vc, on, vo, peak, e = carry
            rpm_mid = r0 + (r1 - r0) * mid[:, None]
            turned = phase + 2 * jnp.pi / 60.0 * dt * (jnp.cumsum(rpm_mid, axis=0) - rpm_mid)
            u, g, static = forcing(turned + jnp.pi * rpm_mid / 60.0 * dt, rpm_mid)
            inputs = jnp.concatenate([u, g], axis=1) @ bd.T
            qd_start, v_start = x[m:2 * m], x[2 * m:]
            (x, vc, on, vo, peak, e), (qd1, v_lin, v_out) = jax.lax.scan(fine, (x, vc, on, vo, peak, e),
                                                                        (inputs, g, static))
            qd0 = jnp.concatenate([qd_start[None], qd1[:-1]])
            v0 = jnp.concatenate([v_start[None], v_out[:-1]])
            e = _booked(e, input=0.5 * dt * (jnp.sum(u * (qd0 + qd1)) - jnp.sum(g * (v0 + v_lin))),
                        damping=dt * jnp.sum(zeta * omega * (qd0**2 + qd1**2)))
            phase = phase + 2 * jnp.pi / 60.0 * dt * jnp.sum(rpm_mid, axis=0)
            return (x, phase, vc, on, vo, peak, e), (x[2 * m:], vc, vo, arr["observe"] @ x[:m], e[4])

        x0 = jnp.zeros(2 * m + p)
        vc0 = jnp.full(p, cp["v_dc"]) if kind in ("dc", "sshi") else jnp.zeros(p)
        peak0 = (jnp.zeros(p), jnp.zeros(p), jnp.zeros(p), jnp.ones(p, bool))    # last rate, strain, swing, armed
        carry0 = (x0, jnp.zeros(rpm_hist.shape[1]), vc0, jnp.zeros(p, bool), jnp.asarray(0.0), peak0,
                  jnp.zeros(len(_ENERGY_KEYS)))
        carry, rec = jax.lax.scan(segment, carry0, (rpm_hist[:-1], rpm_hist[1:]))
        return carry, rec

    return jax.jit(run)


def simulate(red: ReducedModel, circuit: CircuitSpec, rpm: np.ndarray, interval_s: float,
             samples_per_period: int = SAMPLES_PER_PERIOD, phases_rad=None, max_modes: int = MAX_MODES) -> TimeResult:
    """Run ``red`` with ``circuit`` along ``rpm`` (n_points, n_motors) [RPM] sampled every ``interval_s``
    (linear in between), at ≥ ``samples_per_period`` steps per period of the highest tone. The modes below
    a quarter of the step rate and below 6 × the highest tone (the lowest ``max_modes`` of them, and the rest of
    a repeated frequency that count ends in) are integrated; the rest enter the static correction.

    ``phases_rad`` (n_motors,) starts each shaft at that angle (default 0). Records at each sample after
    the first (``t_s`` = interval, 2·interval, …).
    """
    rpm = np.asarray(rpm, float)
    if rpm.ndim == 1:
        rpm = rpm[:, None]
    if rpm.ndim != 2 or rpm.shape[1] != red.n_motors or rpm.shape[0] < 2:
        raise ValueError(f"rpm must be (n_points ≥ 2, {red.n_motors} motors), got shape {rpm.shape}")
    if not np.all(np.isfinite(rpm)) or rpm.min() < 0:
        raise ValueError("rpm must be finite and ≥ 0")
    require_positive("interval_s", interval_s)
    require_int_range("samples_per_period", samples_per_period, 4, 10_000)
    f_max = red.highest_tone_hz(float(rpm.max()))
    substeps = max(1, math.ceil(samples_per_period * f_max * interval_s))
    dt = interval_s / substeps
    f_modes = red.omega_rad_s / (2 * math.pi)
    limit = min(KEEP_BELOW_STEP_RATE / dt, KEEP_ABOVE_TONE * f_max)
    order = np.argsort(f_modes)
    count = max(1, min(max_modes, int(np.sum(f_modes < limit))))
    # a repeated frequency is kept whole: which of its modes a cut keeps would depend on the eigenvector basis
    count = next(stop for _, stop in cluster_bounds(f_modes[order]) if stop >= count)
    keep = np.zeros(red.n_modes, bool)
    keep[order[:count]] = True
    red = red.truncated(keep)
    ad, bd = _discretise(red, dt, circuit.load_ohm if circuit.kind == "ac" else None)
    phase0 = np.zeros(red.n_motors) if phases_rad is None else np.asarray(phases_rad, float)
    with jax.enable_x64(True):
        runner = _make_runner(circuit.kind, red.n_modes, red.n_patches, substeps)
        turn = np.exp(1j * red.source_multiple * phase0[red.source_motor])
        arr = {"omega": red.omega_rad_s, "zeta": red.zeta, "theta": red.theta, "cp": red.cp_f + red.residual_cap_f,
               "sf": red.source_force * turn, "sr": red.residual_charge * turn,
               "smotor": red.source_motor, "smult": red.source_multiple, "ad": ad, "bd": bd, "observe": red.observe}
        arr = jax.tree_util.tree_map(jnp.asarray, arr)
        cp = jax.tree_util.tree_map(jnp.asarray, _circuit_params(circuit))
        carry, rec = runner(arr, cp, jnp.asarray(rpm), dt)
        carry, rec = jax.device_get((carry, rec))
    x, _, vc, _, vo, _, e = carry
    m = red.n_modes
    energy = dict(zip(_ENERGY_KEYS, map(float, e), strict=True))
    energy["stored_structure"] = float(0.5 * np.sum(x[m:2 * m] ** 2 + (red.omega_rad_s * x[:m]) ** 2)
                                       + 0.5 * np.sum((red.cp_f + red.residual_cap_f) * x[2 * m:] ** 2))
    energy["stored_circuit"] = float(0.5 * circuit.input_capacitance_f * np.sum(vc**2) + 0.5 * circuit.supercap_f * vo**2) \
        if circuit.kind == "ltc3588" else 0.0
    t = interval_s * np.arange(1, rpm.shape[0])
    return TimeResult(t, rec[0], rec[1], rec[2], rec[3], rec[4], energy)
