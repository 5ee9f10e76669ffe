"""Networks and action distributions shared by the agents.

All networks are plain ReLU MLPs (paper §3.4: 128×128) written directly in JAX. Weights use orthogonal
initialisation (gain √2 in hidden layers, a per-network gain on the output layer) and zero biases, as in
PureJaxRL/CleanRL. The parameter tree of an :class:`MLP` is
``{"params": {"Dense_0": {"kernel", "bias"}, ...}}`` (kernel ``(in, out)``), which is what saved policies
and the ONNX exporter read.

``matmul_dtype`` selects the precision of the matrix products: ``"float32"``, or ``"bfloat16"`` inputs
with float32 accumulation (weights, biases, activations between layers, gradients' accumulation and
the optimiser stay float32 — mixed precision as on TPUs, whose default matmul precision this is). On the
2-core development machine SAC's update runs ≈ 1.4× faster with them (``benchmarks/profile_sac.py``), and
``benchmarks/study_agents.py`` measures that it learns as well (``benchmarks/README.md``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

MATMUL_DTYPES = {"float32": jnp.float32, "bfloat16": jnp.bfloat16}


def dense(x, kernel, bias, matmul_dtype: str = "float32"):
    """``x @ kernel + bias`` with the products' inputs in ``matmul_dtype`` and float32 accumulation.

    A single input vector (acting on one observation) always uses float32: it is a cheap matrix-vector
    product that XLA:CPU has no bf16 kernel for.
    """
    if matmul_dtype == "float32" or x.ndim < 2:
        return x @ kernel + bias
    return _dense_bf16(x, kernel, bias)


def _mm(a, b, spec):
    return jnp.einsum(spec, a, b, preferred_element_type=jnp.float32)


@jax.custom_vjp
def _dense_bf16(x, kernel, bias):
    return _mm(x.astype(jnp.bfloat16), kernel.astype(jnp.bfloat16), "...i,ij->...j") + bias


def _dense_bf16_fwd(x, kernel, bias):
    kb = kernel.astype(jnp.bfloat16)
    return _mm(x.astype(jnp.bfloat16), kb, "...i,ij->...j") + bias, (x, kb)


def _dense_bf16_bwd(res, ct):
    # The input gradient takes bf16 inputs too (XLA would otherwise promote the mixed f32·bf16 product
    # to f32 and lose the speed-up); the weight gradient, a reduction over the batch that XLA:CPU runs
    # no faster in bf16, and the bias gradient stay float32.
    x, kb = res
    dx = _mm(ct.astype(jnp.bfloat16), kb, "...j,ij->...i")
    dw = _mm(x.reshape(-1, x.shape[-1]), ct.reshape(-1, ct.shape[-1]), "ni,nj->ij")
    return dx, dw, jnp.sum(ct.reshape(-1, ct.shape[-1]), axis=0)


_dense_bf16.defvjp(_dense_bf16_fwd, _dense_bf16_bwd)


@dataclass(frozen=True)
class MLP:
    """``x → [Dense → ReLU] × len(hidden) → Dense(out)`` (static description; parameters live apart)."""

    out: int
    hidden: Sequence[int] = (128, 128)
    out_scale: float = 1.0
    matmul_dtype: str = "float32"

    def init(self, key, x) -> dict:
        """Parameters for inputs shaped like ``x`` (last axis = input size)."""
        sizes = [int(jnp.shape(x)[-1]), *[int(h) for h in self.hidden], int(self.out)]
        keys = jax.random.split(key, len(sizes) - 1)
        layers = {}
        for i, (k, n_in, n_out) in enumerate(zip(keys, sizes[:-1], sizes[1:], strict=True)):
            gain = self.out_scale if i == len(sizes) - 2 else float(np.sqrt(2.0))
            layers[f"Dense_{i}"] = {"kernel": jax.nn.initializers.orthogonal(gain)(k, (n_in, n_out), jnp.float32),
                                    "bias": jnp.zeros((n_out,), jnp.float32)}
        return {"params": layers}

    def apply(self, params: dict, x):
        layers = params["params"]
        n = len(layers)
        for i in range(n):
            x = dense(x, layers[f"Dense_{i}"]["kernel"], layers[f"Dense_{i}"]["bias"], self.matmul_dtype)
            if i < n - 1:
                x = jax.nn.relu(x)
        return x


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


def squashed_gaussian(mean, log_std, noise):
    """Reparameterised sample ``a = tanh(mean + σ·ε)`` for standard-normal ``noise`` ε, and its exact log-density.

    log π(a) = log N(u; mean, σ) − Σ log(1 − tanh(u)²) with u the pre-squash sample.
    Gradients flow through ``mean`` and ``log_std`` (the reparameterisation trick).
    """
    u = mean + jnp.exp(log_std) * noise
    return jnp.tanh(u), gaussian_log_prob(u, mean, log_std) - tanh_log_det_jacobian(u)


def squashed_gaussian_sample(key, mean, log_std):
    """:func:`squashed_gaussian` with fresh noise drawn from ``key``."""
    return squashed_gaussian(mean, log_std, jax.random.normal(key, mean.shape))


def squashed_gaussian_log_prob(a, mean, log_std, clip: float = 1.0 - 1e-6):
    """log-density of a given squashed action ``a ∈ (−1, 1)`` (inverse through atanh)."""
    u = jnp.arctanh(jnp.clip(a, -clip, clip))
    return gaussian_log_prob(u, mean, log_std) - tanh_log_det_jacobian(u)
