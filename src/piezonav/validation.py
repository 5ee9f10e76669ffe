"""Input validators: each raises one ``ValueError`` naming the field, the value and the allowed range
(what the CLI turns into a one-line error and exit code 2)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from numbers import Integral, Real
from typing import Any


def check(cond: bool, field: str, value: Any, allowed: str) -> None:
    if not cond:
        raise ValueError(f"{field} = {value!r} is invalid; allowed: {allowed}")


def require_finite(field: str, value: float) -> None:
    if not isinstance(value, Real) or isinstance(value, bool) or not math.isfinite(value):
        raise ValueError(f"{field} must be a finite number, got {value!r}")


def require_positive(field: str, value: float) -> None:
    require_finite(field, value)
    if value <= 0.0:
        raise ValueError(f"{field} must be > 0, got {value!r}")


def require_range(field: str, value: float, low: float, high: float, *, closed: bool = True) -> None:
    require_finite(field, value)
    ok = low <= value <= high if closed else low < value < high
    if not ok:
        brackets = "[{}, {}]" if closed else "({}, {})"
        raise ValueError(f"{field} must be in {brackets.format(low, high)}, got {value!r}")


def require_int_range(field: str, value: int, low: int, high: int) -> None:
    if not isinstance(value, Integral) or isinstance(value, bool) or not low <= value <= high:
        raise ValueError(f"{field} must be an integer in [{low}, {high}], got {value!r}")


def require_choice(field: str, value: str, choices: Sequence[str]) -> None:
    if value not in choices:
        raise ValueError(f"{field} must be one of {', '.join(choices)}; got {value!r}")
