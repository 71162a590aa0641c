"""Numeric command-line values checked before any work: finite, in range, one line each."""

from __future__ import annotations

import math

from .errors import MotionlogError


def check_seconds(
    name: str, value: float | None, *, minimum: float = 0.0, maximum: float = 1e7
) -> float | None:
    """A finite number of seconds in ``[minimum, maximum]`` (None passes: not given)."""
    if value is None:
        return None
    if not math.isfinite(value):
        raise MotionlogError(f"{name} must be a finite number of seconds, got {value}")
    if not minimum <= value <= maximum:
        raise MotionlogError(f"{name} must be between {minimum:g} and {maximum:g} s, got {value:g}")
    return value


def check_positive(name: str, value: float | None, *, maximum: float = 1e6) -> float | None:
    """A finite number > 0 and <= ``maximum`` (rates, factors)."""
    if value is None:
        return None
    if not math.isfinite(value) or not 0 < value <= maximum:
        raise MotionlogError(f"{name} must be a finite number in (0, {maximum:g}], got {value}")
    return value


def check_count(name: str, value: int | None, *, maximum: int = 2**32 - 1) -> int | None:
    """An integer in ``[0, maximum]`` (seeds, ports, counts)."""
    if value is None:
        return None
    if not 0 <= value <= maximum:
        raise MotionlogError(f"{name} must be an integer in [0, {maximum}], got {value}")
    return value


def check_window(what: str, start: float | None, end: float | None) -> None:
    """``--start``/``--end`` seconds: each finite and >= 0, and start before end."""
    check_seconds(f"{what}: --start", start)
    check_seconds(f"{what}: --end", end)
    if start is not None and end is not None and not start < end:
        raise MotionlogError(f"{what}: --start ({start:g} s) must come before --end ({end:g} s)")
