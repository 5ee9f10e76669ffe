"""Rotor forces on the X-frame and its steady-state response, tone by tone.

Each motor has its own speed, phase and spin direction and loads its arm tip with

* the **static imbalance** U = m·r: a force U·Ω² rotating in the rotor plane at the shaft frequency Ω
  (two components 90° apart: F_x = F cos(Ωt + φ), F_y = s·F sin(Ωt + φ), s = +1 counter-clockwise seen
  from above);
* the **dynamic imbalance** U_d (kg·m²): a moment U_d·Ω² rotating about the in-plane axes, same phase;
* **thrust ripple** at k × blade-pass (k = 1, 2, …): a vertical force c_k·T(RPM), T = T_hover·(RPM/RPM_hover)²,
  with phase k·n_blades·φ.

A tone is Re{F̂ e^{iωt}}; the steady state of each is q̂ = (K − ω²M + iωC)⁻¹ F̂ with Rayleigh damping
C = αM + βK. Mean-square responses of tones at distinct frequencies add. Where several motors excite the
same frequency their phases matter: :func:`combine_tones` gives the mean over independent uniform phases
(Σ|a_i|², the cross terms average out), the envelope over all phases ((Σ|a_i|)²) and the value at the
given phases (|Σ a_i|²).

Per-motor defaults are those of :class:`piezonav.harvest.inputs.spec.ExcitationSpec` (the one-arm model's, with
their sources and assumptions): 0.1 g at 5 mm of static imbalance, the same imbalance 10 mm out of the rotor
plane as the dynamic imbalance (U_d = U·h), and its blade-pass coefficients. The one-arm ``physical``
convention is this forcing's out-of-plane part on one clamped arm (tested).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from piezonav.harvest.coupled.power_table import PowerTable
from piezonav.harvest.coupled.system import CoupledSystem
from piezonav.harvest.inputs.frame_spec import FramePatch
from piezonav.harvest.inputs.rotors import F450_SPINS, Rotor, RotorForcing
from piezonav.harvest.structure.damping import rayleigh_coefficients
from piezonav.harvest.structure.frame import (
    DOFS_PER_NODE,
    Frame,
    cluster_bounds,
    local_axes,
    natural_frequencies_hz,
    rigid_below_hz,
)
from piezonav.util import require_positive


@dataclass(frozen=True)
class Tone:
    """One harmonic load: frequency [Hz], the motor and source it comes from, complex force on every
    node's six DOFs (n_nodes, 6) [N, N·m]."""

    freq_hz: float
    motor: int
    source: str
    load: np.ndarray


def rotor_tones(frame: Frame, rotors: list[Rotor], forcing: RotorForcing = RotorForcing()) -> list[Tone]:
    """The tones of every motor at its arm's tip (one motor per arm, in arm order)."""
    if len(rotors) != len(frame.arm_nodes):
        raise ValueError(f"rotors must give one motor per arm ({len(frame.arm_nodes)}), got {len(rotors)}")
    n_nodes = len(frame.nodes_m)
    tones = []
    for i, (rotor, ids) in enumerate(zip(rotors, frame.arm_nodes, strict=True)):
        tip = ids[-1]
        f_bp = rotor.rpm * forcing.n_blades / 60.0
        if forcing.convention == "paper":
            load = np.zeros((n_nodes, DOFS_PER_NODE), complex)
            load[tip, 2] = forcing.imbalance_kg_m * (2 * math.pi * f_bp) ** 2 * np.exp(1j * rotor.phase_rad)
            tones.append(Tone(f_bp, i, "paper imbalance (vertical, blade pass)", load))
            continue
        omega = 2 * math.pi * rotor.rpm / 60.0
        phase = np.exp(1j * rotor.phase_rad)
        rotating = np.array([1.0, -1j * rotor.spin, 0.0]) * phase          # x + s·y rotating at +Ω
        load = np.zeros((n_nodes, DOFS_PER_NODE), complex)
        load[tip, :3] = forcing.imbalance_kg_m * omega**2 * rotating
        load[tip, 3:] = forcing.dynamic_imbalance_kg_m2 * omega**2 * rotating
        tones.append(Tone(rotor.rpm / 60.0, i, "imbalance", load))
        thrust = forcing.hover_thrust_n * (rotor.rpm / forcing.hover_rpm) ** 2
        for k, c in enumerate(forcing.thrust_ripple, start=1):
            load = np.zeros((n_nodes, DOFS_PER_NODE), complex)
            load[tip, 2] = c * thrust * np.exp(1j * k * forcing.n_blades * rotor.phase_rad)
            tones.append(Tone(k * f_bp, i, f"thrust ripple ×{k}", load))
    return tones


