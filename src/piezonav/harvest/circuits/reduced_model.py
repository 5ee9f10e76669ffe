"""The harvester reduced to the modal form the time-domain simulation steps (:mod:`.timedomain`).

The structure is its lowest elastic modes (mass-normalised, short-circuit), each with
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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg

from piezonav.harvest.coupled.frame_response import patch_coupling, rotor_tones
from piezonav.harvest.coupled.model import HarvesterModel
from piezonav.harvest.coupled.solvers import tip_load_vectors
from piezonav.harvest.inputs.excitation import harmonics
from piezonav.harvest.inputs.frame_spec import FramePatch
from piezonav.harvest.inputs.rotors import F450_SPINS, Rotor, RotorForcing
from piezonav.harvest.structure.frame import RIGID_BODY_HZ, Frame
from piezonav.util import require_int_range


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
