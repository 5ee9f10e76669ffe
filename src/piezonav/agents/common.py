"""Pieces shared by the three agents: episode bookkeeping and config validation."""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import jax.numpy as jnp
import numpy as np

# Finished-episode statistics the env reports in ``info`` (valid where ``info["done"]``). Agents log
# whichever of these the env provides; the reference envs provide the first three.
EPISODE_STAT_KEYS = (
    "episode_return", "success", "steps", "battery_used_pct", "crash", "out_of_bounds", "depleted",
    "harvested_energy_j", "climb_fraction", "path_length_m",
)


def episode_log(info: dict) -> dict:
    """Sums of each finished-episode statistic over all axes, plus ``count`` of finished episodes."""
    done = jnp.asarray(info["done"], jnp.float32)
    out = {k: jnp.sum(jnp.asarray(info[k], jnp.float32) * done) for k in EPISODE_STAT_KEYS if k in info}
    out["count"] = jnp.sum(done)
    return out


def select_fields(pred, new, old, fields: tuple[str, ...]):
    """``old`` with ``fields`` taken from ``new`` where ``pred``.

    Used instead of ``lax.cond`` for "update once warm": under ``vmap`` a cond becomes a select over
    its whole operand, which would copy the replay buffer every step; selecting only the learner
    fields keeps the per-step cost at one update.
    """
    import jax
    return old.replace(**{f: jax.tree.map(lambda a, b: jnp.where(pred, a, b), getattr(new, f),
                                          getattr(old, f)) for f in fields})


def check(cond: bool, field: str, value: Any, allowed: str) -> None:
    """Raise a ValueError naming the field, the value and the allowed range."""
    if not cond:
        raise ValueError(f"{field} = {value!r} is invalid; allowed: {allowed}")


def config_from_dict(cls, d: dict):
    """Build a config dataclass from JSON-ish data (lists back to tuples), rejecting unknown keys."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(d) - names
    if unknown:
        raise ValueError(f"unknown {cls.__name__} field(s): {', '.join(sorted(unknown))}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def check_common(cfg) -> None:
    check(len(cfg.hidden) >= 1 and all(int(h) > 0 for h in cfg.hidden), "hidden", cfg.hidden,
          "non-empty tuple of positive ints")
    check(cfg.lr > 0, "lr", cfg.lr, "> 0")
    check(0.0 <= cfg.gamma <= 1.0, "gamma", cfg.gamma, "[0, 1]")
    check(cfg.reward_scale > 0, "reward_scale", cfg.reward_scale, "> 0")


def jsonable(obj: Any) -> Any:
    """NumPy/JAX values (and nested containers) as plain JSON types; non-finite floats → None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if hasattr(obj, "tolist"):
        return jsonable(np.asarray(obj).tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def read_npz_record(path: str, what: str, fmt: str) -> tuple[dict, dict]:
    """(arrays, meta) of a piezonav ``.npz`` file carrying a JSON ``meta`` record of format ``fmt``.

    Any unreadable, foreign or wrong-format file is a ``ValueError`` naming ``path`` and ``what`` it should be.
    """
    try:
        with np.load(path) as z:
            files = dict(z.items())
    except Exception as exc:  # noqa: BLE001 — any unreadable file is reported the same way
        raise ValueError(f"{path}: not a readable {what} ({exc})") from exc
    if "meta" not in files:
        raise ValueError(f"{path}: not a piezonav {what} (no meta record)")
    meta = json.loads(files.pop("meta").tobytes().decode())
    if meta.get("format") != fmt:
        raise ValueError(f"{path}: unknown {what} format {meta.get('format')!r}")
    return files, meta
