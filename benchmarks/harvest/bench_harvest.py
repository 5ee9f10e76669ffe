"""Speed of the harvesting model: the whole report, and a 2,000-point FRF two ways.

Peers, side by side in one run:
- the paper's approach — assemble Z(ω) = K − ω²M + jωC and solve it at each frequency in a Python loop
  (np.linalg.solve per point, as §2.4 describes);
- ours — one eigen-decomposition, then the coupled modal solve vectorised over all frequencies.

Run: ``python benchmarks/harvest/bench_harvest.py``.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from dataclasses import replace

import numpy as np

from piezonav.harvest import build_model, preset
from piezonav.harvest.coupled.arm_solvers import solve_harmonic, tip_force_vector


def best_of(fn, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def per_frequency_loop(model, freqs, force):
    """Direct per-point solve of the coupled system [[Z, −Θ], [jωΘᵀ, Y]]·[U; V] = [F; 0] in a Python loop."""
    k, m, c, theta = model.stiffness, model.mass, model.damping, model.theta
    n = len(force)
    rhs = np.append(force, 0.0)
    out = np.empty((len(freqs), n), complex)
    for i, f in enumerate(freqs):
        w = 2 * np.pi * f
        a = np.zeros((n + 1, n + 1), complex)
        a[:n, :n] = k - w**2 * m + 1j * w * c
        a[:n, n] = -theta
        a[n, :n] = 1j * w * theta
        a[n, n] = 1j * w * model.capacitance_f + 1.0 / model.spec.load_ohm
        out[i] = np.linalg.solve(a, rhs)[:n]
    return out


def main() -> None:
    study = preset("paper")
    freqs = study.frequency_grid.values()
    rows = []
    for n_el in (10, 40, 160):
        spec = replace(study.spec_for("P3"), n_elements=n_el)
        model = build_model(spec)
        force = tip_force_vector(model, 1.0)
        ours = best_of(lambda model=model, force=force: solve_harmonic(model, freqs, force))
        build = best_of(lambda spec=spec: build_model(spec))
        loop = best_of(lambda model=model, force=force: per_frequency_loop(model, freqs, force), repeats=2)
        a = solve_harmonic(model, freqs, force).displacement
        b = per_frequency_loop(model, freqs, force)
        agree = np.max(np.abs(a - b)) / np.max(np.abs(b))
        rows.append((n_el, build * 1e3, ours * 1e3, loop * 1e3, loop / ours, agree))
    print("2,000-point FRF (10–400 Hz), P3 patch, best of repeats")
    print(f"{'elements':>8} {'build (ms)':>11} {'modal solve (ms)':>17} {'per-point loop (ms)':>20} {'speed-up':>9}"
          f" {'max rel diff':>13}")
    for r in rows:
        print(f"{r[0]:>8} {r[1]:>11.2f} {r[2]:>17.2f} {r[3]:>20.1f} {r[4]:>8.0f}× {r[5]:>13.1e}")

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "piezonav", "harvest", "report", "--out", tmp], check=True,
                       stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
    print(f"\npiezonav harvest report (subprocess, incl. interpreter start and imports): {wall:.2f} s (target < 10 s)")


if __name__ == "__main__":
    main()
