"""Training checkpoints: the whole carry of a batch of runs (networks, optimiser states, traced settings, replay
buffers, env states, keys), its curves and policy snapshots in one ``.npz`` written atomically, and the check that a
checkpoint belongs to the run that wants to resume from it."""

from __future__ import annotations

import json
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from piezonav.agents.batch import TrainResult
from piezonav.agents.common import read_npz_record
from piezonav.files import atomic_write_bytes, jsonable

CHECKPOINT_FORMAT = "piezonav-agents-checkpoint/2"


def save_checkpoint(path: str, result: TrainResult, meta: dict) -> None:
    arrays = {f"leaf_{i:05d}": np.asarray(x) for i, x in enumerate(jax.tree.leaves(result.state))}
    arrays.update({f"curve_{k}": np.asarray(v) for k, v in result.curve_sums.items()})
    for steps, pp in result.snapshots.items():
        arrays.update({f"snap_{steps}_{i:05d}": np.asarray(x) for i, x in enumerate(jax.tree.leaves(pp))})
    full_meta = dict(meta, format=CHECKPOINT_FORMAT, windows_done=result.windows_done,
                     snapshots_taken=sorted(result.snapshots))
    arrays["meta"] = np.frombuffer(json.dumps(jsonable(full_meta)).encode(), dtype=np.uint8)
    atomic_write_bytes(path, lambda f: np.savez(f, **arrays))


def load_checkpoint(path: str, template_state) -> tuple[Any, dict, dict]:
    """(state, curve_sums, meta); ValueError if the file is not a checkpoint matching the template."""
    files, meta = read_npz_record(path, "checkpoint", CHECKPOINT_FORMAT)
    leaves_t, treedef = jax.tree.flatten(template_state)
    leaves = [files.get(f"leaf_{i:05d}") for i in range(len(leaves_t))]
    for i, (a, t) in enumerate(zip(leaves, leaves_t, strict=True)):
        if a is None or a.shape != t.shape or a.dtype != t.dtype:
            raise ValueError(f"{path}: checkpoint leaf {i} does not match this config "
                             f"({None if a is None else (a.shape, a.dtype)} vs {(t.shape, t.dtype)})")
    state = jax.tree.unflatten(treedef, [jnp.asarray(a) for a in leaves])
    curves = {k[len("curve_"):]: v for k, v in files.items() if k.startswith("curve_")}
    meta["snapshot_leaves"] = {int(s): [files[f"snap_{s}_{i:05d}"] for i in range(len(
        [k for k in files if k.startswith(f"snap_{s}_")]))] for s in meta.get("snapshots_taken", [])}
    return state, curves, meta


def check_resumable(path: str, saved: dict, meta: dict) -> None:
    """Refuse a checkpoint made for another run: algorithm, configs, seeds, schedule or env params."""
    for k in ("algo", "seeds", "schedule", "configs", "snapshot_steps"):
        if saved.get(k) != json.loads(json.dumps(jsonable(meta[k]))):
            raise ValueError(f"{path}: the checkpoint's {k} do not match this run ({saved.get(k)!r} there, "
                             f"{meta[k]!r} now); use another checkpoint path or the original settings")
    new = json.loads(json.dumps(jsonable(meta["env_params"])))
    for i, (old_run, new_run) in enumerate(zip(saved.get("env_params") or [{}] * len(new), new, strict=True)):
        for name in sorted(set(old_run) | set(new_run)):
            if old_run.get(name) != new_run.get(name):
                raise ValueError(f"{path}: checkpoint was made under other env params (run {i}, {name}: "
                                 f"{old_run.get(name)!r} there, {new_run.get(name)!r} now); use another "
                                 "checkpoint path or the original env settings")