def default_damping(frame: Frame, zeta: float = 0.02) -> tuple[float, float]:
    """Rayleigh fit at the frame's first two distinct elastic frequencies (rigid-body modes skipped; a repeated
    frequency, a cluster of :func:`~piezonav.harvest.structure.frame.cluster_bounds`, counts once, at its mean)."""
    f = natural_frequencies_hz(frame, min(24, frame.stiffness.shape[0]))
    rigid = rigid_below_hz(frame)
    distinct = [float(np.mean(f[a:b])) for a, b in cluster_bounds(f, rigid) if f[a] >= rigid]
    return rayleigh_coefficients(zeta, distinct[0], distinct[1] if len(distinct) > 1 else distinct[0])


def steady_state(frame: Frame, tone: Tone, alpha: float, beta: float) -> np.ndarray:
    """Complex steady-state amplitudes of every node's six DOFs (n_nodes, 6) under ``tone``."""
    w = 2 * math.pi * tone.freq_hz
    dyn = frame.stiffness * (1 + 1j * w * beta) - frame.mass * (w**2 - 1j * w * alpha)
    q = np.linalg.solve(dyn, frame.transform.T @ tone.load.reshape(-1))
    return frame.full(q)


def tip_displacement(frame: Frame, shape: np.ndarray, arm: int) -> np.ndarray:
    """An arm tip's displacement in its own axes: (along the arm, across it in plane, out of plane)."""
    ids = frame.arm_nodes[arm]
    return local_axes(frame.nodes_m[ids[0]], frame.nodes_m[ids[-1]]) @ shape[ids[-1], :3]


def combine_tones(contributions: list[tuple[float, complex]], rel_tol: float = 1e-9) -> dict:
    """Mean square of a response made of tones ``(freq_hz, complex amplitude)``: tones at distinct
    frequencies add; at one frequency ``mean`` averages over independent uniform phases (Σ|a|²),
    ``envelope`` is the worst phase alignment ((Σ|a|)²) and ``given`` the stated phases (|Σa|²). Each is
    the time mean of the squared signal, i.e. ½ × the sum of squared amplitudes.
    """
    groups: dict[float, list[complex]] = defaultdict(list)
    keys: list[float] = []
    for f, a in contributions:
        key = next((k for k in keys if abs(k - f) <= rel_tol * max(abs(f), 1.0)), None)
        if key is None:
            keys.append(f)
            key = f
        groups[key].append(complex(a))
    out = {"mean": 0.0, "envelope": 0.0, "given": 0.0}
    for amps in groups.values():
        a = np.asarray(amps)
        out["mean"] += 0.5 * float(np.sum(np.abs(a) ** 2))
        out["envelope"] += 0.5 * float(np.sum(np.abs(a)) ** 2)
        out["given"] += 0.5 * float(np.abs(np.sum(a)) ** 2)
    return out


def footprint_strain_operator(frame: Frame, arm: int, start_m: float, end_m: float, offset_m: float = 0.0,
                              surface: str = "upper") -> np.ndarray:
    """Row operator b (n_nodes·6) with b·shape = the axial strain averaged over a footprint on the arm's
    ``upper``/``lower`` surface spanning ``start_m``…``end_m`` from the root and centred ``offset_m``
    across the width (+ towards ŷ = ẑ × x̂).

    ε(x, y, z) = u′ − z·w″ − y·v″, so the footprint mean is Δu/ℓ − z_s·Δ(w′)/ℓ − y₀·Δ(v′)/ℓ (the strain is
    linear across the width, so a centred footprint collects no in-plane bending). Needs nodes at both
    ends (``FrameSpec.stations_m``).
    """
    if surface not in ("upper", "lower"):
        raise ValueError(f"surface must be upper or lower, got {surface!r}")
    z = (0.5 if surface == "upper" else -0.5) * frame.sections[arm].thickness_m
    return strain_operator(frame, arm, start_m, end_m, offset_m, z)


