"""Which forms of a layer's matrix products XLA:CPU runs fast, and what the weight gradient costs.

    python benchmarks/agents/bench_matmul_forms.py [--json out.json]

On one pinned core with one XLA host device (what a training worker has), for the shapes of SAC's twin
critics' hidden layer batched over 3 runs — (3, 2) leading axes, batch 64, 128 × 128 weights — the time
of one bfloat16 product (float32 accumulation) in each operand layout:

* ``A``: lhs contracted on its last axis, rhs on its first — the forward ``x·W``;
* ``B``: both contracted on their last axis — the input gradient ``ct·Wᵀ``;
* ``C``: both contracted on their first axis — the weight gradient ``xᵀ·ct`` of batch-major activations;

then the weight gradient as it is computed: ``float32 C`` (before), and ``bf16 identity transpose``
(``xᵀ`` made by a product with the identity, then an ``A`` product; what
``piezonav.agents.networks`` does now); and the float32 forms ``A`` and ``B``, and float32 ``xᵀ`` made
behind an optimisation barrier or by the identity before an ``A`` product (on CPUs without native bf16).
Each product runs inside a ``lax.scan`` whose carry feeds it (so nothing is hoisted out of the loop); the
time of the same loop without the product is subtracted.
Whether XLA put the product on its XNNPACK kernels (``ynn_fusion``) is printed beside it.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})   # before JAX sizes its thread pool

from piezonav.xla import configure_xla_cpu  # noqa: E402

configure_xla_cpu(1)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from piezonav.agents.networks import _weight_grad_bf16  # noqa: E402
from piezonav.files import atomic_write_json  # noqa: E402

BF16 = jnp.bfloat16
LEAD = (3, 2)            # runs × twin critics


def _loop_time(body, carry, steps: int) -> tuple[float, str]:
    """Best-of-3 seconds per step of ``carry = body(carry)``, and the compiled program's text."""
    f = jax.jit(lambda c: jax.lax.scan(lambda c, _: (body(c), None), c, None, length=steps)[0])
    jax.block_until_ready(f(carry))
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        jax.block_until_ready(f(carry))
        best = min(best, time.perf_counter() - t0)
    return best / steps, f.lower(carry).compile().as_text()


def time_product(fn, a_shape, b_shape, out_shape, a_dtype, b_dtype, steps: int) -> dict:
    """µs of ``fn(a, b)`` inside a loop that accumulates it and perturbs ``b`` with the result."""
    a = jnp.ones(LEAD + a_shape, a_dtype)
    b = jnp.ones(LEAD + b_shape, b_dtype)
    acc = jnp.zeros(LEAD + out_shape, jnp.float32)

    def feed(c, new):
        a, b, acc = c
        acc = 0.5 * acc + new
        return a, b + (acc[..., :1, :1] * 1e-9).astype(b_dtype), acc

    with_product, text = _loop_time(lambda c: feed(c, fn(c[0], c[1])), (a, b, acc), steps)
    without, _ = _loop_time(lambda c: feed(c, 1.0), (a, b, acc), steps)
    return {"us": (with_product - without) * 1e6, "xnnpack": "ynn_fusion" in text}


def _mm(spec):
    return lambda a, b: jnp.einsum(spec, a, b, preferred_element_type=jnp.float32)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=1_000)
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    n, h = 64, 128
    cases = {
        "A  x·W        (64,128)·(128,128)": (_mm("...mk,...kn->...mn"), (n, h), (h, h), (n, h), BF16, BF16),
        "B  ct·Wᵀ      (64,128)·(128,128)ᵀ": (_mm("...mk,...nk->...mn"), (n, h), (h, h), (n, h), BF16, BF16),
        "C  xᵀ·ct      (64,128)ᵀ·(64,128)": (_mm("...km,...kn->...mn"), (n, h), (n, h), (h, h), BF16, BF16),
        "weight gradient, float32 C (before)": (_mm("...km,...kn->...mn"), (n, h), (n, h), (h, h),
                                                jnp.float32, jnp.float32),
        "f32 A  x·W": (_mm("...mk,...kn->...mn"), (n, h), (h, h), (n, h), jnp.float32, jnp.float32),
        "f32 B  ct·Wᵀ": (_mm("...mk,...nk->...mn"), (n, h), (h, h), (n, h), jnp.float32, jnp.float32),
        "f32 barrier transpose then A": (
            lambda x, ct: _mm("...in,...nj->...ij")(jax.lax.optimization_barrier(jnp.swapaxes(x, -1, -2)), ct),
            (n, h), (n, h), (h, h), jnp.float32, jnp.float32),
        "f32 identity transpose then A": (
            lambda x, ct: _mm("...in,...nj->...ij")(_mm("...ik,...nk->...in")(
                jnp.broadcast_to(jnp.eye(h, dtype=jnp.float32), x.shape[:-2] + (h, h)), x), ct),
            (n, h), (n, h), (h, h), jnp.float32, jnp.float32),
        "weight gradient, bf16 identity transpose (now)": (
            lambda x, ct: jax.vmap(jax.vmap(_weight_grad_bf16))(x, ct), (n, h), (n, h), (h, h),
            jnp.float32, jnp.float32),
    }
    out = {}
    print(f"{'product (3 runs × 2 critics)':50s} {'µs':>8s}  XNNPACK")
    for name, (fn, sa, sb, so, da, db) in cases.items():
        try:
            r = time_product(fn, sa, sb, so, da, db, args.steps)
        except Exception as exc:  # noqa: BLE001 — XLA:CPU rejects some bf16 forms; report and go on
            r = {"us": float("nan"), "xnnpack": False, "error": str(exc).splitlines()[0][:120]}
        out[name] = r
        print(f"{name:50s} {r['us']:8.1f}  {'yes' if r['xnnpack'] else 'no'}  {r.get('error', '')}")
    if args.json:
        atomic_write_json(args.json, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
