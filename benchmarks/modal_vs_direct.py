"""Modal against direct coupled harmonic solve, on the arm and on the free four-arm frame (issue 19's CoupledSystem).

    python benchmarks/modal_vs_direct.py

The arm's solver (:func:`piezonav.harvest.coupled.solvers.solve_harmonic`) eliminates the voltage in the full
mass-normalised modal basis; the frame's (:func:`piezonav.harvest.coupled.frame_response.solve_coupled`) solves the
augmented structural + electrical system directly. For one shared core, this prints for each model: the largest
relative difference in patch voltage between the two, the residual each leaves in the structural equations
‖(K − ω²M + jωC)q − ΘV − F‖ / ‖F‖, and the time of a sweep.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import scipy.linalg

from bench_harvest import best_of  # the benchmarks folder is on the path when a script runs
from piezonav.harvest.coupled import frame_response as rsp
from piezonav.harvest.coupled.model import build_model
from piezonav.harvest.coupled.solvers import solve_harmonic, tip_load_vectors
from piezonav.harvest.inputs.excitation import harmonics
from piezonav.harvest.inputs.frame_spec import frame_preset
from piezonav.harvest.inputs.presets import preset
from piezonav.harvest.inputs.rotors import F450_SPINS, Rotor, four_root_patches
from piezonav.harvest.structure import frame as fr


def _direct(k, m, c, theta, cp, loads, w, force):
    """The augmented system at one ω, each patch on its own load: (structure, voltages)."""
    n, n_p = k.shape[0], theta.shape[1]
    a = np.zeros((n + n_p, n + n_p), complex)
    a[:n, :n] = k - w**2 * m + 1j * w * c
    a[:n, n:] = -theta
    a[n:, :n] = 1j * w * theta.T
    a[n:, n:] = np.diag(1j * w * cp + 1.0 / loads)
    x = np.linalg.solve(a, np.r_[force, np.zeros(n_p)])
    return x[:n], x[n:]


def _modal(lam, phi, alpha, beta, theta, cp, loads, w, force):
    """The same in the modal basis (λ, Φ of K φ = λ M φ): (structure, voltages)."""
    d = lam - w**2 + 1j * w * (alpha + beta * lam)
    th_r, f_r = phi.T @ theta, phi.T @ force
    v = np.linalg.solve(1j * w * (th_r.T @ (th_r / d[:, None]) + np.diag(cp)) + np.diag(1.0 / loads),
                        -1j * w * (th_r.T @ (f_r / d)))
    return phi @ ((f_r + th_r @ v) / d), v


def _residual(k, m, c, theta, w, q, v, force):
    return float(np.linalg.norm((k - w**2 * m + 1j * w * c) @ q - theta @ v - force) / np.linalg.norm(force))


def compare(name, k, m, alpha, beta, theta, cp, loads, tones):
    """Largest voltage difference, the worst residual of each solve, over ``tones`` [(ω, F)]."""
    c = alpha * m + beta * k
    lam, phi = scipy.linalg.eigh(k, m)
    dv, r_d, r_m = 0.0, 0.0, 0.0
    for w, force in tones:
        qd, vd = _direct(k, m, c, theta, cp, loads, w, force)
        qm, vm = _modal(lam, phi, alpha, beta, theta, cp, loads, w, force)
        dv = max(dv, float(np.max(np.abs(vm - vd)) / np.max(np.abs(vd))))
        r_d, r_m = max(r_d, _residual(k, m, c, theta, w, qd, vd, force)), max(r_m, _residual(k, m, c, theta, w, qm, vm, force))
    print(f"{name:38s} {k.shape[0]:5d} DOFs  |ΔV|/|V| {dv:8.1e}  residual direct {r_d:8.1e}  modal {r_m:8.1e}")


def main() -> None:
    spec = preset("paper").spec_for("P3")
    model = build_model(spec)
    rpm = np.linspace(4000.0, 10_000.0, 601)
    freqs, forces, moments = harmonics(spec.excitation, rpm)
    loads_f = tip_load_vectors(model, forces.ravel(), moments.ravel())
    tones = [(2 * math.pi * f, loads_f[i]) for i, f in enumerate(freqs.ravel())]
    compare("arm + P3 (paper preset)", model.stiffness, model.mass, model.alpha, model.beta, model.theta[:, None],
            np.array([model.capacitance_f]), np.array([spec.load_ohm]), tones[::50])
    t_modal = best_of(lambda: solve_harmonic(model, freqs.ravel(), loads_f))
    c = model.damping
    t_direct = best_of(lambda: [_direct(model.stiffness, model.mass, c, model.theta[:, None], np.array([model.capacitance_f]),
                                      np.array([spec.load_ohm]), w, force) for w, force in tones])
    print(f"arm, {len(tones)} speeds, best of 5: modal (vectorised) {t_modal * 1e3:.1f} ms, direct (one solve per speed) "
          f"{t_direct * 1e3:.1f} ms ({t_direct / t_modal:.0f}×)")
    for preset_name, hub in (("paper-frame", "clamped"), ("f450-frame", "free")):
        fspec = replace(frame_preset(preset_name).with_hub(hub), patches=four_root_patches())
        frame = fr.build_frame(fspec)
        alpha, beta = rsp.default_damping(frame)
        pairs = [rsp.patch_coupling(frame, p) for p in fspec.patches]
        theta = np.stack([frame.transform.T @ th for th, _ in pairs], axis=1)
        rotors = [Rotor(6000.0, 0.3 * a, F450_SPINS[a % 4]) for a in range(frame.n_arms)]
        tones = [(2 * math.pi * t.freq_hz, frame.transform.T @ t.load.reshape(-1)) for t in rsp.rotor_tones(frame, rotors)]
        compare(f"{preset_name}, {hub} hub, 4 root patches", frame.stiffness, frame.mass, alpha, beta, theta,
                np.array([c for _, c in pairs]), np.full(len(pairs), 100e3), tones)


if __name__ == "__main__":
    main()
