"""Interval estimates for sweeps and margins, from scipy.stats: Student-t intervals for
means, Wilson score intervals for proportions (a share of runs that arrived is not a mean of
normal numbers: its interval stays in [0, 1]), bootstrap intervals for medians and tail
figures, and intervals of quantities that cannot be negative clipped at zero.

The bootstrap draws from a generator of fixed seed, so a sweep's aggregate.csv is the same
file each time it is computed from the same results."""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy import stats as st

LEVEL = 0.95
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 20140101        # fixed: equal results give equal intervals


def t_quantile(p: float, df: float) -> float:
    """The p-quantile of Student's t with df degrees of freedom."""
    if not 0.0 < p < 1.0 or df <= 0:
        raise ValueError(f"t_quantile: p in (0, 1) and df > 0, got p={p}, df={df}")
    return float(st.t.ppf(p, df))


def mean_interval(vals: Sequence[float], *, non_negative: bool = False):
    """(mean, low, high) of a 95 % Student-t interval; (mean, None, None) for one value,
    (None, None, None) for none. ``non_negative``: the low end is clipped at 0."""
    n = len(vals)
    if n == 0:
        return None, None, None
    mean = math.fsum(vals) / n
    if n == 1:
        return mean, None, None
    sd = math.sqrt(math.fsum((v - mean) ** 2 for v in vals) / (n - 1))
    half = t_quantile(0.5 + LEVEL / 2, n - 1) * sd / math.sqrt(n)
    low = mean - half
    return mean, max(0.0, low) if non_negative else low, mean + half


def wilson(successes: int, n: int):
    """(share, low, high) of the 95 % Wilson score interval of a proportion."""
    if n == 0:
        return None, None, None
    ci = st.binomtest(successes, n).proportion_ci(confidence_level=LEVEL, method="wilson")
    return successes / n, float(ci.low), float(ci.high)


def bootstrap_interval(vals: Sequence[float], statistic: Callable = np.median):
    """(value, low, high) of ``statistic`` (default the median; a tail figure such as
    ``lambda v, axis: np.quantile(v, 0.9, axis=axis)`` works too) with its 95 % percentile
    bootstrap interval; (value, None, None) for fewer than 3 values, where resampling says
    nothing; (None, None, None) for none."""
    data = np.asarray(vals, dtype=float)
    if len(data) == 0:
        return None, None, None
    value = float(statistic(data, axis=0))
    if len(data) < 3:
        return value, None, None
    res = st.bootstrap((data,), statistic, n_resamples=BOOTSTRAP_RESAMPLES, confidence_level=LEVEL,
                       method="percentile", rng=np.random.default_rng(BOOTSTRAP_SEED))
    return value, float(res.confidence_interval.low), float(res.confidence_interval.high)
