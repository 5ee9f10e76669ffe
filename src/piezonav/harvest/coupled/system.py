"""The coupled electromechanical system that the single arm and the four-arm frame both are.

On the structure's independent DOFs q (n) and the patch voltages V (p), with Rayleigh damping C = αM + βK
(Erturk & Inman, *Piezoelectric Energy Harvesting*, 2011, §§3–6, discretised):

    (K − ω²M + jωC) q − Θ V = F,        jω Θᵀ q + jω C_p V + I = 0,

I the currents the circuit draws. The circuit closes it: each patch on its own load (I_p = V_p/R_p), or all
patches wired in ``parallel`` (one voltage) or ``series`` (one current) into one load.

Two harmonic solves of the same equations, and one modal reduction:

* :meth:`CoupledSystem.solve_direct` factorises the augmented (n + p [+ 1]) system at one frequency: any
  structure, any wiring.
* :meth:`CoupledSystem.solve_modal` eliminates V in the full mass-normalised modal basis, where Rayleigh damping
  is diagonal (ΦᵀCΦ = αI + βΩ²), vectorised over frequencies, for separately loaded patches:

      d_r = ω_r² − ω² + jω(α + βω_r²),   (diag(Y) + jω Θ_rᵀ D⁻¹ Θ_r) V = −jω Θ_rᵀ D⁻¹ f_r,
      q_r = (f_r + Θ_r V) / d_r,          Y_p = jωC_p + 1/R_p.

  It is exact where the eigen-decomposition is; a free hub's rigid-body modes make that basis too coarse for the
  frame (study: ``benchmarks/harvest/modal_vs_direct.py``, ``benchmarks/harvest/README.md``), which therefore solves directly.
* :meth:`CoupledSystem.reduced` keeps the elastic modes for the time domain (:class:`ReducedModel`).

Every solve returns its energy balance: ½·Re(jω Fᴴ q) = ½ω² qᴴ C q + Σ loads.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
import scipy.linalg

from piezonav.harvest.structure.damping import damping_ratios
from piezonav.validation import require_int_range

CIRCUITS = ("separate", "parallel", "series")


@dataclass(frozen=True, eq=False)
class CoupledSystem:
    """K, M (n × n) [N/m, kg]; Rayleigh ``alpha`` [1/s], ``beta`` [s]; ``theta`` (n × p) [N/V]; ``capacitance_f``
    (p,) the patches' own capacitance [F]. ``basis``: the short-circuit modal basis (ω_r [rad/s], mass-normalised
    Φ (n × n)) where the caller has it already; else :attr:`modal` computes it on first use."""

    stiffness: np.ndarray
    mass: np.ndarray
    alpha: float
    beta: float
    theta: np.ndarray
    capacitance_f: np.ndarray
    basis: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def n_dofs(self) -> int:
        return self.stiffness.shape[0]

    @property
    def n_patches(self) -> int:
        return len(self.capacitance_f)

    @property
    def damping(self) -> np.ndarray:
        """C = αM + βK [N·s/m]."""
        return self.alpha * self.mass + self.beta * self.stiffness

    @cached_property
    def modal(self) -> tuple[np.ndarray, np.ndarray]:
        """(ω_r [rad/s], Φ): ``basis`` if given, else :func:`modal_basis` of K and M, computed once."""
        return self.basis if self.basis is not None else modal_basis(self.stiffness, self.mass)

    # ── direct: one frequency, any wiring ──
    def solve_direct(self, freq_hz: float, forces: np.ndarray, loads_ohm, circuit: str = "separate") -> DirectSolution:
        """Steady state at ``freq_hz`` for each column of ``forces`` (n × m, complex [N]); ``loads_ohm`` one per
        patch (``separate``) or one for the circuit (``parallel`` / ``series``)."""
        if circuit not in CIRCUITS:
            raise ValueError(f"circuit must be one of {', '.join(CIRCUITS)}, got {circuit!r}")
        if self.n_patches == 0:
            raise ValueError("the coupled solve needs at least one patch")
        loads = np.atleast_1d(np.asarray(loads_ohm, float))
        if len(loads) != (self.n_patches if circuit == "separate" else 1) or np.any(~(loads > 0)):
            raise ValueError(f"loads_ohm must give one load > 0 {'per patch' if circuit == 'separate' else 'for the circuit'}, "
                             f"got {loads.tolist()}")
        w = 2 * np.pi * freq_hz
        damping = self.damping
        n, n_p = self.n_dofs, self.n_patches
        extra = 1 if circuit == "series" else 0
        a = np.zeros((n + n_p + extra, n + n_p + extra), complex)
        a[:n, :n] = self.stiffness - w**2 * self.mass + 1j * w * damping
        a[:n, n:n + n_p] = -self.theta
        a[n:n + n_p, :n] = 1j * w * self.theta.T
        a[n:n + n_p, n:n + n_p] = np.diag(1j * w * self.capacitance_f)
        if circuit == "separate":
            a[n:n + n_p, n:n + n_p] += np.diag(1.0 / loads)
        elif circuit == "series":                         # one current I through every patch; Σ V_p = R·I
            a[n:n + n_p, -1] = 1.0
            a[-1, n:n + n_p], a[-1, -1] = 1.0, -loads[0]
        else:                                             # parallel: V_p = V_0 for all, Σ I_p = V_0 / R
            a[n + 1:n + n_p, :] = 0.0
            for p in range(1, n_p):
                a[n + p, n], a[n + p, n + p] = 1.0, -1.0
            a[n, :n] = 1j * w * self.theta.sum(axis=1)
            a[n, n:n + n_p] = 1j * w * self.capacitance_f
            a[n, n] += 1.0 / loads[0]
        f = np.asarray(forces, complex).reshape(n, -1)
        rhs = np.zeros((a.shape[0], f.shape[1]), complex)
        rhs[:n] = f
        x = np.linalg.solve(a, rhs)
        q, v = x[:n].T, x[n:n + n_p].T
        if circuit == "separate":
            power = np.abs(v) ** 2 / (2 * loads)
        elif circuit == "series":
            power = 0.5 * loads[0] * np.abs(x[-1])[:, None] ** 2
        else:
            power = np.abs(v[:, :1]) ** 2 / (2 * loads[0])
        p_in = np.array([0.5 * float(np.real(np.conj(f[:, k]) @ (1j * w * q[k]))) for k in range(f.shape[1])])
        p_damp = np.array([0.5 * w**2 * float(np.real(np.conj(qk) @ damping @ qk)) for qk in q])
        return DirectSolution(freq_hz, q, v, power, p_in, p_damp)

    # ── modal: many frequencies, each patch on its own load ──
    def modal_terms(self, freqs_hz: np.ndarray, forces: np.ndarray) -> tuple[np.ndarray, ...]:
        """(ω (n_f, 1), d (n_f, n_modes), Θ_r (n_modes, p), f_r (n_f, n_modes)): the modal quantities of
        :meth:`solve_modal`, for studies that close the circuit many times on one structural solve."""
        omegas, phi = self.modal
        w = 2 * np.pi * np.asarray(freqs_hz, float)[:, None]
        d = omegas**2 - w**2 + 1j * w * (self.alpha + self.beta * omegas**2)
        return w, d, phi.T @ self.theta, np.asarray(forces) @ phi

    def solve_modal(self, freqs_hz, forces: np.ndarray, loads_ohm) -> ModalSolution:
        """Steady state at each of ``freqs_hz`` (n_f,) under ``forces`` ((n,) for every frequency, or n_f × n;
        real or complex [N]), patch p on its own load ``loads_ohm[p]`` [Ω] (``inf``: open circuit)."""
        freqs = np.atleast_1d(np.asarray(freqs_hz, float))
        if np.any(~np.isfinite(freqs)) or np.any(freqs <= 0):
            raise ValueError("freqs_hz must be finite and > 0")
        f = np.broadcast_to(np.asarray(forces), (len(freqs), self.n_dofs))
        loads = np.broadcast_to(np.asarray(loads_ohm, float), (self.n_patches,))
        w, d, th_r, f_r = self.modal_terms(freqs, f)
        if self.n_patches:
            y = 1j * w * self.capacitance_f + 1.0 / loads                                 # (n_f, p)
            rhs = -1j * w * ((f_r / d) @ th_r)                                           # −jω Θ_rᵀ D⁻¹ f_r
            if self.n_patches == 1:                                                      # the arm: a division
                v = rhs / (y + 1j * w * ((1.0 / d) @ th_r**2))
            else:
                g = np.einsum("rp,fr,rs->fps", th_r, 1.0 / d, th_r)                      # Θ_rᵀ D⁻¹ Θ_r
                lhs = 1j * w[:, :, None] * g + y[:, :, None] * np.eye(self.n_patches)
                v = np.linalg.solve(lhs, rhs[:, :, None])[:, :, 0]
            q = (f_r + v @ th_r.T) / d
        else:
            v = np.zeros((len(freqs), 0), complex)
            q = f_r / d
        omegas, phi = self.modal
        u = q @ phi.T
        p_in = 0.5 * np.real(1j * w[:, 0] * np.sum(np.conj(f) * u, axis=1))
        p_damp = 0.5 * w[:, 0] ** 2 * np.sum(np.abs(q) ** 2 * (self.alpha + self.beta * omegas**2), axis=1)
        return ModalSolution(freqs, u, v, np.array(loads), p_in, p_damp)

    # ── the time domain's modal model ──
    def reduced(self, source_loads: np.ndarray, source_motor, source_multiple, n_motors: int, observe: np.ndarray,
                rigid_below_hz: float = 0.0) -> ReducedModel:
        """Every mode at or above ``rigid_below_hz`` kept (rigid-body modes carry no strain), no static
        correction yet (:meth:`ReducedModel.truncated`). ``source_loads`` (n × n_sources) complex [N per RPM²],
        source k from motor ``source_motor[k]`` at ``source_multiple[k]`` × its shaft frequency; ``observe`` (n,):
        the DOF combination to record."""
        omegas, phi = self.modal
        keep = omegas / (2 * np.pi) >= rigid_below_hz
        omegas, phi = omegas[keep], phi[:, keep]
        return ReducedModel(omegas, damping_ratios(self.alpha, self.beta, omegas), phi.T @ self.theta,
                            np.asarray(self.capacitance_f, float), np.zeros(self.n_patches),
                            (phi.T @ source_loads).astype(complex), np.zeros((self.n_patches, source_loads.shape[1]), complex),
                            np.asarray(source_motor, int), np.asarray(source_multiple, float), n_motors, phi.T @ observe)


def modal_basis(stiffness: np.ndarray, mass: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ω_r [rad/s], Φ mass-normalised) of K φ = ω² M φ; round-off negative eigenvalues of rigid-body modes → 0."""
    eigvals, modes = scipy.linalg.eigh(stiffness, mass)
    return np.sqrt(np.clip(eigvals, 0.0, None)), modes


