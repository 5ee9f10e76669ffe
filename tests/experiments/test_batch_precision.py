"""A batch of the matrix resolves ``matmul_dtype = "auto"`` where it trains, records the precision, and trains on in
that precision when it is resumed from its checkpoint, whatever ``auto`` picks on the machine that resumes it."""

from __future__ import annotations

import pytest

from piezonav.agents.policy import load_policy
from piezonav.agents.registry import config_to_dict, make_config
from piezonav.experiments.execution import run_batch
from piezonav.experiments.matrix import Batch, Run, batch_key, canonical_env, run_key
from piezonav.files import read_json

TINY = {"hidden": (16,), "buffer_size": 256, "batch_size": 16, "warmup_steps": 64}
STEPS = 1_024


class Interrupted(Exception):
    """Stands for a training process killed after its first checkpoint."""


def _stop(_progress: dict) -> None:
    raise Interrupted


def test_a_resumed_batch_keeps_the_precision_it_started_with(tmp_path, auto_picks):
    agent = config_to_dict(make_config("sac", TINY, resolve=False))
    env = canonical_env({})
    run = Run(run_key("sac", agent, env, STEPS, 42), "sac", agent, env, STEPS, 42)
    batch = Batch(batch_key("sac", agent, STEPS), "sac", STEPS, (run,))
    out, started = tmp_path / "res", tmp_path / "res" / "batches" / batch.key
    auto_picks("bfloat16_all")
    with pytest.raises(Interrupted):
        run_batch(out, batch, 1, 256, progress=_stop, checkpoint_every=512, workers=1)
    assert (started / "checkpoint.npz").exists()
    assert read_json(started / "batch.json")["matmul_dtype"] == "bfloat16_all"        # recorded at the start
    auto_picks("float32")                                    # resumed on a machine whose auto picks float32
    assert run_batch(out, batch, 1, 256, checkpoint_every=512, workers=1) == "done"
    assert not started.exists()
    record = read_json(out / "runs" / run.key / "run.json")
    assert record["matmul_dtype"] == "bfloat16_all" and record["agent"]["matmul_dtype"] == "auto"
    assert load_policy(str(out / "runs" / run.key / "policy.npz")).config.matmul_dtype == "bfloat16_all"
