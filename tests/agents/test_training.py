"""Training driver: resume == uninterrupted, checkpoint validation, env-param vmap, evaluation, policies."""

from __future__ import annotations

import importlib.util
import os

import jax
import numpy as np
import pytest

from piezonav.agents import parallel, rundir, runner, sac
from piezonav.agents.evaluation import evaluate, summarize_evaluation
from piezonav.agents.parallel import Job, pick_victim, plan_jobs, runs_to_move, start_worker
from piezonav.agents.policy import EnvSpec, Policy, load_policy, onnx_session, save_policy, to_onnx
from piezonav.agents.reference_envs import CartPole, Pendulum, PendulumParams
from piezonav.agents.registry import make_config, static_config

TINY = {
    # lr 3e-4 (not the preset's 1e-3): these tests compare runs to float rounding and settings against each
    # other, and a gentler rate keeps rounding differences from growing over the test's updates
    "sac": {"hidden": (8,), "buffer_size": 128, "batch_size": 8, "warmup_steps": 40, "lr": 3e-4},
    "dqn": {"hidden": (8,), "buffer_size": 128, "batch_size": 8, "warmup_steps": 40},
    "ppo": {"hidden": (8,), "num_envs": 2, "num_steps": 16, "num_minibatches": 2, "update_epochs": 2},
}


KW = dict(curve_every=32, checkpoint_every=64)
_ENVS = {"dqn": CartPole(), "sac": Pendulum(), "ppo": Pendulum()}   # shared: compiled programs are reused


def _env(algo):
    return _ENVS[algo]


def _leaves_equal(a, b) -> bool:
    return all(np.array_equal(np.asarray(x), np.asarray(y))
               for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True))


def _max_abs_diff(a, b) -> float:
    return max(float(np.max(np.abs(np.asarray(x) - np.asarray(y))))
               for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True))


@pytest.mark.parametrize("algo", ["sac", "ppo", "dqn"])
def test_resume_gives_same_result_as_uninterrupted(tmp_path, algo):
    env = _env(algo)
    cfg = make_config(algo, TINY[algo])
    kw = KW
    full = runner.train(algo, env, env.default_params(), [3, 7], 192, cfg, **kw)
    ck = str(tmp_path / "ck.npz")
    part = runner.train(algo, env, env.default_params(), [3, 7], 192, cfg, checkpoint_path=ck, max_chunks=1, **kw)
    assert not part.finished and os.path.exists(ck)
    resumed = runner.train(algo, env, env.default_params(), [3, 7], 192, cfg, checkpoint_path=ck, **kw)
    assert resumed.finished and resumed.steps_done == full.steps_done
    assert _leaves_equal(resumed.state, full.state)
    for k in full.curve_sums:
        np.testing.assert_array_equal(resumed.curve_sums[k], full.curve_sums[k])
    # seeds differ from each other
    p = jax.tree.leaves(full.policy_params())[0]
    assert not np.array_equal(np.asarray(p[0]), np.asarray(p[1]))


def test_checkpoint_mismatch_and_foreign_file_are_refused(tmp_path):
    env, cfg = _env("sac"), make_config("sac", TINY["sac"])
    ck = str(tmp_path / "ck.npz")
    runner.train("sac", env, env.default_params(), [3, 7], 192, cfg, **KW, checkpoint_path=ck, max_chunks=1)
    other = make_config("sac", {**TINY["sac"], "lr": 1e-3})
    with pytest.raises(ValueError, match="configs do not match"):
        runner.train("sac", env, env.default_params(), [3, 7], 192, other, **KW, checkpoint_path=ck)
    with pytest.raises(ValueError, match=r"other env params \(run 0, g: 10.0 there, 9.0 now\)"):
        runner.train("sac", env, PendulumParams(g=9.0), [3, 7], 192, cfg, **KW, checkpoint_path=ck)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a readable checkpoint"):
        runner.train("sac", env, env.default_params(), [1], 64, cfg, checkpoint_path=str(bad))


def test_traced_settings_are_per_run_in_one_program():
    """Runs that differ only in traced settings train in one program, each with its own values."""
    env = _env("sac")
    a = make_config("sac", TINY["sac"])
    b = make_config("sac", {**TINY["sac"], "lr": 1e-3, "n_step": 3, "tau": 0.02, "autotune_alpha": True})
    assert static_config(sac, a) == static_config(sac, b)

    def actor(cfgs):
        return jax.device_get(runner.train("sac", env, env.default_params(), [7, 7], 192, cfgs, **KW).policy_params())

    ab, aa, ba = actor([a, b]), actor([a, a]), actor([b, a])
    first = lambda tree, i: jax.tree.map(lambda x: x[i], tree)  # noqa: E731
    assert _leaves_equal(first(ab, 0), first(aa, 0))      # run 0 does not see run 1's settings
    # Nor its own position in the batch, up to rounding: XLA:CPU may vectorise a lane differently from
    # another (AVX2: 1e-7 after these 152 updates, AVX-512: bit-identical), while the settings move the
    # weights by ~0.1; both bounds leave a factor of 100.
    position = _max_abs_diff(first(ab, 1), first(ba, 0))
    settings = _max_abs_diff(first(ab, 0), first(ab, 1))
    assert position < 1e-4 < 1e-2 < settings
    with pytest.raises(ValueError, match="static field"):
        runner.train("sac", env, env.default_params(), [1, 2], 64, [a, make_config("sac", {**TINY["sac"],
                                                                                      "batch_size": 4})], **KW)


