"""Wall time per 200k env steps: our JAX DQN/PPO/SAC vs Stable-Baselines3 vs the paper's NumPy agents.

    python benchmarks/peers/bench_agents.py                       # everything, 5 seeds × 200k steps (~15 min)
    python benchmarks/peers/bench_agents.py --algos ppo,dqn --steps 50000 --sb3-steps 2000

Side by side, on this machine, on the navigation env (default params: full reward, 8 obstacles):

* **ours** — ``piezonav.agents.runner.train``: the whole loop (env + agent) in one jitted program, the
  seeds vmapped and split over one pinned worker process per core (``workers``), with the agents'
  ``default`` preset (``--preset paper`` for Table 9's settings). Timed end to end including process
  start-up and compile, then the 5-seed wall time divided by 5 is the per-seed figure. Evaluated
  afterwards (40 episodes per seed, deterministic, env seeds + 9999) next to a uniformly random policy
  on the same episodes.
* **Stable-Baselines3** (the ``sb3`` extra) — same hyperparameters, same env through the Gymnasium
  wrapper ``gymnasium.make("piezonav/DroneNav-v0")``, one seed. It is timed for ``--sb3-steps`` steps
  after its warm-up and **extrapolated** linearly to 200k steps (warm-up time + per-step cost × the rest).
* **paper NumPy** — the *peer being measured*: a re-implementation of just the cost structure of the
  paper's Appendix agents (per-sample Python loops of float64 NumPy forward/backward passes through
  128×128 MLPs, one update per env step for DQN/SAC, one per-transition pass for PPO). We time
  ``--numpy-updates`` updates and extrapolate to 200k; env cost is not included (it favours the peer).

Prints a table (and ``--json PATH`` writes the figures). Numbers depend on machine load: the run
reports ``os.getloadavg()`` at start and end.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from piezonav.agents.runner import enable_cpu_devices

enable_cpu_devices()    # before JAX starts

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from piezonav.agents import runner  # noqa: E402
from piezonav.agents.evaluation import evaluate, summarize_evaluation  # noqa: E402
from piezonav.agents.parallel import default_workers  # noqa: E402
from piezonav.agents.registry import PRESET_NAMES, config_to_dict, make_config  # noqa: E402
from piezonav.nav.env import DroneNavEnv, make_params  # noqa: E402

PAPER_SEEDS = (42, 123, 456, 789, 1011)


# ── ours ────────────────────────────────────────────────────────────────────────────────────────

def bench_ours(algo: str, steps: int, seeds, episodes: int, preset: str = "default", workers: int | None = None) -> dict:
    env, params = DroneNavEnv(discrete=algo == "dqn"), make_params()
    cfg = make_config(algo, preset=preset)
    marks = []
    t0 = time.perf_counter()
    res = runner.train(algo, env, params, seeds, steps, cfg, checkpoint_every=20_000,
                       workers=default_workers() if workers is None else workers,
                       progress=lambda d: marks.append((time.perf_counter(), d["steps_done"])))
    wall = time.perf_counter() - t0
    (t1, s1), (t2, s2) = marks[0], marks[-1]
    steady = (t2 - t1) / max(s2 - s1, 1) * res.steps_done if s2 > s1 else wall
    stats = evaluate(algo, cfg, env, res.policy_params(), params, seeds, episodes=episodes)
    summ = summarize_evaluation(stats, seeds)
    rnd = random_policy_success(env, params, seeds, episodes)
    return {"algo": algo, "preset": preset, "config": config_to_dict(cfg), "steps_per_seed": res.steps_done,
            "seeds": len(seeds), "wall_s": wall,
            "wall_per_seed_s": wall / len(seeds), "steady_per_seed_s": steady / len(seeds),
            "first_chunk_s_incl_compile": t1 - t0, "devices": jax.local_device_count(),
            "eval_success_per_seed": [r["success"] for r in summ["per_seed"]],
            "eval_battery_used_pct_per_seed": [r.get("battery_used_pct") for r in summ["per_seed"]],
            "eval_success_mean": summ["mean"]["success"], "random_success_per_seed": rnd,
            "last_curve_success": np.nanmean(res.curves()["success"][:, -1]).item()}


def random_policy_success(env, params, seeds, episodes: int) -> list[float]:
    """Success rate of uniform random actions on the evaluation episodes (seed + 9999)."""
    def episode(key):
        obs, st = env.reset(key, params)

        def body(c):
            done, t, st, succ = c
            k_a, k_s = jax.random.split(jax.random.fold_in(key, t))
            a = (jax.random.randint(k_a, (), 0, env.num_actions) if env.discrete
                 else jax.random.uniform(k_a, (env.action_size,), minval=-1, maxval=1))
            _, st, _, _, _, info = env.step(k_s, st, a, params)
            return info["done"], t + 1, st, jnp.where(info["done"], info["success"].astype(jnp.float32), succ)

        out = jax.lax.while_loop(lambda c: ~c[0] & (c[1] < 100_000), body,
                                 (jnp.bool_(False), jnp.int32(0), st, jnp.float32(0)))
        return out[3]

    f = jax.jit(jax.vmap(episode))
    return [float(jnp.mean(f(jax.random.split(jax.random.PRNGKey(s + 9999), episodes)))) for s in seeds]


# ── Stable-Baselines3 ───────────────────────────────────────────────────────────────────────────

def bench_sb3(algo: str, n_steps: int, train_freq: int = 1) -> dict:
    """SB3 with the paper's settings (``train_freq`` env steps per gradient step: the paper's 1, or ours)."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import DQN, PPO, SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import Logger

    import piezonav.nav  # noqa: F401  (registers piezonav/DroneNav-v0)

    class Clock(BaseCallback):
        def __init__(self):
            super().__init__()
            self.marks = []

        def _on_step(self) -> bool:
            self.marks.append((time.perf_counter(), self.num_timesteps))
            return True

    relu = dict(activation_fn=torch.nn.ReLU)
    if algo == "sac":
        warm = 1_500
        model = SAC("MlpPolicy", gym.make("piezonav/DroneNav-v0"), learning_rate=3e-4, buffer_size=40_000,
                    batch_size=64, tau=0.005, gamma=0.99, learning_starts=warm, ent_coef=0.2, train_freq=train_freq,
                    gradient_steps=1, policy_kwargs=dict(net_arch=[128, 128], **relu), seed=0, device="cpu")
    elif algo == "dqn":
        warm = 1_000
        model = DQN("MlpPolicy", gym.make("piezonav/DroneNav-v0", discrete=True), learning_rate=3e-4,
                    buffer_size=40_000, learning_starts=warm, batch_size=64, gamma=0.99, train_freq=train_freq,
                    gradient_steps=1, target_update_interval=400, exploration_initial_eps=1.0,
                    exploration_final_eps=0.05, exploration_fraction=0.05, max_grad_norm=10,
                    policy_kwargs=dict(net_arch=[128, 128], **relu), seed=0, device="cpu")
    else:
        warm = 2_048
        venv = make_vec_env("piezonav/DroneNav-v0", n_envs=4, seed=0)
        model = PPO("MlpPolicy", venv, learning_rate=3e-4, n_steps=512, batch_size=64, n_epochs=10,
                    gamma=0.99, gae_lambda=0.95, clip_range=0.2, ent_coef=0.01, vf_coef=0.5, max_grad_norm=0.5,
                    policy_kwargs=dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-0.5, **relu),
                    seed=0, device="cpu")
    model.set_logger(Logger(folder=None, output_formats=[]))   # SB3's default logger makes a /tmp/SB3-* directory per run
    clock = Clock()
    t0 = time.perf_counter()
    model.learn(total_timesteps=warm + n_steps, callback=clock)
    t_end = time.perf_counter()
    t_warm = next(t for t, s in clock.marks if s >= warm)
    s_end = clock.marks[-1][1]
    per_step = (t_end - t_warm) / max(s_end - warm, 1)
    est = (t_warm - t0) + per_step * (200_000 - warm)
    return {"algo": algo, "measured_steps": s_end, "measured_s": t_end - t0, "per_step_ms": per_step * 1e3,
            "extrapolated_200k_s": est, "torch_threads": torch.get_num_threads()}


