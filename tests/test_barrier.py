"""The safety filter (zswarm.agents.barrier) on the world's own physics: pure functions."""
import math

import numpy as np

from zswarm.agents import barrier
from zswarm.protocol.config import Limits, Obstacle, Safety, with_defaults
from zswarm.world import physics

LIMITS = with_defaults(Limits)
SAFETY = with_defaults(Safety)
DT = 0.05


def other_of(row, age_s=0.0):
    x, y, th, v, w = (float(c) for c in row)
    return barrier.Other(x_m=x, y_m=y, theta_rad=th, v_mps=v, omega_radps=w, age_s=age_s)


def drive(state, law, *, ticks, obstacles=(), seen=None, ages=None, safety=SAFETY):
    """Step robots under ``law(k, row) -> (alpha, beta)`` through the filter; ``seen(k, t,
    history)`` what robot k knows of the others. Returns (states over time, codes)."""
    history = [state.copy()]
    codes = []
    for t in range(ticks):
        alpha = np.zeros(len(state))
        beta = np.zeros(len(state))
        for k, row in enumerate(state):
            a, b = law(k, row)
            others = seen(k, t, history) if seen else [
                other_of(r) for j, r in enumerate(state) if j != k]
            f = barrier.safe_command(tuple(map(float, row)), a, b, others, obstacles,
                                     safety=safety, limits=LIMITS, dt_s=DT)
            alpha[k], beta[k] = f.alpha_mps2, f.beta_radps2
            codes.append(f.code)
        state, _, _ = physics.step(state, alpha, beta, DT, LIMITS)
        history.append(state.copy())
    return history, codes


def full_ahead(k, row):
    return LIMITS.max_accel_mps2, 0.0


def min_pair(history):
    return min(math.dist(s[0, :2], s[1, :2]) for s in history)


def test_head_on_at_full_speed_keeps_two_radii_plus_margin():
    state = np.array([[0.0, 0.0, 0.0, 1.5, 0.0], [8.0, 0.0, math.pi, 1.5, 0.0]])
    history, codes = drive(state, full_ahead, ticks=200)
    assert min_pair(history) >= 2 * LIMITS.radius_m + SAFETY.margin_m
    assert barrier.CHANGED in codes                     # the filter did the work
    off, _ = drive(state, full_ahead, ticks=200, seen=lambda k, t, h: [])   # sees no one
    assert min_pair(off) < 2 * LIMITS.radius_m          # the same drive unfiltered: contact


def test_robot_aimed_at_an_obstacle_stops_outside_it():
    obstacle = Obstacle(center_m=(6.0, 0.0), radius_m=1.0)
    state = np.array([[0.0, 0.0, 0.0, 1.5, 0.0]])
    history, codes = drive(state, full_ahead, ticks=200, obstacles=(obstacle,))
    clearance = min(math.dist(s[0, :2], obstacle.center_m) - 1.0 - LIMITS.radius_m for s in history)
    assert clearance >= SAFETY.margin_m
    assert abs(history[-1][0, 3]) < 0.05                # it came to rest before it
    assert barrier.INFEASIBLE not in codes


def test_a_pose_200_ms_old_still_keeps_the_distance():
    """Each robot sees the other as it was 4 ticks ago (not dead-reckoned): with the
    distance widened by speed bound x age the pair keeps 2 r + margin, and keeps more
    than when the same stale poses are taken as fresh."""
    lag = 4

    def kept(age_s):
        def seen(k, t, history):
            old = history[max(0, len(history) - 1 - lag)]
            return [other_of(old[1 - k], age_s=age_s)]
        state = np.array([[0.0, 0.0, 0.0, 1.5, 0.0], [8.0, 0.2, math.pi, 1.5, 0.0]])
        return min_pair(drive(state, full_ahead, ticks=200, seen=seen)[0])
    inflated = kept(lag * DT)
    assert inflated >= 2 * LIMITS.radius_m + SAFETY.margin_m
    assert inflated > kept(0.0) + 0.5 * LIMITS.max_speed_mps * lag * DT


def test_infeasible_brakes_at_the_limits_and_says_so():
    obstacle = Obstacle(center_m=(0.9, 0.0), radius_m=0.3)     # right in front, at full speed
    own = (0.0, 0.0, 0.0, 1.5, 0.5)
    f = barrier.safe_command(own, 2.0, 0.0, [], (obstacle,), safety=SAFETY, limits=LIMITS, dt_s=DT)
    assert f.code == barrier.INFEASIBLE
    # to rest at the limits: alpha -2 (not -1.5 / dt), beta -6 (not -0.5 / dt)
    assert (f.alpha_mps2, f.beta_radps2) == (-LIMITS.max_accel_mps2, -LIMITS.max_angular_accel_radps2)
    assert f.barrier_min_mps < 0


def test_command_far_from_everything_passes_unchanged():
    f = barrier.safe_command((0.0, 0.0, 0.0, 1.0, 0.0), 0.7, -0.3,
                             [other_of((20.0, 0.0, 0.0, 0.0, 0.0))], (), safety=SAFETY,
                             limits=LIMITS, dt_s=DT)
    assert (f.code, f.alpha_mps2, f.beta_radps2) == (barrier.UNCHANGED, 0.7, -0.3)
    assert f.barrier_min_mps > 0


def test_changed_command_is_the_nearest_safe_one():
    """The QP's answer keeps every row and is no farther from the law's command than any
    other command that keeps them (checked on a grid)."""
    own = (0.0, 0.0, 0.0, 1.0, 0.0)
    others = [other_of((3.0, 0.3, math.pi, 0.8, 0.0))]
    f = barrier.safe_command(own, 2.0, 0.0, others, (), safety=SAFETY, limits=LIMITS, dt_s=DT)
    assert f.code == barrier.CHANGED
    rows, rhs, _ = barrier.constraints(own, others, (), safety=SAFETY, limits=LIMITS)
    (lo_a, lo_b), (hi_a, hi_b) = barrier.command_bounds(own[3], own[4], DT, LIMITS)

    def ok(a, b):
        return all(ga * a + gb * b <= g + 1e-7 for (ga, gb), g in zip(rows, rhs, strict=False))

    def cost(a, b):
        return (a - 2.0) ** 2 + SAFETY.point_m ** 2 * b ** 2
    assert ok(f.alpha_mps2, f.beta_radps2)
    best = min(cost(a, b) for a in np.linspace(lo_a, hi_a, 81) for b in np.linspace(lo_b, hi_b, 81)
               if ok(a, b))
    assert cost(f.alpha_mps2, f.beta_radps2) <= best + 1e-6
