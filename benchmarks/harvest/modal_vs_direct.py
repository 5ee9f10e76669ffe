"""Modal against direct coupled harmonic solve, on the arm and on the free four-arm frame (issue 19's CoupledSystem).

    python benchmarks/harvest/modal_vs_direct.py

Both solves of :class:`piezonav.harvest.coupled.system.CoupledSystem` on the same system: ``solve_modal`` (the
arm's: the voltage eliminated in the full mass-normalised modal basis, vectorised over frequencies) and
``solve_direct`` (the frame's: the augmented structural + electrical system, one factorisation per frequency).
For each model this prints the largest relative difference in patch voltage between the two, the residual each
leaves in the structural equations ‖(K − ω²M + jωC)q − ΘV − F‖ / ‖F‖, and the time of an arm sweep.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from bench_harvest import best_of  # benchmarks/harvest/, this script's folder, is on the path when it runs

from piezonav.harvest.coupled import frame_coupled as rsp
from piezonav.harvest.coupled.arm_model import build_model
from piezonav.harvest.coupled.arm_solvers import solve_harmonic, tip_load_vectors
from piezonav.harvest.coupled.arm_table import build_lookup
from piezonav.harvest.coupled.power_table import SOLVERS
from piezonav.harvest.inputs.excitation import harmonics
from piezonav.harvest.inputs.frame_spec import frame_preset
from piezonav.harvest.inputs.presets import preset
from piezonav.harvest.inputs.rotors import F450_SPINS, Rotor, four_root_patches
from piezonav.harvest.structure import frame as fr


def _residual(system, w, q, v, force):
    dyn = system.stiffness - w**2 * system.mass + 1j * w * system.damping
    return float(np.linalg.norm(dyn @ q - system.theta @ v - force) / np.linalg.norm(force))


def compare(name, system, loads, tones):
    """Largest voltage difference, the worst residual of each solve, over ``tones`` [(f_hz, F)]."""
    dv, r_d, r_m = 0.0, 0.0, 0.0
    for f_hz, force in tones:
        direct = system.solve_direct(f_hz, force[:, None], loads)
        modal = system.solve_modal([f_hz], force[None, :], loads)
        qd, vd, qm, vm = direct.q[0], direct.voltages_v[0], modal.displacement[0], modal.voltages_v[0]
        w = 2 * math.pi * f_hz
        dv = max(dv, float(np.max(np.abs(vm - vd)) / np.max(np.abs(vd))))
        r_d, r_m = max(r_d, _residual(system, w, qd, vd, force)), max(r_m, _residual(system, w, qm, vm, force))
    print(f"{name:38s} {system.n_dofs:5d} DOFs  |ΔV|/|V| {dv:8.1e}  residual direct {r_d:8.1e}  modal {r_m:8.1e}")


def time_arm_table(name: str) -> None:
    """``build_lookup`` of preset ``name``'s first patch (paper: P3) with each :data:`SOLVERS` entry."""
    study = preset(name)
    patch = "P3" if name == "paper" else study.patches[0].name
    t = {solver: best_of(lambda solver=solver: build_lookup(study, patch, solver=solver)) for solver in SOLVERS}
    print(f"arm table build_lookup({name}, {patch}), {len(study.rpm_grid.values())} speeds, best of 5: modal "
          f"{t['modal'] * 1e3:.1f} ms, direct {t['direct'] * 1e3:.1f} ms ({t['direct'] / t['modal']:.0f}×)")


def main() -> None:
    spec = preset("paper").spec_for("P3")
    model = build_model(spec)
    rpm = np.linspace(4000.0, 10_000.0, 601)
    freqs, forces, moments = harmonics(spec.excitation, rpm)
    loads_f = tip_load_vectors(model, forces.ravel(), moments.ravel())
    tones = list(zip(freqs.ravel(), loads_f, strict=True))
    loads = np.array([spec.load_ohm])
    compare("arm + P3 (paper preset)", model.system, loads, tones[::50])
    t_modal = best_of(lambda: solve_harmonic(model, freqs.ravel(), loads_f))
    t_direct = best_of(lambda: [model.system.solve_direct(f_hz, force[:, None], loads) for f_hz, force in tones])
    print(f"arm, {len(tones)} speeds, best of 5: modal (vectorised) {t_modal * 1e3:.1f} ms, direct (one solve per speed) "
          f"{t_direct * 1e3:.1f} ms ({t_direct / t_modal:.0f}×)")
    for name in ("paper", "f450"):
        time_arm_table(name)
    for preset_name, hub in (("paper-frame", "clamped"), ("f450-frame", "free")):
        fspec = replace(frame_preset(preset_name).with_hub(hub), patches=four_root_patches())
        frame = fr.build_frame(fspec)
        system = rsp.frame_system(frame, fspec.patches, *rsp.default_damping(frame))
        rotors = [Rotor(6000.0, 0.3 * a, F450_SPINS[a % 4]) for a in range(frame.n_arms)]
        tones = [(t.freq_hz, frame.transform.T @ t.load.reshape(-1)) for t in rsp.rotor_tones(frame, rotors)]
        compare(f"{preset_name}, {hub} hub, 4 root patches", system, np.full(system.n_patches, 100e3), tones)


if __name__ == "__main__":
    main()