def bench_sb3_per_core(algo: str, n_steps: int, procs: int, train_freq: int = 1) -> dict:
    """SB3 as a user with ``procs`` cores would run seeds: one process per core, one torch thread each, all
    at once; per-seed time = the slowest process's extrapolated 200k-step time ÷ ``procs``."""
    import subprocess

    cmd = [sys.executable, os.path.abspath(__file__), "--sb3-child", algo, str(n_steps), "--sb3-train-freq",
           str(train_freq)]
    children = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(procs)]
    runs = [json.loads(c.communicate()[0].strip().splitlines()[-1]) for c in children]
    slowest = max(r["extrapolated_200k_s"] for r in runs)
    return {"procs": procs, "runs": runs, "per_seed_200k_s": slowest / procs}


# ── the paper's NumPy agents (peer being measured: per-sample loops) ────────────────────────────

class _NpMLP:
    def __init__(self, sizes, rng):
        self.W = [rng.normal(0, np.sqrt(2.0 / a), (a, b)) for a, b in zip(sizes[:-1], sizes[1:], strict=True)]
        self.b = [np.zeros(b) for b in sizes[1:]]

    def forward(self, x):
        h = x.astype(np.float64)
        for i, (w, b) in enumerate(zip(self.W, self.b, strict=True)):
            h = h @ w + b
            if i < len(self.W) - 1:
                h = np.maximum(0, h)
        return h

    def fwd_cache(self, x):
        acts, pres = [x.astype(np.float64)], []
        for i, (w, b) in enumerate(zip(self.W, self.b, strict=True)):
            z = acts[-1] @ w + b
            pres.append(z)
            acts.append(np.maximum(0, z) if i < len(self.W) - 1 else z)
        return acts, pres

    def backward(self, acts, pres, d):
        dW, db = [None] * len(self.W), [None] * len(self.W)
        for l in range(len(self.W) - 1, -1, -1):
            dW[l], db[l] = np.outer(acts[l], d), d.copy()
            if l > 0:
                d = d @ self.W[l].T * (pres[l - 1] > 0)
        return dW, db

    def apply(self, dW, db, lr):
        for l in range(len(self.W)):
            self.W[l] -= lr * np.clip(dW[l], -1, 1)
            self.b[l] -= lr * np.clip(db[l], -1, 1)


