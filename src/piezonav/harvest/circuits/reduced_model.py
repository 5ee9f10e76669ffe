"""The harvester reduced to the modal form the time-domain simulation steps (:mod:`.timedomain`): the arm's or the
frame's :class:`~piezonav.harvest.coupled.system.CoupledSystem` (its elastic modes, every patch) and its rotor
loads.

Every rotor load grows with RPM², so source k of motor j is a complex modal vector b_k per RPM² at a
multiple h_k of the shaft rotation: u(t) = Σ_k Re(b_k·e^{i h_k φ_j(t)})·RPM_j(t)², with the shaft angle
φ_j = ∫ 2π·RPM_j/60 dt. Changing speed changes frequency and amplitude together, as in flight.
"""

from __future__ import annotations

import numpy as np

from piezonav.harvest.coupled.arm_model import HarvesterModel
from piezonav.harvest.coupled.arm_solvers import tip_load_vectors
from piezonav.harvest.coupled.frame_coupled import frame_system, rotor_tones, tone_force
from piezonav.harvest.coupled.system import ReducedModel
from piezonav.harvest.inputs.excitation import harmonics
from piezonav.harvest.inputs.frame_spec import FramePatch
from piezonav.harvest.inputs.rotors import F450_SPINS, Rotor
from piezonav.harvest.inputs.spec import ExcitationSpec
from piezonav.harvest.structure.frame import Frame, rigid_below_hz


def reduce_arm(model: HarvesterModel) -> ReducedModel:
    """The one-arm model's modes, its patch, and its excitation (tip forces and moments)."""
    if not model.has_patch:
        raise ValueError("the time-domain model needs a patch (spec.patch is None)")
    exc = model.spec.excitation
    freqs, forces, moments = harmonics(exc, [1.0])
    f2, forces2, moments2 = harmonics(exc, [2.0])
    if not (np.allclose(forces2, 4 * forces) and np.allclose(moments2, 4 * moments) and np.allclose(f2, 2 * freqs)):
        raise ValueError("the time-domain model needs loads ∝ RPM² at fixed multiples of the shaft frequency")
    observe = np.zeros(model.mesh.n_free_dofs)
    observe[model.tip_dof] = 1.0
    return model.system.reduced(tip_load_vectors(model, forces[0], moments[0]).T, np.zeros(len(freqs[0]), int),
                                freqs[0] * 60.0, 1, observe)


def reduce_frame(frame: Frame, patches: tuple[FramePatch, ...], forcing: ExcitationSpec,
                 damping: tuple[float, float]) -> ReducedModel:
    """The frame's elastic modes (rigid-body ones carry no strain and are dropped), each patch on its own
    circuit, and every motor's tones (one motor per arm, F450 spins); records arm 1's tip deflection."""
    if not patches:
        raise ValueError("the time-domain model needs at least one patch")
    system = frame_system(frame, patches, *damping)
    rotors = [Rotor(1.0, 0.0, F450_SPINS[a % 4]) for a in range(frame.n_arms)]
    tones = rotor_tones(frame, rotors, forcing)
    loads = np.stack([tone_force(frame, t) for t in tones], axis=1)
    observe = np.zeros(frame.transform.shape[0])
    observe[6 * frame.arm_nodes[0][-1] + 2] = 1.0
    return system.reduced(loads, [t.motor for t in tones], [t.freq_hz * 60.0 for t in tones], frame.n_arms,
                          frame.transform.T @ observe, rigid_below_hz(frame))
