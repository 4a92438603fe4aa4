"""How the write-up's tables write a range of values: ``lo–hi``, or one value when both ends
read the same."""

from __future__ import annotations


def span(values, fmt: str = "g", unit: str = "") -> str:
    """``values``' smallest and largest, formatted with ``fmt`` (``unit`` after each end)."""
    values = list(values)
    lo, hi = format(min(values), fmt) + unit, format(max(values), fmt) + unit
    return lo if lo == hi else f"{lo}–{hi}"


def median_span(median: float, lo: float, hi: float, n: int, fmt: str = ".3g", unit: str = "") -> str:
    """``median unit (lo–hi)`` of ``n`` values, or ``median unit (all n)`` when the ends read
    the same."""
    s = span([lo, hi], fmt)
    return f"{format(median, fmt)}{unit} ({f'all {n}' if '–' not in s else s})"
