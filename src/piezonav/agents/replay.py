"""A functional, fixed-capacity replay buffer (ring buffer over a pytree of arrays).

Every field has a leading ``capacity`` axis; ``add`` writes one transition at ``pos`` and wraps
around; ``sample`` draws indices uniformly, with replacement, from the filled part. ``sample_nstep``
reads the transitions that follow each drawn one (the buffer holds one env's stream in order) and folds
up to n of them into an n-step transition. Pure functions, jit/vmap-able.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from piezonav.pytrees import pytree_dataclass


@pytree_dataclass
class Transition:
    obs: jnp.ndarray
    action: jnp.ndarray
    reward: jnp.ndarray
    next_obs: jnp.ndarray       # final_obs of the finished episode where done (bootstrapping target)
    terminated: jnp.ndarray     # 1.0 only on true termination; truncation still bootstraps
    done: jnp.ndarray           # 1.0 where the episode ended here (terminated or truncated)


@pytree_dataclass
class NStepBatch:
    obs: jnp.ndarray            # s_i
    action: jnp.ndarray         # a_i
    reward: jnp.ndarray         # Σ_{k<m} γ^k r_{i+k}
    next_obs: jnp.ndarray       # s'_{i+m-1}, the state to bootstrap from
    terminated: jnp.ndarray     # terminated flag of transition i+m-1
    discount: jnp.ndarray       # γ^m


@pytree_dataclass
class ReplayBuffer:
    data: Any
    pos: jnp.ndarray
    size: jnp.ndarray

    @property
    def capacity(self) -> int:
        return jax.tree.leaves(self.data)[0].shape[0]


def replay_init(example: Any, capacity: int) -> ReplayBuffer:
    """Empty buffer shaped like ``example`` (one transition), ``capacity`` slots."""
    if capacity <= 0:
        raise ValueError(f"replay capacity must be > 0, got {capacity}")
    data = jax.tree.map(lambda x: jnp.zeros((capacity, *jnp.shape(x)), jnp.asarray(x).dtype), example)
    return ReplayBuffer(data=data, pos=jnp.int32(0), size=jnp.int32(0))


def replay_add(buf: ReplayBuffer, item: Any) -> ReplayBuffer:
    cap = buf.capacity
    data = jax.tree.map(lambda d, x: d.at[buf.pos].set(x), buf.data, item)
    return ReplayBuffer(data=data, pos=(buf.pos + 1) % cap, size=jnp.minimum(buf.size + 1, cap))


def _index(positions, n):
    """Indices in [0, n) (n ≥ 1) at ``positions`` in [0, 1): uniform ones give uniform indices."""
    return jnp.minimum((positions * n).astype(jnp.int32), n - 1)


def replay_sample(buf: ReplayBuffer, key, batch_size: int) -> Any:
    idx = _index(jax.random.uniform(key, (batch_size,)), jnp.maximum(buf.size, 1))
    return jax.tree.map(lambda d: d[idx], buf.data)


def replay_sample_nstep(buf: ReplayBuffer, key, batch_size: int, window: int, gamma, n_step=None) -> NStepBatch:
    """``batch_size`` n-step transitions drawn uniformly (:func:`replay_sample_nstep_at` at uniform positions)."""
    return replay_sample_nstep_at(buf, jax.random.uniform(key, (batch_size,)), window, gamma, n_step)


def replay_sample_nstep_at(buf: ReplayBuffer, positions, window: int, gamma, n_step=None) -> NStepBatch:
    """The n-step transitions at ``positions`` in [0, 1) along a buffer holding one env's transitions in time
    order (0 = the oldest stored), one per position; uniform positions sample the buffer uniformly.

    From the transition i at a position, the fold runs over i … i+m−1 with m ≤ ``n_step`` ≤ ``window``: it
    stops after the first transition that ends an episode (``done``) and at the newest transition stored.
    The bootstrap state is the last folded transition's ``next_obs`` with weight γ^m; a terminated last
    transition does not bootstrap (the caller multiplies by 1 − terminated). ``window`` (static) is how
    many transitions are read; ``n_step`` (traced, default ``window``) how many may be folded, so runs
    with different n share one program. ``n_step = 1`` is the one-step transition.
    """
    if window < 1:
        raise ValueError(f"n-step window = {window} is invalid; allowed: >= 1")
    n_step = window if n_step is None else n_step
    cap = buf.capacity
    oldest = (buf.pos - buf.size) % cap
    batch_size = positions.shape[0]
    j = _index(positions, jnp.maximum(buf.size, 1))                                    # logical, 0 = oldest
    ks = jnp.arange(window)
    idx = (oldest + j[:, None] + ks[None, :]) % cap                                    # (batch, window)
    available = ((j[:, None] + ks[None, :]) < jnp.maximum(buf.size, 1)) & (ks[None, :] < n_step)
    done = buf.data.done[idx] > 0
    ended_before = jnp.cumsum(done, axis=1) - done                                      # dones strictly before k
    include = available & (ended_before == 0)                                           # a prefix, k = 0 always
    m = jnp.sum(include, axis=1)
    last = idx[jnp.arange(batch_size), m - 1]
    gamma = jnp.asarray(gamma, jnp.float32)
    reward = jnp.sum(jnp.where(include, buf.data.reward[idx] * gamma ** ks[None, :], 0.0), axis=1)
    first = idx[:, 0]
    return NStepBatch(obs=buf.data.obs[first], action=buf.data.action[first], reward=reward,
                      next_obs=buf.data.next_obs[last], terminated=buf.data.terminated[last],
                      discount=gamma ** m.astype(jnp.float32))
