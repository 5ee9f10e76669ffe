"""piezonav's quadrotor against crazyflow's first-principles model: open-loop scenarios, then throughput.

    python benchmarks/peers/compare_crazyflow.py --crazyflow-python .venv-crazyflow/bin/python [--worlds 1024]
                                                 [--agent-steps 200] [--json PATH]

crazyflow (PyPI ``crazyflow`` 0.4.0, the JAX/MuJoCo simulator of the gym-pybullet-drones group) pins a JAX other
than ours (``jax != 0.10.2``), so it lives in its own virtual environment::

    python -m venv .venv-crazyflow && .venv-crazyflow/bin/pip install crazyflow==0.4.0

This script runs piezonav in this process and crazyflow as ``--side crazyflow`` under that interpreter; the
crazyflow side imports nothing from piezonav (scenarios and constants go to it as JSON on stdin).

**Open loop.** gym-pybullet-drones' Crazyflie 2.x constants (:func:`piezonav.nav.quadrotor.cf2x_params`, no
drag) in both models; crazyflow's :func:`crazyflow.dynamics.first_principles.dynamics` integrated with its own
symplectic Euler (``_integrate_symplectic``), ours with :func:`piezonav.nav.quadrotor.physics_step`. Scenarios:
hover, every rotor +10 %, a ±5 % roll pair, a ±5 % yaw pair; each with instantaneous rotors and no propeller
inertia at 240 Hz (the env's physics rate; there the two models are the same equations), and with rotor lag
(τ = 20 ms) and propeller inertia (crazyflow's J_p = 3.45e-8 kg·m²) at 2,400 and 9,600 Hz. With lag the two
discretise the rotors differently — crazyflow explicit Euler with forces from the rotor speeds at the start of
the step (O(dt/τ) off, unstable for τ < dt/2), ours the exact response with forces from the speeds at its end —
so they agree only as dt → 0, at first order: the difference shrinks 4× from 2,400 to 9,600 Hz.

**Motor numbering and spins.** Ours: rotor i at 45° + 90°·i from body x (x forward, y left, z up), spins
+1, −1, +1, −1 (+1 counter-clockwise seen from above): front-left CCW. crazyflow and gym-pybullet-drones (its
CF2X since 2025-08): motor 0 front-right (315°), 1 rear-right, 2 rear-left, 3 front-left, spins (in our sign)
+1, −1, +1, −1: front-right CCW, as PX4's and DJI's quad X. So crazyflow's motor j is our rotor 3 − j, and at
each position our spin is the opposite of theirs (the mirror image: a yaw command is carried by the other
diagonal). For the comparison crazyflow is given our spin layout (its mixing matrix's yaw row); its positions
and numbering are its own, and commands are mapped j ↔ 3 − j.

**Throughput**, like for like: ``--worlds`` vehicles, each agent step = 12 physics steps at 240 Hz of the
attitude cascade + rigid body (ours: :func:`~piezonav.nav.quadrotor.agent_step` under ``vmap``; crazyflow: its
``Sim`` with ``control="attitude"``, first-principles dynamics, symplectic Euler, controller at 240 Hz), and the
bare physics (rotor speeds held; ours ``physics_step``, crazyflow ``control="rotor_vel"``), timed after a warm-up
on one XLA host device each.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
G = 9.80665
TAU_LAG_S = 0.02
PROP_INERTIA = 3.45e-8          # kg·m², crazyflow 0.4.0's cf2x value
#: name, seconds, rotor commands as multiples of hover (our order), the quantities it is read by
SCENARIOS = (("hover", 1.0, (1.0, 1.0, 1.0, 1.0), ("z_m", "roll_rad", "pitch_rad")),
             ("thrust +10 %", 0.5, (1.1, 1.1, 1.1, 1.1), ("z_m", "vz_m_s")),
             ("roll pair ±5 %", 0.2, (1.05, 1.05, 0.95, 0.95), ("roll_rad", "z_m")),
             ("yaw pair ±5 %", 0.2, (1.05, 0.95, 1.05, 0.95), ("yaw_rad", "yaw_rate_rad_s")))
#: variant, rotor lag, propeller inertia, physics rate [Hz]
VARIANTS = (("instantaneous rotors, no J_p", False, 0.0, 240), ("τ = 20 ms, J_p = 3.45e-8", True, PROP_INERTIA, 2400),
            ("τ = 20 ms, J_p = 3.45e-8", True, PROP_INERTIA, 9600))


def scenarios(constants: dict) -> list[dict]:
    """Every scenario in both variants, in our motor order (rotor speeds in rad/s)."""
    hover = math.sqrt(constants["mass_kg"] * G / (4 * constants["kf_n_per_rad2"]))
    out = []
    for variant, lag, j_p, freq in VARIANTS:
        for name, seconds, factors, read in SCENARIOS:
            cmd = [hover * f for f in factors]
            out.append({"name": name, "variant": f"{variant}, {freq} Hz", "seconds": seconds, "freq": freq, "cmd": cmd,
                        "read_by": read,
                        "omega0": [hover] * 4 if lag else cmd, "tau_s": TAU_LAG_S if lag else None,
                        "prop_inertia": j_p})
    return out


# ── piezonav side ───────────────────────────────────────────────────────────────────────────────

def run_piezonav(scen: list[dict]) -> list[dict]:
    import jax
    import jax.numpy as jnp

    from piezonav.nav import quadrotor as qd

    out = []
    for s in scen:
        p = qd.cf2x_params(drag_n_per_mps=0.0, motor_tau_s=s["tau_s"] or 1e-9, prop_inertia_kg_m2=s["prop_inertia"],
                           omega_max_rad_s=1e5)
        n, dt = round(s["seconds"] * s["freq"]), 1.0 / s["freq"]
        cmd = jnp.asarray(s["cmd"], jnp.float32)
        st = qd.QuadState(jnp.zeros(3), jnp.zeros(3), jnp.array([1.0, 0.0, 0.0, 0.0]), jnp.zeros(3),
                          jnp.asarray(s["omega0"], jnp.float32))
        st = jax.jit(lambda x, cmd=cmd, p=p, dt=dt, n=n: jax.lax.fori_loop(
            0, n, lambda _, y: qd.physics_step(y, cmd, jnp.zeros(3), dt, p), x))(st)
        out.append({"pos": np.asarray(st.pos).tolist(), "vel": np.asarray(st.vel).tolist(),
                    "quat_xyzw": np.roll(np.asarray(st.quat), -1).tolist(), "rates": np.asarray(st.rates).tolist(),
                    "omega": np.asarray(st.omega).tolist()})
    return out


def throughput_piezonav(worlds: int, agent_steps: int) -> dict:
    import jax
    import jax.numpy as jnp

    from piezonav.nav import quadrotor as qd

    p = qd.cf2x_params()
    s0 = jax.tree.map(lambda x: jnp.broadcast_to(x, (worlds, *x.shape)), qd.rest_state(jnp.zeros(3), p))
    accel = jnp.tile(jnp.array([0.5, -0.3, 0.2]), (worlds, 1))
    zero = jnp.zeros((worlds, 3))

    @jax.jit
    def cascade(s):
        def body(s, _):
            return jax.vmap(lambda x, a, w: qd.agent_step(x, a, w, 0.05, p)[0])(s, accel, zero), None
        return jax.lax.scan(body, s, None, length=agent_steps)[0]

    @jax.jit
    def physics(s):
        def body(s, _):
            def sub(x, _):
                return jax.vmap(lambda y: qd.physics_step(y, y.omega, jnp.zeros(3), 1 / 240, p))(x), None
            return jax.lax.scan(sub, s, None, length=p.substeps)[0], None
        return jax.lax.scan(body, s, None, length=agent_steps)[0]

    return {"cascade": _rate(cascade, s0, worlds * agent_steps), "physics": _rate(physics, s0, worlds * agent_steps)}


def _rate(fn, arg, n_steps: int, repeats: int = 3) -> float:
    """Agent steps per second (best of ``repeats``, after one warm-up call)."""
    import jax

    jax.block_until_ready(fn(arg))
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(arg))
        best = min(best, time.perf_counter() - t0)
    return n_steps / best


# ── crazyflow side (runs under crazyflow's interpreter; no piezonav imports) ──────────────────

def run_crazyflow(job: dict) -> dict:
    import jax
    import jax.numpy as jnp
    from crazyflow.dynamics.first_principles.dynamics import dynamics
    from crazyflow.sim.integration import _integrate_symplectic

    c = job["constants"]
    mix = np.array([[-1.0, -1.0, 1.0, 1.0], [-1.0, 1.0, 1.0, -1.0], [-1.0, 1.0, -1.0, 1.0]])
    ours_spins = np.asarray(c["spins"])
    mix[2] = -ours_spins[::-1]                   # our spin layout, in crazyflow's numbering (j = 3 − i)
    j = np.diag(c["inertia_kg_m2"])
    results = []
    for s in job["scenarios"]:
        inv_tau = 0.0 if s["tau_s"] is None else 1.0 / s["tau_s"]
        params = dict(mass=c["mass_kg"], L=jnp.array([c["arm_m"] / math.sqrt(2)]),
                      prop_inertia=jnp.array([s["prop_inertia"]]), gravity_vec=jnp.array([0.0, 0.0, -G]),
                      J=jnp.asarray(j), J_inv=jnp.asarray(np.linalg.inv(j)),
                      rpm2thrust=jnp.array([[0.0, 0.0, c["kf_n_per_rad2"] / RPM_PER_RAD_S**2]]),
                      rpm2torque=jnp.array([[0.0, 0.0, c["km_nm_per_rad2"] / RPM_PER_RAD_S**2]]),
                      mixing_matrix=jnp.asarray(mix), drag_matrix=jnp.zeros((3, 3)),
                      rotor_dyn_coef=jnp.array([[inv_tau, 0.0, inv_tau, 0.0]]))
        cmd = jnp.asarray(s["cmd"][::-1], jnp.float32) * RPM_PER_RAD_S
        rotor0 = jnp.asarray(s["omega0"][::-1], jnp.float32) * RPM_PER_RAD_S
        n, dt = round(s["seconds"] * s["freq"]), 1.0 / s["freq"]

        def step(state, _, params=params, cmd=cmd, dt=dt):
            pos, quat, vel, ang_vel, rotor = state
            _, _, acc, ang_acc, rotor_acc = dynamics(pos, quat, vel, ang_vel, cmd, rotor, **params)
            return _integrate_symplectic(pos, quat, vel, ang_vel, rotor, acc, ang_acc, rotor_acc, dt), None

        z3 = jnp.zeros(3)
        init = (z3, jnp.array([0.0, 0.0, 0.0, 1.0]), z3, z3, rotor0)
        pos, quat, vel, ang_vel, rotor = jax.jit(lambda x, step=step, n=n: jax.lax.scan(step, x, None, length=n)[0])(init)
        results.append({"pos": np.asarray(pos).tolist(), "vel": np.asarray(vel).tolist(),
                        "quat_xyzw": np.asarray(quat).tolist(), "rates": np.asarray(ang_vel).tolist(),
                        "omega": (np.asarray(rotor)[::-1] / RPM_PER_RAD_S).tolist()})
    return {"scenarios": results, "throughput": throughput_crazyflow(job["worlds"], job["agent_steps"]),
            "versions": {"jax": jax.__version__, "crazyflow": _version("crazyflow")}}


def throughput_crazyflow(worlds: int, agent_steps: int) -> dict:
    import jax.numpy as jnp
    from crazyflow.sim import Sim

    out = {}
    for kind, control in (("cascade", "attitude"), ("physics", "rotor_vel")):
        sim = Sim(n_worlds=worlds, drone="cf2x_L250", dynamics="first_principles", control=control,
                  integrator="symplectic_euler", freq=240, attitude_freq=240)
        if control == "attitude":
            cmd = jnp.tile(jnp.array([0.02, -0.01, 0.0, 0.3]), (worlds, 1, 1))      # roll, pitch, yaw, thrust
            sim.attitude_control(cmd)
        else:
            sim.rotor_vel_control(jnp.full((worlds, 1, 4), 15_000.0))

        def run(_, sim=sim):
            for _ in range(agent_steps):
                sim.step(12)
            return sim.data.states.pos

        out[kind] = _rate(run, None, worlds * agent_steps)
    return out


def _version(pkg: str) -> str:
    from importlib.metadata import version

    return version(pkg)


# ── comparison ──────────────────────────────────────────────────────────────────────────────────

def quantities(r: dict) -> dict:
    """What each scenario is read by: altitude, climb rate, Euler angles (xyz, rad), yaw rate."""
    from scipy.spatial.transform import Rotation

    roll, pitch, yaw = Rotation.from_quat(r["quat_xyzw"]).as_euler("xyz")
    return {"z_m": r["pos"][2], "vz_m_s": r["vel"][2], "roll_rad": roll, "pitch_rad": pitch, "yaw_rad": yaw,
            "yaw_rate_rad_s": r["rates"][2], "omega_mean_rad_s": float(np.mean(r["omega"]))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--crazyflow-python", required=False, help="python of the virtual environment with crazyflow")
    ap.add_argument("--worlds", type=int, default=1024)
    ap.add_argument("--agent-steps", type=int, default=200)
    ap.add_argument("--json")
    ap.add_argument("--side", choices=("crazyflow",), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.side == "crazyflow":
        print(json.dumps(run_crazyflow(json.load(sys.stdin))))
        return 0
    if not args.crazyflow_python:
        ap.error("--crazyflow-python is required (see the module docstring for the virtual environment)")

    from piezonav.nav import quadrotor as qd

    p = qd.cf2x_params(drag_n_per_mps=0.0)
    constants = {k: np.asarray(getattr(p, k)).tolist() for k in
                 ("mass_kg", "inertia_kg_m2", "arm_m", "kf_n_per_rad2", "km_nm_per_rad2", "spins")}
    scen = scenarios(constants)
    job = {"constants": constants, "scenarios": scen, "worlds": args.worlds, "agent_steps": args.agent_steps}
    proc = subprocess.run([args.crazyflow_python, os.path.abspath(__file__), "--side", "crazyflow"],
                          input=json.dumps(job), capture_output=True, text=True,
                          cwd=tempfile.gettempdir())          # MuJoCo writes its log file into the cwd
    if proc.returncode:
        print(proc.stderr[-3000:], file=sys.stderr)
        return 1
    theirs = json.loads(proc.stdout.strip().splitlines()[-1])
    ours = run_piezonav(scen)
    rows = []
    print(f"{'scenario':<16} {'variant':<38} {'quantity':<16} {'piezonav':>12} {'crazyflow':>12} {'rel. diff':>10}")
    for s, a, b in zip(scen, ours, theirs["scenarios"], strict=True):
        qa, qb = quantities(a), quantities(b)
        for k in s["read_by"]:
            diff = abs(qa[k] - qb[k])
            rel = diff / max(abs(qa[k]), abs(qb[k])) if s["name"] != "hover" else None   # hover: nothing moves
            rows.append({"scenario": s["name"], "variant": s["variant"], "quantity": k, "piezonav": qa[k],
                         "crazyflow": qb[k], "abs_diff": diff, "rel_diff": rel})
            shown = f"{100 * rel:>9.4f}%" if rel is not None else f"{diff:>9.1e} abs"
            print(f"{s['name']:<16} {s['variant']:<38} {k:<16} {qa[k]:>12.6g} {qb[k]:>12.6g} {shown:>10}")
    tp_ours = throughput_piezonav(args.worlds, args.agent_steps)
    tp_theirs = theirs["throughput"]
    print(f"\nThroughput, {args.worlds} vehicles, agent steps of 12 physics steps at 240 Hz (agent steps/s, one host "
          f"device each; crazyflow {theirs['versions']['crazyflow']} on JAX {theirs['versions']['jax']}):")
    for kind in ("cascade", "physics"):
        print(f"  {kind:<8} piezonav {tp_ours[kind]:>12,.0f}   crazyflow {tp_theirs[kind]:>12,.0f}   "
              f"ratio {tp_ours[kind] / tp_theirs[kind]:.2f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"open_loop": rows, "throughput": {"piezonav": tp_ours, "crazyflow": tp_theirs},
                       "versions": theirs["versions"], "worlds": args.worlds, "agent_steps": args.agent_steps}, f,
                      indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
