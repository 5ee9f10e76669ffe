"""``matmul_dtype = "auto"``: the choice rule, the per-machine cache, and configs that record what ran."""

from __future__ import annotations

import json

import pytest

from piezonav.agents import dqn, ppo, precision, sac
from piezonav.agents.networks import MATMUL_DTYPES
from piezonav.agents.registry import make_config, per_run_configs

SLOW_BF16 = {"float32": 100.0, "bfloat16": 121.0, "bfloat16_all": 143.0}     # AVX2-like: bf16 emulated
FAST_BF16 = {"float32": 100.0, "bfloat16": 70.0, "bfloat16_all": 60.0}       # AMX-like


def test_choose_takes_the_fastest_allowed_and_bf16_only_with_a_clear_gain():
    assert precision.choose(SLOW_BF16, sac.AUTO_MATMUL_DTYPES) == "float32"
    assert precision.choose(FAST_BF16, sac.AUTO_MATMUL_DTYPES) == "bfloat16_all"
    assert precision.choose(FAST_BF16, dqn.AUTO_MATMUL_DTYPES) == "bfloat16"      # never bf16 weight gradients
    assert precision.choose(FAST_BF16, ppo.AUTO_MATMUL_DTYPES) == "float32"
    near = {"float32": 100.0, "bfloat16": 91.0, "bfloat16_all": 95.0}
    assert precision.choose(near, sac.AUTO_MATMUL_DTYPES) == "float32"              # 9 % < MIN_GAIN: noise
    assert precision.choose({**near, "bfloat16": 89.0}, sac.AUTO_MATMUL_DTYPES) == "bfloat16"


@pytest.fixture
def counted(monkeypatch, tmp_path):
    """A fresh cache directory and a fake measurement that counts its calls."""
    monkeypatch.setenv("PIEZONAV_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(precision, "_memo", {})
    calls = []

    def fake():
        calls.append(1)
        return dict(FAST_BF16)

    monkeypatch.setattr(precision, "time_update_products", fake)
    return calls, tmp_path


def test_measured_once_per_machine_then_read_from_the_cache(counted, monkeypatch):
    calls, cache = counted
    first = precision.measured_times()
    assert calls == [1] and first["times_us"] == FAST_BF16
    monkeypatch.setattr(precision, "_memo", {})                  # a new process: reads the file
    assert precision.measured_times()["times_us"] == FAST_BF16 and calls == [1]
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_max_isa=AVX2")     # another instruction set: measured again
    assert precision.machine_key() != first["key"] and "isa AVX2" in precision.machine_key()
    precision.measured_times()
    assert calls == [1, 1] and len(json.loads((cache / precision.CACHE_FILE).read_text())) == 2


def test_a_broken_cache_file_is_measured_again_not_an_error(counted, monkeypatch):
    calls, cache = counted
    (cache / precision.CACHE_FILE).write_text("{not json")
    assert precision.measured_times()["times_us"] == FAST_BF16 and calls == [1]
    monkeypatch.setattr(precision, "_memo", {})
    (cache / precision.CACHE_FILE).write_text(json.dumps({precision.machine_key(): {"times_us": "nonsense"}}))
    precision.measured_times()
    assert calls == [1, 1]


def test_configs_record_the_precision_that_runs(counted):
    calls, _ = counted
    assert sac.PRESETS["default"]["matmul_dtype"] == "auto" and dqn.PRESETS["default"]["matmul_dtype"] == "auto"
    assert make_config("sac").matmul_dtype == "bfloat16_all"
    assert make_config("dqn").matmul_dtype == "bfloat16"
    assert make_config("ppo", {"matmul_dtype": "auto"}).matmul_dtype == "float32"
    assert make_config("sac", {"matmul_dtype": "float32"}).matmul_dtype == "float32"   # asked for: kept
    assert make_config("sac", preset="paper").matmul_dtype == "float32"
    cfgs = per_run_configs(sac, [sac.SACConfig(matmul_dtype="auto")] * 2, 2)
    assert [c.matmul_dtype for c in cfgs] == ["bfloat16_all"] * 2
    assert calls == [1]


def test_the_real_measurement_times_every_precision():
    times = precision.time_update_products(rounds=1, steps=2)
    assert set(times) == set(MATMUL_DTYPES) and all(0 < t < 1e6 for t in times.values())
