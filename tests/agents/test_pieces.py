"""Unit tests for the agent pieces: squashed Gaussian, GAE, ε schedule, targets, replay, bootstrapping."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.stats import norm

from piezonav.agents import dqn, ppo, sac
from piezonav.agents.common import updates_before
from piezonav.agents.networks import (
    BF16_WEIGHT_GRAD_MIN_WIDTH,
    MLP,
    dense,
    gaussian_log_prob,
    open_uniform,
    squashed_gaussian,
    squashed_gaussian_log_prob,
    standard_normal,
    tanh_log_det_jacobian,
)
from piezonav.agents.reference_envs import CartPole, CartPoleParams, Pendulum, PendulumParams
from piezonav.agents.registry import static_config
from piezonav.agents.replay import NStepBatch, Transition, replay_add, replay_init, replay_sample, replay_sample_nstep
from piezonav.agents.runner import init_run

# ── squashed Gaussian ───────────────────────────────────────────────────────────────────────────

@pytest.mark.parametrize("mu,log_std", [(0.3, -0.2), (-1.2, 0.5), (0.0, -2.0)])
def test_squashed_log_prob_matches_numerical_density(mu, log_std):
    """exp(log π(a)) equals dF/da of the squashed CDF F(a) = Φ((atanh a − μ)/σ) (central differences)."""
    sigma = np.exp(log_std)
    a = np.linspace(-0.97, 0.97, 41)
    h = 1e-6
    cdf = lambda x: norm.cdf((np.arctanh(x) - mu) / sigma)  # noqa: E731
    ref = (cdf(a + h) - cdf(a - h)) / (2 * h)
    ours = np.exp(np.asarray(squashed_gaussian_log_prob(jnp.asarray(a)[:, None], jnp.float32(mu),
                                                        jnp.float32(log_std)), np.float64))
    np.testing.assert_allclose(ours, ref, rtol=2e-3, atol=1e-6)


def test_squashed_density_integrates_to_interval_probability():
    mu, log_std = np.array([0.4, -0.7]), np.array([-0.3, 0.2])
    grid = np.linspace(-0.999, 0.999, 4001)
    for d in range(2):
        p = np.exp(np.asarray(squashed_gaussian_log_prob(jnp.asarray(grid)[:, None], mu[d], log_std[d])))
        integral = np.trapezoid(p, grid)
        ref = norm.cdf((np.arctanh(0.999) - mu[d]) / np.exp(log_std[d])) - norm.cdf(
            (np.arctanh(-0.999) - mu[d]) / np.exp(log_std[d]))
        assert integral == pytest.approx(ref, abs=2e-3)


def test_sample_log_prob_is_sum_over_dims_and_consistent():
    key = jax.random.PRNGKey(0)
    mean, log_std = jnp.array([[0.1, -0.5, 1.0]] * 256), jnp.array([[-0.5, 0.0, -1.0]] * 256)
    a, logp = squashed_gaussian(mean, log_std, standard_normal(open_uniform(key, mean.shape)))
    assert a.shape == (256, 3) and logp.shape == (256,)
    assert float(jnp.max(jnp.abs(a))) < 1.0
    ok = jnp.all(jnp.abs(a) < 0.999, axis=-1)
    ref = squashed_gaussian_log_prob(a, mean, log_std)
    np.testing.assert_allclose(np.asarray(logp)[ok], np.asarray(ref)[ok], rtol=1e-3, atol=1e-3)


def test_open_uniform_is_open_and_standard_normal_matches_jax():
    """The draws avoid ±1 (erfinv(±1) = ±∞) and √2·erfinv(u) is jax.random.normal's own transform."""
    u = open_uniform(jax.random.PRNGKey(0), (200_000,))
    assert float(jnp.min(u)) > -1.0 and float(jnp.max(u)) < 1.0
    z = np.asarray(standard_normal(u), np.float64)
    assert np.all(np.isfinite(z))
    assert abs(z.mean()) < 0.01 and abs(z.std() - 1.0) < 0.01
    edge = standard_normal(jnp.asarray([np.nextafter(np.float32(-1), np.float32(0)), 0.0]))
    assert np.all(np.isfinite(np.asarray(edge))) and float(edge[1]) == 0.0
    grid = jnp.linspace(-0.99, 0.99, 101)
    np.testing.assert_allclose(np.asarray(standard_normal(grid)), norm.ppf((np.asarray(grid) + 1) / 2), rtol=1e-4,
                               atol=1e-5)