def strain_operator(frame: Frame, arm: int, start_m: float, end_m: float, offset_m: float, z_m: float,
                    stretch: bool = True) -> np.ndarray:
    """Like :func:`footprint_strain_operator`, at height ``z_m`` above the arm's centroid (a patch's mid-plane);
    ``stretch=False`` leaves out the axial term Δu/ℓ (bending strain only)."""
    ids = frame.arm_nodes[arm]
    root = frame.nodes_m[ids[0]]
    span = np.linalg.norm(frame.nodes_m[list(ids)] - root, axis=1)
    half_width = 0.5 * frame.sections[arm].width_m
    if not (0.0 <= start_m < end_m <= span[-1] + 1e-12):
        raise ValueError(f"footprint must lie on the arm: 0 ≤ start_m < end_m ≤ {span[-1]:.4f} m, got {start_m}, {end_m}")
    if abs(offset_m) > half_width:
        raise ValueError(f"offset_m must be within the arm's half-width ±{half_width:.4f} m, got {offset_m}")
    nodes = []
    for x in (start_m, end_m):
        j = int(np.argmin(np.abs(span - x)))
        if abs(span[j] - x) > 1e-9:
            raise ValueError(f"no node at {x} m on arm {arm}: add it to FrameSpec.stations_m")
        nodes.append(ids[j])
    axes = local_axes(root, frame.nodes_m[ids[-1]])
    length = end_m - start_m
    b = np.zeros((len(frame.nodes_m), DOFS_PER_NODE))
    for node, sign in ((nodes[1], 1.0), (nodes[0], -1.0)):
        # local u = x̂·u_g; w′ = −θ_ŷ (right-handed: rotation about ŷ tilts x̂ down); v′ = θ_ẑ
        if stretch:
            b[node, :3] += sign * axes[0] / length
        b[node, 3:] += sign * (z_m * axes[1] - offset_m * axes[2]) / length
    return b.reshape(-1)


# ── patches: two-way electromechanical coupling and their circuits ────────────────────────────────────


def patch_coupling(frame: Frame, patch: FramePatch, neutral_axis: bool = False) -> tuple[np.ndarray, float]:
    """(Θ on every node's six DOFs [N/V], C_p [F]) of a bonded patch.

    The enthalpy term ∫ e31·ε·E₃ dV with E₃ = −V/t_p uniform through the patch gives
    Θ = e31·b_p·ℓ·ε̄_mid, the strain operator at the patch's mid-plane (so in-plane bending enters through
    the width offset and cancels for a centred patch). Each patch is poled along its outward normal, so a
    bimorph pair's charges add in parallel (the one-arm model's convention). C_p = ε33ˢ·b_p·ℓ/t_p.

    ``neutral_axis=True`` is the one-arm model's (Erturk & Inman's) assumption instead: the patch strains
    only by bending about the composite neutral axis, so the stretch its own stress induces is left out.
    With the axial DOF free that stretch is real; it lowers the open-circuit voltage of the paper's P3
    patch by ≈ 3 % (tests/harvest/test_frame_response.py).
    """
    sec = frame.sections[patch.arm]
    z, y = patch.z_m(sec.thickness_m), patch.offset_m
    if neutral_axis:
        root = frame.nodes_m[frame.arm_nodes[patch.arm][0]]
        comp = next(frame.sections[s] for i, j, a, s in frame.members if a == patch.arm and s >= frame.n_arms
                    and patch.start_m < np.linalg.norm(0.5 * (frame.nodes_m[i] + frame.nodes_m[j]) - root) < patch.end_m)
        z, y = z - comp.es_z_n_m / comp.ea_n, y - comp.es_y_n_m / comp.ea_n
    op = strain_operator(frame, patch.arm, patch.start_m, patch.end_m, y, z, stretch=not neutral_axis)
    poling = 1.0 if patch.surface == "upper" else -1.0
    theta = poling * patch.material.e31_c_m2 * patch.width_m * patch.length_m * op
    cp = patch.material.permittivity_s_f_m * patch.width_m * patch.length_m / patch.thickness_m
    return theta, cp


@dataclass(frozen=True)
class CoupledResult:
    """Steady state of one tone with the patches connected: ``shape`` (n_nodes, 6) complex amplitudes,
    ``patch_voltages_v`` per patch, ``load_power_w`` per load (one per patch for ``separate``, one
    otherwise) [W, time mean], and the energy balance ``input_power_w`` = ``damping_power_w`` + Σ loads."""

    freq_hz: float
    shape: np.ndarray
    patch_voltages_v: np.ndarray
    load_power_w: np.ndarray
    input_power_w: float
    damping_power_w: float

    @property
    def energy_balance_error(self) -> float:
        residual = self.input_power_w - self.damping_power_w - float(np.sum(self.load_power_w))
        return abs(residual) / max(abs(self.input_power_w), np.finfo(float).tiny)


