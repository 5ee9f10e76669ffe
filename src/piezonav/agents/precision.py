"""``matmul_dtype = "auto"``: the fastest matrix-product precision on this CPU, measured once and cached.

Which precision is fastest depends on the CPU, not on the agent: on a CPU with native bf16 products
(AMX, AVX-512 BF16) XLA:CPU runs bf16 products several times faster than float32, while on an AVX2-only
CPU it converts bf16 to float32 around every product and bf16 is the slow choice (study:
``benchmarks/agents/bench_dtype_auto.py``, ``benchmarks/agents/README.md``, "Precision per machine"). So
``"auto"`` times the products of one training update — value and gradient of a critic-shaped MLP (19 → 128 →
128 → 1, batch 64, six vmapped lanes: 3 runs × 2 critics) — in each precision on the first use on a machine,
and picks among the
precisions the algorithm is known to learn with (each algorithm's ``AUTO_MATMUL_DTYPES``, from
``benchmarks/studies/study_agents.py`` and ``benchmarks/peers/bench_agents.py``: DQN loses success with bf16
weight gradients, PPO was never measured with bf16).

The pick must come out the same every time it is measured, or two machines of one kind (or one machine after
its cache is deleted) would train differently. Two defences against timing noise:

* the rule (:func:`choose`): the most exact precision (:data:`PREFERENCE`) whose time is within
  :data:`MIN_GAIN` of the fastest one's. A less exact precision must save a clear share of the time to be taken,
  so near-ties (``bfloat16`` and ``bfloat16_all`` on an AVX-512 BF16 CPU) go to the more exact one whichever
  way the noise falls;
* the measurement (:func:`measure_in_fresh_process`): a new Python process pinned to one core with one XLA host
  device (what a training worker has), so the asking process's own threads and programs (a pytest run, a
  training process) stay out of it; best of :data:`ROUNDS` short interleaved rounds, so a burst of load on the
  machine slows some rounds of every precision rather than all rounds of one.

The choice is cached per CPU (model name and the instruction-set flags that matter), JAX/jaxlib version,
``--xla_cpu_max_isa`` setting and :data:`TIMING` (how it was measured), in ``$PIEZONAV_CACHE_DIR`` (default
``$XDG_CACHE_HOME/piezonav`` or ``~/.cache/piezonav``) as ``matmul_dtype.json``; delete the file to measure again.

``"auto"`` is a request, resolved where training happens (:func:`resolve_config`): the experiment matrix keeps
``"auto"`` in its run keys so a plan is the same on every machine, and the run directories record the precision
each run trained with; a resumed training continues in its recorded precision, whatever this machine would pick.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

from piezonav.files import atomic_write_json
from piezonav.user_cache import cache_dir

AUTO = "auto"
#: The precisions from the most exact to the least: float32; bf16 products with float32 weight gradients; bf16
#: weight gradients too (:mod:`piezonav.agents.networks`). :func:`choose` takes the most exact one among near-ties.
PREFERENCE = ("float32", "bfloat16", "bfloat16_all")
#: A less exact precision is chosen only if it saves at least this share of the time of every more exact
#: candidate (time ratio ≤ 1 − gain): twice the scatter of the bfloat16 / float32 time ratio over repeated
#: fresh-process measurements on a busy machine, so noise does not tip a near-tie; a precision that saves less is
#: not worth giving up exactness for. Study: ``benchmarks/agents/bench_dtype_auto.py --repeats --load``
#: (``benchmarks/agents/README.md``, "The tie rule").
MIN_GAIN = 0.10
#: Interleaved rounds of the measurement (best of) and update steps per round: many short rounds rather than a
#: few long ones, so that each precision gets rounds no other process interrupts, each still long enough that the
#: fixed cost of a call does not blur the precisions' differences (study: ``benchmarks/agents/bench_dtype_auto.py
#: --repeats --load``, ``benchmarks/agents/README.md``, "The tie rule").
ROUNDS = 40
STEPS = 5
#: How the cached times were measured; part of the cache key, so that times measured another way (before the
#: fresh process, with fewer rounds) are measured again.
TIMING = f"fresh process, best of {ROUNDS} × {STEPS}"
#: CPU flags (Linux ``/proc/cpuinfo`` names) that change which products XLA:CPU can run fast.
RELEVANT_FLAGS = ("fma", "avx2", "avx512f", "avx512_bf16", "avx512_vnni", "amx_bf16", "amx_tile", "avx512_fp16")
CACHE_FILE = "matmul_dtype.json"

_memo: dict[str, dict] = {}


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
    """What the cached choice depends on: CPU, JAX and jaxlib versions, the max-ISA setting, the way of timing."""
    import jax
    import jaxlib

    cpu = cpu_description()
    text = (f"{cpu['model']}|{','.join(cpu['flags'])}|jax {jax.__version__}|jaxlib {jaxlib.__version__}"
            f"|isa {max_isa()}|{TIMING}")
    return hashlib.sha256(text.encode()).hexdigest()[:16] + " " + text


def time_update_products(rounds: int = ROUNDS, steps: int = STEPS) -> dict[str, float]:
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


def measure_in_fresh_process(rounds: int = ROUNDS, steps: int = STEPS) -> dict[str, float]:
    """:func:`time_update_products` in a new Python process pinned to one core with one XLA host device.

    That is what a training worker has (:mod:`piezonav.agents.parallel`), and it keeps the asking process out of
    the timing: its own threads and compiled programs (a pytest run, a training process), its XLA device count.
    The child gets this process's environment otherwise (``--xla_cpu_max_isa`` included, which the cache key
    names). RuntimeError, with the child's error output, if it fails.
    """
    env = dict(os.environ)
    env["XLA_FLAGS"] = re.sub(r"--xla_force_host_platform_device_count=\d+", "", env.get("XLA_FLAGS", "")).strip()
    code = f"from piezonav.agents.precision import _measure_here; _measure_here({int(rounds)}, {int(steps)})"
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"timing the matmul precisions in a fresh process failed (exit {proc.returncode}): "
                           f"{proc.stderr.strip()[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _measure_here(rounds: int, steps: int) -> None:
    """The child of :func:`measure_in_fresh_process`: pin to one core before JAX starts (its CPU client sizes
    its thread pool from the affinity mask), time, print the times as JSON."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    from piezonav.xla import configure_xla_cpu

    configure_xla_cpu(1)
    print(json.dumps(time_update_products(rounds, steps)))