@pytest.mark.parametrize("n_in,n_out", [(17, 128), (128, 128), (128, 6), (4, 8)])
def test_mlp_init_kernels_are_orthogonal_times_gain(n_in, n_out):
    """Orthogonal init: KᵀK = g²I for tall kernels, KKᵀ = g²I for wide ones; zero biases."""
    net = MLP(out=n_out, hidden=(), out_scale=0.7)
    k = np.asarray(net.init(jax.random.PRNGKey(1), jnp.zeros(n_in))["params"]["Dense_0"]["kernel"], np.float64)
    gram = k.T @ k if n_in >= n_out else k @ k.T
    np.testing.assert_allclose(gram, 0.49 * np.eye(min(n_in, n_out)), atol=1e-5)
    assert not np.any(np.asarray(net.init(jax.random.PRNGKey(1), jnp.zeros(n_in))["params"]["Dense_0"]["bias"]))


def test_mlp_init_layers_have_their_shapes_gains_and_own_draws():
    deep = MLP(out=3, hidden=(16, 16)).init(jax.random.PRNGKey(2), jnp.zeros(16))["params"]
    assert [deep[f"Dense_{i}"]["kernel"].shape for i in range(3)] == [(16, 16), (16, 16), (16, 3)]
    k0, k1 = (np.asarray(deep[f"Dense_{i}"]["kernel"], np.float64) for i in range(2))
    np.testing.assert_allclose(k1.T @ k1, 2.0 * np.eye(16), atol=1e-5)                  # hidden gain √2
    assert np.abs(k0 - k1).max() > 0.1                  # same shape, different parts of the one draw


@pytest.mark.parametrize("dtype", ["bfloat16", "bfloat16_all"])
@pytest.mark.parametrize("n_in,n_out", [(20, 128), (128, 128), (128, 6), (128, 1)])
def test_bf16_dense_gradients(n_in, n_out, dtype):
    """The bf16 layers' backward pass: close to float32 autodiff, and the weight gradient is exactly the
    product of the float32 inputs (``bfloat16``, and ``bfloat16_all`` in layers narrower than the
    threshold) or of the bf16-rounded inputs (``bfloat16_all``: the identity transpose loses nothing),
    summed over leading axes, or per run under vmap."""
    kx, kw, kc = jax.random.split(jax.random.PRNGKey(3), 3)
    x = jax.random.normal(kx, (2, 64, n_in))           # a leading axis, as the twin critics have
    w = jax.random.normal(kw, (n_in, n_out)) / np.sqrt(n_in)
    b = jnp.linspace(-0.5, 0.5, n_out)
    ct = jax.random.normal(kc, (2, 64, n_out))

    def grads(dtype, x, ct):
        return jax.grad(lambda x, w, b: jnp.sum(dense(x, w, b, dtype) * ct), argnums=(0, 1, 2))(x, w, b)

    for a, r in zip(grads(dtype, x, ct), grads("float32", x, ct), strict=True):
        a, r = np.asarray(a, np.float64), np.asarray(r, np.float64)
        assert np.linalg.norm(a - r) <= 1e-2 * np.linalg.norm(r)
    rounded = dtype == "bfloat16_all" and min(n_in, n_out) >= BF16_WEIGHT_GRAD_MIN_WIDTH
    q = (lambda v: np.asarray(v.astype(jnp.bfloat16), np.float64)) if rounded else (lambda v: np.asarray(v, np.float64))
    exact = np.einsum("tni,tnj->ij", q(x), q(ct))
    dw = np.asarray(grads(dtype, x, ct)[1], np.float64)
    np.testing.assert_allclose(dw, exact, rtol=1e-5, atol=1e-5 * np.abs(exact).max())
    per_run = np.asarray(jax.vmap(lambda x, ct: grads(dtype, x, ct)[1])(x, ct), np.float64)
    for t in range(2):
        ref = np.einsum("ni,nj->ij", q(x[t]), q(ct[t]))
        np.testing.assert_allclose(per_run[t], ref, rtol=1e-5, atol=1e-5 * np.abs(ref).max())


