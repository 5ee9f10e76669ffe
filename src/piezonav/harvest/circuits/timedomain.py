"""Time-domain simulation of the harvester and its conditioning circuit along an RPM history.

**Reduced model.** The structure is its lowest elastic modes (mass-normalised, short-circuit), each with
the modal damping ratio the Rayleigh fit implies, coupled to every patch's voltage:

    q̈_r + 2ζ_r ω_r q̇_r + ω_r² q_r − Σ_p Θ_rp V_p = u_r(t),     C_p V̇_p + Σ_r Θ_rp q̇_r = −i_p(t),

the modal form of the frequency-domain model in :mod:`piezonav.harvest.coupled.solvers` (same signs; i_p the current
the circuit draws). The modes left out respond quasi-statically (their frequencies are far above the
forcing): q_r = (u_r + Θ_r·V)/ω_r², which adds Σ Θ_r²/ω_r² to each patch's capacitance and a current
g_p = Σ Θ_rp·u̇_r/ω_r² to its equation (the static correction, or mode-acceleration method); without it a
tip-loaded arm's root patch misses ≈ 1 % of its power even with half the modes kept.

Every rotor load grows with RPM², so source k of motor j is a complex modal vector b_k per RPM² at a
multiple h_k of the shaft rotation: u(t) = Σ_k Re(b_k·e^{i h_k φ_j(t)})·RPM_j(t)², with the shaft angle
φ_j = ∫ 2π·RPM_j/60 dt. Changing speed changes frequency and amplitude together, as in flight.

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
segments, an inner loop the fine steps of each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg

from piezonav.harvest.coupled.frame_response import patch_coupling, rotor_tones
from piezonav.harvest.coupled.model import HarvesterModel
from piezonav.harvest.coupled.solvers import tip_load_vectors
from piezonav.harvest.inputs.circuit_spec import CircuitSpec
from piezonav.harvest.inputs.excitation import harmonics
from piezonav.harvest.inputs.frame_spec import FramePatch
from piezonav.harvest.inputs.rotors import F450_SPINS, Rotor, RotorForcing
from piezonav.harvest.structure.frame import RIGID_BODY_HZ, Frame
from piezonav.util import require_int_range, require_positive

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
#: At most this many modes are integrated (a state pair each; the step's cost grows with their square). The
#: flying f450-frame at 7,800–9,000 RPM (tones to 600 Hz): 12 modes −12 %, 24 modes +0.5 %, 36 modes
#: +0.3 % against the frequency domain; a 10-minute mission with 24 modes runs in ≈ 20 s.
MAX_MODES = 24


@dataclass(frozen=True)
class ReducedModel:
    """Modal model for time stepping (see the module docstring).

    ``omega_rad_s``, ``zeta`` (n_modes,); ``theta`` (n_modes, n_patches) [N/V per unit modal coordinate];
    ``cp_f`` (n_patches,) the patches' own capacitance, ``residual_cap_f`` (n_patches,) what the left-out
    modes add; ``sources``: ``source_force`` (n_modes, n_sources) complex [N per RPM²], ``residual_charge``
    (n_patches, n_sources) complex [C per RPM²] (Σ over left-out modes of Θ_rp·b_kr/ω_r²),
    ``source_motor`` and ``source_multiple`` (n_sources,) — the motor and the multiple of its shaft
    frequency; ``n_motors``; ``observe`` (n_modes,): the modal vector of the displacement to record [m].
    """

    omega_rad_s: np.ndarray
    zeta: np.ndarray
    theta: np.ndarray
    cp_f: np.ndarray
    residual_cap_f: np.ndarray
    source_force: np.ndarray
    residual_charge: np.ndarray
    source_motor: np.ndarray
    source_multiple: np.ndarray
    n_motors: int
    observe: np.ndarray

    def truncated(self, keep: np.ndarray) -> ReducedModel:
        """Keep the modes where ``keep`` (bool, (n_modes,)) is true; the others respond quasi-statically
        (the static correction)."""
        keep = np.asarray(keep, bool)
        if keep.shape != self.omega_rad_s.shape or not keep.any():
            raise ValueError(f"keep must select at least one of the {self.n_modes} modes")
        rest = ~keep
        w2 = self.omega_rad_s[rest, None] ** 2
        return replace(self, omega_rad_s=self.omega_rad_s[keep], zeta=self.zeta[keep], theta=self.theta[keep],
                       source_force=self.source_force[keep], observe=self.observe[keep],
                       residual_cap_f=self.residual_cap_f + np.sum(self.theta[rest] ** 2 / w2, axis=0),
                       residual_charge=self.residual_charge + (self.theta[rest] / w2).T @ self.source_force[rest])

    def replicated(self, n: int) -> ReducedModel:
        """``n`` independent copies (block-diagonal), copy i driven by motor i: one-arm models on a
        clamped hub, e.g. four arms, each patch on its own circuit, all into one supercapacitor."""
        require_int_range("n", n, 1, 64)
        if self.n_motors != 1:
            raise ValueError("replicated needs a one-motor model")
        blocks = lambda a: scipy.linalg.block_diag(*([a] * n))  # noqa: E731
        k = self.source_force.shape[1]
        return replace(self, omega_rad_s=np.tile(self.omega_rad_s, n), zeta=np.tile(self.zeta, n),
                       theta=blocks(self.theta), cp_f=np.tile(self.cp_f, n), residual_cap_f=np.tile(self.residual_cap_f, n),
                       source_force=blocks(self.source_force), residual_charge=blocks(self.residual_charge),
                       source_motor=np.repeat(np.arange(n), k), source_multiple=np.tile(self.source_multiple, n),
                       n_motors=n, observe=np.r_[self.observe, np.zeros((n - 1) * self.n_modes)])

    @property
    def n_modes(self) -> int:
        return len(self.omega_rad_s)

    @property
    def n_patches(self) -> int:
        return len(self.cp_f)

    def highest_tone_hz(self, rpm: float) -> float:
        """Frequency of the highest source at ``rpm`` [Hz]."""
        return float(np.max(self.source_multiple)) * rpm / 60.0


def modal_model(omega_rad_s: np.ndarray, zeta: np.ndarray, modes: np.ndarray, theta: np.ndarray, cp_f,
                loads: np.ndarray, source_motor, source_multiple, n_motors: int, observe: np.ndarray) -> ReducedModel:
    """Every mode of a complete elastic set kept (no static correction yet; see :meth:`ReducedModel.truncated`).

    ``modes`` mass-normalised (n_dof, N) with ``omega_rad_s`` and ``zeta`` (N,); ``theta`` (n_dof, n_patches)
    [N/V]; ``loads`` (n_dof, n_sources) complex [N per RPM²]; ``observe`` (n_dof,): the DOF combination to
    record."""
    p = np.shape(theta)[1]
    return ReducedModel(np.asarray(omega_rad_s, float), np.asarray(zeta, float), modes.T @ theta, np.asarray(cp_f, float),
                        np.zeros(p), (modes.T @ loads).astype(complex), np.zeros((p, loads.shape[1]), complex),
                        np.asarray(source_motor, int), np.asarray(source_multiple, float), n_motors, modes.T @ observe)


def reduce_arm(model: HarvesterModel) -> ReducedModel:
    """The one-arm model's modes, its patch, and its excitation (tip forces and moments)."""
    if not model.has_patch:
        raise ValueError("the time-domain model needs a patch (spec.patch is None)")
    exc = model.spec.excitation
    freqs, forces, moments = harmonics(exc, [1.0])
    f2, forces2, moments2 = harmonics(exc, [2.0])
    if not (np.allclose(forces2, 4 * forces) and np.allclose(moments2, 4 * moments) and np.allclose(f2, 2 * freqs)):
        raise ValueError("the time-domain model needs loads ∝ RPM² at fixed multiples of the shaft frequency")
    omega = model.omegas_rad_s
    observe = np.zeros(model.mesh.n_free_dofs)
    observe[model.tip_dof] = 1.0
    return modal_model(omega, model.alpha / (2 * omega) + model.beta * omega / 2, model.modes, model.theta[:, None],
                       [model.capacitance_f], tip_load_vectors(model, forces[0], moments[0]).T,
                       np.zeros(len(freqs[0]), int), freqs[0] * 60.0, 1, observe)


