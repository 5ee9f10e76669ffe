"""A functional, fixed-capacity replay buffer (ring buffer over a pytree of arrays).

Every field has a leading ``capacity`` axis; ``add`` writes one transition at ``pos`` and wraps
around; ``sample`` draws indices uniformly, with replacement, from the filled part. Pure functions,
jit/vmap-able.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class Transition:
    obs: jnp.ndarray
    action: jnp.ndarray
    reward: jnp.ndarray
    next_obs: jnp.ndarray       # final_obs of the finished episode where done (bootstrapping target)
    terminated: jnp.ndarray     # 1.0 only on true termination; truncation still bootstraps


@struct.dataclass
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


def replay_sample(buf: ReplayBuffer, key, batch_size: int) -> Any:
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buf.size, 1))
    return jax.tree.map(lambda d: d[idx], buf.data)