def balance_error(p_in, p_damp, p_loads) -> np.ndarray:
    """The energy balance of a harmonic solve, |P_in − P_damping − Σ P_load| / P_in, from the time-mean input
    power ½·Re(jω Fᴴ q), the damping's ½ω² qᴴ C q and the loads' total [W] (round-off level for a correct
    solve); every result class of the arm and the frame reports it."""
    residual = np.asarray(p_in) - np.asarray(p_damp) - np.asarray(p_loads)
    return np.abs(residual) / np.maximum(np.abs(p_in), np.finfo(float).tiny)


@dataclass(frozen=True)
class DirectSolution:
    """:meth:`CoupledSystem.solve_direct` at ``freq_hz`` for m load cases: ``q`` (m, n), ``voltages_v`` (m, p)
    complex amplitudes; ``load_power_w`` (m, n_loads) [W, time mean]; ``input_power_w``, ``damping_power_w`` (m,)."""

    freq_hz: float
    q: np.ndarray
    voltages_v: np.ndarray
    load_power_w: np.ndarray
    input_power_w: np.ndarray
    damping_power_w: np.ndarray

    @property
    def energy_balance_error(self) -> np.ndarray:
        return balance_error(self.input_power_w, self.damping_power_w, self.load_power_w.sum(axis=1))


