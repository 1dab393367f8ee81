"""Sweep statistics against published values: Student-t quantiles, Wilson intervals."""
import numpy as np
import pytest

from zswarm.experiments import stats


@pytest.mark.parametrize("df,t", [(1, 12.7062), (2, 4.3027), (5, 2.5706), (10, 2.2281),
                                  (12, 2.1788), (14, 2.1448), (30, 2.0423), (40, 2.0211),
                                  (100, 1.9840), (1000, 1.9623)])
def test_t_quantiles_match_the_tables(df, t):
    assert stats.t_quantile(0.975, df) == pytest.approx(t, abs=1e-4)
    assert stats.t_quantile(0.025, df) == pytest.approx(-t, abs=1e-4)


def test_mean_interval_and_its_clip_at_zero():
    mean, lo, hi = stats.mean_interval([1.0, 2.0, 3.0])
    assert mean == 2.0 and hi - mean == pytest.approx(4.3027 * 1.0 / 3 ** 0.5, abs=1e-3)
    assert lo == pytest.approx(2 * mean - hi)
    _, lo0, _ = stats.mean_interval([0.0, 0.0, 0.3], non_negative=True)
    assert lo0 == 0.0
    assert stats.mean_interval([4.0]) == (4.0, None, None)
    assert stats.mean_interval([]) == (None, None, None)


def test_wilson_stays_inside_zero_one():
    p, lo, hi = stats.wilson(10, 10)
    assert p == 1.0 and hi == 1.0 and lo == pytest.approx(0.7225, abs=1e-4)
    p, lo, hi = stats.wilson(0, 3)
    assert p == 0.0 and lo == 0.0 and hi == pytest.approx(0.5615, abs=1e-4)
    p, lo, hi = stats.wilson(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)


def test_bootstrap_interval_of_the_median_and_a_tail():
    vals = [1.0, 2.0, 3.0, 4.0, 100.0]
    med, lo, hi = stats.bootstrap_interval(vals)
    assert med == 3.0 and lo <= med <= hi and 1.0 <= lo and hi <= 100.0
    assert stats.bootstrap_interval(vals) == (med, lo, hi)          # fixed seed: the same
    p90, plo, phi = stats.bootstrap_interval(vals, lambda v, axis: np.quantile(v, 0.9, axis=axis))
    assert p90 == pytest.approx(61.6) and plo <= p90 <= phi == 100.0
    assert stats.bootstrap_interval([2.0, 5.0]) == (3.5, None, None)
    assert stats.bootstrap_interval([]) == (None, None, None)
    same = stats.bootstrap_interval([0.4, 0.4, 0.4])
    assert same == (0.4, 0.4, 0.4)
