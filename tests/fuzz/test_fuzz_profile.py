"""Fuzzed mission CSV profiles (``harvest mission --profile``, ``harvest frame mission --profile``): the reader
returns a uniform RPM history or refuses in one line naming the column; a refused profile is exit 2 from the CLI
with that line, before any flight is simulated."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from _fuzz import NUMBERS, assert_result_or_refusal, budget, run_cli
from hypothesis import example, given
from hypothesis import strategies as st

from piezonav.harvest.circuits.sensor_chain import HISTORY_INTERVAL_S, read_profile_csv

COLUMNS = ["time_s", "rpm", "rpm_1", "rpm_2", "rpm_3", "rpm_4", "rpm_10", "rpm_x", "volts", " time_s", "RPM", ""]
CELL = st.one_of(NUMBERS.map(repr), st.sampled_from(["", " ", "nan", "inf", "-1", "1e999", "abc", "1_0", "0x1"]),
                 st.text(max_size=5))


@st.composite
def any_profile(draw) -> str:
    """A CSV that may be anything near a profile: odd headers, cells, comments and blank lines."""
    header = draw(st.lists(st.sampled_from(COLUMNS), min_size=0, max_size=5))
    rows = draw(st.lists(st.lists(CELL, max_size=6), max_size=5))
    lines = [",".join(header), *(",".join(r) for r in rows)]
    extra = draw(st.lists(st.sampled_from(["# a comment", "", "   ", "#time_s,rpm"]), max_size=2))
    return "\n".join(extra + lines)


@st.composite
def plausible_profile(draw) -> str:
    """A well-formed profile: increasing times (any spacing and span), ≥ 2 rows, one or four RPM columns."""
    times = draw(st.lists(st.floats(0.0, 1e12), min_size=2, max_size=6, unique=True).map(sorted))
    motors = draw(st.sampled_from([["rpm"], ["rpm_1", "rpm_2", "rpm_3", "rpm_4"]]))
    rpm = st.floats(0.0, 2e4)
    rows = [[repr(t), *(repr(draw(rpm)) for _ in motors)] for t in times]
    return "\n".join([",".join(["time_s", *motors]), *(",".join(r) for r in rows)])


def _read(text: str):
    """``read_profile_csv`` of ``text`` written to a file: the result, or the refusal's message."""
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "flight.csv"
        path.write_text(text, encoding="utf-8")
        try:
            return read_profile_csv(path), None
        except ValueError as exc:
            return None, str(exc)


def _check(text: str) -> None:
    result, refusal = _read(text)
    if refusal is not None:
        assert "\n" not in refusal and "flight.csv" in refusal, refusal
        assert any(c in refusal for c in ("time_s", "rpm", "row", "header")), f"names no column or row: {refusal}"
        return
    interval, rpm = result
    assert 0 < interval <= HISTORY_INTERVAL_S
    assert rpm.ndim == 2 and rpm.shape[0] >= 1 and rpm.shape[1] >= 1
    assert np.all(np.isfinite(rpm)) and rpm.min() >= 0


@budget(60)
@given(text=any_profile())
@example(text="time_s,rpm\n0,1\n1,nan\n")
@example(text="time_s,rpm_1,rpm_2\n0,1,2\n1,3\n")
def test_any_csv_is_a_history_or_one_line(text):
    _check(text)


@budget(40)
@given(text=plausible_profile())
@example(text="time_s,rpm\n0,5000\n1e12,5000\n")
@example(text="time_s,rpm\n0,5000\n1e-9,5000\n2e-9,5000\n3600,5000\n")
def test_any_span_and_spacing_is_a_history_or_one_line(text):
    _check(text)


@budget(20)
@given(text=st.one_of(any_profile(), plausible_profile()))
@pytest.mark.parametrize("command", [["harvest", "mission"], ["harvest", "frame", "mission"]])
def test_a_refused_profile_is_exit_2_before_any_flight(command, text):
    _, refusal = _read(text)
    if refusal is None:
        return           # a flight is simulated: tests/harvest cover those (a JAX compile per length here)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "flight.csv"
        path.write_text(text, encoding="utf-8")
        code, _, err = run_cli([*command, "--profile", str(path), "--json"])
    assert code == 2
    assert_result_or_refusal(code, err)
    assert refusal.strip() in err