def test_tanh_jacobian_stable_for_large_inputs():
    u = jnp.array([[0.0], [3.0], [20.0], [-20.0]])
    out = np.asarray(tanh_log_det_jacobian(u))
    assert np.all(np.isfinite(out))
    np.testing.assert_allclose(out[:2], np.log(1 - np.tanh([0.0, 3.0]) ** 2), rtol=1e-5)
    assert out[2] == pytest.approx(2 * (np.log(2) - 20.0), rel=1e-5)


def test_gaussian_log_prob_matches_scipy():
    x, m, ls = np.array([0.3, -1.0]), np.array([0.0, 0.5]), np.array([-0.5, 0.2])
    ref = norm.logpdf(x, m, np.exp(ls)).sum()
    assert float(gaussian_log_prob(jnp.asarray(x), jnp.asarray(m), jnp.asarray(ls))) == pytest.approx(ref, rel=1e-5)


# ── GAE ─────────────────────────────────────────────────────────────────────────────────────────

def test_gae_hand_computed_with_truncation_and_termination():
    # step 2 is a truncation (bootstrap from V(final_obs) = 9.0), step 3 a termination (no bootstrap)
    r = jnp.array([1.0, 2.0, 3.0, 4.0])
    v = jnp.array([0.5, 0.4, 0.3, 0.2])
    nv = jnp.array([0.4, 0.3, 9.0, 0.1])
    term = jnp.array([0, 0, 0, 1])
    done = jnp.array([0, 0, 1, 1])
    adv, ret = ppo.gae(r, v, nv, term, done, gamma=0.9, lam=0.8)
    # δ = [1+.36-.5, 2+.27-.4, 3+8.1-.3, 4-.2] = [0.86, 1.87, 10.8, 3.8];  γλ = 0.72
    expected = np.array([0.86 + 0.72 * (1.87 + 0.72 * 10.8), 1.87 + 0.72 * 10.8, 10.8, 3.8])
    np.testing.assert_allclose(np.asarray(adv), [7.80512, 9.646, 10.8, 3.8], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(adv), expected, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(ret), expected + np.asarray(v), rtol=1e-6)


def test_gae_batched_over_envs():
    T, N = 5, 3
    k = jax.random.split(jax.random.PRNGKey(1), 3)
    r, v, nv = (jax.random.normal(kk, (T, N)) for kk in k)
    done = jnp.zeros((T, N))
    adv, _ = ppo.gae(r, v, nv, done, done, 0.99, 0.95)
    for n in range(N):
        a1, _ = ppo.gae(r[:, n], v[:, n], nv[:, n], done[:, n], done[:, n], 0.99, 0.95)
        np.testing.assert_allclose(np.asarray(adv[:, n]), np.asarray(a1), rtol=1e-6)


# ── PPO: correlated exploration noise ─────────────────────────────────────────────────────────

def _autocorrelation(x, lag):
    x = x - x.mean(axis=0)
    return float(np.sum(x[lag:] * x[:-lag]) / np.sum(x * x))


@pytest.mark.parametrize("rho", [0.5, 0.9])
def test_correlated_noise_is_a_unit_variance_ar1_process(rho):
    """Started stationary, ε_t = ρ·ε_{t−1} + √(1 − ρ²)·ξ_t keeps variance 1 and has autocorrelation ρ^k at lag k."""
    white = jax.random.normal(jax.random.PRNGKey(3), (100_000, 4))
    eps0 = jax.random.normal(jax.random.PRNGKey(4), (4,))
    _, eps = jax.lax.scan(lambda e, w: (ppo.correlated_noise(e, w, rho),) * 2, eps0, white)
    eps = np.asarray(eps)
    assert eps.var(axis=0) == pytest.approx(np.ones(4), abs=0.05)
    for lag in (1, 2, 5):
        assert _autocorrelation(eps, lag) == pytest.approx(rho**lag, abs=0.02)


