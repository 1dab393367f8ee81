"""W-MSR trimming (LeBlanc, Zhang, Koutsoukos & Sundaram 2013), pure maths: which of a
robot's neighbour contributions on one axis it keeps under ``safety.trust = "resilient"``.

The robot's own value is 0 (a neighbour's contribution is a force on it). Of the values
above 0 it drops the ``f`` largest, of those below 0 the ``f`` smallest (all of them where
there are fewer), ties in the order given. The bound this gives, whatever up to ``f`` of
the values are: every kept value lies within the range of the honest values and 0. (A kept
value above 0 had ``f`` values at least as large dropped; at most ``f - 1`` of those can be
liars besides itself, so an honest one is at least as large; below 0 alike.)
``tests/test_resilient.py`` checks the bound on random values and liars.
"""
from __future__ import annotations

from collections.abc import Sequence


def kept(values: Sequence[float], f: int) -> list[bool]:
    """Whether each of ``values`` is kept when the ``f`` most extreme on each side of 0 are
    dropped."""
    keep = [True] * len(values)
    if f <= 0:
        return keep
    above = sorted((i for i, v in enumerate(values) if v > 0.0), key=lambda i: (-values[i], i))
    below = sorted((i for i, v in enumerate(values) if v < 0.0), key=lambda i: (values[i], i))
    for i in above[:f] + below[:f]:
        keep[i] = False
    return keep