def bench_numpy_paper(algo: str, n_updates: int) -> dict:
    """Seconds per update of the paper's per-sample-loop agents, extrapolated to 200k steps."""
    rng = np.random.default_rng(0)
    obs_n, act_n, bs = 17, 3, 64
    S, S2 = rng.normal(size=(bs, obs_n)), rng.normal(size=(bs, obs_n))
    A, R = rng.uniform(-1, 1, (bs, act_n)), rng.normal(size=bs)
    if algo == "dqn":
        q, qt = _NpMLP([obs_n, 128, 128, 27], rng), _NpMLP([obs_n, 128, 128, 27], rng)

        def update():
            Q = np.array([q.forward(s) for s in S])
            Q2 = np.array([qt.forward(s) for s in S2])
            T = Q.copy()
            for i in range(bs):
                T[i, i % 27] = R[i] + 0.99 * np.max(Q2[i])
            gW = [np.zeros_like(w) for w in q.W]
            gb = [np.zeros_like(b) for b in q.b]
            for i in range(bs):
                acts, pres = q.fwd_cache(S[i])
                dW, db = q.backward(acts, pres, 2 * (Q[i] - T[i]) / bs)
                for l in range(len(gW)):
                    gW[l] += dW[l]
                    gb[l] += db[l]
            q.apply(gW, gb, 3e-4)
    elif algo == "sac":
        actor = _NpMLP([obs_n, 128, 128, 2 * act_n], rng)
        q1, q2, q1t, q2t = (_NpMLP([obs_n + act_n, 128, 128, 1], rng) for _ in range(4))

        def sample(o):
            out = actor.forward(o)
            mn, ls = out[:act_n], np.clip(out[act_n:], -4, 2)
            eps = rng.standard_normal(act_n)
            z = mn + eps * np.exp(ls)
            a = np.tanh(z)
            return a, np.sum(-0.5 * eps**2 - ls - 0.5 * np.log(2 * np.pi)) - np.sum(np.log(1 - a**2 + 1e-6))

        def update():
            for i in range(bs):
                a2, lp2 = sample(S2[i])
                sa2 = np.concatenate([S2[i], a2])
                y = R[i] + 0.99 * (min(q1t.forward(sa2)[0], q2t.forward(sa2)[0]) - 0.2 * lp2)
                sa = np.concatenate([S[i], A[i]])
                for qn in (q1, q2):
                    ac, pc = qn.fwd_cache(sa)
                    dW, db = qn.backward(ac, pc, np.array([2 * (ac[-1][0] - y) / bs]))
                    qn.apply(dW, db, 3e-4)
            gW = [np.zeros_like(w) for w in actor.W]
            gb = [np.zeros_like(b) for b in actor.b]
            for i in range(bs):              # actor: sample, Q fwd, dQ/da through both critics, backprop
                a, _ = sample(S[i])
                sa = np.concatenate([S[i], a])
                q1.forward(sa)
                q2.forward(sa)
                for qn in (q1, q2):
                    _, pc = qn.fwd_cache(sa)
                    d = np.array([1.0])
                    for l in range(len(qn.W) - 1, -1, -1):
                        d = d @ qn.W[l].T
                        if l > 0:
                            d = d * (pc[l - 1] > 0)
                acts, pres = actor.fwd_cache(S[i])
                dW, db = actor.backward(acts, pres, rng.normal(size=2 * act_n))
                for l in range(len(gW)):
                    gW[l] += dW[l] / bs
                    gb[l] += db[l] / bs
            actor.apply(gW, gb, 3e-4)
            for t, o in ((q1t, q1), (q2t, q2)):
                t.W = [0.005 * a + 0.995 * b for a, b in zip(o.W, t.W, strict=True)]
                t.b = [0.005 * a + 0.995 * b for a, b in zip(o.b, t.b, strict=True)]
    else:   # PPO: per transition one critic and one actor backward pass (the paper's update loop)
        actor, critic = _NpMLP([obs_n, 128, 128, act_n], rng), _NpMLP([obs_n, 128, 128, 1], rng)
        bs = 1

        def update():
            ac, pc = critic.fwd_cache(S[0])
            dW, db = critic.backward(ac, pc, np.array([0.1]))
            critic.apply(dW, db, 3e-4)
            np.tanh(actor.forward(S[0]))
            aa, pa = actor.fwd_cache(S[0])
            dW, db = actor.backward(aa, pa, rng.normal(size=act_n))
            actor.apply(dW, db, 1e-4)
    update()
    t = time.perf_counter()
    for _ in range(n_updates):
        update()
    per = (time.perf_counter() - t) / n_updates
    return {"algo": algo, "per_update_ms": per * 1e3, "extrapolated_200k_s": per * 200_000,
            "measured_updates": n_updates}


