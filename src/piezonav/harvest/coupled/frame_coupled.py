"""The X-frame's coupled part: rotor tones at the arm tips, footprint strain, the patches' two-way coupling as one
:class:`~piezonav.harvest.coupled.system.CoupledSystem`, and the per-patch × per-motor power table.

Each motor has its own speed, phase and spin; its tones (static and dynamic imbalance at the shaft frequency,
thrust ripple at the blade-pass harmonics, or the paper's one vertical force) are those of
:func:`piezonav.harvest.inputs.excitation.motor_tones` from one
:class:`~piezonav.harvest.inputs.spec.ExcitationSpec` (sources and assumptions there), applied whole at its arm's
tip in global axes. A tone is Re{F̂ e^{iωt}}; its steady state with the patches connected is a direct solve of the
coupled system (:meth:`~piezonav.harvest.coupled.system.CoupledSystem.solve_direct`) with Rayleigh damping
C = αM + βK. Mean-square responses of tones at distinct frequencies add; where several motors excite the same
frequency their phases matter (:meth:`~piezonav.harvest.coupled.power_table.PowerTable.common_speed`). The one-arm
``physical`` convention is this forcing's out-of-plane part on one clamped arm (tested).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from piezonav.harvest.coupled.piezo import layer_capacitance_f, strain_coupling
from piezonav.harvest.coupled.power_table import PowerTable, ToneLoad, tabulate
from piezonav.harvest.coupled.system import CoupledSystem
from piezonav.harvest.inputs.excitation import harmonic_names, motor_tones
from piezonav.harvest.inputs.frame_spec import FramePatch
from piezonav.harvest.inputs.rotors import F450_SPINS, Rotor
from piezonav.harvest.inputs.spec import OUTWARD_NORMAL, ExcitationSpec
from piezonav.harvest.structure.damping import rayleigh_coefficients
from piezonav.harvest.structure.frame import (
    DOFS_PER_NODE,
    Frame,
    cluster_bounds,
    local_axes,
    natural_frequencies_hz,
    rigid_below_hz,
)

#: The frame's default forcing: every load a motor puts on its arm tip.
PHYSICAL = ExcitationSpec(convention="physical")


@dataclass(frozen=True)
class Tone:
    """One harmonic load: frequency [Hz], the motor and source it comes from, complex force on every
    node's six DOFs (n_nodes, 6) [N, N·m]."""

    freq_hz: float
    motor: int
    source: str
    load: np.ndarray


def rotor_tones(frame: Frame, rotors: list[Rotor], forcing: ExcitationSpec = PHYSICAL) -> list[Tone]:
    """The tones of every motor (:func:`~piezonav.harvest.inputs.excitation.motor_tones` with its phase and spin)
    at its arm's tip, force and moment in global axes (one motor per arm, in arm order)."""
    if len(rotors) != len(frame.arm_nodes):
        raise ValueError(f"rotors must give one motor per arm ({len(frame.arm_nodes)}), got {len(rotors)}")
    tones = []
    for i, (rotor, ids) in enumerate(zip(rotors, frame.arm_nodes, strict=True)):
        mt = motor_tones(forcing, [rotor.rpm], rotor.phase_rad, rotor.spin)
        for k, name in enumerate(mt.names):
            load = np.zeros((len(frame.nodes_m), DOFS_PER_NODE), complex)
            load[ids[-1], :3], load[ids[-1], 3:] = mt.force_n[0, k], mt.moment_n_m[0, k]
            tones.append(Tone(float(mt.freq_hz[0, k]), i, name, load))
    return tones


def tone_force(frame: Frame, tone: Tone) -> np.ndarray:
    """``tone``'s load on the frame's independent DOFs (n_dof,), the force vector its coupled system solves for."""
    return frame.transform.T @ tone.load.reshape(-1)


def default_damping(frame: Frame, zeta: float = 0.02) -> tuple[float, float]:
    """Rayleigh fit at the frame's first two distinct elastic frequencies (rigid-body modes skipped; a repeated
    frequency, a cluster of :func:`~piezonav.harvest.structure.frame.cluster_bounds`, counts once, at its mean)."""
    f = natural_frequencies_hz(frame, min(24, frame.stiffness.shape[0]))
    rigid = rigid_below_hz(frame)
    distinct = [float(np.mean(f[a:b])) for a, b in cluster_bounds(f, rigid) if f[a] >= rigid]
    if not distinct:
        raise ValueError(f"frame: no elastic mode at or above {rigid:g} Hz among its first {len(f)} (highest "
                         f"{f[-1]:.3g} Hz); allowed: a stiffer or lighter arm (arm.material.youngs_modulus_pa, "
                         "density_kg_m3, arm.length_m)")
    return rayleigh_coefficients(zeta, distinct[0], distinct[1] if len(distinct) > 1 else distinct[0])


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


