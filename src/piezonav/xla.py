"""XLA:CPU set-up, called explicitly by the entry points (the CLI, the training workers, the test session and
the benchmarks) before JAX starts its backend; importing the package changes nothing. And the cores a process
may use, which sizes its workers."""

from __future__ import annotations

import os

# XLA:CPU (jaxlib 0.10) deadlocks executing the vmapped init of ≥ 12 runs with 20k+-slot replay buffers on
# 2 cores under its concurrency-optimised scheduler; the default scheduler runs it fine and no slower.
XLA_CPU_SCHEDULER_FLAG = "--xla_cpu_enable_concurrency_optimized_scheduler=false"


def configure_xla_cpu(device_count: int | None = None) -> None:
    """Add the scheduler work-around (and ``device_count`` > 1 host devices) to ``XLA_FLAGS``.

    Has an effect only before JAX initialises its backend; flags already in ``XLA_FLAGS`` are left alone.
    """
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_enable_concurrency_optimized_scheduler" not in flags:
        flags = f"{flags} {XLA_CPU_SCHEDULER_FLAG}"
    if device_count and device_count > 1 and "xla_force_host_platform_device_count" not in flags:
        flags = f"{flags} --xla_force_host_platform_device_count={device_count}"
    os.environ["XLA_FLAGS"] = flags.strip()


def usable_cores() -> int:
    """The CPU cores this process may run on (its affinity mask; the machine's count where the platform has
    none)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - platforms without sched_getaffinity
        return os.cpu_count() or 1