def frame_system(frame: Frame, patches: tuple[FramePatch, ...], alpha: float, beta: float,
                 neutral_axis: bool = False) -> CoupledSystem:
    """The frame with ``patches`` bonded, as a :class:`CoupledSystem` on its independent DOFs."""
    if not patches:
        raise ValueError("the coupled frame needs at least one patch")
    pairs = [patch_coupling(frame, p, neutral_axis) for p in patches]
    theta = np.stack([frame.transform.T @ th for th, _ in pairs], axis=1)       # (n_dof, n_p)
    return CoupledSystem(frame.stiffness, frame.mass, alpha, beta, theta, np.array([c for _, c in pairs]))


def solve_coupled(frame: Frame, patches: tuple[FramePatch, ...], tone: Tone, alpha: float, beta: float,
                  loads_ohm, circuit: str = "separate", neutral_axis: bool = False) -> CoupledResult:
    """Two-way coupled steady state of ``tone`` with ``patches`` connected to resistive loads.

    ``separate``: each patch on its own load (``loads_ohm`` one per patch); ``parallel`` / ``series``: all
    patches wired together into one load (``loads_ohm`` one value). Per patch p, with I_p its current
    into the circuit: jωΘ_pᵀq + jωC_p V_p + I_p = 0; the structure: (K − ω²M + jωC)q − Σ Θ_p V_p = F.
    """
    return solve_tones(frame, frame_system(frame, patches, alpha, beta, neutral_axis), [tone], loads_ohm, circuit)[0]


def solve_tones(frame: Frame, system: CoupledSystem, tones: list[Tone], loads_ohm,
                circuit: str = "separate") -> list[CoupledResult]:
    """:func:`solve_coupled` on a built ``system`` for several tones of one frequency (one factorisation)."""
    if any(abs(t.freq_hz - tones[0].freq_hz) > 1e-9 * tones[0].freq_hz for t in tones):
        raise ValueError("solve_tones needs tones of one frequency")
    forces = frame.transform.T @ np.stack([t.load.reshape(-1) for t in tones], axis=1)
    sol = system.solve_direct(tones[0].freq_hz, forces, loads_ohm, circuit)
    return [CoupledResult(tone.freq_hz, frame.full(sol.q[k]), sol.voltages_v[k], sol.load_power_w[k],
                          float(sol.input_power_w[k]), float(sol.damping_power_w[k])) for k, tone in enumerate(tones)]


# ── the per-patch × per-motor power table ──

def power_table(frame: Frame, patches: tuple[FramePatch, ...], rpm, forcing: RotorForcing = RotorForcing(),
                zeta: float = 0.02, loads_ohm=100e3, neutral_axis: bool = False,
                damping: tuple[float, float] | None = None) -> PowerTable:
    """Tabulate :class:`PowerTable` on ``rpm`` (each patch on its own ``loads_ohm`` load); Rayleigh
    ``damping`` (α, β), by default :func:`default_damping` with ``zeta``."""
    rpm = np.atleast_1d(np.asarray(rpm, float))
    loads = np.broadcast_to(np.asarray(loads_ohm, float), (len(patches),))
    for v in loads:
        require_positive("loads_ohm", float(v))
    alpha, beta = default_damping(frame, zeta) if damping is None else damping
    system = frame_system(frame, patches, alpha, beta, neutral_axis)
    n_arms = frame.n_arms
    first = rotor_tones(frame, [Rotor(float(rpm[0]), 0.0, F450_SPINS[a % 4]) for a in range(n_arms)], forcing)
    names = tuple(dict.fromkeys(t.source for t in first))
    out = np.zeros((len(patches), n_arms, len(names), len(rpm)))
    for r, speed in enumerate(rpm):
        rotors = [Rotor(float(speed), 0.0, F450_SPINS[a % 4]) for a in range(n_arms)]
        by_freq: dict[float, list[Tone]] = defaultdict(list)
        for tone in rotor_tones(frame, rotors, forcing):
            by_freq[round(tone.freq_hz, 9)].append(tone)
        for tones in by_freq.values():
            for tone, res in zip(tones, solve_tones(frame, system, tones, loads), strict=True):
                if res.energy_balance_error > 1e-6:
                    raise RuntimeError(f"energy balance violated ({res.energy_balance_error:.1e}) at {tone.freq_hz:.1f} Hz")
                out[:, tone.motor, names.index(tone.source), r] = res.load_power_w
    return PowerTable(rpm, out, tuple(p.name for p in patches), names)