# ── patches: two-way electromechanical coupling ──────────────────────────────────────────────────────────


def patch_coupling(frame: Frame, patch: FramePatch, neutral_axis: bool = False) -> tuple[np.ndarray, float]:
    """(Θ on every node's six DOFs [N/V], C_p [F]) of a bonded patch.

    Θ = p·e31·b_p·ℓ·ε̄_mid (:func:`~piezonav.harvest.coupled.piezo.strain_coupling`, poled along the surface's
    outward normal, so a bimorph pair's charges add in parallel, as in the one-arm model) on the strain operator
    at the patch's mid-plane (so in-plane bending enters through the width offset and cancels for a centred
    patch); C_p = ε33ˢ·b_p·ℓ/t_p (:func:`~piezonav.harvest.coupled.piezo.layer_capacitance_f`).

    ``neutral_axis=True`` is the one-arm model's (Erturk & Inman's) assumption instead: the patch strains
    only by bending about the composite neutral axis, so the stretch its own stress induces is left out.
    With the axial DOF free that stretch is real; it lowers the open-circuit voltage of the paper's P3
    patch by ≈ 3 % (tests/harvest/test_frame_coupled.py).
    """
    sec = frame.sections[patch.arm]
    z, y = patch.layer_z_m(sec.thickness_m, patch.surface), patch.offset_m
    if neutral_axis:
        root = frame.nodes_m[frame.arm_nodes[patch.arm][0]]
        comp = next(frame.sections[s] for i, j, a, s in frame.members if a == patch.arm and s >= frame.n_arms
                    and patch.start_m < np.linalg.norm(0.5 * (frame.nodes_m[i] + frame.nodes_m[j]) - root) < patch.end_m)
        z, y = z - comp.es_z_n_m / comp.ea_n, y - comp.es_y_n_m / comp.ea_n
    op = strain_operator(frame, patch.arm, patch.start_m, patch.end_m, y, z, stretch=not neutral_axis)
    theta = strain_coupling(patch.material, patch.width_m, OUTWARD_NORMAL[patch.surface]) * patch.length_m * op
    return theta, layer_capacitance_f(patch.material, patch.width_m, patch.length_m, patch.thickness_m)


def frame_system(frame: Frame, patches: tuple[FramePatch, ...], alpha: float, beta: float,
                 neutral_axis: bool = False) -> CoupledSystem:
    """The frame with ``patches`` bonded, as a :class:`CoupledSystem` on its independent DOFs."""
    if not patches:
        raise ValueError("the coupled frame needs at least one patch")
    pairs = [patch_coupling(frame, p, neutral_axis) for p in patches]
    theta = np.stack([frame.transform.T @ th for th, _ in pairs], axis=1)       # (n_dof, n_p)
    return CoupledSystem(frame.stiffness, frame.mass, alpha, beta, theta, np.array([c for _, c in pairs]))


# ── the per-patch × per-motor power table ──

def power_table(frame: Frame, patches: tuple[FramePatch, ...], rpm, forcing: ExcitationSpec = PHYSICAL,
                zeta: float = 0.02, loads_ohm=100e3, neutral_axis: bool = False,
                damping: tuple[float, float] | None = None) -> PowerTable:
    """Tabulate :class:`PowerTable` on ``rpm`` (:func:`~piezonav.harvest.coupled.power_table.tabulate`, each patch
    on its own ``loads_ohm`` load, every motor at the speed with phase 0 and the F450's spins); Rayleigh
    ``damping`` (α, β), by default :func:`default_damping` with ``zeta``."""
    alpha, beta = default_damping(frame, zeta) if damping is None else damping
    system = frame_system(frame, patches, alpha, beta, neutral_axis)
    names = harmonic_names(forcing)

    rpm = np.atleast_1d(np.asarray(rpm, float))
    tone_loads = [ToneLoad(r, t.freq_hz, t.motor, names.index(t.source), tone_force(frame, t))
                  for r, speed in enumerate(rpm)
                  for t in rotor_tones(frame, [Rotor(float(speed), 0.0, F450_SPINS[a % 4]) for a in range(frame.n_arms)],
                                       forcing)]
    return tabulate(system, rpm, tone_loads, [p.name for p in patches], names, frame.n_arms, loads_ohm)
