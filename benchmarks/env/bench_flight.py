"""A trained policy through the MAVLink link: success against the in-process evaluation, under latency and loss;
the on-board numbers (inference latency, the 20 Hz loop's jitter, bytes per second).

    python benchmarks/env/bench_flight.py RUN_DIR [--seed 42] [--episodes 20] [--time-scale 4]
                                          [--conditions 0:0,50:0.05,100:0.10] [--json out.json]

Each condition ``LATENCY_MS:LOSS`` is applied by the simulated vehicle to every message in both directions (the
delay in simulated time, so a faster-than-real-time flight sees the same network). Episode i of the run's seed is
flown by ``piezonav sitl`` ↔ ``piezonav fly`` in threads on the loopback, and compared with the same episode of
``piezonav evaluate`` (in process, same keys). The jitter is measured on one real-time flight (time scale 1): the
wall-clock intervals between the policy's set-points.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time

import jax
import numpy as np

from piezonav.agents import rundir
from piezonav.agents.evaluation import evaluate
from piezonav.agents.policy import load_policy, measure_latency, onnx_session, to_onnx
from piezonav.deploy.flight_policy import load_flight_policy
from piezonav.deploy.fly import FlightError, FlightResult, FlySettings, fly
from piezonav.deploy.link import Impairment
from piezonav.deploy.sitl import Sitl, SitlSettings
from piezonav.deploy.vehicle import world_goal
from piezonav.files import atomic_write_json


def fly_episode(policy, seed: int, episode: int, port: int, time_scale: float, impairment: Impairment):
    sitl = Sitl(SitlSettings(port=port, seed=seed, episode=episode, time_scale=time_scale, impairment=impairment))
    thread = threading.Thread(target=sitl.run, daemon=True)
    thread.start()
    try:
        settings = FlySettings(connect=f"udp:127.0.0.1:{port}", time_scale=time_scale, seconds=25.0, land_timeout_s=25.0)
        try:
            return fly(policy, settings, world_goal(policy.env, policy.params, seed, episode))
        except FlightError as exc:                    # refused before take-off: counts as not reaching the goal
            return FlightResult("not flown", str(exc), 0, 0.0, float("inf"), False)
    finally:
        sitl.stop.set()
        thread.join(timeout=10)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run_dir")
    ap.add_argument("--seed", type=int)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--time-scale", type=float, default=4.0)
    ap.add_argument("--conditions", default="0:0,50:0.05,100:0.10")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    policy = load_flight_policy(args.run_dir, args.seed)
    seed = policy.seed
    saved = load_policy(rundir.policy_path(args.run_dir, seed))
    stats = evaluate(policy.algo, saved.config, policy.env, jax.tree.map(lambda x: x[None], saved.params), policy.params,
                     [seed], episodes=args.episodes)
    want = stats["success"][0].astype(bool)
    print(f"{policy.source}: in process {100 * want.mean():.0f} % of {args.episodes} episodes")

    rows, port = [], 15_000
    for cond in args.conditions.split(","):
        latency_ms, loss = (float(x) for x in cond.split(":"))
        imp = Impairment(latency_ms / 1e3, 0.0, loss)
        t0 = time.perf_counter()
        results = []
        for i in range(args.episodes):
            results.append(fly_episode(policy, seed, i, port, args.time_scale, imp))
            port += 1
        got = np.array([r.reached_goal for r in results])
        flown = max(sum(r.flight_s for r in results), 1e-9)
        row = {"latency_ms": latency_ms, "loss": loss, "success_pct": 100 * got.mean(),
               "in_process_pct": 100 * want.mean(), "same_outcome_pct": 100 * (got == want).mean(),
               "outcomes": {k: sum(r.outcome == k for r in results)
                            for k in ("goal", "time", "failsafe", "vehicle", "not flown")},
               "bytes_per_s_up": sum(r.bytes_sent for r in results) / flown,
               "bytes_per_s_down": sum(r.bytes_received for r in results) / flown,
               "wall_s": time.perf_counter() - t0}
        rows.append(row)
        print(f"latency {latency_ms:g} ms, loss {100 * loss:g} %: success {row['success_pct']:.0f} % "
              f"(same outcome as in process: {row['same_outcome_pct']:.0f} %), {row['outcomes']}, "
              f"{row['bytes_per_s_up']:.0f} B/s up, {row['bytes_per_s_down']:.0f} B/s down, {row['wall_s']:.0f} s")

    obs = np.zeros((1, 17), np.float32)
    sess = onnx_session(to_onnx(saved))
    latency = {"jax_ms": measure_latency(lambda o: saved.act(o[0]), obs),
               "onnxruntime_ms": measure_latency(lambda o: sess.run(None, {"obs": o}), obs)}
    realtime = fly_episode(policy, seed, int(np.flatnonzero(want)[0]) if want.any() else 0, port, 1.0, Impairment())
    gaps = np.diff(realtime.sent_wall_s) * 1e3
    jitter = {"median_ms": float(np.median(gaps)), "p99_ms": float(np.percentile(gaps, 99)), "max_ms": float(gaps.max()),
              "std_ms": float(np.std(gaps)), "setpoints": len(realtime.sent_wall_s)}
    print(f"inference: JAX {latency['jax_ms']['median_ms']:.3f} ms, onnxruntime {latency['onnxruntime_ms']['median_ms']:.3f} ms "
          f"(median of {latency['jax_ms']['repeats']}); 20 Hz loop in real time: interval median {jitter['median_ms']:.1f} ms, "
          f"std {jitter['std_ms']:.2f} ms, p99 {jitter['p99_ms']:.1f} ms, max {jitter['max_ms']:.1f} ms")
    if args.json:
        atomic_write_json(args.json, {"run": args.run_dir, "seed": seed, "episodes": args.episodes,
                                      "time_scale": args.time_scale, "conditions": rows, "latency": latency,
                                      "loop_jitter": jitter})
    return 0


if __name__ == "__main__":
    sys.exit(main())