def reduce_frame(frame: Frame, patches: tuple[FramePatch, ...], forcing: RotorForcing,
                 damping: tuple[float, float]) -> ReducedModel:
    """The frame's elastic modes (rigid-body ones carry no strain and are dropped), each patch on its own
    circuit, and every motor's tones (one motor per arm, F450 spins); records arm 1's tip deflection."""
    if not patches:
        raise ValueError("the time-domain model needs at least one patch")
    w2, vecs = scipy.linalg.eigh(frame.stiffness, frame.mass)
    elastic = np.sqrt(np.clip(w2, 0.0, None)) / (2 * math.pi) >= (RIGID_BODY_HZ if frame.free_hub else 0.0)
    omega, vecs = np.sqrt(w2[elastic]), vecs[:, elastic]
    alpha, beta = damping
    pairs = [patch_coupling(frame, p) for p in patches]
    theta = np.stack([frame.transform.T @ th for th, _ in pairs], axis=1)
    rotors = [Rotor(1.0, 0.0, F450_SPINS[a % 4]) for a in range(frame.n_arms)]
    tones = rotor_tones(frame, rotors, forcing)
    loads = np.stack([frame.transform.T @ t.load.reshape(-1) for t in tones], axis=1)
    observe = np.zeros(frame.transform.shape[0])
    observe[6 * frame.arm_nodes[0][-1] + 2] = 1.0
    return modal_model(omega, alpha / (2 * omega) + beta * omega / 2, vecs, theta, [c for _, c in pairs], loads,
                       [t.motor for t in tones], [t.freq_hz * 60.0 for t in tones], frame.n_arms, frame.transform.T @ observe)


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


