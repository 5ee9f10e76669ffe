"""Networks and action distributions shared by the agents.

All networks are plain ReLU MLPs (paper §3.4: 128×128) written directly in JAX. Weights use orthogonal
initialisation (gain √2 in hidden layers, a per-network gain on the output layer) and zero biases, as in
PureJaxRL/CleanRL. The parameter tree of an :class:`MLP` is
``{"params": {"Dense_0": {"kernel", "bias"}, ...}}`` (kernel ``(in, out)``), which is what saved policies
and the ONNX exporter read.

``matmul_dtype`` selects the precision of the matrix products: ``"float32"``; ``"bfloat16"``, bf16
inputs with float32 accumulation in the forward and input-gradient products and a float32 weight
gradient; or ``"bfloat16_all"``, the weight gradient in bf16 too. Weights, biases, activations between
layers and the optimiser stay float32 (mixed precision as on TPUs, whose default matmul precision this
is). Which precision is faster depends on the CPU (study: ``benchmarks/agents/bench_dtype_auto.py``,
``benchmarks/agents/README.md``), so the presets ask for ``"auto"`` (:mod:`piezonav.agents.precision`); which ones
an agent learns with is each algorithm's ``AUTO_MATMUL_DTYPES`` (studies: ``benchmarks/studies/study_agents.py``,
``benchmarks/peers/bench_agents.py``): ``"auto"`` never gives ``"bfloat16_all"`` to DQN.

Random draws: each call of a ``jax.random`` sampler is a loop of its own in the compiled program,
which XLA:CPU compiles in ≈ 0.35 s and runs at a fixed cost, so the agents draw what one step needs in
one call (:func:`open_uniform`, turned into normals by :func:`standard_normal`) and :meth:`MLP.init`
draws all its layers' weights at once.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

MATMUL_DTYPES = ("float32", "bfloat16", "bfloat16_all")


def dense(x, kernel, bias, matmul_dtype: str = "float32"):
    """``x @ kernel + bias`` with the products' inputs in ``matmul_dtype`` and float32 accumulation.

    A single input vector (acting on one observation) always uses float32: it is a cheap matrix-vector
    product that XLA:CPU has no bf16 kernel for.
    """
    if matmul_dtype == "float32" or x.ndim < 2:
        return x @ kernel + bias
    return _dense_bf16(x, kernel, bias, matmul_dtype == "bfloat16_all")


def _mm(a, b, spec):
    return jnp.einsum(spec, a, b, preferred_element_type=jnp.float32)


@functools.partial(jax.custom_vjp, nondiff_argnums=(3,))
def _dense_bf16(x, kernel, bias, bf16_weight_grad: bool):
    return _mm(x.astype(jnp.bfloat16), kernel.astype(jnp.bfloat16), "...i,ij->...j") + bias


def _dense_bf16_fwd(x, kernel, bias, bf16_weight_grad: bool):
    kb = kernel.astype(jnp.bfloat16)
    return _mm(x.astype(jnp.bfloat16), kb, "...i,ij->...j") + bias, (x, kb)


def _dense_bf16_bwd(bf16_weight_grad: bool, res, ct):
    # The input gradient takes bf16 inputs too (XLA would otherwise promote the mixed f32·bf16 product
    # to f32 and lose the speed-up); the bias gradient is a float32 sum.
    x, kb = res
    dx = _mm(ct.astype(jnp.bfloat16), kb, "...j,ij->...i")
    xr, cr = x.reshape(-1, x.shape[-1]), ct.reshape(-1, ct.shape[-1])
    dw = _weight_grad_bf16(xr, cr) if bf16_weight_grad else _mm(xr, cr, "ni,nj->ij")
    return dx, dw, jnp.sum(cr, axis=0)


_dense_bf16.defvjp(_dense_bf16_fwd, _dense_bf16_bwd)

#: Layers narrower than this (on either side) take their weight gradient in float32 (see below).
BF16_WEIGHT_GRAD_MIN_WIDTH = 16


def _weight_grad_bf16(x, ct):
    """``xᵀ·ct`` for ``x`` (n, in) and ``ct`` (n, out): the weight gradient, contracted over the batch.

    XLA:CPU runs a bf16 product on its fast (XNNPACK) kernels only when the contraction is the left
    operand's last axis; here it is the batch, the first axis of both, and the product would fall back
    to a generic float32 dot, several times slower than the forward's (``benchmarks/agents/bench_matmul_forms.py``). So
    ``xᵀ`` is made first, as a product with the identity — exact in bf16, one nonzero term per output, and
    itself in the fast form (a plain transpose is folded back into the product's dimension numbers by
    XLA) — and the weight gradient becomes a fast product. The identity is given the batch axes of ``x``
    under ``vmap`` (faster than an unbatched one), and layers narrower than :data:`BF16_WEIGHT_GRAD_MIN_WIDTH`
    (the output layers) keep the float32 product, which is faster there (study: ``benchmarks/agents/profile_sac.py``,
    ``benchmarks/agents/README.md``, "bf16 weight gradients").
    """
    n_in, n_out = x.shape[-1], ct.shape[-1]
    if min(n_in, n_out) < BF16_WEIGHT_GRAD_MIN_WIDTH:
        return _mm(x, ct, "ni,nj->ij")
    eye = jnp.eye(n_in, dtype=jnp.bfloat16) + jnp.zeros_like(x[0, 0], jnp.bfloat16)
    xt = _mm(eye, x.astype(jnp.bfloat16), "ik,nk->in").astype(jnp.bfloat16)
    return _mm(xt, ct.astype(jnp.bfloat16), "in,nj->ij")


@dataclass(frozen=True)
class MLP:
    """``x → [Dense → ReLU] × len(hidden) → Dense(out)`` (static description; parameters live apart)."""

    out: int
    hidden: Sequence[int] = (128, 128)
    out_scale: float = 1.0
    matmul_dtype: str = "float32"

    def init(self, key, x) -> dict:
        """Parameters for inputs shaped like ``x`` (last axis = input size).

        Each kernel is ``jax.nn.initializers.orthogonal``'s construction (Q of the QR of a standard
        normal matrix, column signs fixed by R's diagonal, transposed for wide layers, times the gain);
        the normal matrices of all layers come from one draw.
        """
        sizes = [int(jnp.shape(x)[-1]), *[int(h) for h in self.hidden], int(self.out)]
        shapes = [(max(n_in, n_out), min(n_in, n_out)) for n_in, n_out in zip(sizes[:-1], sizes[1:], strict=True)]
        z = jax.random.normal(key, (sum(a * b for a, b in shapes),), jnp.float32)
        layers, start = {}, 0
        for i, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
            a = z[start:start + n_in * n_out].reshape(shapes[i])
            start += n_in * n_out
            gain = self.out_scale if i == len(sizes) - 2 else float(np.sqrt(2.0))
            layers[f"Dense_{i}"] = {"kernel": gain * _orthogonal(a, n_in < n_out),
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


def _orthogonal(a, wide: bool):
    """The orthogonal factor of the tall normal matrix ``a`` (signs fixed so that it is Haar-distributed),
    transposed when the layer is ``wide`` (fewer inputs than outputs)."""
    q, r = jnp.linalg.qr(a)
    q = q * jnp.sign(jnp.diag(r))[None, :]
    return q.T if wide else q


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


_ABOVE_MINUS_ONE = float(np.nextafter(np.float32(-1.0), np.float32(0.0)))


def open_uniform(key, shape):
    """Uniform draws in the open interval (−1, 1): what :func:`standard_normal` needs, and also a
    uniform action, or a position in [0, 1) as ``(u + 1) / 2``."""
    return jax.random.uniform(key, shape, jnp.float32, minval=_ABOVE_MINUS_ONE, maxval=1.0)


def standard_normal(u):
    """Standard normal values from :func:`open_uniform` draws: √2·erfinv(u), as ``jax.random.normal``
    makes them from its own uniform draw."""
    return jnp.sqrt(2.0) * jax.lax.erf_inv(u)


def squashed_gaussian_log_prob(a, mean, log_std, clip: float = 1.0 - 1e-6):
    """log-density of a given squashed action ``a ∈ (−1, 1)`` (inverse through atanh)."""
    u = jnp.arctanh(jnp.clip(a, -clip, clip))
    return gaussian_log_prob(u, mean, log_std) - tanh_log_det_jacobian(u)
