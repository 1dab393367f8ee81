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