def test_uncorrelated_noise_is_the_white_draw_exactly():
    white = jax.random.normal(jax.random.PRNGKey(5), (64, 3))
    prev = jax.random.normal(jax.random.PRNGKey(6), (64, 3))
    np.testing.assert_array_equal(np.asarray(ppo.correlated_noise(prev, white, 0.0)), np.asarray(white))


@pytest.mark.parametrize("rho", [0.0, 0.8])
def test_ppo_rollout_explores_with_the_configured_correlation(rho):
    """The rollout's actions deviate from the policy mean by σ·ε with ε of unit variance and lag-1 correlation ρ,
    and the logged log-probability is that of the marginal N(mean, σ²)."""
    env = Pendulum()
    p = env.default_params()
    cfg = dataclasses.replace(ppo.PPOConfig(hidden=(8,), num_envs=32, num_steps=1024, num_minibatches=8),
                              noise_correlation=rho)
    s = init_run("ppo", cfg, env, jax.random.PRNGKey(2), p)
    _, traj = ppo.rollout(static_config(ppo, cfg), env, s, p)
    mean = np.asarray(ppo._mean(cfg, env, s.params["actor"], traj["obs"]))
    sigma = np.exp(cfg.log_std)
    eps = (np.asarray(traj["action"]) - mean) / sigma                   # (T, envs, actions)
    assert eps[100:].var() == pytest.approx(1.0, abs=0.1)
    assert _autocorrelation(eps[100:].reshape(len(eps) - 100, -1), 1) == pytest.approx(rho, abs=0.05)
    np.testing.assert_allclose(np.asarray(traj["logp"]), norm.logpdf(eps * sigma, scale=sigma).sum(-1), rtol=1e-4)


# ── DQN: ε schedule, target copies, TD target ──────────────────────────────────────────────────

def test_epsilon_schedule_paper_values():
    hp = dqn.hyperparams(dqn.DQNConfig())
    assert float(dqn.epsilon(hp, 0)) == pytest.approx(1.0)
    assert float(dqn.epsilon(hp, 1000)) == pytest.approx(0.9997**1000, rel=1e-4)
    n_floor = int(np.ceil(np.log(0.05) / np.log(0.9997)))  # ≈ 9,985 updates
    assert float(dqn.epsilon(hp, n_floor - 50)) > 0.05
    assert float(dqn.epsilon(hp, n_floor + 1)) == pytest.approx(0.05)
    assert float(dqn.epsilon(hp, 10**6)) == pytest.approx(0.05)


def _stepper(mod, cfg, env, params):
    """Jitted single-run ``iteration``; call as ``step(state, t)`` with the env-step count ``t``."""
    return jax.jit(lambda st, t: mod.iteration(static_config(mod, cfg), env, st, params, t))


def _tiny_dqn():
    return dqn.DQNConfig(hidden=(8,), buffer_size=32, batch_size=4, warmup_steps=6, target_update_every=3)


def _same(a, b) -> bool:
    return jax.tree.all(jax.tree.map(lambda x, y: bool(jnp.array_equal(x, y)), a, b))


def test_dqn_updates_start_after_warmup_and_target_copies_every_n():
    cfg, env = _tiny_dqn(), CartPole()
    p = env.default_params()
    s = init_run("dqn", cfg, env, jax.random.PRNGKey(0), p)
    step = _stepper(dqn, cfg, env, p)
    q0, prev_target = s.q_params, s.target_params
    for t in range(15):
        prev_q = s.q_params
        s = step(s, t)[0]
        n = t + 1                                   # env steps taken
        assert _same(s.q_params, prev_q) == (n < dqn.updates_start(cfg))     # one update per step once warm
        if n % cfg.target_update_every == 0:
            assert _same(s.target_params, s.q_params)
        else:
            assert _same(s.target_params, prev_target)
        prev_target = s.target_params
    assert not _same(s.q_params, q0)


