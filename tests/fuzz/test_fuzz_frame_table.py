"""Fuzzed four-arm frame tables (``train --dynamics quadrotor --frame-table PIJ.json``): a table is either taken
into the env (training starts) or refused in one line naming what is wrong, exit 2, with no run directory made.
Training itself is replaced by a stub: the table is read and the env built before it, as the CLI does."""

from __future__ import annotations

import copy
import json
import math
import tempfile
from pathlib import Path
from unittest import mock

from _fuzz import JUNK, NUMBERS, VALUES, assert_result_or_refusal, budget, run_cli
from hypothesis import example, given
from hypothesis import strategies as st

from piezonav.agents import rundir
from piezonav.harvest.coupled.power_table import TABLE_FORMAT

#: A valid table: two patches × four motors × two tones × three speeds.
BASE = {"format": TABLE_FORMAT, "preset": "paper-frame", "rpm": [4000.0, 7000.0, 10000.0], "patches": ["root1", "root2"],
        "tones": ["imbalance", "blade"],
        "power_w": [[[[1e-4 * (i + j + k + r) for r in range(3)] for k in range(2)] for j in range(4)] for i in range(2)]}
FIELDS = ("format", "rpm", "patches", "tones", "power_w", "frame table")


class TrainingStarted(Exception):
    """The table was taken and the env built: what would train next."""


def _train(table_text: str) -> tuple[str | int, str, list[str]]:
    """(exit code or ``"accepted"``, stderr, what is in the folder of ``--out``) for the table's JSON text."""
    with tempfile.TemporaryDirectory() as d:
        table, out = Path(d) / "pij.json", Path(d) / "runs" / "quad"
        table.write_text(table_text, encoding="utf-8")
        argv = ["train", "--algo", "sac", "--dynamics", "quadrotor", "--frame-table", str(table), "--out", str(out),
                "--steps", "1000", "--seeds", "1", "--workers", "1"]
        with mock.patch.object(rundir, "train_run", side_effect=TrainingStarted):
            try:
                code, _, err = run_cli(argv)
            except TrainingStarted:
                code, err = "accepted", ""
        return code, err, sorted(p.name for p in out.parent.glob("*")) if out.parent.exists() else []


def _mutated(draw, doc: dict) -> dict:
    """``doc`` with one field replaced, dropped, or one entry of its nested power array replaced."""
    doc = copy.deepcopy(doc)
    key = draw(st.sampled_from(sorted(doc) + ["power_w[…]", "extra"]))
    how = draw(st.sampled_from(["replace", "drop"]))
    if key == "power_w[…]" and doc.get("power_w") == BASE["power_w"]:
        i, j, k, r = (draw(st.integers(0, n - 1)) for n in (2, 4, 2, 3))
        doc["power_w"][i][j][k][r] = draw(VALUES)
    elif how == "drop" or key == "power_w[…]":
        doc.pop(key, None)
    else:
        doc[key] = draw(VALUES)
    return doc


@st.composite
def tables(draw) -> str:
    doc = _mutated(draw, BASE)
    if draw(st.booleans()):
        doc = _mutated(draw, doc)
    return json.dumps(doc, allow_nan=True)


@budget(30)
@given(text=tables())
@example(text=json.dumps(BASE))
@example(text=json.dumps(BASE | {"rpm": [4000.0, math.inf, 1e4]}, allow_nan=True))
@example(text=json.dumps(BASE | {"patches": ["a", "b", "c", "d", "e"]}))
@example(text="{")
@example(text=json.dumps(BASE | {"patches": 0.0}))
@example(text=json.dumps(BASE | {"patches": "root"}))
@example(text=json.dumps(BASE | {"rpm": [math.nan, 7000.0, 1e4]}, allow_nan=True))
@example(text=json.dumps(BASE | {"rpm": [-3000.0, 0.0, 1e4]}))
def test_a_frame_table_is_taken_or_refused_in_one_line(text):
    code, err, made = _train(text)
    if code == "accepted":
        return
    assert_result_or_refusal(code, err, FIELDS)
    assert code == 2 and made == [], f"refused, yet --out's folder holds {made}"


@budget(15)
@given(value=st.one_of(NUMBERS, JUNK))
def test_a_table_that_is_no_object_is_refused(value):
    code, err, made = _train(json.dumps(value, allow_nan=True))
    assert code == 2 and made == []
    assert_result_or_refusal(code, err, FIELDS)
