"""Helpers every layer shares and none owns: durable atomic writes, JSON conversion, input validators,
Markdown tables and frozen pytree dataclasses.

Nothing here knows about harvesting, navigation or learning; it sits below every layer (harvest, nav →
agents → experiments → cli), so no layer borrows helpers sideways or upward. NumPy is the only hard import; JAX and Matplotlib are
imported where a helper needs them, so the harvest layer stays JAX-free.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
from collections.abc import Callable, Sequence
from numbers import Integral, Real
from pathlib import Path
from typing import IO, Any

import numpy as np

# ── durable atomic writes ───────────────────────────────────────────────────────────────────────────


def atomic_write_bytes(path: str | os.PathLike, data: bytes | Callable[[IO[bytes]], None]) -> None:
    """Write ``data`` (bytes, or a function writing to a binary file) to ``path`` atomically and durably.

    A temporary file in the same directory is written, flushed and fsync'ed, made world-readable (0644)
    and renamed over ``path``; the directory is fsync'ed too, so after a crash ``path`` holds either the
    old or the new content, never a half file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            if callable(data):
                data(fh)
            else:
                fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; results are meant to be shared
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    try:
        dir_fd = os.open(path.parent, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    """``obj`` as indented JSON (NumPy/JAX values converted by :func:`jsonable`)."""
    atomic_write_text(path, json.dumps(jsonable(obj), indent=2))


def new_figure(nrows: int = 1, ncols: int = 1, figsize: tuple[float, float] = (7.0, 4.0), **subplots_kw):
    """``(figure, axes)`` like ``pyplot.subplots`` but without pyplot: no global figure registry and no backend
    to select — the figure gets its own Agg canvas (which also measures text, for label placement). ``nrows =
    0``: no axes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, (fig.subplots(nrows, ncols, **subplots_kw) if nrows else None)


def save_figure(fig, path: str | os.PathLike, dpi: int = 110) -> None:
    """Save a Matplotlib figure as PNG atomically."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    atomic_write_bytes(path, buf.getvalue())


# ── JSON ────────────────────────────────────────────────────────────────────────────────────────────


def jsonable(obj: Any) -> Any:
    """NumPy/JAX values (and nested containers) as plain JSON types; non-finite floats become None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "tolist"):
        return jsonable(np.asarray(obj).tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def read_json(path: str | os.PathLike, what: str = "JSON file") -> Any:
    """Parsed JSON of ``path``; a missing or malformed file is a ``ValueError`` naming it."""
    try:
        with open(path) as f:
            return json.load(f)
    except FileNotFoundError:
        raise ValueError(f"{path}: no such {what}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: unreadable {what} ({exc})") from None


# ── input validation: each raises one ValueError naming the field, the value and the allowed range ────


def check(cond: bool, field: str, value: Any, allowed: str) -> None:
    if not cond:
        raise ValueError(f"{field} = {value!r} is invalid; allowed: {allowed}")


def require_finite(field: str, value: float) -> None:
    if not isinstance(value, Real) or isinstance(value, bool) or not math.isfinite(value):
        raise ValueError(f"{field} must be a finite number, got {value!r}")


def require_positive(field: str, value: float) -> None:
    require_finite(field, value)
    if value <= 0.0:
        raise ValueError(f"{field} must be > 0, got {value!r}")


def require_range(field: str, value: float, low: float, high: float, *, closed: bool = True) -> None:
    require_finite(field, value)
    ok = low <= value <= high if closed else low < value < high
    if not ok:
        brackets = "[{}, {}]" if closed else "({}, {})"
        raise ValueError(f"{field} must be in {brackets.format(low, high)}, got {value!r}")


def require_int_range(field: str, value: int, low: int, high: int) -> None:
    if not isinstance(value, Integral) or isinstance(value, bool) or not low <= value <= high:
        raise ValueError(f"{field} must be an integer in [{low}, {high}], got {value!r}")


def require_choice(field: str, value: str, choices: Sequence[str]) -> None:
    if value not in choices:
        raise ValueError(f"{field} must be one of {', '.join(choices)}; got {value!r}")


# ── tables ──────────────────────────────────────────────────────────────────────────────────────────


def md_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub-flavoured Markdown table (cells rendered with ``str``)."""
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


# ── pytrees ─────────────────────────────────────────────────────────────────────────────────────────


def static_field(**kwargs):
    """A dataclass field that is static (part of the tree structure, not a leaf) in :func:`pytree_dataclass`."""
    return dataclasses.field(metadata={"static": True}, **kwargs)


def pytree_dataclass(cls):
    """A frozen dataclass registered as a JAX pytree, with ``.replace(**changes)``.

    Fields are leaves unless declared with :func:`static_field`. Uses ``jax.tree_util.register_dataclass``
    (what ``flax.struct.dataclass`` provides, without the dependency).
    """
    import jax

    cls = dataclasses.dataclass(frozen=True)(cls)
    fields = dataclasses.fields(cls)
    jax.tree_util.register_dataclass(
        cls, data_fields=[f.name for f in fields if not f.metadata.get("static")],
        meta_fields=[f.name for f in fields if f.metadata.get("static")])
    cls.replace = dataclasses.replace
    return cls


# ── evaluation episodes ─────────────────────────────────────────────────────────────────────────────

#: The paper's evaluation convention (§3.5): the evaluation episodes of seed s come from seed s + 9999.
EVAL_SEED_OFFSET = 9_999


def eval_episode_keys(seed: int, episodes: int, offset: int = EVAL_SEED_OFFSET):
    """Reset keys of the evaluation episodes of ``seed``: ``split(PRNGKey(seed + offset), episodes)``.

    Episode ``i`` starts from ``env.reset(keys[i])``; its step ``t`` is ``env.step(eval_step_key(keys[i], t))``.
    The agents' evaluation, the trajectory recorder and the A*+PID baseline all use these two helpers,
    so the same seed gives the same episodes, sensor noise and wind included.
    """
    import jax

    return jax.random.split(jax.random.PRNGKey(seed + offset), int(episodes))


def eval_step_key(episode_key, t):
    """Key of step ``t`` (0-based) of the evaluation episode that started from ``episode_key``."""
    import jax

    return jax.random.fold_in(episode_key, t)


# ── metrics: one naming scheme for every machine-readable output ────────────────────────────────────
#
# Per-episode statistics keep the env's ``info`` names and units (``success``, ``crash``, ``out_of_bounds``,
# ``depleted`` as 0/1; ``battery_used_pct`` in %; ``harvested_energy_j`` in J; ``episode_return``;
# ``climb_fraction`` in 0–1; ``steps``; ``path_length_m``). A seed's summary is the mean of each over its
# evaluation episodes, under the same name (so ``success`` is the success *rate*, 0–1). Across seeds:
# ``{"per_seed": [...], "mean": {name: …}, "std": {name: …}}`` with the sample standard deviation (ddof 1;
# NaN, JSON null, for a single seed). Percent and mJ appear only in printed tables and the reports.


def episode_means(per_episode: dict, seed: int) -> dict:
    """One seed's summary: ``seed``, ``episodes`` and the mean over episodes of every per-episode statistic
    (a list for one with an axis of its own, e.g. per arm)."""
    arrays = {k: np.asarray(v, float) for k, v in per_episode.items()}
    n = len(next(iter(arrays.values())))
    means = {k: np.mean(v, axis=0) for k, v in arrays.items()}
    return {"seed": int(seed), "episodes": int(n), **{k: float(m) if m.ndim == 0 else m.tolist() for k, m in means.items()}}


def across_seeds(per_seed: Sequence[dict]) -> dict:
    """``{"per_seed", "mean", "std"}`` over seed summaries (sample std, ddof 1; NaN entries ignored)."""
    keys = [k for k in per_seed[0] if k not in ("seed", "episodes")]
    mean, std = {}, {}
    for k in keys:
        v = np.asarray([r[k] for r in per_seed], float)
        if v.ndim > 1:      # a statistic with an axis of its own (per arm): per component
            mean[k] = np.mean(v, axis=0).tolist()
            std[k] = (np.std(v, axis=0, ddof=1) if len(v) > 1 else np.full(v.shape[1:], np.nan)).tolist()
            continue
        v = v[np.isfinite(v)]
        mean[k] = float(np.mean(v)) if v.size else float("nan")
        std[k] = float(np.std(v, ddof=1)) if v.size > 1 else float("nan")
    return {"per_seed": list(per_seed), "mean": mean, "std": std}