@pytest.mark.parametrize("algo", ["dqn", "sac"])
@pytest.mark.parametrize("every", [1, 3])
def test_updates_happen_every_update_every_steps_once_warm(algo, every):
    """With ``update_every = k`` the learner changes exactly on env steps n = t + 1 ≥ start with n ≡ 0 (mod k),
    and DQN's ε decays per update done, not per env step."""
    mod = {"dqn": dqn, "sac": sac}[algo]
    env = CartPole() if algo == "dqn" else Pendulum()
    cfg = dataclasses.replace(_tiny_dqn(), update_every=every) if algo == "dqn" else _tiny_sac(update_every=every)
    p = env.default_params()
    s = init_run(algo, cfg, env, jax.random.PRNGKey(1), p)
    step = _stepper(mod, cfg, env, p)
    learner = (lambda st: st.q_params) if algo == "dqn" else (lambda st: st.critic_params)
    start, updates = mod.updates_start(cfg), 0
    for t in range(16):
        if algo == "dqn":
            assert int(updates_before(cfg, t, start)) == updates
        prev = learner(s)
        s = step(s, t)[0]
        n = t + 1
        due = n >= start and n % every == 0
        assert _same(learner(s), prev) == (not due), f"env step {n}"
        updates += due
    assert updates == len([n for n in range(start, 17) if n % every == 0]) > 0


def test_update_every_is_checked():
    for bad in (0, -1, 1.5):
        with pytest.raises(ValueError, match="update_every"):
            sac.SACConfig(update_every=bad)
        with pytest.raises(ValueError, match="update_every"):
            dqn.DQNConfig(update_every=bad)


def test_dqn_td_target_bootstraps_on_truncation_only():
    cfg, env = _tiny_dqn(), CartPole()
    net = dqn.actor_network(cfg, env)
    params = net.init(jax.random.PRNGKey(0), jnp.zeros(4))
    nxt = jnp.ones((2, 4))
    b = NStepBatch(obs=nxt, action=jnp.zeros(2, jnp.int32), reward=jnp.array([1.0, 1.0]), next_obs=nxt,
                   terminated=jnp.array([0.0, 1.0]), discount=jnp.full(2, cfg.gamma))
    y = np.asarray(dqn.td_target(cfg, net, params, params, b))
    qmax = float(jnp.max(net.apply(params, nxt[0])))
    assert y[0] == pytest.approx(1.0 + cfg.gamma * qmax, rel=1e-5)
    assert y[1] == pytest.approx(1.0)


# ── SAC: Polyak targets, stored transitions bootstrap from final_obs ───────────────────────────

def _tiny_sac(**kw):
    return sac.SACConfig(hidden=(8,), buffer_size=64, batch_size=4, warmup_steps=4, **kw)


def test_sac_polyak_target_update():
    cfg, env = _tiny_sac(tau=0.02), Pendulum()
    p = env.default_params()
    s = init_run("sac", cfg, env, jax.random.PRNGKey(0), p)
    step = _stepper(sac, cfg, env, p)
    for t in range(6):
        s = step(s, t)[0]
    # make target differ from online, then one update: θ̄' = τ θ' + (1 − τ) θ̄
    s = s.replace(target_params=jax.tree.map(lambda x: x + 1.0, s.target_params))
    s2 = jax.jit(lambda st: sac.update(static_config(sac, cfg), env, st, jax.random.PRNGKey(3)))(s)
    expect = jax.tree.map(lambda new, old: cfg.tau * new + (1 - cfg.tau) * old, s2.critic_params, s.target_params)
    for a, b in zip(jax.tree.leaves(s2.target_params), jax.tree.leaves(expect), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6, atol=1e-6)
    assert not np.allclose(np.asarray(jax.tree.leaves(s2.actor_params)[0]),
                           np.asarray(jax.tree.leaves(s.actor_params)[0]))


