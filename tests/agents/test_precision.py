"""``matmul_dtype = "auto"``: the choice rule, the per-machine cache, the fresh-process measurement, and configs
that record what ran."""

from __future__ import annotations

import itertools
import json
import math

import pytest

from piezonav.agents import dqn, ppo, precision, sac
from piezonav.agents.networks import MATMUL_DTYPES
from piezonav.agents.registry import make_config, per_run_configs

SLOW_BF16 = {"float32": 100.0, "bfloat16": 121.0, "bfloat16_all": 143.0}     # AVX2-like: bf16 emulated
FAST_BF16 = {"float32": 100.0, "bfloat16": 70.0, "bfloat16_all": 60.0}       # AMX-like
TIED_BF16 = {"float32": 100.0, "bfloat16": 61.0, "bfloat16_all": 60.0}       # AVX-512 BF16-like: a near-tie
CLEAR_BF16 = {"float32": 100.0, "bfloat16": 70.0, "bfloat16_all": 50.0}      # every step a clear gain


def test_choose_takes_the_fastest_allowed_and_bf16_only_with_a_clear_gain():
    assert precision.choose(SLOW_BF16, sac.AUTO_MATMUL_DTYPES) == "float32"
    assert precision.choose(FAST_BF16, sac.AUTO_MATMUL_DTYPES) == "bfloat16_all"
    assert precision.choose(FAST_BF16, dqn.AUTO_MATMUL_DTYPES) == "bfloat16"      # never bf16 weight gradients
    assert precision.choose(FAST_BF16, ppo.AUTO_MATMUL_DTYPES) == "float32"
    near = {"float32": 100.0, "bfloat16": 91.0, "bfloat16_all": 95.0}
    assert precision.choose(near, sac.AUTO_MATMUL_DTYPES) == "float32"              # 9 % < MIN_GAIN: noise
    assert precision.choose({**near, "bfloat16": 89.0}, sac.AUTO_MATMUL_DTYPES) == "bfloat16"
    # bfloat16_all: 15 % off float32's time, 10.5 % off bfloat16's
    assert precision.choose({**near, "bfloat16": 95.0, "bfloat16_all": 85.0}, sac.AUTO_MATMUL_DTYPES) == "bfloat16_all"


def test_a_near_tie_goes_to_the_more_exact_precision_whichever_way_the_noise_falls():
    assert set(precision.PREFERENCE) == set(MATMUL_DTYPES)
    assert precision.choose(TIED_BF16, sac.AUTO_MATMUL_DTYPES) == "bfloat16"
    assert precision.choose({**TIED_BF16, "bfloat16": 59.0}, sac.AUTO_MATMUL_DTYPES) == "bfloat16"
    # every precision's time moved by up to ±4 %: one answer wherever the gaps are more than that away from the
    # margin (a tie, or a clear gain)
    factors = (0.96, 1.0, 1.04)
    for base, expect in ((TIED_BF16, "bfloat16"), (SLOW_BF16, "float32"), (CLEAR_BF16, "bfloat16_all")):
        picks = {precision.choose({d: base[d] * f for d, f in zip(MATMUL_DTYPES, fs, strict=True)},
                                  sac.AUTO_MATMUL_DTYPES) for fs in itertools.product(factors, repeat=3)}
        assert picks == {expect}, base
    # the less exact one wins only with the margin: bfloat16_all 11 % below bfloat16, not 9 %
    assert precision.choose({**TIED_BF16, "bfloat16_all": 0.89 * 61.0}, sac.AUTO_MATMUL_DTYPES) == "bfloat16_all"
    assert precision.choose({**TIED_BF16, "bfloat16_all": 0.91 * 61.0}, sac.AUTO_MATMUL_DTYPES) == "bfloat16"
    assert precision.choose(TIED_BF16, sac.AUTO_MATMUL_DTYPES, min_gain=0.0) == "bfloat16_all"   # no margin: fastest


@pytest.mark.parametrize("times, candidates, min_gain", [
    (FAST_BF16, (), 0.1),                                                  # nothing to choose from
    (FAST_BF16, ("float32", "float16"), 0.1),                              # unknown precision
    (FAST_BF16, ("float32", "float32"), 0.1),                              # repeated
    ({"float32": 100.0, "bfloat16": 70.0}, sac.AUTO_MATMUL_DTYPES, 0.1),   # a candidate without a time
    ({**FAST_BF16, "bfloat16": -1.0}, sac.AUTO_MATMUL_DTYPES, 0.1),
    ({**FAST_BF16, "bfloat16": 0.0}, sac.AUTO_MATMUL_DTYPES, 0.1),
    ({**FAST_BF16, "bfloat16": math.nan}, sac.AUTO_MATMUL_DTYPES, 0.1),
    ({**FAST_BF16, "bfloat16": math.inf}, sac.AUTO_MATMUL_DTYPES, 0.1),
    ({**FAST_BF16, "bfloat16": "70"}, sac.AUTO_MATMUL_DTYPES, 0.1),
    ({**FAST_BF16, "bfloat16": True}, sac.AUTO_MATMUL_DTYPES, 0.1),
    ("fast", sac.AUTO_MATMUL_DTYPES, 0.1),
    (FAST_BF16, sac.AUTO_MATMUL_DTYPES, 1.0),                              # a margin of the whole time
    (FAST_BF16, sac.AUTO_MATMUL_DTYPES, -0.1),
])
def test_choose_rejects_bad_inputs(times, candidates, min_gain):
    with pytest.raises(ValueError, match="invalid"):
        precision.choose(times, candidates, min_gain)


