"""Pieces shared by the three agents: episode bookkeeping, optimisers, config handling."""

from __future__ import annotations

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import optax

from piezonav import episodes
from piezonav.validation import check

#: Finished-episode statistics an env may report in ``info`` (valid where ``info["done"]``,
#: :mod:`piezonav.episodes`). Agents log whichever of these the env provides; the reference envs provide
#: ``episode_return``, ``success`` and ``steps``.
EPISODE_STAT_KEYS = (*episodes.SCALARS, *episodes.QUADROTOR_SCALARS)
#: Per-episode statistics with an axis of their own (per arm), kept by evaluation only.
EPISODE_VECTOR_KEYS = episodes.QUADROTOR_VECTORS


def episode_log(info: dict) -> dict:
    """Sums of each finished-episode statistic over all axes, plus ``count`` of finished episodes."""
    done = jnp.asarray(info["done"], jnp.float32)
    out = {k: jnp.sum(jnp.asarray(info[k], jnp.float32) * done) for k in EPISODE_STAT_KEYS if k in info}
    out["count"] = jnp.sum(done)
    return out


def make_optimizer(learning_rate, max_grad_norm: float, eps: float = 1e-8):
    """Adam whose learning rate lives in its state (``optax.inject_hyperparams``), so each run of a
    vmapped batch carries its own; optionally after global-norm gradient clipping (``max_grad_norm > 0``).

    Updates read the rate from the state, so ``make_optimizer(0.0, ...)`` serves every run's update.
    """
    adam = optax.inject_hyperparams(optax.adam)(learning_rate=learning_rate, eps=eps)
    return optax.chain(optax.clip_by_global_norm(max_grad_norm), adam) if max_grad_norm > 0 else adam


def traced_values(cfg, static_fields: tuple[str, ...], ints: tuple[str, ...] = (), drop: tuple[str, ...] = ()) -> dict:
    """The traced settings of ``cfg`` as JAX scalars (float32; ``ints`` as int32; bools as 0/1)."""
    out = {}
    for f in dataclasses.fields(cfg):
        if f.name in static_fields or f.name in drop:
            continue
        v = getattr(cfg, f.name)
        out[f.name] = jnp.int32(v) if f.name in ints else jnp.float32(float(v))
    return out


def config_from_dict(cls, d: dict):
    """Build a config dataclass from JSON-ish data (lists back to tuples), rejecting unknown keys."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(d) - names
    if unknown:
        raise ValueError(f"unknown {cls.__name__} field(s): {', '.join(sorted(unknown))}; allowed: "
                         f"{', '.join(sorted(names))}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def check_common(cfg) -> None:
    check(len(cfg.hidden) >= 1 and all(isinstance(h, int) and h > 0 for h in cfg.hidden), "hidden", cfg.hidden,
          "non-empty list of positive integers")
    check(cfg.lr > 0, "lr", cfg.lr, "> 0")
    check(0.0 <= cfg.gamma <= 1.0, "gamma", cfg.gamma, "[0, 1]")
    check(cfg.reward_scale > 0, "reward_scale", cfg.reward_scale, "> 0")


def check_update_every(cfg) -> None:
    check(isinstance(cfg.update_every, int) and cfg.update_every >= 1, "update_every", cfg.update_every,
          "integer >= 1")


def update_due(cfg, t, start: int):
    """Whether env step ``t`` (the batch's step count, the same for every run) ends with a gradient update:
    from env step ``start`` on, one update every ``cfg.update_every`` env steps (Stable-Baselines3's
    ``train_freq``). ``t`` is unbatched, so the agents' ``lax.cond`` on this skips the update's work."""
    if cfg.update_every == 1:
        return t + 1 >= start
    return (t + 1 >= start) & ((t + 1) % cfg.update_every == 0)


def updates_before(cfg, t, start: int):
    """Gradient updates done before env step ``t`` under :func:`update_due`."""
    if cfg.update_every == 1:
        return jnp.maximum(t - start + 1, 0)
    k = cfg.update_every
    return jnp.maximum(t // k - (start - 1) // k, 0)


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


def tree_select(pred, new, old):
    """``new`` where ``pred`` else ``old``, leaf by leaf."""
    return jax.tree.map(lambda a, b: jnp.where(pred, a, b), new, old)
