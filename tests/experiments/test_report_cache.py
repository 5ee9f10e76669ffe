"""The report's Section 2 from the user cache: the same report as computed afresh; a new key, a torn or foreign entry
recompute and overwrite it; the cache can be turned off. Section 2's studies are stubbed (the mechanism is under
test, not the FE model): a stub result with NumPy values, one stub figure."""

from __future__ import annotations

import json

import numpy as np
import pytest

from piezonav import user_cache
from piezonav.experiments import report_harvest as rh
from piezonav.experiments.execution import manifest_for, prepare_results_dir
from piezonav.experiments.matrix import experiment_matrix, plan_batches
from piezonav.experiments.reproduction_report import write_report


@pytest.fixture
def stub(monkeypatch, tmp_path):
    """Section 2 stubbed, the user cache in ``tmp_path / "cache"``; returns the calls made to the stub's compute."""
    calls = []

    def compute(study, sobol_n, frame, circuit):
        calls.append(sobol_n)
        return {"patches": [{"patch": "P3", "power_w": {"hover": np.float64(1.234567e-3), "max_throttle": 2e-3}}],
                "modal": [{"fe_hz": np.float64(31.04)}], "mission": {"energy_per_patch_j": np.float32(0.0123)},
                "curve": np.linspace(0, 1, 5)}

    def draw_figures(study, res, fig_dir):
        fig_dir.mkdir(parents=True, exist_ok=True)
        (fig_dir / "stub.png").write_bytes(b"\x89PNG stub " + bytes(range(256)))
        return {"stub": str(fig_dir / "stub.png")}

    def render_markdown(study, res, figs):
        return f"# Section 2 report\n## Table 4 — stub\n\n{res['curve'][1]:.3f}\n\n![stub]({figs['stub']})\n"

    monkeypatch.setenv("PIEZONAV_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv(rh.CACHE_ENV, raising=False)
    for name, fn in (("compute", compute), ("draw_figures", draw_figures), ("render_markdown", render_markdown)):
        monkeypatch.setattr(rh, name, fn)
    return calls


def _results(tmp_path, write_synthetic_runs):
    out = tmp_path / "res"
    cells = experiment_matrix("quick")
    manifest = manifest_for("quick", cells, plan_batches(cells))
    prepare_results_dir(out, manifest)
    rng = np.random.default_rng(0)

    def evaluation(cell, seed):
        succ = (rng.random(10) < 0.7).astype(float).tolist()
        return {"success": succ, "battery_used_pct": [35.0] * 10, "episode_return": succ, "steps": [100.0] * 10,
                "harvested_energy_j": [1e-3] * 10, "climb_fraction": [0.5] * 10, "crash": [1 - s for s in succ]}

    write_synthetic_runs(out, manifest, evaluation)
    for path in (out / "runs").glob("*/curves.json"):            # Figure 1's battery panel
        path.write_text(json.dumps(json.loads(path.read_text()) | {"battery_used_pct": [40.0] * 10}))
    return out


def _files(out):
    return {p.relative_to(out).as_posix(): p.read_bytes() for p in [out / "report.md", out / "report.html",
                                                                    *sorted((out / "figures").rglob("*.png"))]}


def test_the_cached_report_is_byte_identical_to_the_uncached_one(stub, tmp_path, synthetic_runs):
    out = _results(tmp_path, synthetic_runs)
    write_report(out, sobol_n=16, cache=False)
    fresh = _files(out)
    assert stub == [16] and not rh.cache_path().exists()          # cache=False: neither read nor written
    write_report(out, sobol_n=16)                                  # fills the cache
    assert _files(out) == fresh and rh.cache_path().exists()
    for p in (out / "figures").rglob("*.png"):
        p.unlink()
    write_report(out, sobol_n=16)                                  # from the cache, its figure written back
    assert stub == [16, 16] and _files(out) == fresh
    assert "figures/harvest/stub.png" in fresh and "1.2346 / 2.0000 mW" in fresh["report.md"].decode()


def test_a_changed_key_recomputes_and_overwrites(stub, tmp_path, monkeypatch):
    rh.harvest_section(tmp_path / "f", sobol_n=16)
    rh.harvest_section(tmp_path / "f", sobol_n=16)
    assert stub == [16]
    rh.harvest_section(tmp_path / "f", sobol_n=32)                 # another input
    assert stub == [16, 32]
    monkeypatch.setattr(rh, "__version__", "99.0")                 # another version of the package
    rh.harvest_section(tmp_path / "f", sobol_n=32)
    assert stub == [16, 32, 32]
    key = rh.cache_key(rh.preset("paper"), 32)
    assert json.loads(rh.cache_path().read_text())["key"] == key
    rh.harvest_section(tmp_path / "f", sobol_n=32)
    assert stub == [16, 32, 32]


def test_the_key_covers_the_study_the_code_and_the_libraries(monkeypatch):
    from dataclasses import replace

    study = rh.preset("paper")
    key = rh.cache_key(study, 128)
    assert rh.cache_key(replace(study, name="other"), 128) != key
    monkeypatch.setattr(rh, "source_digest", lambda: "0" * 64)
    assert rh.cache_key(study, 128) != key
    monkeypatch.undo()
    monkeypatch.setattr(rh.metadata, "version", lambda name: "0.0")
    assert rh.cache_key(study, 128) != key


@pytest.mark.parametrize("damage", ["torn", "foreign", "bad figure", "not json"])
def test_a_torn_or_foreign_entry_is_ignored_and_rewritten(stub, tmp_path, damage):
    first = rh.harvest_section(tmp_path / "f", sobol_n=16)
    path = rh.cache_path()
    text = path.read_text()
    entry = json.loads(text)
    if damage == "torn":
        path.write_text(text[: len(text) // 2])
    elif damage == "foreign":
        path.write_text(json.dumps({"key": entry["key"], "payload": {"md": 1}}))
    elif damage == "bad figure":
        path.write_text(json.dumps({"key": entry["key"], "payload": {**entry["payload"], "png": {"stub.png": "no ! b64"}}}))
    else:
        path.write_bytes(b"\xff\x00")
    again = rh.harvest_section(tmp_path / "f", sobol_n=16)
    assert stub == [16, 16] and again == first
    assert json.loads(path.read_text()) == entry                  # rewritten whole


def test_the_environment_variable_turns_the_cache_off(stub, tmp_path, monkeypatch):
    monkeypatch.setenv(rh.CACHE_ENV, "0")
    rh.harvest_section(tmp_path / "f", sobol_n=16)
    rh.harvest_section(tmp_path / "f", sobol_n=16)
    assert stub == [16, 16] and not rh.cache_path().exists()
    assert rh.cache_enabled(True) and not rh.cache_enabled(False)


def test_an_interrupted_write_leaves_the_old_entry(tmp_path, monkeypatch):
    from piezonav import files

    path = tmp_path / "e.json"
    user_cache.write_entry(path, "k", {"a": 1})

    def crash(src, dst):
        raise KeyboardInterrupt                                    # killed after the temporary file, before the rename

    monkeypatch.setattr(files.os, "replace", crash)
    with pytest.raises(KeyboardInterrupt):
        user_cache.write_entry(path, "k2", {"a": 2})
    assert user_cache.read_entry(path, "k") == {"a": 1} and user_cache.read_entry(path, "k2") is None
    assert [p.name for p in tmp_path.iterdir()] == ["e.json"]     # the temporary file removed
