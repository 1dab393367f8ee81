"""Percentiles of a list and of a histogram, the same numbers from either: pure maths."""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence


def percentile(values: Sequence[float], q: float) -> float | None:
    """The q-th percentile (0..100) by linear interpolation; None for no values."""
    if not values:
        return None
    s = sorted(values)
    pos = (len(s) - 1) * q / 100.0
    lo = int(math.floor(pos))
    hi = min(lo + 1, len(s) - 1)
    return float(s[lo] + (s[hi] - s[lo]) * (pos - lo))


def percentile_of_counts(counts: Mapping[float, int], q: float) -> float | None:
    """``percentile`` of the values a histogram {value: count} stands for: the same number
    the sorted list of those values gives, in memory bounded by the distinct values."""
    n = sum(counts.values())
    if not n:
        return None
    pos = (n - 1) * q / 100.0
    lo = int(math.floor(pos))
    hi = min(lo + 1, n - 1)
    v_lo: float | None = None
    v_hi: float | None = None
    seen = 0
    for value in sorted(counts):
        seen += counts[value]
        if v_lo is None and seen > lo:
            v_lo = value
        if seen > hi:
            v_hi = value
            break
    assert v_lo is not None and v_hi is not None      # seen reaches n > hi
    return float(v_lo + (v_hi - v_lo) * (pos - lo))