@pytest.fixture
def counted(monkeypatch, tmp_path):
    """A fresh cache directory and a fake measurement (FAST_BF16 unless ``times`` is changed) counting its calls."""
    monkeypatch.setenv("PIEZONAV_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(precision, "_memo", {})
    calls, times = [], dict(FAST_BF16)

    def fake(*_, **__):
        calls.append(1)
        return dict(times)

    monkeypatch.setattr(precision, "measure_in_fresh_process", fake)
    return calls, tmp_path, times


def test_measured_once_per_machine_then_read_from_the_cache(counted, monkeypatch):
    calls, cache, _ = counted
    first = precision.measured_times()
    assert calls == [1] and first["times_us"] == FAST_BF16
    assert precision.TIMING in first["key"]                     # times measured another way are measured again
    monkeypatch.setattr(precision, "_memo", {})                  # a new process: reads the file
    assert precision.measured_times()["times_us"] == FAST_BF16 and calls == [1]
    other = "AVX" if precision.max_isa() == "AVX2" else "AVX2"   # another instruction set (CI may hold one already)
    monkeypatch.setenv("XLA_FLAGS", f"--xla_cpu_max_isa={other}")  # ... is measured again
    assert precision.machine_key() != first["key"] and f"isa {other}|" in precision.machine_key()
    precision.measured_times()
    assert calls == [1, 1] and len(json.loads((cache / precision.CACHE_FILE).read_text())) == 2


def test_a_broken_cache_file_is_measured_again_not_an_error(counted, monkeypatch):
    calls, cache, _ = counted
    (cache / precision.CACHE_FILE).write_text("{not json")
    assert precision.measured_times()["times_us"] == FAST_BF16 and calls == [1]
    for nonsense in ("nonsense", {"float32": 1.0}, {**FAST_BF16, "bfloat16": -3.0}):
        monkeypatch.setattr(precision, "_memo", {})
        (cache / precision.CACHE_FILE).write_text(json.dumps({precision.machine_key(): {"times_us": nonsense}}))
        precision.measured_times()
    assert calls == [1, 1, 1, 1]


def test_configs_record_the_precision_that_runs(counted):
    calls, _, _ = counted
    assert sac.PRESETS["default"]["matmul_dtype"] == "auto" and dqn.PRESETS["default"]["matmul_dtype"] == "auto"
    assert make_config("sac").matmul_dtype == "bfloat16_all"
    assert make_config("dqn").matmul_dtype == "bfloat16"
    assert make_config("ppo", {"matmul_dtype": "auto"}).matmul_dtype == "float32"
    assert make_config("sac", {"matmul_dtype": "float32"}).matmul_dtype == "float32"   # asked for: kept
    assert make_config("sac", preset="paper").matmul_dtype == "float32"
    cfgs = per_run_configs(sac, [sac.SACConfig(matmul_dtype="auto")] * 2, 2)
    assert [c.matmul_dtype for c in cfgs] == ["bfloat16_all"] * 2
    assert calls == [1]
    assert make_config("sac", resolve=False).matmul_dtype == "auto"          # the request, for a run's identity
    assert make_config("sac", resolve=False) == make_config("sac", {"matmul_dtype": "auto"}, resolve=False)


def test_a_recorded_precision_wins_over_this_machines_pick(counted):
    calls, _, _ = counted
    requested = make_config("sac", resolve=False)
    assert precision.resolve_config(requested, sac.AUTO_MATMUL_DTYPES, "float32").matmul_dtype == "float32"
    assert calls == []                                   # nothing measured: the record decides
    asked = make_config("sac", {"matmul_dtype": "bfloat16"})
    assert precision.resolve_config(asked, sac.AUTO_MATMUL_DTYPES, "float32") == asked     # a concrete request: kept
    with pytest.raises(ValueError, match="recorded matmul_dtype"):
        precision.resolve_config(make_config("dqn", resolve=False), dqn.AUTO_MATMUL_DTYPES, "bfloat16_all")


def test_a_run_directory_resumes_in_its_recorded_precision(counted, tmp_path):
    """``piezonav train`` into a run directory whose config.json says bfloat16_all, on a machine whose ``auto``
    picks float32: the run goes on in bfloat16_all instead of being refused as another run."""
    from piezonav.agents import rundir
    from piezonav.nav.env import make_env

    _, _, times = counted
    env, params = make_env("point-mass")
    cfg = make_config("sac", {"hidden": (16,), "buffer_size": 256, "batch_size": 16, "warmup_steps": 64},
                      resolve=False)
    out = str(tmp_path / "run")
    first = rundir.train_run(out, "sac", env, params, [42], 1_024, cfg, curve_every=512, max_chunks=0)
    assert first["status"] == "partial" and rundir.read_config(out)["agent_config"]["matmul_dtype"] == "bfloat16_all"
    times.update(SLOW_BF16)                                         # the other machine
    precision._memo.clear()
    (tmp_path / precision.CACHE_FILE).unlink()
    assert make_config("sac").matmul_dtype == "float32"
    again = rundir.train_run(out, "sac", env, params, [42], 1_024, cfg, curve_every=512, max_chunks=0)
    assert again["status"] == "partial" and rundir.read_config(out)["agent_config"]["matmul_dtype"] == "bfloat16_all"


def test_the_real_measurement_runs_in_a_fresh_process_and_times_every_precision():
    times = precision.measure_in_fresh_process(rounds=1, steps=2)
    assert precision.valid_times(times) and set(times) == set(MATMUL_DTYPES) and all(t < 1e6 for t in times.values())


def test_a_failed_measurement_says_so(monkeypatch):
    monkeypatch.setattr(precision.sys, "executable", "false")
    with pytest.raises(RuntimeError, match="fresh process failed"):
        precision.measure_in_fresh_process(rounds=1, steps=1)