def _make_runner(kind: str, m: int, p: int, substeps: int):
    """A jitted run(model arrays, circuit params, rpm history) for one circuit kind and shape."""

    def run(arr, cp, rpm_hist, dt):
        omega, zeta, theta, cpf = arr["omega"], arr["zeta"], arr["theta"], arr["cp"]
        sf, sr, smotor, smult, ad, bd = arr["sf"], arr["sr"], arr["smotor"], arr["smult"], arr["ad"], arr["bd"]

        def forcing(phase, rpm):
            """Modal forces u (m,), the static-correction currents g (p,) and charges (p,) at one instant."""
            w = 2 * jnp.pi * rpm[smotor] / 60.0
            x = 0.5 * smult * w * dt
            hold = jnp.where(x > 1e-12, x / jnp.sin(jnp.maximum(x, 1e-12)), 1.0)
            tones = jnp.exp(1j * smult * phase[smotor]) * rpm[smotor] ** 2 * hold
            return jnp.real(sf @ tones), jnp.real(sr @ (1j * smult * w * tones)), jnp.real(sr @ tones)

        def fine(i, carry, r0, r1):
            x, phase, vc, on, vo, peak, e = carry
            s_mid = (i + 0.5) / substeps
            rpm_mid = r0 + (r1 - r0) * s_mid
            phase_mid = phase + jnp.pi * rpm_mid / 60.0 * dt
            u, g, static = forcing(phase_mid, rpm_mid)
            qd0, v0 = x[m:2 * m], x[2 * m:]
            x = ad @ x + bd @ jnp.concatenate([u, g])
            qd1 = x[m:2 * m]
            e = e.at[0].add(0.5 * dt * (u @ (qd0 + qd1) - g @ (v0 + x[2 * m:])))
            e = e.at[1].add(dt * jnp.sum(zeta * omega * (qd0**2 + qd1**2)))
            v = x[2 * m:]
            if kind == "ac":
                heat = 0.5 * dt * jnp.sum(v0**2 + v**2) / cp["load_ohm"]
                e = e.at[2].add(heat)
                e = e.at[3].add(heat)
                e = e.at[4].add(heat)
            elif kind in ("dc", "sshi"):
                vt = cp["v_dc"] + cp["drop"]
                over = jnp.maximum(jnp.abs(v) - vt, 0.0)
                q = cpf * over
                v_new = v - jnp.sign(v) * over
                e = e.at[2].add(jnp.sum(0.5 * cpf * (v**2 - v_new**2)))
                e = e.at[4].add(jnp.sum(q) * cp["v_dc"])
                e = e.at[5].add(jnp.sum(q) * cp["drop"])
                e = e.at[6].add(jnp.sum(0.5 * cpf * (v**2 - v_new**2)) - jnp.sum(q) * vt)
                v = v_new
                if kind == "sshi":
                    # switch at the extremum of the patch strain (its open-circuit charge Θᵀq + static part),
                    # where its rate (the open-circuit current) flips sign, once the strain has moved 1 % of
                    # the last swing away from the previous switching point (no chatter on higher-mode ripple)
                    strain = theta.T @ x[:m] + static
                    dprev, last, swing, armed = peak
                    d = theta.T @ qd1 + g
                    armed = armed | (jnp.abs(strain - last) > 0.01 * swing)
                    passed = armed & (d * dprev < 0.0)
                    v_inv = jnp.where(passed, -cp["gamma"] * v, v)
                    swing = jnp.where(passed, jnp.abs(strain - last), swing)
                    last = jnp.where(passed, strain, last)
                    peak = (d, last, swing, armed & ~passed)
                    lost = jnp.sum(0.5 * cpf * (v**2 - v_inv**2))
                    e = e.at[2].add(lost)
                    e = e.at[7].add(lost)
                    v = v_inv
            else:                                             # ltc3588
                c_in = cp["c_in"]
                over = jnp.maximum(jnp.abs(v) - cp["drop"] - vc, 0.0)
                q = over / (1.0 / cpf + 1.0 / c_in)
                v_new = v - jnp.sign(v) * q / cpf
                vc_new = vc + q / c_in
                out_of_patch = 0.5 * cpf * (v**2 - v_new**2)
                e = e.at[2].add(jnp.sum(out_of_patch))
                e = e.at[5].add(jnp.sum(q) * cp["drop"])
                e = e.at[6].add(jnp.sum(out_of_patch - q * cp["drop"] - 0.5 * c_in * (vc_new**2 - vc**2)))
                v, vc = v_new, vc_new
                on = jnp.where(vc > cp["v_rise"], True, jnp.where(vc < cp["v_fall"], False, on))
                avail = jnp.where(on, 0.5 * c_in * jnp.maximum(vc**2 - cp["v_fall"] ** 2, 0.0), 0.0)
                need = 0.5 * cp["c_out"] * jnp.maximum(cp["v_out"] ** 2 - vo**2, 0.0) / cp["eta"]
                share = jnp.where(jnp.sum(avail) > need, need / jnp.maximum(jnp.sum(avail), 1e-300), 1.0)
                taken = avail * share
                vc = jnp.sqrt(jnp.maximum(vc**2 - 2.0 * taken / c_in, 0.0))
                on = jnp.where((taken > 0) & (share >= 1.0), False, on)          # drained to V_fall: lock out
                vo = jnp.sqrt(vo**2 + 2.0 * cp["eta"] * jnp.sum(taken) / cp["c_out"])
                e = e.at[4].add(cp["eta"] * jnp.sum(taken))
                e = e.at[8].add((1.0 - cp["eta"]) * jnp.sum(taken))
                iq = jnp.where(on, cp["iq_active"], cp["iq_uvlo"])
                vc_q = jnp.maximum(vc - iq * dt / c_in, 0.0)
                e = e.at[9].add(jnp.sum(0.5 * c_in * (vc**2 - vc_q**2)))
                vc_s = jnp.minimum(vc_q, SHUNT_V)
                e = e.at[11].add(jnp.sum(0.5 * c_in * (vc_q**2 - vc_s**2)))
                vc = vc_s
                vo_l = vo * jnp.exp(-dt / (cp["r_leak"] * cp["c_out"]))
                e = e.at[10].add(0.5 * cp["c_out"] * (vo**2 - vo_l**2))
                vo = vo_l
            x = x.at[2 * m:].set(v)
            phase = phase + 2 * jnp.pi * rpm_mid / 60.0 * dt
            return x, phase, vc, on, vo, peak, e

        def segment(carry, rr):
            r0, r1 = rr
            carry = jax.lax.fori_loop(0, substeps, lambda i, c: fine(i, c, r0, r1), carry)
            x, _, vc, _, vo, _, e = carry
            return carry, (x[2 * m:], vc, vo, arr["observe"] @ x[:m], e[4])

        x0 = jnp.zeros(2 * m + p)
        vc0 = jnp.full(p, cp["v_dc"]) if kind in ("dc", "sshi") else jnp.zeros(p)
        peak0 = (jnp.zeros(p), jnp.zeros(p), jnp.zeros(p), jnp.ones(p, bool))    # last rate, strain, swing, armed
        carry0 = (x0, jnp.zeros(rpm_hist.shape[1]), vc0, jnp.zeros(p, bool), jnp.asarray(0.0), peak0,
                  jnp.zeros(len(_ENERGY_KEYS)))
        carry, rec = jax.lax.scan(segment, carry0, (rpm_hist[:-1], rpm_hist[1:]))
        return carry, rec

    return jax.jit(run)


