"""Trained policies against ``fly``'s envelope: how many evaluation episodes it would stop at the floor or the fence.

    python benchmarks/env/envelope_stops.py RUN_DIR [RUN_DIR ...] [--episodes 200] [--json PATH]

``fly`` flies from the ground: home is the arena's floor below the start (``vehicle.world_home``), and its envelope
stops the flight (hold, land) when the stopping point — braking at the env's ``max_accel_mps2`` after the reaction
time, two loop periods and the vehicle's brake lag (``Limits.reaction_s``) — comes within
``Limits.floor_clearance_m`` of the ground or leaves the fence (``safety.envelope_failure``). The env
itself has no ground: its goals are ≥ ``spawn_margin_m`` above the floor, and an episode ends at the goal at any
speed, so a policy may dive onto a low goal faster than it could stop above the ground.

Each run's policy flies ``--episodes`` evaluation episodes of its seed in the env (its own keys, noise and wind: as
``piezonav evaluate``), vectorised, with the check of ``fly``'s envelope before every step: the first failure ends the
episode as ``fly`` would end the mission (hold, land). Per run: success with the envelope (goal reached before any
failure), the env's own success, the episodes stopped by the floor and by the fence, and of those the ones the env
counts as successes (what the envelope costs).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import jax
import numpy as np

from piezonav.agents import rundir
from piezonav.agents.policy import load_policy
from piezonav.agents.registry import get_algorithm
from piezonav.deploy.flight_policy import run_env_spec
from piezonav.deploy.fly import FlySettings
from piezonav.deploy.safety import Envelope, Limits, stopping_point
from piezonav.episodes import eval_episode_keys, eval_step_key
from piezonav.nav.env import env_from_settings, spec_settings


def _envelope(env, params) -> Envelope:
    """``fly``'s envelope with its defaults, home on the arena's floor."""
    limits, half = Limits(), float(params.world.arena_half_m)
    return Envelope(limits.fence_m or half, float(params.common.max_accel_mps2), -half, limits.floor_clearance_m,
                    reaction_s=limits.reaction_s(env.dynamics, FlySettings().rate_hz))


def _failures(pos, vel, env: Envelope) -> tuple[np.ndarray, np.ndarray]:
    """(floor, fence) failure of each episode's stopping point now, as ``safety.envelope_failure`` decides them."""
    stop = stopping_point(pos, vel, env.max_accel_mps2, env.reaction_s)
    fence = np.maximum(np.maximum(np.abs(stop[:, 0]), np.abs(stop[:, 1])), stop[:, 2]) > env.fence_m
    return (stop[:, 2] < env.floor_z + env.clearance_m) & ~fence, fence


def _runs_of(run_dir: Path) -> list[tuple[str, dict, int, Path]]:
    """(algo, env settings, seed, policy file) of each seed of a ``piezonav train`` run directory, or of a run of a
    ``piezonav reproduce`` results directory."""
    if (run_dir / "run.json").is_file():                      # a run of a results directory
        run = json.loads((run_dir / "run.json").read_text())
        return [(run["algo"], run["env"], int(run["seed"]), run_dir / "policy.npz")]
    conf = rundir.read_config(str(run_dir))
    algo, spec = run_env_spec(str(run_dir), conf)
    return [(algo, spec, int(seed), Path(rundir.policy_path(str(run_dir), seed))) for seed in conf["seeds"]]


def fly_episodes(run_dir: Path, algo: str, spec: dict, seed: int, policy_file: Path, episodes: int) -> dict:
    """The policy of ``seed`` on ``episodes`` evaluation episodes with ``fly``'s envelope."""
    policy = load_policy(str(policy_file))
    mod = get_algorithm(algo)
    env, params = env_from_settings(spec_settings(spec), discrete=policy.spec.discrete)
    keys = eval_episode_keys(seed, episodes)
    act = jax.jit(jax.vmap(lambda o: mod.deterministic_action(policy.config, policy.spec, policy.params, o)))
    step = jax.jit(jax.vmap(lambda k, s, a: env.step_env(k, s, a, params)))
    obs, state = jax.jit(jax.vmap(lambda k: env.reset(k, params)))(keys)
    envelope = _envelope(env, params)
    live = np.ones(episodes, bool)
    out = {k: np.zeros(episodes, bool) for k in ("goal", "env_goal", "floor", "fence")}
    env_live = live.copy()
    for t in range(int(params.world.max_steps)):
        pos, vel = np.asarray(state.pos, float), np.asarray(state.vel, float)
        floor, fence = _failures(pos, vel, envelope)
        out["floor"] |= live & floor
        out["fence"] |= live & fence
        live &= ~(floor | fence)
        obs, state, _, _, _, info = step(jax.vmap(eval_step_key, (0, None))(keys, t), state, act(obs))
        done, success = np.asarray(info["done"]), np.asarray(info["success"])
        out["goal"] |= live & success
        out["env_goal"] |= env_live & success
        live &= ~done
        env_live &= ~done
        if not env_live.any():
            break
    out["floor_lost"], out["fence_lost"] = out["floor"] & out["env_goal"], out["fence"] & out["env_goal"]
    pct = {k: 100.0 * float(v.mean()) for k, v in out.items()}
    return {"run": str(run_dir), "algo": algo, "dynamics": spec.get("dynamics", "point-mass"),
            "sensors": spec.get("sensors", "paper"), "seed": seed, "episodes": episodes,
            "success_pct": pct["goal"], "env_success_pct": pct["env_goal"],
            "floor_stops_pct": pct["floor"], "fence_stops_pct": pct["fence"],
            "env_successes_stopped_by_floor_pct": pct["floor_lost"],
            "env_successes_stopped_by_fence_pct": pct["fence_lost"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path,
                    help="run directories: of `piezonav train` (each of its seeds) or runs of a `piezonav reproduce` "
                         "results directory")
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args()
    rows = [fly_episodes(run, *of, args.episodes) for run in args.runs for of in _runs_of(run)]
    print("| run | success with fly's envelope | env success | stopped by the floor | by the fence "
          "| env successes stopped: floor / fence |\n|---|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['algo']} {r['dynamics']} {r['sensors']} s{r['seed']} | {r['success_pct']:.1f} % | "
              f"{r['env_success_pct']:.1f} % | {r['floor_stops_pct']:.1f} % | {r['fence_stops_pct']:.1f} % | "
              f"{r['env_successes_stopped_by_floor_pct']:.1f} / {r['env_successes_stopped_by_fence_pct']:.1f} % |")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