def test_runs_trained_in_groups_equal_runs_trained_alone():
    """Grouping runs (one program per group, groups one after the other) does not mix them up."""
    if jax.local_device_count() > 1:        # a CLI test in this process started JAX with one device per core
        pytest.skip("runs are grouped only on one host device; this process has several")
    env, cfg = _env("dqn"), make_config("dqn", TINY["dqn"])
    grouped = runner.train("dqn", env, env.default_params(), [4, 5, 6], 128, cfg, group_size=1, **KW)
    alone = runner.train("dqn", env, env.default_params(), [5], 128, cfg, **KW)
    assert _leaves_equal(jax.tree.map(lambda x: x[1:2], grouped.state), alone.state)
    np.testing.assert_array_equal(grouped.curve_sums["episode_return"][1:2], alone.curve_sums["episode_return"])


def test_snapshot_equals_shorter_run():
    env, cfg = _env("dqn"), make_config("dqn", TINY["dqn"])
    long = runner.train("dqn", env, env.default_params(), [1, 2], 192, cfg, snapshot_steps=(96,), **KW)
    short = runner.train("dqn", env, env.default_params(), [1, 2], 96, cfg, **KW)
    assert _leaves_equal(long.snapshots[96], short.policy_params())
    with pytest.raises(ValueError, match="snapshot_steps"):
        runner.train("dqn", env, env.default_params(), [1], 192, cfg, snapshot_steps=(50,), **KW)


def test_workers_train_resume_and_match_an_uninterrupted_worker_run(tmp_path):
    env, cfg = _env("ppo"), make_config("ppo", TINY["ppo"])
    kw = dict(KW, workers=2, snapshot_steps=(64,))
    full = runner.train("ppo", env, env.default_params(), [3, 7, 9], 192, cfg, **kw)
    assert full.finished and full.curve_sums["count"].shape == (3, 6) and 64 in full.snapshots
    ck = str(tmp_path / "ck.npz")
    part = runner.train("ppo", env, env.default_params(), [3, 7, 9], 192, cfg, checkpoint_path=ck, max_chunks=1, **kw)
    assert not part.finished
    resumed = runner.train("ppo", env, env.default_params(), [3, 7, 9], 192, cfg, checkpoint_path=ck, **kw)
    assert _leaves_equal(resumed.state, full.state)
    assert _leaves_equal(resumed.snapshots[64], full.snapshots[64])


@pytest.mark.parametrize("algo", ["sac", "dqn"])
def test_uneven_worker_split_moves_a_run_halfway_and_matches_one_process(algo, monkeypatch):
    """3 runs on 2 workers: the first worker's third run moves to the second worker after half the
    chunks (McNaughton); states, curves and snapshots equal an in-process run's to float rounding (the
    batched kernels round differently for other run counts)."""
    env, cfg = _env(algo), make_config(algo, TINY[algo])
    seeds, kw = [3, 7, 9], dict(KW, snapshot_steps=(256,))
    jobs = plan_jobs(3, 2, 0, None, 6, None)
    assert [(list(j.runs), j.max_chunks, j.move_to) for j in jobs] == [([0, 1], 3, 1), ([2], None, None)]
    assert [j.max_chunks for j in plan_jobs(3, 2, 0, None, 5, None)] == [None, None]   # too few chunks
    assert [j.max_chunks for j in plan_jobs(4, 2, 0, None, 6, None)] == [None, None]   # even split
    assert [j.max_chunks for j in plan_jobs(3, 2, 0, None, 6, 1)] == [1, 1]           # user's max_chunks
    assert [j.max_chunks for j in plan_jobs(3, 2, 0, None, 6, None, 2048)] == [None, None]  # PPO
    started = []
    real_start = start_worker
    monkeypatch.setattr(parallel, "start_worker", lambda spec, *a: started.append(
        (spec["seeds"], spec["windows_done"])) or real_start(spec, *a))
    moved = runner.train(algo, env, env.default_params(), seeds, 384, cfg, workers=2, **kw)
    assert sorted(started) == [([3], 6), ([3, 7], 0), ([7], 6), ([9], 0)]
    alone = runner.train(algo, env, env.default_params(), seeds, 384, cfg, workers=1, **kw)
    assert moved.finished and moved.steps_done == alone.steps_done == 384
    assert _leaves_close(moved.state, alone.state)
    assert _leaves_close(moved.snapshots[256], alone.snapshots[256])
    assert _leaves_close(moved.curve_sums, alone.curve_sums)