@pytest.mark.parametrize("autotune", [False, True])
def test_sac_alpha_moves_only_when_autotuned(autotune):
    cfg, env = _tiny_sac(autotune_alpha=autotune, alpha=0.3), Pendulum()
    p = env.default_params()
    s = init_run("sac", cfg, env, jax.random.PRNGKey(0), p)
    assert float(s.log_alpha) == pytest.approx(float(np.log(0.3)))
    step = _stepper(sac, cfg, env, p)
    for t in range(8):
        s = step(s, t)[0]
    assert (float(s.log_alpha) != pytest.approx(float(np.log(0.3)))) == autotune


def test_replay_stores_final_obs_on_truncation_and_flags_termination():
    # Pendulum truncates after 3 steps: the stored next_obs is the final obs, not the reset obs,
    # and terminated stays 0 so the target bootstraps.
    cfg, env = _tiny_sac(), Pendulum()
    p = PendulumParams(max_steps=3)
    s = init_run("sac", cfg, env, jax.random.PRNGKey(0), p)
    step = _stepper(sac, cfg, env, p)
    for t in range(3):
        s, log = step(s, t)
    d = s.buffer.data
    assert float(log["count"]) == 1.0
    np.testing.assert_array_equal(np.asarray(d.next_obs[0]), np.asarray(d.obs[1]))
    assert not np.allclose(np.asarray(d.next_obs[2]), np.asarray(s.obs))    # s.obs = next episode's first
    assert np.asarray(d.terminated[:3]).tolist() == [0.0, 0.0, 0.0]
    # the final obs continues the dynamics: |θ̇| of next_obs[2] obeys the speed clip and cos²+sin²=1
    assert float(d.next_obs[2, 0] ** 2 + d.next_obs[2, 1] ** 2) == pytest.approx(1.0, rel=1e-5)

    # CartPole pushed one way terminates: terminated = 1 is stored on that transition
    cenv, cp = CartPole(), CartPoleParams()
    cd = dqn.DQNConfig(hidden=(8,), buffer_size=64, batch_size=4, warmup_steps=1000)
    st = init_run("dqn", cd, cenv, jax.random.PRNGKey(0), cp)
    dstep = _stepper(dqn, cd, cenv, cp)
    for t in range(60):
        st = dstep(st, t)[0]
    term = np.asarray(st.buffer.data.terminated[:60])
    assert term.sum() >= 1


# ── replay buffer ───────────────────────────────────────────────────────────────────────────────

def test_replay_ring_buffer_wraps_and_samples_filled_part():
    buf = replay_init({"x": jnp.float32(0)}, 5)
    for i in range(3):
        buf = replay_add(buf, {"x": jnp.float32(i)})
    samples = np.asarray(replay_sample(buf, jax.random.PRNGKey(0), 3000)["x"])
    assert set(np.unique(samples)) == {0.0, 1.0, 2.0}
    counts = np.bincount(samples.astype(int))
    assert counts.min() > 850                       # uniform: ≈ 1000 each
    for i in range(3, 7):
        buf = replay_add(buf, {"x": jnp.float32(i)})
    assert int(buf.size) == 5 and int(buf.pos) == 2
    assert sorted(np.asarray(buf.data["x"]).tolist()) == [2.0, 3.0, 4.0, 5.0, 6.0]


def _nstep_reference(stream, t, n, gamma):
    """Hand-rolled n-step fold of ``stream`` (list of dicts in time order) from index ``t``."""
    ret, m = 0.0, 0
    for k in range(n):
        if t + k >= len(stream):
            break
        tr = stream[t + k]
        ret += gamma**k * tr["reward"]
        m += 1
        if tr["done"]:
            break
    last = stream[t + m - 1]
    return ret, last["next_obs"], last["terminated"], gamma**m