@dataclass(frozen=True)
class ModalSolution:
    """:meth:`CoupledSystem.solve_modal` at ``freqs_hz`` (n_f,): ``displacement`` (n_f, n), ``voltages_v`` (n_f, p)
    complex amplitudes, ``loads_ohm`` (p,); powers [W, time mean]."""

    freqs_hz: np.ndarray
    displacement: np.ndarray
    voltages_v: np.ndarray
    loads_ohm: np.ndarray
    input_power_w: np.ndarray
    damping_power_w: np.ndarray

    @property
    def load_power_w(self) -> np.ndarray:
        """|V_p|²/(2R_p) (n_f, p); zero on an open circuit."""
        finite = np.isfinite(self.loads_ohm)
        return np.where(finite, np.abs(self.voltages_v) ** 2 / (2 * np.where(finite, self.loads_ohm, 1.0)), 0.0)

    @property
    def energy_balance_error(self) -> np.ndarray:
        return balance_error(self.input_power_w, self.damping_power_w, self.load_power_w.sum(axis=1))


@dataclass(frozen=True)
class ReducedModel:
    """Modal model for time stepping (:mod:`piezonav.harvest.circuits.timedomain`):

        q̈_r + 2ζ_r ω_r q̇_r + ω_r² q_r − Σ_p Θ_rp V_p = u_r(t),     C_p V̇_p + Σ_r Θ_rp q̇_r = −i_p(t),

    the modal form of :class:`CoupledSystem` (i_p the current the circuit draws). The modes left out respond
    quasi-statically (their frequencies are far above the forcing): q_r = (u_r + Θ_r·V)/ω_r², which adds
    Σ Θ_r²/ω_r² to each patch's capacitance and a current g_p = Σ Θ_rp·u̇_r/ω_r² to its equation (the static
    correction, or mode-acceleration method); without it a tip-loaded arm's root patch misses ≈ 1 % of its power
    even with half the modes kept.

    ``omega_rad_s``, ``zeta`` (n_modes,); ``theta`` (n_modes, n_patches) [N/V per unit modal coordinate];
    ``cp_f`` (n_patches,) the patches' own capacitance, ``residual_cap_f`` (n_patches,) what the left-out
    modes add; ``source_force`` (n_modes, n_sources) complex [N per RPM²], ``residual_charge``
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
        k = self.source_force.shape[1]

        def blocks(a):
            return scipy.linalg.block_diag(*([a] * n))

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
