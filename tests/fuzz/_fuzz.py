"""What every fuzz test checks, and the inputs they share.

The property (issue 36, item 7): any input gives a result (exit 0) or a refusal — exit 2 and ONE line on stderr
naming the field — never a traceback, never a half-written output file. :func:`run_cli` runs ``piezonav`` in this
process (no subprocess per example) and :func:`assert_result_or_refusal` checks the property.
"""

from __future__ import annotations

import io
import math
import os
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

from hypothesis import settings
from hypothesis import strategies as st

from piezonav.cli import main

SCALE = float(os.environ.get("PIEZONAV_FUZZ_SCALE", "1"))


def budget(examples: int) -> settings:
    """``examples`` per property in the default suite, times ``PIEZONAV_FUZZ_SCALE``."""
    return settings(max_examples=max(1, int(examples * SCALE)))


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``piezonav argv`` run in-process; argparse's own exits count as exit codes."""
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def assert_result_or_refusal(code: int, err: str, fields: tuple[str, ...] = ()) -> None:
    """Exit 0, or exit 2 with one ``piezonav…: error: …`` line on stderr naming one of ``fields`` (when given)."""
    assert code in (0, 2), f"exit {code}, stderr:\n{err}"
    if code == 2:
        lines = err.splitlines()
        assert len(lines) == 1, f"a refusal is one line, got {len(lines)}:\n{err}"
        assert lines[0].startswith("piezonav") and ": error: " in lines[0], lines[0]
        if fields:
            assert any(f in lines[0] for f in fields), f"the refusal names none of {fields}: {lines[0]}"


def files_under(folder: Path) -> list[str]:
    """Every file under ``folder`` (temporary files of an atomic write included), relative."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


# ── values ──────────────────────────────────────────────────────────────────────────────────────────────────

#: Numbers at and past the edges: NaN, ±inf, zero, negative, tiny, huge.
NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-10**6, max_value=10**6),
    st.sampled_from([0, -1, 1, 2, 0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, math.nan, math.inf, -math.inf, 2**63]),
)
#: What a TOML value may be besides a number: strings (newlines too), booleans, arrays, a table.
JUNK = st.one_of(
    st.text(max_size=12),
    st.booleans(),
    st.lists(NUMBERS, max_size=3),
    st.lists(st.text(max_size=4), min_size=1, max_size=2),
    st.just({}),
)
VALUES = st.one_of(NUMBERS, NUMBERS, JUNK)

#: A command-line value: a number's text, or text that is not quite one.
ARG_TEXT = st.one_of(
    NUMBERS.map(repr),
    st.integers(min_value=-10**9, max_value=10**9).map(str),
    st.sampled_from(["nan", "inf", "-inf", "NaN", "1e999", "-0", "", " ", "abc", "0x10", "1_000", "1,2", "--", "½"]),
    st.text(max_size=6),
)


# ── TOML ────────────────────────────────────────────────────────────────────────────────────────────────────

def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_string(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def _toml_string(text: str) -> str:
    """A TOML basic string: quotes, backslashes and control characters escaped, the rest as it is."""
    return '"' + "".join(f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F or c in '"\\' else c for c in text) + '"'


def _toml_table(lines: list[str], header: str, table: dict) -> None:
    plain = {k: v for k, v in table.items() if not _is_table(v) and not _is_table_array(v)}
    lines += [f"{_toml_string(k)} = {_toml_value(v)}" for k, v in plain.items()]
    for k, v in table.items():
        name = f"{header}.{_toml_string(k)}" if header else _toml_string(k)
        if _is_table(v):
            lines.append(f"[{name}]")
            _toml_table(lines, name, v)
        elif _is_table_array(v):
            for item in v:
                lines.append(f"[[{name}]]")
                _toml_table(lines, name, item)


def _is_table(v) -> bool:
    return isinstance(v, dict) and bool(v)


def _is_table_array(v) -> bool:
    return isinstance(v, list) and bool(v) and all(_is_table(x) for x in v)


def to_toml(doc: dict) -> str:
    """``doc`` as TOML (non-empty dicts as ``[tables]``, lists of them as ``[[arrays of tables]]``)."""
    lines: list[str] = []
    _toml_table(lines, "", doc)
    return "\n".join(lines) + "\n"