def valid_times(times_us, names=PREFERENCE) -> bool:
    """Whether ``times_us`` maps each of ``names`` to a positive, finite time."""
    def ok(t) -> bool:
        return isinstance(t, int | float) and not isinstance(t, bool) and math.isfinite(t) and t > 0

    return isinstance(times_us, dict) and all(ok(times_us.get(n)) for n in names)


def choose(times_us: dict[str, float], candidates: tuple[str, ...], min_gain: float = MIN_GAIN) -> str:
    """The most exact of ``candidates`` (order of :data:`PREFERENCE`) whose time is within ``min_gain`` of the
    fastest candidate's (``(1 − min_gain) · time ≤ fastest``).

    So a less exact precision is taken only where it saves at least ``min_gain`` of every more exact one's time,
    and two precisions closer than that — a tie that timing noise could tip either way — give the more exact one
    whichever of the two measured faster. ValueError for an unknown or repeated candidate, a candidate without a
    positive finite time, or ``min_gain`` outside [0, 1).
    """
    if not candidates or len(set(candidates)) != len(candidates) or not set(candidates) <= set(PREFERENCE):
        raise ValueError(f"candidates = {candidates!r} is invalid; allowed: distinct names among {PREFERENCE}")
    if not valid_times(times_us, candidates):
        raise ValueError(f"times_us = {times_us!r} is invalid; allowed: a positive, finite time for each of "
                         f"{candidates}")
    if not (isinstance(min_gain, int | float) and 0.0 <= min_gain < 1.0):
        raise ValueError(f"min_gain = {min_gain!r} is invalid; allowed: 0 <= min_gain < 1")
    fastest = min(times_us[c] for c in candidates)
    return next(c for c in PREFERENCE if c in candidates and (1.0 - min_gain) * times_us[c] <= fastest)


def measured_times() -> dict:
    """This machine's timings (``{"key", "times_us", "measured"}``): from memory, the cache file, or measured now
    (:func:`measure_in_fresh_process`)."""
    key = machine_key()
    if key in _memo:
        return _memo[key]
    path = cache_dir() / CACHE_FILE
    try:
        cached = json.loads(path.read_text())
    except (OSError, ValueError):
        cached = {}
    entry = cached.get(key) if isinstance(cached, dict) else None
    if not (isinstance(entry, dict) and valid_times(entry.get("times_us"))):
        entry = {"key": key, "times_us": measure_in_fresh_process(), "measured": time.strftime("%Y-%m-%d %H:%M:%S")}
        try:
            atomic_write_json(path, {**(cached if isinstance(cached, dict) else {}), key: entry})
        except OSError:
            pass                      # a read-only home: measure again next time
    _memo[key] = entry
    return entry


def auto_choice(candidates: tuple[str, ...]) -> str:
    """What ``"auto"`` means on this machine for an algorithm that may use ``candidates`` (measured once)."""
    if len(candidates) == 1:
        return candidates[0]
    return choose(measured_times()["times_us"], candidates)


def resolve_config(cfg, candidates: tuple[str, ...], recorded: str | None = None):
    """``cfg`` with ``matmul_dtype = "auto"`` replaced by a concrete precision; any other config as it is.

    ``recorded``: the precision an earlier session of the same training chose (a checkpoint continues in the
    precision it was trained in, not in what this machine would pick); None: :func:`auto_choice`. ValueError if
    ``recorded`` is not among ``candidates``.
    """
    if getattr(cfg, "matmul_dtype", None) != AUTO:
        return cfg
    if recorded is not None and recorded not in candidates:
        raise ValueError(f"recorded matmul_dtype = {recorded!r} is invalid; allowed: one of {candidates}")
    return dataclasses.replace(cfg, matmul_dtype=recorded if recorded is not None else auto_choice(candidates))