@pytest.mark.parametrize("n", [1, 3, 5])
def test_replay_nstep_matches_hand_fold_across_wrap_and_episode_ends(n):
    gamma, cap = 0.9, 6
    # 9 transitions into 6 slots (wraps); episode ends at t=3 (terminated) and t=6 (truncated)
    stream = [dict(obs=float(t), action=0, reward=float(t + 1), next_obs=100.0 + t,
                   terminated=float(t == 3), done=float(t in (3, 6))) for t in range(9)]
    buf = replay_init(Transition(obs=jnp.float32(0), action=jnp.int32(0), reward=jnp.float32(0),
                                 next_obs=jnp.float32(0), terminated=jnp.float32(0), done=jnp.float32(0)), cap)
    for tr in stream:
        buf = replay_add(buf, Transition(**{k: jnp.asarray(v) for k, v in tr.items()}))
    kept = stream[-cap:]                       # what the ring buffer still holds, oldest first
    b = replay_sample_nstep(buf, jax.random.PRNGKey(1), 400, n, gamma)
    seen = set()
    for i in range(400):
        t = int(b.obs[i]) - (len(stream) - cap)
        seen.add(t)
        ret, nxt, term, disc = _nstep_reference(kept, t, n, gamma)
        assert float(b.reward[i]) == pytest.approx(ret, rel=1e-6)
        assert float(b.next_obs[i]) == nxt and float(b.terminated[i]) == term
        assert float(b.discount[i]) == pytest.approx(disc, rel=1e-6)
    assert seen == set(range(cap))             # only the filled part, all of it
    # a wider window with the fold limited to n (a traced n_step) gives the same batch
    wide = replay_sample_nstep(buf, jax.random.PRNGKey(1), 400, 8, gamma, jnp.int32(n))
    for f in ("obs", "reward", "next_obs", "terminated", "discount"):
        np.testing.assert_array_equal(np.asarray(getattr(wide, f)), np.asarray(getattr(b, f)))


def test_replay_nstep_one_step_equals_plain_transition():
    buf = replay_init(Transition(obs=jnp.float32(0), action=jnp.int32(0), reward=jnp.float32(0),
                                 next_obs=jnp.float32(0), terminated=jnp.float32(0), done=jnp.float32(0)), 8)
    for t in range(5):
        buf = replay_add(buf, Transition(obs=jnp.float32(t), action=jnp.int32(t), reward=jnp.float32(2 * t),
                                         next_obs=jnp.float32(t + 1), terminated=jnp.float32(0), done=jnp.float32(0)))
    b = replay_sample_nstep(buf, jax.random.PRNGKey(0), 50, 1, 0.99)
    np.testing.assert_array_equal(np.asarray(b.reward), 2 * np.asarray(b.obs))
    np.testing.assert_array_equal(np.asarray(b.next_obs), np.asarray(b.obs) + 1)
    np.testing.assert_allclose(np.asarray(b.discount), 0.99)
    with pytest.raises(ValueError, match="n-step window"):
        replay_sample_nstep(buf, jax.random.PRNGKey(0), 4, 0, 0.99)


def test_config_validation_names_field():
    with pytest.raises(ValueError, match="tau"):
        sac.SACConfig(tau=0.0)
    with pytest.raises(ValueError, match="num_minibatches"):
        ppo.PPOConfig(num_envs=3, num_steps=5, num_minibatches=4)
    for rho in (-0.1, 1.0, float("nan")):
        with pytest.raises(ValueError, match=r"noise_correlation .*\[0, 1\)"):
            ppo.PPOConfig(noise_correlation=rho)
    with pytest.raises(ValueError, match="eps"):
        dqn.DQNConfig(eps_end=0.5, eps_start=0.1)
    for cls in (sac.SACConfig, dqn.DQNConfig):
        with pytest.raises(ValueError, match="n_step"):
            cls(n_step=0)
        with pytest.raises(ValueError, match="n_step"):
            cls(n_step=11)                  # beyond max_n_step = 10
        with pytest.raises(ValueError, match="matmul_dtype"):
            cls(matmul_dtype="float16")
