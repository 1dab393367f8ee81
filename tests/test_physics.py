import math

import numpy as np
import pytest

from zswarm.protocol.config import Limits, with_defaults
from zswarm.world import physics

LIM = with_defaults(Limits, max_accel_mps2=2.0, max_angular_accel_radps2=6.0, max_speed_mps=1.5,
                    max_omega_radps=3.0)


def test_straight_line_is_exact():
    s = np.array([[0.0, 0.0, 0.3, 1.0, 0.0]])
    for _ in range(100):
        s, a, b = physics.step(s, [0.0], [0.0], 0.05, LIM)
    assert s[0, 0] == pytest.approx(5.0 * math.cos(0.3), abs=1e-12)
    assert s[0, 1] == pytest.approx(5.0 * math.sin(0.3), abs=1e-12)


def test_circle_matches_closed_form():
    v, w = 1.0, 0.5
    s = np.array([[0.0, 0.0, 0.0, v, w]])
    steps, dt = 200, 0.05
    for _ in range(steps):
        s, _, _ = physics.step(s, [0.0], [0.0], dt, LIM)
    t = steps * dt
    assert s[0, 0] == pytest.approx(v / w * math.sin(w * t), abs=1e-6)
    assert s[0, 1] == pytest.approx(v / w * (1 - math.cos(w * t)), abs=1e-6)


def test_limits_are_applied_and_speed_reached_exactly():
    s = np.array([[0.0, 0.0, 0.0, 1.45, 2.9]])
    s2, a, b = physics.step(s, [100.0], [100.0], 0.05, LIM)
    assert a[0] == pytest.approx(1.0) and s2[0, 3] == pytest.approx(1.5)
    assert s2[0, 4] == pytest.approx(3.0)
    s3, a, b = physics.step(np.zeros((1, 5)), [-100.0], [-100.0], 0.05, LIM)
    assert a[0] == pytest.approx(-2.0) and b[0] == pytest.approx(-6.0)


def test_the_scalar_step_is_the_array_step_bit_for_bit():
    """Up to SCALAR_UP_TO robots the step runs on Python floats; its result (state, applied
    accelerations) is the numpy step's, bit for bit: headings across the wrap, speeds and
    accelerations beyond the limits, robots at rest."""
    import numpy as np

    from zswarm.protocol.config import Limits, with_defaults
    from zswarm.world import physics
    lim = with_defaults(Limits)
    rng = np.random.default_rng(11)
    for _ in range(3000):
        n = int(rng.integers(1, physics.SCALAR_UP_TO + 1))
        state = np.column_stack([rng.uniform(-50, 50, n), rng.uniform(-50, 50, n),
                                 rng.uniform(-3.2, 3.2, n), rng.uniform(-2, 2, n), rng.uniform(-4, 4, n)])
        state[rng.random(n) < 0.2, 3:] = 0.0
        alpha, beta = rng.uniform(-6, 6, n), rng.uniform(-12, 12, n)
        for got, want in zip(physics.step_scalar(state, alpha, beta, 0.05, lim),
                             physics.step_arrays(state, alpha, beta, 0.05, lim), strict=True):
            assert got.shape == want.shape and np.array_equal(got, want)
    big = np.zeros((physics.SCALAR_UP_TO + 1, 5))
    assert physics.step(big, np.ones(len(big)), np.ones(len(big)), 0.05, lim)[0].shape == big.shape
