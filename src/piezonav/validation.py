"""Input validators: each raises one ``ValueError`` naming the field, the value and the allowed range
(what the CLI turns into a one-line error and exit code 2)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from numbers import Integral, Real
from typing import Any

#: The fastest motor speed any input may ask for [RPM]: past every multirotor motor's (an F450's runs below 12,000;
#: small racing motors near 40,000), and where the forcing (∝ RPM²) still has room before it overflows.
MAX_MOTOR_RPM = 100_000.0


def check(cond: bool, field: str, value: Any, allowed: str) -> None:
    if not cond:
        raise ValueError(f"{field} = {value!r} is invalid; allowed: {allowed}")


def require_finite(field: str, value: float) -> None:
    if not isinstance(value, Real) or isinstance(value, bool) or not math.isfinite(value):
        raise ValueError(f"{field} must be a finite number, got {value!r}")


def require_name(field: str, value: Any) -> None:
    """A name that other messages print: a non-empty string on one line (no newline or other control character)."""
    if not isinstance(value, str) or not value or not value.isprintable():
        raise ValueError(f"{field} must be a non-empty one-line printable string, got {value!r}")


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


def require_numbers(field: str, values: Any, low: float, high: float, *, count: int | None = None,
                    min_count: int = 0) -> None:
    """``values`` a list or tuple of finite numbers in [low, high]: exactly ``count`` of them, else at least ``min_count``."""
    sized = isinstance(values, list | tuple) and (len(values) == count if count is not None else len(values) >= min_count)
    if not sized:
        how_many = count if count is not None else f"≥ {min_count}"
        raise ValueError(f"{field} must be a list of {how_many} numbers in [{low}, {high}], got {values!r}")
    for v in values:
        require_range(field, v, low, high)


def require_rpm(field: str, value: float) -> None:
    """A motor speed: in (0, :data:`MAX_MOTOR_RPM`] RPM."""
    require_positive(field, value)
    require_range(field, value, 0.0, MAX_MOTOR_RPM)


def require_int_range(field: str, value: int, low: int, high: int) -> None:
    if not isinstance(value, Integral) or isinstance(value, bool) or not low <= value <= high:
        raise ValueError(f"{field} must be an integer in [{low}, {high}], got {value!r}")


def require_choice(field: str, value: str, choices: Sequence[str]) -> None:
    if value not in choices:
        raise ValueError(f"{field} must be one of {', '.join(choices)}; got {value!r}")
