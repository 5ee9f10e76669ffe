"""``matmul_dtype = "auto"``: the fastest matrix-product precision on this CPU, measured once and cached.

Which precision is fastest depends on the CPU, not on the agent: on a CPU with native bf16 products
(AMX, AVX-512 BF16) XLA:CPU runs bf16 products several times faster than float32, while on an AVX2-only
CPU it converts bf16 to float32 around every product and bf16 is the slow choice
(``benchmarks/bench_dtype_auto.py``; table in ``benchmarks/README.md``: on an AVX2 AMD EPYC
``"bfloat16_all"`` costs 1.6× float32's time per SAC training step). So ``"auto"`` times the products of one
training update — value and gradient of a critic-shaped MLP (19 → 128 → 128 → 1, batch 64, six vmapped
lanes: 3 runs × 2 critics) — in each precision on the first use on a machine, and picks the fastest of the
precisions the algorithm is known to learn with (each algorithm's ``AUTO_MATMUL_DTYPES``, from
``benchmarks/study_agents.py`` and ``benchmarks/bench_agents.py``: DQN loses success with bf16 weight gradients,
PPO was never measured with bf16). A bf16 precision must beat
float32 by :data:`MIN_GAIN` to be chosen, so timing noise cannot tip a tie away from float32.

The choice is cached per CPU (model name and the instruction-set flags that matter), JAX/jaxlib version and
``--xla_cpu_max_isa`` setting, in ``$PIEZONAV_CACHE_DIR`` (default ``$XDG_CACHE_HOME/piezonav`` or
``~/.cache/piezonav``) as ``matmul_dtype.json``; delete the file to measure again. The config a run records
holds the precision actually used, never ``"auto"``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import platform
import re
import time
from pathlib import Path

from piezonav.util import atomic_write_json

AUTO = "auto"
#: A bf16 precision is chosen only if it is at least this much faster than float32 (time ratio ≤ 1 − gain).
MIN_GAIN = 0.10
#: CPU flags (Linux ``/proc/cpuinfo`` names) that change which products XLA:CPU can run fast.
RELEVANT_FLAGS = ("fma", "avx2", "avx512f", "avx512_bf16", "avx512_vnni", "amx_bf16", "amx_tile", "avx512_fp16")
CACHE_FILE = "matmul_dtype.json"

_memo: dict[str, dict] = {}


def cache_dir() -> Path:
    """Where the measured choice is cached (``$PIEZONAV_CACHE_DIR``, else the XDG user cache)."""
    if os.environ.get("PIEZONAV_CACHE_DIR"):
        return Path(os.environ["PIEZONAV_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "piezonav"


def cpu_description() -> dict:
    """Model name and the relevant instruction-set flags of this CPU (Linux; elsewhere what Python knows)."""
    model, flags = platform.processor() or platform.machine(), set()
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        text = ""
    if m := re.search(r"^model name\s*:\s*(.+)$", text, re.M):
        model = m.group(1).strip()
    if m := re.search(r"^flags\s*:\s*(.+)$", text, re.M):
        flags = set(m.group(1).split())
    return {"model": model, "flags": [f for f in RELEVANT_FLAGS if f in flags]}


def max_isa() -> str:
    """The ``--xla_cpu_max_isa`` value in ``XLA_FLAGS`` ('' when XLA may use every feature of the CPU)."""
    m = re.search(r"--xla_cpu_max_isa=(\S+)", os.environ.get("XLA_FLAGS", ""))
    return m.group(1) if m else ""


def machine_key() -> str:
    """What the cached choice depends on: CPU, JAX and jaxlib versions, the max-ISA setting."""
    import jax
    import jaxlib

    cpu = cpu_description()
    text = f"{cpu['model']}|{','.join(cpu['flags'])}|jax {jax.__version__}|jaxlib {jaxlib.__version__}|isa {max_isa()}"
    return hashlib.sha256(text.encode()).hexdigest()[:16] + " " + text


def time_update_products(rounds: int = 3, steps: int = 10) -> dict[str, float]:
    """µs per update of the critic-shaped MLP's loss and gradient in each precision (best of ``rounds``,
    the precisions interleaved so that a busy machine slows all of them alike; compile excluded)."""
    import jax
    import jax.numpy as jnp

    from piezonav.agents.networks import MATMUL_DTYPES, MLP

    lanes, batch, n_in = 6, 64, 19
    x = jax.random.normal(jax.random.key(0), (lanes, batch, n_in), jnp.float32)
    programs = {}
    for dtype in MATMUL_DTYPES:
        net = MLP(out=1, hidden=(128, 128), matmul_dtype=dtype)
        params = jax.vmap(net.init)(jax.random.split(jax.random.key(1), lanes), x)

        def sgd_steps(p, x, net=net):
            def one(p, _):
                g = jax.vmap(jax.grad(lambda q, xx: jnp.mean(net.apply(q, xx) ** 2)))(p, x)
                return jax.tree.map(lambda a, b: a - 1e-3 * b, p, g), None
            return jax.lax.scan(one, p, None, length=steps)[0]

        f = jax.jit(sgd_steps)
        jax.block_until_ready(f(params, x))
        programs[dtype] = (f, params)
    best = dict.fromkeys(MATMUL_DTYPES, float("inf"))
    for _ in range(rounds):
        for dtype, (f, params) in programs.items():
            t0 = time.perf_counter()
            jax.block_until_ready(f(params, x))
            best[dtype] = min(best[dtype], (time.perf_counter() - t0) / steps * 1e6)
    return best


def choose(times_us: dict[str, float], candidates: tuple[str, ...], min_gain: float = MIN_GAIN) -> str:
    """The fastest of ``candidates``; a bf16 precision only where it saves at least ``min_gain`` of float32's time."""
    allowed = [c for c in candidates if c == "float32" or times_us[c] <= (1.0 - min_gain) * times_us["float32"]]
    return min(allowed, key=lambda c: times_us[c])


def measured_times() -> dict:
    """This machine's timings (``{"key", "times_us", "measured"}``): from memory, the cache file, or measured now."""
    key = machine_key()
    if key in _memo:
        return _memo[key]
    path = cache_dir() / CACHE_FILE
    try:
        cached = json.loads(path.read_text())
    except (OSError, ValueError):
        cached = {}
    entry = cached.get(key) if isinstance(cached, dict) else None
    if not (isinstance(entry, dict) and isinstance(entry.get("times_us"), dict)):
        entry = {"key": key, "times_us": time_update_products(), "measured": time.strftime("%Y-%m-%d %H:%M:%S")}
        try:
            atomic_write_json(path, {**(cached if isinstance(cached, dict) else {}), key: entry})
        except OSError:
            pass                      # a read-only home: measure again next time
    _memo[key] = entry
    return entry


def resolve_config(cfg, candidates: tuple[str, ...]):
    """``cfg`` with ``matmul_dtype = "auto"`` replaced by the fastest of ``candidates`` on this machine."""
    if getattr(cfg, "matmul_dtype", None) != AUTO:
        return cfg
    if len(candidates) == 1:
        return dataclasses.replace(cfg, matmul_dtype=candidates[0])
    return dataclasses.replace(cfg, matmul_dtype=choose(measured_times()["times_us"], candidates))
