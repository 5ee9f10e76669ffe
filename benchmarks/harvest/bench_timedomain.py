"""Speed and accuracy of the time-domain harvester + circuit solver, beside SciPy's ODE integrator.

1. A 10-minute §2.12 mission through the LTC3588-like chain (20 samples per period of the highest tone),
   wall time with and without compilation, for the one-arm model × 4, the free paper-frame and the free
   f450-frame (physical forcing: tones to 600 Hz).
2. 2 s at a steady 5,200 RPM into 100 kΩ: ours (exact modal stepping, static correction) vs
   ``scipy.integrate.solve_ivp`` on the same modal equations with every mode kept — the obvious peer —,
   implicit Radau (the modes reach tens of kHz, so an explicit RK45 needs µs steps: it had not finished
   10 s of flight after 15 min), each against the frequency-domain power over the last second.

Run: ``python benchmarks/harvest/bench_timedomain.py``.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
from scipy.integrate import solve_ivp

from piezonav.harvest import build_model, preset, speed_response
from piezonav.harvest.circuits.reduced_model import reduce_arm, reduce_frame
from piezonav.harvest.circuits.sensor_chain import HISTORY_INTERVAL_S, mission_history
from piezonav.harvest.circuits.timedomain import simulate
from piezonav.harvest.coupled import frame_coupled as rsp
from piezonav.harvest.inputs.circuit_spec import CircuitSpec
from piezonav.harvest.inputs.frame_spec import frame_preset
from piezonav.harvest.inputs.rotors import four_root_patches
from piezonav.harvest.inputs.spec import ExcitationSpec
from piezonav.harvest.structure import frame as fr


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def mission_rows():
    rpm = mission_history()
    chain = CircuitSpec(kind="ltc3588")
    cases = [("paper P3, one arm × 4", reduce_arm(build_model(preset("paper").spec_for("P3"))).replicated(4), "paper")]
    for name, forcing in (("paper-frame", "paper"), ("f450-frame", "physical")):
        spec = replace(frame_preset(name), hub="free", patches=four_root_patches())
        frame = fr.build_frame(spec)
        cases.append((f"{name}, free hub", reduce_frame(frame, spec.patches, ExcitationSpec(convention=forcing),
                                                         rsp.default_damping(frame)), forcing))
    rows = []
    for label, red, _ in cases:
        spread = 1 + 0.01 * (np.arange(red.n_motors) / max(red.n_motors - 1, 1) - 0.5)
        hist = np.repeat(rpm[:, None], red.n_motors, axis=1) * spread
        res, first = timed(lambda red=red, hist=hist: simulate(red, chain, hist, HISTORY_INTERVAL_S))
        _, second = timed(lambda red=red, hist=hist: simulate(red, chain, hist, HISTORY_INTERVAL_S))
        f_top = red.highest_tone_hz(float(hist.max()))
        steps = int(np.ceil(20 * f_top * HISTORY_INTERVAL_S)) * (len(hist) - 1)
        rows.append((label, f_top, steps, first, second, 1e6 * second / steps, res.energy_j["delivered"], res.balance_error))
    return rows


def peer_rows(seconds: float = 2.0, rpm: float = 5200.0):
    model = build_model(preset("paper").spec_for("P3"))
    exact = float(speed_response(model, [rpm]).power_w[0])
    red = reduce_arm(model)
    n = int(seconds / HISTORY_INTERVAL_S) + 1
    res, t_ours = timed(lambda: simulate(red, CircuitSpec(kind="ac"), np.full(n, rpm), HISTORY_INTERVAL_S))
    ours = res.mean_power_w(seconds / 2)
    # peer: every mode, x = (q, q̇, V), dV/dt with the resistor, forcing Re(b·e^{i h Ω t})·RPM²
    w, z, th, cp = red.omega_rad_s, red.zeta, red.theta[:, 0], red.cp_f[0]
    b, h = red.source_force[:, 0], red.source_multiple[0]
    om = 2 * np.pi * rpm / 60.0
    r = model.spec.load_ohm
    m = len(w)

    def rhs(t, x):
        q, qd, v = x[:m], x[m:2 * m], x[-1]
        u = np.real(b * np.exp(1j * h * om * t)) * rpm**2
        return np.r_[qd, u + th * v - 2 * z * w * qd - w**2 * q, -(th @ qd + v / r) / cp]

    jac = np.zeros((2 * m + 1, 2 * m + 1))
    jac[:m, m:2 * m] = np.eye(m)
    jac[m:2 * m, :m], jac[m:2 * m, m:2 * m], jac[m:2 * m, -1] = -np.diag(w**2), -np.diag(2 * z * w), th
    jac[-1, m:2 * m], jac[-1, -1] = -th / cp, -1.0 / (r * cp)

    def run_peer():
        sol = solve_ivp(rhs, (0.0, seconds), np.zeros(2 * m + 1), method="Radau", rtol=1e-7, atol=1e-12, jac=jac,
                        t_eval=np.linspace(seconds / 2, seconds, 20001))
        return float(np.mean(sol.y[-1] ** 2) / r), sol.nfev

    (peer, nfev), t_peer = timed(run_peer)
    return exact, (ours, t_ours), (peer, t_peer, nfev)


def main():
    exact, (ours, t_ours), (peer, t_peer, nfev) = peer_rows()
    rows = mission_rows()
    print("10-minute mission through the LTC3588-like chain, 20 samples per period of the highest tone")
    print(f"{'case':26s} {'top tone Hz':>11s} {'steps':>10s} {'first run s':>11s} {'again s':>8s} {'µs/step':>8s} "
          f"{'into cap mJ':>11s} {'balance':>8s}")
    for label, f_top, steps, first, second, us, e, bal in rows:
        print(f"{label:26s} {f_top:11.0f} {steps:10d} {first:11.1f} {second:8.1f} {us:8.2f} {1e3 * e:11.2f} {bal:8.1e}")
    print("\n2 s at 5,200 RPM into 100 kΩ (paper P3): mean power over the last 1 s vs the frequency domain")
    print(f"frequency domain      {exact * 1e6:9.4f} µW")
    print(f"ours (20 samples/period)  {ours * 1e6:9.4f} µW  ({ours / exact - 1:+.2e})  {t_ours:6.2f} s incl. compile")
    print(f"solve_ivp Radau 1e-7  {peer * 1e6:9.4f} µW  ({peer / exact - 1:+.2e})  {t_peer:6.2f} s, {nfev} evaluations")
    print(f"ratio solve_ivp / ours: {t_peer / t_ours:.1f}×")


if __name__ == "__main__":
    main()