def test_an_idle_worker_takes_half_the_runs_of_a_slowed_one_and_results_do_not_change(monkeypatch):
    """Work stealing: the worker on the first core is slowed after every chunk (as by another process);
    the second finishes its one run, asks the first to stop at a chunk boundary and trains one of its two
    runs from there. Every run ends where an in-process run ends, to float rounding."""
    env, cfg = _env("ppo"), make_config("ppo", TINY["ppo"])
    seeds, kw = [3, 7, 9], dict(curve_every=32, checkpoint_every=32)
    core0 = sorted(os.sched_getaffinity(0))[0]
    # 1 s per chunk on the first core: its 12 chunks take ≥ 12 s, so the second worker finishes its one run well
    # before even when the test suite's other process shares its core (at 0.4 s it sometimes did not, in CI)
    monkeypatch.setenv("PIEZONAV_WORKER_CHUNK_DELAY", f"{core0}:1.0")
    monkeypatch.setattr(parallel, "STEAL_MIN_S", 0.5)
    started = []
    real_start = start_worker
    monkeypatch.setattr(parallel, "start_worker", lambda spec, *a: started.append(
        (spec["seeds"], spec["windows_done"])) or real_start(spec, *a))
    stolen = runner.train("ppo", env, env.default_params(), seeds, 384, cfg, workers=2, **kw)
    first, later = started[:2], started[2:]
    assert sorted(first) == [([3, 7], 0), ([9], 0)]
    assert sorted(s for s, _ in later) == [[3], [7]] and len({w for _, w in later}) == 1   # split at one boundary
    assert 0 < later[0][1] < 12
    monkeypatch.delenv("PIEZONAV_WORKER_CHUNK_DELAY")
    alone = runner.train("ppo", env, env.default_params(), seeds, 384, cfg, workers=1, **kw)
    assert stolen.finished and stolen.steps_done == alone.steps_done == 384
    assert _leaves_close(stolen.state, alone.state) and _leaves_close(stolen.curve_sums, alone.curve_sums)


def test_the_victim_is_the_busiest_job_that_can_give_runs_away():
    jobs = [Job(range(0, 3), 0, 0, None, None), Job(range(3, 5), 1, 0, None, None),
            Job(range(5, 6), 2, 0, None, None), Job(range(6, 8), 3, 0, None, None, move_to=2)]
    running = {0: 0, 1: 1, 2: 2, 3: 3}
    pick = lambda left, idle=4, min_s=30.0: pick_victim(jobs, running, idle, left, min_s)  # noqa: E731
    assert pick({0: 100.0, 1: 200.0, 2: 900.0, 3: 900.0}) == 1        # 2: one run; 3: a move is planned already
    assert pick({0: 100.0, 1: 20.0}) == 0 and pick({0: 29.0, 1: 20.0}) is None     # not worth a restart
    assert pick({0: 100.0}, idle=0) is None and pick({}) is None          # not from itself; no estimate yet
    running.pop(0)
    assert pick({0: 100.0, 1: 50.0}) == 1                                 # only running jobs
    # the idle slot takes as many runs as makes both finish together
    assert runs_to_move(4, None, None) == 2 and runs_to_move(3, None, 1.0) == 1
    assert runs_to_move(3, 2.0, 1.0) == 2          # busy slot half as fast: it keeps one run
    assert runs_to_move(4, 1.0, 1.0) == 2 and runs_to_move(2, 1.0, 9.0) == 1
    assert runs_to_move(6, 1.0, 5.0) == 1          # the idle slot is 5× slower: it takes one


def _leaves_close(a, b) -> bool:
    """Equal to the rounding of another batch position after a few hundred updates (Adam's moments of the
    10-step SAC critics differ by up to 4e-4 relative on AVX2); a run restarted from a wrong state, or
    another run's, differs by ≥ 1e-2."""
    return all(np.allclose(np.asarray(x, np.float64), np.asarray(y, np.float64), rtol=1e-3, atol=1e-4)
               for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True))


