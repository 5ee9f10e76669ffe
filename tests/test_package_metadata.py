"""What a user who copies or cites piezonav relies on: the licence the metadata declares is the file shipped, and one
version string (``piezonav.__version__``) is what the build, ``--version``, the citation file and the changelog say."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from importlib.metadata import metadata, version
from pathlib import Path

import yaml

import piezonav

ROOT = Path(__file__).resolve().parents[1]


def test_the_declared_licence_is_the_mit_text_shipped_beside_it():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]       # PEP 639 SPDX expression
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "Permission is hereby granted, free of charge" in text
    assert re.search(r"Copyright \(c\) \d{4} ", text)
    assert metadata("piezonav")["License-Expression"] == "MIT"


def test_one_version_string_everywhere():
    v = piezonav.__version__
    assert re.fullmatch(r"\d+\.\d+\.\d+", v)
    assert "version" in tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dynamic"]
    assert version("piezonav") == v
    out = subprocess.run([sys.executable, "-m", "piezonav", "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == f"piezonav {v}"
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert (cff["cff-version"], cff["version"], cff["license"]) == ("1.2.0", v, "MIT")
    released = re.findall(r"^## (\d+\.\d+\.\d+) — \d{4}-\d{2}-\d{2}$", (ROOT / "CHANGELOG.md").read_text(), re.M)
    assert released and released[0] == v                      # the newest release heading is this version


def test_the_citation_names_the_paper_it_reproduces_without_inventing_its_authors():
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    (paper,) = [r for r in cff["references"] if r["type"] == "article"]
    assert "F450" in paper["title"] and "not stated" in paper["authors"][0]["name"].lower()