_RUNNERS: dict = {}


def simulate(red: ReducedModel, circuit: CircuitSpec, rpm: np.ndarray, interval_s: float,
             samples_per_period: int = SAMPLES_PER_PERIOD, phases_rad=None, max_modes: int = MAX_MODES) -> TimeResult:
    """Run ``red`` with ``circuit`` along ``rpm`` (n_points, n_motors) [RPM] sampled every ``interval_s``
    (linear in between), at ≥ ``samples_per_period`` steps per period of the highest tone. The modes below
    a quarter of the step rate and below 6 × the highest tone (the lowest ``max_modes`` of them) are
    integrated; the rest enter the static correction.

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
    keep = np.zeros(red.n_modes, bool)
    keep[order[:max(1, min(max_modes, int(np.sum(f_modes < limit))))]] = True
    red = red.truncated(keep)
    ad, bd = _discretise(red, dt, circuit.load_ohm if circuit.kind == "ac" else None)
    phase0 = np.zeros(red.n_motors) if phases_rad is None else np.asarray(phases_rad, float)
    with jax.enable_x64(True):
        key = (circuit.kind, red.n_modes, red.n_patches, substeps)
        if key not in _RUNNERS:
            _RUNNERS[key] = _make_runner(*key)
        turn = np.exp(1j * red.source_multiple * phase0[red.source_motor])
        arr = {"omega": red.omega_rad_s, "zeta": red.zeta, "theta": red.theta, "cp": red.cp_f + red.residual_cap_f,
               "sf": red.source_force * turn, "sr": red.residual_charge * turn,
               "smotor": red.source_motor, "smult": red.source_multiple, "ad": ad, "bd": bd, "observe": red.observe}
        arr = jax.tree_util.tree_map(jnp.asarray, arr)
        cp = jax.tree_util.tree_map(jnp.asarray, _circuit_params(circuit))
        carry, rec = _RUNNERS[key](arr, cp, jnp.asarray(rpm), dt)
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