def test_vmap_over_env_params_and_curves():
    env, cfg = _env("sac"), make_config("sac", TINY["sac"])
    params = [PendulumParams(g=10.0), PendulumParams(g=0.0)]
    res = runner.train("sac", env, params, [5, 5], 400, cfg, curve_every=200, checkpoint_every=400)
    c = res.curves()
    assert c["episode_return"].shape == (2, 2) and list(c["env_steps"]) == [200, 400]
    assert np.all(c["episodes"] == 1)
    # same seed, different gravity → different experience
    assert not np.allclose(c["episode_return"][0], c["episode_return"][1])


def test_evaluation_deterministic_and_offset():
    env, cfg = _env("dqn"), make_config("dqn", TINY["dqn"])
    res = runner.train("dqn", env, env.default_params(), [1, 2], 192, cfg, **KW)
    a = evaluate("dqn", cfg, env, res.policy_params(), env.default_params(), res.seeds, episodes=6)
    b = evaluate("dqn", cfg, env, res.policy_params(), env.default_params(), res.seeds, episodes=6)
    assert a["episode_return"].shape == (2, 6)
    np.testing.assert_array_equal(a["episode_return"], b["episode_return"])
    s = summarize_evaluation(a, res.seeds)
    assert [r["seed"] for r in s["per_seed"]] == [1, 2] and "success" in s["mean"]
    v = [r["episode_return"] for r in s["per_seed"]]
    assert s["std"]["episode_return"] == pytest.approx(float(np.std(v, ddof=1)))    # sample std


@pytest.mark.parametrize("algo", ["sac", "ppo", "dqn"])
def test_policy_save_load_and_onnx_matches_jax(tmp_path, algo):
    env = _env(algo)
    cfg = make_config(algo, TINY[algo])
    res = runner.train(algo, env, env.default_params(), [3, 7], 192, cfg, **KW)
    params = jax.tree.map(lambda x: np.asarray(x[0]), res.policy_params())
    pol = Policy(algo, cfg, EnvSpec.of(env), params)
    path = str(tmp_path / "p.npz")
    save_policy(path, pol)
    loaded = load_policy(path)
    obs = np.random.default_rng(0).normal(size=(32, env.observation_size)).astype(np.float32)
    np.testing.assert_array_equal(loaded.act(obs), pol.act(obs))
    pytest.importorskip("onnx")
    pytest.importorskip("onnxruntime")
    sess = onnx_session(to_onnx(loaded))
    out = sess.run(None, {"obs": obs})[0]
    if algo == "dqn":
        np.testing.assert_array_equal(out, pol.act(obs))
    else:
        np.testing.assert_allclose(out, pol.act(obs), atol=1e-5)
        assert np.all(np.abs(out) <= 1.0)


def test_run_dir_train_resume_skip_and_refusals(tmp_path):
    env, cfg = _env("sac"), make_config("sac", TINY["sac"])
    run = str(tmp_path / "run")
    kw = dict(env_spec={"name": "pendulum", "params": {}}, **KW, eval_episodes=6)
    out = rundir.train_run(run, "sac", env, env.default_params(), [1, 2], 192, cfg, max_chunks=1, **kw)
    assert out["status"] == "partial"
    with pytest.raises(ValueError, match="incomplete"):
        rundir.load_result(run, env, env.default_params())
    out = rundir.train_run(run, "sac", env, env.default_params(), [1, 2], 192, cfg, **kw)
    assert out["status"] == "trained" and len(out["metrics"]["per_seed"]) == 2
    assert {"checkpoint.npz", "config.json", "curves.json", "metrics.json", "policies", "progress.csv"} <= set(os.listdir(run))
    rows = open(os.path.join(run, "progress.csv")).read().splitlines()
    assert rows[0].split(",") == list(rundir.PROGRESS_COLUMNS) and len(rows) == 1 + 2 * 6   # 2 seeds × 6 points
    assert [int(r.split(",")[1]) for r in rows[1:7]] == [32, 64, 96, 128, 160, 192]
    if importlib.util.find_spec("tensorboardX"):     # the optional `tensorboard` extra
        assert sorted(os.listdir(os.path.join(run, "tb"))) == ["seed_1", "seed_2"]
    assert rundir.train_run(run, "sac", env, env.default_params(), [1, 2], 192, cfg, **kw)["status"] == "done"
    with pytest.raises(ValueError, match="different run"):
        rundir.train_run(run, "sac", env, env.default_params(), [1, 3], 192, cfg, **kw)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("hello")
    with pytest.raises(ValueError, match="not a piezonav run directory"):
        rundir.train_run(str(foreign), "sac", env, env.default_params(), [1], 192, cfg, **kw)
    (foreign / "config.json").write_text('{"format": "something-else"}')
    with pytest.raises(ValueError, match="not a piezonav agents run"):
        rundir.read_config(str(foreign))
    m = rundir.evaluate_run(run, env, env.default_params(), episodes=6)
    assert m["per_seed"] == out["metrics"]["per_seed"]
