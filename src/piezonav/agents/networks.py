"""Networks and action distributions shared by the agents.

All networks are plain ReLU MLPs (paper §3.4: 128×128). Weights use orthogonal initialisation
(gain √2 in hidden layers, a per-network gain on the output layer) as in PureJaxRL/CleanRL.
The parameter tree of an :class:`MLP` is ``{"params": {"Dense_0": {"kernel", "bias"}, ...}}``, which
is what the ONNX exporter reads.
"""

from __future__ import annotations

from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np


class MLP(nn.Module):
    """``x → [Dense → ReLU] × len(hidden) → Dense(out)``."""

    out: int
    hidden: Sequence[int] = (128, 128)
    out_scale: float = 1.0

    @nn.compact
    def __call__(self, x):
        for h in self.hidden:
            x = nn.relu(nn.Dense(h, kernel_init=nn.initializers.orthogonal(np.sqrt(2.0)))(x))
        return nn.Dense(self.out, kernel_init=nn.initializers.orthogonal(self.out_scale))(x)


def mlp_layers(params) -> list[tuple[np.ndarray, np.ndarray]]:
    """(kernel, bias) of each Dense layer of an :class:`MLP`, input to output, as NumPy arrays."""
    p = params["params"]
    return [(np.asarray(p[f"Dense_{i}"]["kernel"]), np.asarray(p[f"Dense_{i}"]["bias"]))
            for i in range(len(p))]


# ── Gaussian helpers ────────────────────────────────────────────────────────────────────────────

_LOG_2PI = float(np.log(2.0 * np.pi))


def gaussian_log_prob(x, mean, log_std):
    """log N(x; mean, exp(log_std)²), summed over the last axis."""
    z = (x - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z**2 - log_std - 0.5 * _LOG_2PI, axis=-1)


def tanh_log_det_jacobian(u):
    """Σ log(1 − tanh(u)²), computed stably as 2·(log 2 − u − softplus(−2u)) (no ε fudge)."""
    return jnp.sum(2.0 * (jnp.log(2.0) - u - jax.nn.softplus(-2.0 * u)), axis=-1)


def squashed_gaussian_sample(key, mean, log_std):
    """Reparameterised sample ``a = tanh(mean + σ·ε)`` and its exact log-density.

    log π(a) = log N(u; mean, σ) − Σ log(1 − tanh(u)²) with u the pre-squash sample.
    Gradients flow through ``mean`` and ``log_std`` (the reparameterisation trick).
    """
    u = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    return jnp.tanh(u), gaussian_log_prob(u, mean, log_std) - tanh_log_det_jacobian(u)


def squashed_gaussian_log_prob(a, mean, log_std, clip: float = 1.0 - 1e-6):
    """log-density of a given squashed action ``a ∈ (−1, 1)`` (inverse through atanh)."""
    u = jnp.arctanh(jnp.clip(a, -clip, clip))
    return gaussian_log_prob(u, mean, log_std) - tanh_log_det_jacobian(u)