# ── inference latency ───────────────────────────────────────────────────────────────────────────

def bench_latency() -> dict:
    from piezonav.agents.policy import EnvSpec, Policy, measure_latency
    env = DroneNavEnv()
    cfg = make_config("sac")
    from piezonav.agents import sac
    params = sac.actor_network(cfg, env).init(jax.random.PRNGKey(0), jnp.zeros(env.observation_size))
    pol = Policy("sac", cfg, EnvSpec.of(env), params)
    obs = np.zeros((1, env.observation_size), np.float32)
    out = {"jax_jit_single_obs": measure_latency(pol.act, obs)}
    try:
        from piezonav.agents.policy import onnx_session, to_onnx
        sess = onnx_session(to_onnx(pol))
        out["onnxruntime_single_obs"] = measure_latency(lambda o: sess.run(None, {"obs": o}), obs)
    except (ImportError, ValueError) as exc:
        out["onnxruntime_single_obs"] = f"skipped: {exc}"
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--algos", default="sac,ppo,dqn")
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--seeds", default=",".join(map(str, PAPER_SEEDS)))
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--sb3-steps", type=int, default=5_000, help="SB3 steps timed after warm-up (0: skip)")
    ap.add_argument("--numpy-updates", type=int, default=20, help="paper-NumPy updates timed (0: skip)")
    ap.add_argument("--no-ours", action="store_true")
    ap.add_argument("--preset", default="default", choices=PRESET_NAMES, help="our agents' preset")
    ap.add_argument("--workers", type=int, default=None, help="our training processes (default: one per core)")
    ap.add_argument("--json", help="write all figures to this JSON file")
    ap.add_argument("--sb3-per-core", action="store_true",
                    help="also time SB3 as one single-threaded process per core, all at once")
    ap.add_argument("--sb3-train-freq", type=int, default=1,
                    help="SB3's env steps per gradient step for SAC and DQN (1: the paper's; 2: our SAC default's)")
    ap.add_argument("--sb3-child", nargs=2, metavar=("ALGO", "STEPS"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.sb3_child:                      # one process of --sb3-per-core
        import torch

        torch.set_num_threads(1)
        print(json.dumps(bench_sb3(args.sb3_child[0], int(args.sb3_child[1]), args.sb3_train_freq)))
        return 0
    algos = args.algos.split(",")
    seeds = [int(s) for s in args.seeds.split(",")]
    report = {"load_avg_start": os.getloadavg(), "cpu_count": os.cpu_count(), "ours": {}, "sb3": {},
              "numpy_paper": {}}
    for algo in algos:
        if not args.no_ours:
            report["ours"][algo] = r = bench_ours(algo, args.steps, seeds, args.episodes, args.preset, args.workers)
            print(f"ours {algo}: {r['wall_s']:.1f} s for {len(seeds)} seeds × {r['steps_per_seed']:,} steps "
                  f"({r['wall_per_seed_s']:.1f} s/seed incl. compile); eval success {r['eval_success_per_seed']} "
                  f"vs random {r['random_success_per_seed']}", file=sys.stderr, flush=True)
        if args.sb3_steps:
            try:
                report["sb3"][algo] = r = bench_sb3(algo, args.sb3_steps, args.sb3_train_freq)
                print(f"sb3 {algo}: {r['per_step_ms']:.2f} ms/step -> ~{r['extrapolated_200k_s']:.0f} s per 200k "
                      f"(extrapolated from {r['measured_steps']:,} steps)", file=sys.stderr, flush=True)
            except ImportError as exc:
                report["sb3"][algo] = f"skipped: {exc}"
            if args.sb3_per_core and isinstance(report["sb3"][algo], dict):
                report["sb3"][algo]["per_core"] = r = bench_sb3_per_core(algo, args.sb3_steps, os.cpu_count() or 1,
                                                                    args.sb3_train_freq)
                print(f"sb3 {algo}, one process per core: {r['per_seed_200k_s']:.0f} s per seed per 200k",
                      file=sys.stderr, flush=True)
        if args.numpy_updates:
            report["numpy_paper"][algo] = r = bench_numpy_paper(algo, args.numpy_updates)
            print(f"paper-numpy {algo}: {r['per_update_ms']:.1f} ms/update -> ~{r['extrapolated_200k_s']:.0f} s "
                  f"per 200k", file=sys.stderr, flush=True)
    report["latency"] = bench_latency()
    report["load_avg_end"] = os.getloadavg()

    print(f"\nWall time per seed for 200k env steps ({os.cpu_count()} CPU cores; load avg "
          f"{report['load_avg_start'][0]:.1f} → {report['load_avg_end'][0]:.1f})")
    print(f"{'algo':<5} {'ours s/seed':>12} {'SB3 s (extrap.)':>16} {'paper NumPy s (extrap.)':>24} "
          f"{'SB3/ours':>9} {'NumPy/ours':>11}")
    for algo in algos:
        o = report["ours"].get(algo)
        ours = o["wall_per_seed_s"] * 200_000 / o["steps_per_seed"] if o else float("nan")
        sb = report["sb3"].get(algo)
        sb_s = sb["extrapolated_200k_s"] if isinstance(sb, dict) else float("nan")
        npr = report["numpy_paper"].get(algo)
        np_s = npr["extrapolated_200k_s"] if npr else float("nan")
        print(f"{algo:<5} {ours:>12.1f} {sb_s:>16.0f} {np_s:>24.0f} {sb_s / ours:>9.1f} {np_s / ours:>11.1f}")
    lat = report["latency"]
    ort_lat = lat["onnxruntime_single_obs"]
    ort_ms = f"{ort_lat['median_ms']:.3f}" if isinstance(ort_lat, dict) else "n/a"
    print(f"single-obs SAC actor latency: JAX jit {lat['jax_jit_single_obs']['median_ms']:.3f} ms, "
          f"onnxruntime {ort_ms} ms (paper: 0.22 ms on a Raspberry Pi 4B)")
    if args.json:
        from piezonav.files import jsonable
        with open(args.json, "w") as f:
            json.dump(jsonable(report), f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
