"""The wheel works outside the checkout (issue 36, item 4): built from the tracked files alone, installed in a fresh
venv, it runs ``piezonav --help`` and a short train + evaluate from a folder far from the source, imports itself from
the venv (not from a source tree), and carries every data file of the package."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TINY = ["--algo", "sac", "--seeds", "3", "--steps", "192", "--curve-every", "64", "--checkpoint-every", "192",
        "--episodes", "2", "--set", "hidden=[8]", "--set", "warmup_steps=40", "--set", "batch_size=8",
        "--set", "buffer_size=128", "--workers", "1"]


def _tracked(under: str = "") -> list[str]:
    out = subprocess.run(["git", "ls-files", "-z", "--", under or "."], cwd=ROOT, capture_output=True, text=True, check=True)
    return [p for p in out.stdout.split("\0") if p and (ROOT / p).is_file()]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel ``python -m build`` makes from a copy of the tracked files (what a release builds)."""
    pytest.importorskip("build")
    tree, dist = tmp_path_factory.mktemp("tree"), tmp_path_factory.mktemp("dist")
    for rel in _tracked():
        (tree / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, tree / rel)
    subprocess.run([sys.executable, "-m", "build", "--wheel", "--outdir", str(dist), str(tree)], check=True,
                   capture_output=True, timeout=600)
    (whl,) = dist.glob("piezonav-*.whl")
    return whl


@pytest.fixture(scope="module")
def venv(wheel, tmp_path_factory) -> Path:
    """A fresh venv (the system's packages visible, so JAX is not downloaded again) with the wheel alone installed."""
    env_dir = tmp_path_factory.mktemp("venv") / "env"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(env_dir)], check=True, timeout=300)
    subprocess.run([str(env_dir / "bin" / "python"), "-m", "pip", "install", "--no-deps", "--ignore-installed",
                    "--no-index", str(wheel)], check=True, capture_output=True, timeout=300)
    return env_dir


def _in_venv(venv: Path, cwd: Path, *argv: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    proc = subprocess.run(list(argv), cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, (argv, proc.stderr[-3000:])
    return proc


@pytest.mark.slow
def test_the_wheel_holds_every_package_file_and_its_data(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = [p for p in _tracked("src/piezonav") if p.removeprefix("src/") not in names]
    assert missing == [], f"tracked package files not in the wheel: {missing}"
    assert {"piezonav/data/paper_values.json", "piezonav/data/harvest_table.json"} <= names
    assert not any(n.startswith(("tests/", "examples/", "benchmarks/")) for n in names)


@pytest.mark.slow
def test_the_installed_wheel_runs_from_anywhere(venv, tmp_path):
    work = tmp_path / "elsewhere"
    work.mkdir()
    where = _in_venv(venv, work, "python", "-c", "import piezonav, piezonav.data as d; print(piezonav.__file__); "
                     "print(len(d.paper_values()), len(d.harvest_table()['rpm']))").stdout.split()
    assert Path(where[0]).resolve().is_relative_to(venv.resolve()), f"imported {where[0]}, not the venv's wheel"
    assert int(where[1]) > 5 and int(where[2]) >= 2                   # the paper values and the harvest table load
    assert "train" in _in_venv(venv, work, "piezonav", "--help").stdout

    run = work / "runs" / "sac"
    _in_venv(venv, work, "piezonav", "train", *TINY, "--out", str(run), "--json", timeout=900)
    conf = json.loads((run / "config.json").read_text())
    assert conf["algo"] == "sac" and conf["env"]["name"] == "nav"
    again = json.loads(_in_venv(venv, work, "piezonav", "evaluate", str(run), "--episodes", "2", "--json",
                                timeout=600).stdout)
    assert [r["seed"] for r in again["per_seed"]] == [3] and again["episodes_per_seed"] == 2
