"""The scripts in ``examples/`` run as a researcher runs them (a fresh interpreter each, with a timeout) and print
what their docstrings promise."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _run(script: str, *args: str, timeout: float) -> str:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, str(EXAMPLES / script), *args], capture_output=True, text=True, env=env,
                          timeout=timeout, cwd=EXAMPLES)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.stdout


def test_every_example_says_what_it_shows_and_how_long_it_takes():
    scripts = sorted(EXAMPLES.glob("*.py"))
    assert len(scripts) >= 4
    for script in scripts:
        doc = script.read_text().split('"""')[1]
        assert "Shows:" in doc and re.search(r"Run: .*about \d+ s", doc, re.S), script.name


@pytest.mark.slow
def test_own_arm_from_toml_to_a_power_table():
    out = _run("own_arm_power_table.py", timeout=120)
    assert "paper+own_arm: 260 mm CFRP arm, patch root" in out
    f1 = float(re.search(r"natural frequencies \(Hz\): ([\d.]+)", out).group(1))
    assert 30 < f1 < 150 and abs(f1 - 57.68) > 0.5              # its own arm, not the paper's 57.68 Hz
    powers = [float(m) for m in re.findall(r"^\w+\s+\d+\s+([\d.]+)$", out, re.M)]
    assert len(powers) == 3 and all(p > 0 for p in powers)
    assert "power table: 61 speeds 4000–10000 RPM" in out


@pytest.mark.slow
def test_custom_reward_term_is_added_to_the_papers():
    out = _run("custom_reward.py", timeout=240)
    m = re.search(r"reward: ([-\d.]+) in all = ([-\d.]+) \(the paper's terms\) ([-+\d.]+) \(clearance, on (\d+) steps\)",
                  out)
    total, paper, term, steps = float(m[1]), float(m[2]), float(m[3]), int(m[4])
    assert total == pytest.approx(paper + term, abs=0.02)
    assert term < 0 and steps > 0


@pytest.mark.slow
def test_training_on_the_quadrotor_with_a_frame_table(tmp_path):
    out = _run("quadrotor_frame_table.py", str(tmp_path), timeout=420)
    assert "frame table: 4 patches × 4 motors" in out and "quadrotor with harvest_arms = 4" in out
    conf = json.loads((tmp_path / "sac_quad" / "config.json").read_text())
    assert len(conf["env"]["params"]["harvest_frame_w"]) == 4           # the frame's P_ij went into the env
    assert out.count("deterministic episodes per seed") == 2            # train's metrics, then evaluate's


@pytest.mark.slow
def test_a_policy_flown_by_fly_in_sitl(tmp_path):
    out = _run("fly_in_sitl.py", str(tmp_path), timeout=420)
    summary = json.loads(out[out.index("{"):out.rindex("}") + 1])
    assert summary["reason"] == "2 s flown" and summary["landed"] and summary["disarmed"]
    assert [p["phase"] for p in summary["phases"]][-3:] == ["mission", "land", "disarm"]
    rows = int(re.search(r"flight log flight.csv: (\d+) rows", out).group(1))
    assert rows > 20
