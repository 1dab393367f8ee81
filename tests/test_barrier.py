"""The safety filter (zswarm.agents.barrier) on the world's own physics: pure functions.
Each assumption of the certificate (docs/design.md section 7) has its test here."""
import math
import random

import numpy as np
import pytest

from zswarm.agents import barrier
from zswarm.agents.laws import Decision, Kin, dead_reckon
from zswarm.protocol import envelope
from zswarm.protocol.config import Limits, Obstacle, Safety, with_defaults
from zswarm.world import physics

LIMITS = with_defaults(Limits)
SAFETY = with_defaults(Safety)
DT = 0.05
D = SAFETY.point_m
D_S = envelope.pair_distance_m(LIMITS.radius_m, D, SAFETY.margin_m)
A = barrier.brake_mps2(SAFETY, LIMITS)
TOL_HOLD_M = 2e-3     # the command is held for a tick: h may dip by O(a dt^2) below its bound


def asked(alpha_mps2, beta_radps2):
    """A law's Decision of just a command, as the filter takes it."""
    return Decision(alpha_mps2=alpha_mps2, beta_radps2=beta_radps2)


def other_of(row, age_s=0.0):
    x, y, th, v, w = (float(c) for c in row)
    return Kin(x_m=x, y_m=y, theta_rad=th, v_mps=v, omega_radps=w, age_s=age_s)


def as_row(r):
    """A state row from a Kin (or the row itself): x, y, theta, v, omega."""
    return (r.x_m, r.y_m, r.theta_rad, r.v_mps, r.omega_radps) if isinstance(r, Kin) else r


def point(row):
    row = as_row(row)
    x, y, th = float(row[0]), float(row[1]), float(row[2])
    return np.array([x + D * math.cos(th), y + D * math.sin(th)])


def point_velocity(row):
    row = as_row(row)
    th, v, w = float(row[2]), float(row[3]), float(row[4])
    return np.array([v * math.cos(th) - D * w * math.sin(th), v * math.sin(th) + D * w * math.cos(th)])


def point_accel(row, alpha, beta):
    row = as_row(row)
    th, v, w = float(row[2]), float(row[3]), float(row[4])
    bx, by = alpha - D * w * w, D * beta + v * w
    return np.array([bx * math.cos(th) - by * math.sin(th), bx * math.sin(th) + by * math.cos(th)])


def drive(state, law, *, ticks, obstacles=(), seen=None, safety=SAFETY):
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
            f = barrier.safe_command(other_of(row), asked(a, b), others, obstacles,
                                     safety=safety, limits=LIMITS, dt_s=DT)
            alpha[k], beta[k] = f.alpha_mps2, f.beta_radps2
            codes.append(f.filter_code)
        state, _, _ = physics.step(state, alpha, beta, DT, LIMITS)
        history.append(state.copy())
    return history, codes


def full_ahead(k, row):
    return LIMITS.max_accel_mps2, 0.0


def full_astern(k, row):
    return -LIMITS.max_accel_mps2, 0.0


def min_points(history):
    return min(float(np.linalg.norm(point(s[0]) - point(s[1]))) for s in history)


def min_centres(history):
    return min(math.dist(s[0, :2], s[1, :2]) for s in history)


def barrier_value(dp, dv, reach, brake_total):
    dist = float(np.linalg.norm(dp))
    gap = dist - reach
    return math.copysign(math.sqrt(2 * brake_total * abs(gap)), gap) + float(dp @ dv) / dist


def test_rows_are_dh_dt_plus_gamma_h_over_random_states():
    """Over 10,000 random states with fresh poses, a robot's row is exactly its half of
    ``-dp . du <= b = |dp| (h' + gamma h) - dp . du``: h' from a central difference of h along
    the double integrators, the row read in the command's coordinates; obstacles too."""
    rnd = random.Random(3)
    gamma = SAFETY.gamma_per_s
    worst = 0.0
    for n in range(10_000):
        own = (rnd.uniform(-3, 3), rnd.uniform(-3, 3), rnd.uniform(-math.pi, math.pi),
               rnd.uniform(-1.5, 1.5), rnd.uniform(-3, 3))
        is_obstacle = n % 4 == 0
        if is_obstacle:
            ob = Obstacle(center_m=(rnd.uniform(-6, 6), rnd.uniform(-6, 6)), radius_m=rnd.uniform(0.3, 1.5))
            reach = ob.radius_m + LIMITS.radius_m + D + SAFETY.margin_m
            pj, vj, uj, share, brake_total = np.array(ob.center_m), np.zeros(2), np.zeros(2), 1.0, A
            rows, rhs, *_ = barrier.constraints(other_of(own), [], [ob], safety=SAFETY, limits=LIMITS)
        else:
            o = (rnd.uniform(-6, 6), rnd.uniform(-6, 6), rnd.uniform(-math.pi, math.pi),
                 rnd.uniform(-1.5, 1.5), rnd.uniform(-3, 3))
            reach, share, brake_total = D_S, 0.5, 2 * A
            pj, vj = point(o), point_velocity(o)
            uj = point_accel(o, rnd.uniform(-2, 2), rnd.uniform(-6, 6))
            rows, rhs, *_ = barrier.constraints(other_of(own), [other_of(o)], [], safety=SAFETY,
                                                  limits=LIMITS)
        pi, vi = point(own), point_velocity(own)
        if np.linalg.norm(pi - pj) - reach < 0.05:
            continue                      # h's root has its kink at the boundary
        alpha, beta = rnd.uniform(-2, 2), rnd.uniform(-6, 6)
        ui = point_accel(own, alpha, beta)
        du = ui - uj

        def h_at(t, dp0=pi - pj, dv0=vi - vj, du=du, reach=reach, brake_total=brake_total):
            return barrier_value(dp0 + dv0 * t + 0.5 * du * t * t, dv0 + du * t, reach, brake_total)
        eps = 1e-5
        h_dot = (h_at(eps) - h_at(-eps)) / (2 * eps)
        dp = pi - pj
        b = float(np.linalg.norm(dp)) * (h_dot + gamma * h_at(0.0)) - float(dp @ du)
        (ga, gb), g = rows[0], rhs[0]
        lhs_minus_rhs = ga * alpha + gb * beta - g          # the row: <= 0 when kept
        want = -float(dp @ ui) - share * b                  # its half of the pair's row
        worst = max(worst, abs(lhs_minus_rhs - want) / max(1.0, abs(want)))
    assert worst < 1e-6


def test_robust_bound_is_below_every_true_state_within_the_error():
    """pair_bound's b_lo and h_lo lie below b and h of every true (dp, dv) within E and W
    of the estimate (sampled on and inside the ball's edge), balls that reach into D_s or
    past the other point included."""
    rnd = random.Random(5)
    gamma = SAFETY.gamma_per_s
    for _ in range(3000):
        dp = np.array([rnd.uniform(-5, 5), rnd.uniform(-5, 5)])
        dv = np.array([rnd.uniform(-3, 3), rnd.uniform(-3, 3)])
        e_m, w_mps = rnd.choice([0.0, 0.01, 0.2, 1.0]), rnd.choice([0.0, 0.1, 0.5, 3.0])
        dist = float(np.linalg.norm(dp))
        if dist < 0.05:
            continue
        b_lo, h_lo = barrier.pair_bound(dist, float(dp @ dv), float(dv @ dv), D_S, 2 * A, gamma,
                                        e_m, w_mps)
        for _ in range(20):
            ang1, ang2 = rnd.uniform(0, 2 * math.pi), rnd.uniform(0, 2 * math.pi)
            r1, r2 = e_m * math.sqrt(rnd.random()), w_mps * math.sqrt(rnd.random())
            tp = dp + r1 * np.array([math.cos(ang1), math.sin(ang1)])
            tv = dv + r2 * np.array([math.cos(ang2), math.sin(ang2)])
            td = float(np.linalg.norm(tp))
            if td < 1e-3:
                continue
            b, h = barrier.pair_bound(td, float(tp @ tv), float(tv @ tv), D_S, 2 * A, gamma, 0.0, 0.0)
            assert b_lo <= b + 1e-9
            assert h_lo <= h + 1e-9


def _random_drive(rnd, *, filtered):
    """A start and 60 ticks of random commands (bang-bang switches) through the world's
    physics; ``filtered``: each command through the filter (no one near), as every robot's
    is: it keeps the robot in the admitted states. Yields (age, state, start)."""
    if filtered:                     # an admitted start: the filter keeps it there
        while True:
            v, w = rnd.uniform(-1.5, 1.5), rnd.uniform(-3, 3)
            if (abs(w) <= envelope.admitted_omega_radps(
                    abs(v), max_omega_radps=LIMITS.max_omega_radps, max_accel_mps2=LIMITS.max_accel_mps2,
                    max_angular_accel_radps2=LIMITS.max_angular_accel_radps2, point_m=D, brake_mps2=A,
                    dt_s=DT) and abs(v) <= envelope.admitted_speed_mps(
                    w, max_speed_mps=LIMITS.max_speed_mps, point_m=D, brake_mps2=A, dt_s=DT)):
                break
    else:
        v, w = rnd.uniform(-1.5, 1.5), rnd.uniform(-3, 3)
    state = np.array([[0.0, 0.0, rnd.uniform(-3, 3), v, w]])
    start = state[0].copy()
    alpha, beta = rnd.uniform(-2, 2), rnd.uniform(-6, 6)
    for tick in range(1, 61):
        if rnd.random() < 0.2:
            alpha, beta = rnd.choice([-2.0, 2.0]), rnd.choice([-6.0, 6.0])
        a, b = alpha, beta
        if filtered:
            f = barrier.safe_command(other_of(state[0]), asked(a, b), [], (), safety=SAFETY,
                                     limits=LIMITS, dt_s=DT)
            a, b = f.alpha_mps2, f.beta_radps2
        state, _, _ = physics.step(state, np.array([a]), np.array([b]), DT, LIMITS)
        yield tick * DT, state, start


def _reckoning_error(age, state, start):
    pose = Kin(x_m=start[0], y_m=start[1], theta_rad=start[2], v_mps=start[3], omega_radps=start[4])
    k = dead_reckon(pose, age)
    est = (k.x_m, k.y_m, k.theta_rad, k.v_mps, k.omega_radps)
    return (float(np.linalg.norm(point(state[0]) - point(est))),
            float(np.linalg.norm(point_velocity(state[0]) - point_velocity(est))))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_pose_error_bounds_the_dead_reckoned_pose(seed):
    """A robot driven by random commands through its filter (as every robot is: the
    admitted states) is never farther from its pose dead-reckoned by the core
    (laws.dead_reckon) than pose_error says, in point position and velocity, at every age
    from 0 to 3 s; unfiltered, within the actuator limits only, never farther than the
    limits' bound (``admitted=False``)."""
    rnd = random.Random(seed)
    for filtered in (True, False):
        for _ in range(20):
            for age, state, start in _random_drive(rnd, filtered=filtered):
                e_m, w_mps = barrier.pose_error(age, start[3], start[4], safety=SAFETY, limits=LIMITS,
                                                dt_s=DT, admitted=filtered)
                err_p, err_v = _reckoning_error(age, state, start)
                assert err_p <= e_m + 1e-9 and err_v <= w_mps + 1e-9


def test_the_admitted_bound_rests_on_the_filter():
    """The assumption under the admitted bound: every robot runs the filter. Over random
    drives through the filter, the point's acceleration (its velocity's change over each
    tick) stays within ``admitted_point_accel_bound_mps2``; without the filter, within the
    actuator limits only, it leaves it. The bound is the smaller error: 0.58 m against
    0.89 m from rest at 0.55 s with the defaults."""
    bound = envelope.admitted_point_accel_bound_mps2(
        max_speed_mps=LIMITS.max_speed_mps, max_omega_radps=LIMITS.max_omega_radps,
        max_accel_mps2=LIMITS.max_accel_mps2, max_angular_accel_radps2=LIMITS.max_angular_accel_radps2,
        point_m=D, brake_mps2=A, dt_s=DT)
    rnd = random.Random(4)
    worst = {}
    for filtered in (True, False):
        top = 0.0
        for _ in range(40):
            before = None
            for _age, state, _start in _random_drive(rnd, filtered=filtered):
                now = point_velocity(state[0])
                if before is not None:
                    top = max(top, float(np.linalg.norm(now - before)) / DT)
                before = now
        worst[filtered] = top
    assert worst[True] <= bound + 1e-9 < worst[False]
    admitted = barrier.pose_error(0.55, 0.0, 0.0, safety=SAFETY, limits=LIMITS, dt_s=DT)[0]
    limits = barrier.pose_error(0.55, 0.0, 0.0, safety=SAFETY, limits=LIMITS, admitted=False)[0]
    assert admitted == pytest.approx(0.58, abs=0.01) and limits == pytest.approx(0.89, abs=0.01)


def test_admitted_states_keep_the_braking_disc_in_the_worlds_box():
    """In every state the filter admits, the world's box of commands (actuator limits and
    speed limits one tick on) holds a point acceleration of ``a`` in every direction."""
    rnd = random.Random(11)
    checked = 0
    for _ in range(20_000):
        v, w = rnd.uniform(-1.5, 1.5), rnd.uniform(-3, 3)
        ok_w = envelope.admitted_omega_radps(abs(v), max_omega_radps=LIMITS.max_omega_radps,
                                             max_accel_mps2=LIMITS.max_accel_mps2,
                                             max_angular_accel_radps2=LIMITS.max_angular_accel_radps2,
                                             point_m=D, brake_mps2=A, dt_s=DT)
        ok_v = envelope.admitted_speed_mps(w, max_speed_mps=LIMITS.max_speed_mps, point_m=D,
                                           brake_mps2=A, dt_s=DT)
        if abs(w) > ok_w or abs(v) > ok_v:
            continue
        checked += 1
        (a_lo, b_lo), (a_hi, b_hi) = barrier.command_bounds(v, w, DT, LIMITS)
        # the box of point accelerations in the body frame: [a_lo - d w^2, a_hi - d w^2] x
        # [d b_lo + v w, d b_hi + v w]: it holds the disc of radius a about 0
        assert a_hi - D * w * w >= A - 1e-9 and a_lo - D * w * w <= -A + 1e-9
        assert D * b_hi + v * w >= A - 1e-9 and D * b_lo + v * w <= -A + 1e-9
    assert checked > 2000


def test_the_filter_keeps_a_robot_in_the_admitted_states():
    """From rest, whatever the law asks, the filter's commands keep (v, omega) admitted."""
    rnd = random.Random(2)
    state = np.array([[0.0, 0.0, 0.0, 0.0, 0.0]])
    for _ in range(400):
        a, b = rnd.choice([-2.0, 2.0]), rnd.choice([-6.0, 6.0])
        f = barrier.safe_command(other_of(state[0]), asked(a, b), [], (), safety=SAFETY,
                                 limits=LIMITS, dt_s=DT)
        state, _, _ = physics.step(state, np.array([f.alpha_mps2]), np.array([f.beta_radps2]), DT, LIMITS)
        v, w = float(state[0, 3]), float(state[0, 4])
        assert abs(w) <= envelope.admitted_omega_radps(
            abs(v), max_omega_radps=LIMITS.max_omega_radps, max_accel_mps2=LIMITS.max_accel_mps2,
            max_angular_accel_radps2=LIMITS.max_angular_accel_radps2, point_m=D, brake_mps2=A,
            dt_s=DT) + 1e-9
        assert abs(v) <= envelope.admitted_speed_mps(w, max_speed_mps=LIMITS.max_speed_mps,
                                                     point_m=D, brake_mps2=A, dt_s=DT) + 1e-9


def test_head_on_at_full_speed_keeps_the_certificates_distance():
    """Both at top speed, head on: the points keep D_s = 2 r + 2 d + margin (0.9 m with
    the defaults), less the held tick's allowance; the centres, within d of their points,
    D_s - 2 d."""
    state = np.array([[0.0, 0.0, 0.0, 0.0, 0.0], [12.0, 0.0, math.pi, 0.0, 0.0]])
    history, codes = drive(state, full_ahead, ticks=300)
    assert max(abs(float(s[0, 3])) for s in history) > 1.3          # they got up to speed
    assert min_points(history) >= D_S - TOL_HOLD_M
    assert min_centres(history) >= D_S - 2 * D - TOL_HOLD_M
    assert barrier.CHANGED in codes
    off, _ = drive(state, full_ahead, ticks=300, seen=lambda k, t, h: [])   # sees no one
    assert min_centres(off) < 2 * LIMITS.radius_m          # the same drive unfiltered: contact


def test_robot_aimed_at_an_obstacle_stops_outside_it():
    obstacle = Obstacle(center_m=(6.0, 0.0), radius_m=1.0)
    state = np.array([[0.0, 0.0, 0.0, 1.4, 0.0]])
    history, codes = drive(state, full_ahead, ticks=200, obstacles=(obstacle,))
    reach = obstacle.radius_m + LIMITS.radius_m + D + SAFETY.margin_m
    clearance = min(float(np.linalg.norm(point(s[0]) - np.array(obstacle.center_m))) for s in history)
    assert clearance >= reach - TOL_HOLD_M
    assert abs(history[-1][0, 3]) < 0.05                # it came to rest before it
    assert barrier.RELAXED not in codes


@pytest.mark.parametrize("lag", [0, 1, 4, 10, 20, 30, 45, 60])
def test_reversing_pair_on_dead_reckoned_poses_keeps_its_distance(lag):
    """Two robots reversing toward each other at full power, each knowing the other only
    by a pose ``lag`` ticks old dead-reckoned as the core does (no range sensor): the
    points keep D_s at every age from 0 to 3 s."""
    def seen(k, t, history):
        old = history[max(0, len(history) - 1 - lag)][1 - k]
        age = (len(history) - 1 - max(0, len(history) - 1 - lag)) * DT
        kin = dead_reckon(other_of(old), age)
        return [Kin(x_m=kin.x_m, y_m=kin.y_m, theta_rad=kin.theta_rad, v_mps=kin.v_mps,
                              omega_radps=kin.omega_radps, age_s=age)]
    # facing away from each other, 14 m apart, both driving backwards
    state = np.array([[0.0, 0.0, math.pi, 0.0, 0.0], [14.0, 0.0, 0.0, 0.0, 0.0]])
    history, _ = drive(state, full_astern, ticks=400, seen=seen)
    assert min_points(history) >= D_S - TOL_HOLD_M
    assert min(float(s[0, 3]) for s in history) < -0.5      # they did reverse toward each other


def test_starts_inside_the_filters_distance_separate_without_contact():
    """Two robots start 0.45 m apart facing each other (legal: more than 2 r), their
    points well inside D_s (h < 0): the relaxed rows push them apart, with no contact,
    until the barrier holds again."""
    state = np.array([[0.0, 0.0, 0.0, 0.0, 0.0], [0.45, 0.0, math.pi, 0.0, 0.0]])
    history, codes = drive(state, full_ahead, ticks=200)
    assert min_centres(history) > 2 * LIMITS.radius_m
    assert barrier.RELAXED in codes or barrier.CHANGED in codes
    assert float(np.linalg.norm(point(history[-1][0]) - point(history[-1][1]))) >= D_S - TOL_HOLD_M


def test_relaxed_rows_take_the_least_violation_not_the_axle_brake():
    """An obstacle right in front at full speed: no command keeps the row; the relaxed QP
    pushes the point away as hard as the box allows (full braking, beta chosen for the
    point, not -omega / dt), and says so."""
    obstacle = Obstacle(center_m=(0.9, 0.0), radius_m=0.3)
    own = other_of((0.0, 0.0, 0.0, 1.4, 0.5))
    f = barrier.safe_command(own, asked(2.0, 0.0), [], (obstacle,), safety=SAFETY, limits=LIMITS, dt_s=DT)
    assert f.filter_code == barrier.RELAXED
    assert f.barrier_min_mps < 0
    assert f.alpha_mps2 == pytest.approx(-LIMITS.max_accel_mps2)
    rows, rhs, *_ = barrier.constraints(own, [], (obstacle,), safety=SAFETY, limits=LIMITS)
    (ga, gb), g = rows[0], rhs[0]
    lo, hi = barrier.admitted_bounds(own.v_mps, own.omega_radps, DT, SAFETY, LIMITS)
    best = min(ga * a + gb * b - g for a in np.linspace(lo[0], hi[0], 41)
               for b in np.linspace(lo[1], hi[1], 41))
    assert ga * f.alpha_mps2 + gb * f.beta_radps2 - g <= best + 1e-6


def test_command_far_from_everything_passes_unchanged():
    f = barrier.safe_command(other_of((0.0, 0.0, 0.0, 1.0, 0.0)), asked(0.7, -0.3),
                             [other_of((30.0, 0.0, 0.0, 0.0, 0.0))], (), safety=SAFETY,
                             limits=LIMITS, dt_s=DT)
    assert (f.filter_code, f.alpha_mps2, f.beta_radps2) == (barrier.UNCHANGED, 0.7, -0.3)
    assert f.barrier_min_mps > 0


def test_changed_command_is_the_nearest_safe_one():
    """The QP's answer keeps every row and is no farther from the law's command than any
    other command that keeps them (checked on a grid)."""
    own = other_of((0.0, 0.0, 0.0, 1.0, 0.0))
    others = [other_of((3.0, 0.3, math.pi, 0.8, 0.0))]
    f = barrier.safe_command(own, asked(2.0, 0.0), others, (), safety=SAFETY, limits=LIMITS, dt_s=DT)
    assert f.filter_code == barrier.CHANGED
    lo, hi = barrier.admitted_bounds(own.v_mps, own.omega_radps, DT, SAFETY, LIMITS)
    u_bound = barrier.accel_bound_mps2(own.v_mps, own.omega_radps, lo, hi, D)
    rows, rhs, *_ = barrier.constraints(own, others, (), safety=SAFETY, limits=LIMITS,
                                          accel_bound_mps2=u_bound)

    def ok(a, b):
        return all(ga * a + gb * b <= g + 1e-7 for (ga, gb), g in zip(rows, rhs, strict=False))

    def cost(a, b):
        return (a - 2.0) ** 2 + D ** 2 * b ** 2
    assert ok(f.alpha_mps2, f.beta_radps2)
    best = min(cost(a, b) for a in np.linspace(lo[0], hi[0], 81) for b in np.linspace(lo[1], hi[1], 81)
               if ok(a, b))
    assert cost(f.alpha_mps2, f.beta_radps2) <= best + 1e-6


def test_a_command_applied_a_tick_late_keeps_the_distance_with_the_lag_in_the_rows():
    """Realtime (assumption 7): the world applies each command a tick after the state it
    was filtered for. With the lag in the rows (every robot reckoned a tick on, the
    position error bounds of both added) the head-on pair keeps D_s; the same drive
    without it does not."""
    def run(lag_rows):
        state = np.array([[0.0, 0.0, 0.0, 0.0, 0.0], [12.0, 0.0, math.pi, 0.0, 0.0]])
        pending = np.zeros((2, 2))
        history = [state.copy()]
        for _ in range(300):
            cmd = np.zeros((2, 2))
            for k in range(2):
                row, other = state[k], state[1 - k]
                own = other_of(row)
                o = other_of(other)
                err = (0.0, 0.0)
                if lag_rows:
                    own = dead_reckon(own, DT)
                    o = dead_reckon(o, DT)
                    err = (barrier.pose_error(DT, float(row[3]), float(row[4]), safety=SAFETY,
                                              limits=LIMITS)[0], 0.0)
                f = barrier.safe_command(own, asked(LIMITS.max_accel_mps2, 0.0), [o], (), safety=SAFETY,
                                         limits=LIMITS, dt_s=DT, own_error=err,
                                         lag_s=DT if lag_rows else 0.0)
                cmd[k] = (f.alpha_mps2, f.beta_radps2)
            state, _, _ = physics.step(state, pending[:, 0], pending[:, 1], DT, LIMITS)   # last tick's
            pending = cmd
            history.append(state.copy())
        return min_points(history)
    assert run(True) >= D_S - TOL_HOLD_M
    assert run(False) < D_S - TOL_HOLD_M


def test_exact_pairs_split_by_capability_add_up_to_the_pair_row_and_hold_when_it_can():
    """Two robots that know each other exactly (sensed now) split the pair's row by what
    each can push within its own command box (the filter's, ``admitted_bounds``): over
    random pairs the two rows add up to the pair's row ``-dp . (u_i - u_j) <= b`` for any
    commands, and whenever some commands within the two boxes keep the pair's row, each
    robot can keep its own (even when one of them is at its limits)."""
    rnd = random.Random(7)
    gamma = SAFETY.gamma_per_s
    feasible = one_sided = 0
    for _ in range(5000):
        ri = (rnd.uniform(-2, 2), rnd.uniform(-2, 2), rnd.uniform(-math.pi, math.pi),
              rnd.uniform(-1.5, 1.5), rnd.uniform(-0.8, 0.8))
        rj = (rnd.uniform(-2, 2), rnd.uniform(-2, 2), rnd.uniform(-math.pi, math.pi),
              rnd.uniform(-1.5, 1.5), rnd.uniform(-0.8, 0.8))
        dp = point(ri) - point(rj)
        if np.linalg.norm(dp) < 0.05:
            continue
        boxes = [barrier.admitted_bounds(r[3], r[4], DT, SAFETY, LIMITS) for r in (ri, rj)]
        (Gi, gi), (Gj, gj) = [
            (rows.G[0], rows.g[0]) for rows in (
                barrier.constraints(other_of(ri), [other_of(rj)], [], safety=SAFETY, limits=LIMITS,
                                    box=boxes[0], dt_s=DT, keep_implied=True),
                barrier.constraints(other_of(rj), [other_of(ri)], [], safety=SAFETY, limits=LIMITS,
                                    box=boxes[1], dt_s=DT, keep_implied=True))]
        dv = point_velocity(ri) - point_velocity(rj)
        b = barrier.pair_bound(float(np.linalg.norm(dp)), float(dp @ dv), float(dv @ dv), D_S, 2 * A,
                               gamma, 0.0, 0.0)[0]
        for _ in range(3):                          # the two rows add up to the pair's row
            xi = [rnd.uniform(boxes[0][0][k], boxes[0][1][k]) for k in (0, 1)]
            xj = [rnd.uniform(boxes[1][0][k], boxes[1][1][k]) for k in (0, 1)]
            ui, uj = point_accel(ri, *xi), point_accel(rj, *xj)
            both = (Gi[0] * xi[0] + Gi[1] * xi[1] - gi) + (Gj[0] * xj[0] + Gj[1] * xj[1] - gj)
            assert both == pytest.approx(-float(dp @ (ui - uj)) - b, abs=1e-9 * max(1.0, abs(b)))

        def least(G, box):
            return sum(G[k] * (box[0][k] if G[k] > 0 else box[1][k]) for k in (0, 1))
        # the pair's row can be kept within the boxes: the least of its left side is <= b
        pair_least = least(Gi, boxes[0]) - gi + least(Gj, boxes[1]) - gj + b
        if pair_least <= b:
            feasible += 1
            assert least(Gi, boxes[0]) <= gi + 1e-9 and least(Gj, boxes[1]) <= gj + 1e-9
            half_i = barrier.constraints(other_of(ri), [other_of(rj)], [], safety=SAFETY, limits=LIMITS)
            half_j = barrier.constraints(other_of(rj), [other_of(ri)], [], safety=SAFETY, limits=LIMITS)
            if (least(half_i.G[0], boxes[0]) > half_i.g[0]) or (least(half_j.G[0], boxes[1]) > half_j.g[0]):
                one_sided += 1              # the even split would have left one robot unable
    assert feasible > 2000 and one_sided > 20


def test_relaxed_rows_give_way_to_the_nearest_not_to_the_crowd():
    """No range sensor, poses half a second old: a robot 0.7 m behind a slower one and
    with ten robots 3 to 4 m behind it has no command that keeps every row. The relaxed
    QP weighs each row's violation as an acceleration along its dp (not scaled by the
    distance) and the pair nearest to breaking most: the robot brakes away from the one
    in front rather than being pushed into it by the many behind."""
    age = 0.55
    own = other_of((0.0, 0.0, 0.0, 0.9, 0.0))
    front = Kin(x_m=0.7, y_m=0.05, theta_rad=0.0, v_mps=0.5, omega_radps=0.0, age_s=age)
    crowd = [Kin(x_m=-3.0 - 0.1 * k, y_m=-2.0 + 0.4 * k, theta_rad=0.0, v_mps=0.8,
                           omega_radps=0.0, age_s=age) for k in range(10)]
    f = barrier.safe_command(own, asked(1.0, 0.0), [front, *crowd], (), safety=SAFETY, limits=LIMITS,
                             dt_s=DT)
    assert f.filter_code == barrier.RELAXED
    u = point_accel(own, f.alpha_mps2, f.beta_radps2)
    to_front = point((front.x_m, front.y_m, 0.0, 0.0, 0.0)) - point(own)
    assert float(u @ to_front) < -0.5 * A * float(np.linalg.norm(to_front))   # away, firmly


def test_rows_left_out_are_kept_by_every_command_in_the_box():
    """The filter leaves out a row every command in its box keeps (the QP's feasible set is
    the same without it). Over random crowds (sensed robots, stale poses, obstacles): each
    row left out has its right side at or above the box's top, every other row is the full
    set's to the bit, the least h is the full set's, and the cut happens (far pairs)."""
    rnd = random.Random(7)
    left_out = kept = 0
    for _ in range(400):
        own = (rnd.uniform(-1, 1), rnd.uniform(-1, 1), rnd.uniform(-math.pi, math.pi),
               rnd.uniform(-1.5, 1.5), rnd.uniform(-0.8, 0.8))
        others = [other_of((rnd.uniform(-6, 6), rnd.uniform(-6, 6), rnd.uniform(-math.pi, math.pi),
                            rnd.uniform(-1.5, 1.5), rnd.uniform(-0.8, 0.8)),
                           age_s=rnd.choice((0.0, 0.0, 0.1, 0.5))) for _ in range(rnd.randint(1, 12))]
        obstacles = [Obstacle(center_m=(rnd.uniform(-6, 6), rnd.uniform(-6, 6)), radius_m=0.5)
                     for _ in range(rnd.randint(0, 3))]
        box = barrier.admitted_bounds(own[3], own[4], DT, SAFETY, LIMITS)
        kw = dict(safety=SAFETY, limits=LIMITS, box=box, dt_s=DT,
                  accel_bound_mps2=barrier.accel_bound_mps2(own[3], own[4], *box, SAFETY.point_m))
        full = barrier.constraints(other_of(own), others, obstacles, keep_implied=True, **kw)
        cut = barrier.constraints(other_of(own), others, obstacles, **kw)
        assert cut.h_min == full.h_min == min(full.h)
        rows = iter(zip(cut.G, cut.g, cut.h, cut.stale, strict=True))
        for G, g, h, is_stale in zip(full.G, full.g, full.h, full.stale, strict=True):
            if barrier.box_top(*G, *box) <= g:            # implied: left out
                left_out += 1
                # kept at the box's four corners, where a linear row is largest
                assert all(G[0] * a + G[1] * b <= g for a in (box[0][0], box[1][0])
                           for b in (box[0][1], box[1][1]))
                continue
            kept += 1
            assert next(rows) == (G, g, h, is_stale)
        assert next(rows, None) is None
    assert left_out > 500 and kept > 500


def test_the_admitted_box_holds_the_stopping_command():
    """``brake`` (to rest in a tick, as far as the limits allow) is in ``admitted_bounds``
    for every state, admitted or not: the filter's bound on another robot's least push,
    which leaves far rows out without its box, rests on it."""
    rnd = random.Random(11)
    edge = 0
    for _ in range(20000):
        v = rnd.uniform(-1.3, 1.3) * LIMITS.max_speed_mps
        w = rnd.uniform(-1.3, 1.3) * LIMITS.max_omega_radps
        (a_lo, b_lo), (a_hi, b_hi) = barrier.admitted_bounds(v, w, DT, SAFETY, LIMITS)
        a, b = barrier.brake(v, w, DT, LIMITS)
        assert a_lo <= a <= a_hi and b_lo <= b <= b_hi, (v, w)
        edge += a in (a_lo, a_hi) or b in (b_lo, b_hi)
    assert edge > 100            # states where it is at an end of the box are among them


def test_the_filter_gives_back_the_laws_decision_with_only_the_command_and_its_own_fields():
    """The filter takes the law's Decision and returns it with the command it lets through,
    its code and its smallest h: every diagnostic the law put in stays as it was, on each
    of its three paths (unchanged, changed, relaxed). The report book keeps the filter's
    two columns only when the filter is on, whatever a law wrote in those fields."""
    import dataclasses

    from zswarm.agents.law_io import NOT_FILTERED
    from zswarm.agents.report import ReportBook
    d = Decision(alpha_mps2=2.0, beta_radps2=0.0, force=(0.3, -0.1), phi_rad=0.2,
                 phi_dot_radps=0.01, e_rad=-0.05, active=True, mode="potential", weight=0.7,
                 lyapunov_share=1.5)
    assert d.filter_code == NOT_FILTERED
    cases = {barrier.UNCHANGED: (other_of((0.0, 0.0, 0.0, 1.0, 0.0)),
                                 [other_of((30.0, 0.0, 0.0, 0.0, 0.0))], ()),
             barrier.CHANGED: (other_of((0.0, 0.0, 0.0, 1.0, 0.0)),
                               [other_of((1.6, 0.0, math.pi, 0.5, 0.0))], ()),
             barrier.RELAXED: (other_of((0.0, 0.0, 0.0, 1.4, 0.5)), [],
                               (Obstacle(center_m=(0.9, 0.0), radius_m=0.3),))}
    kept = {f.name for f in dataclasses.fields(Decision)} - {
        "alpha_mps2", "beta_radps2", "filter_code", "barrier_min_mps"}
    for code, (own, others, obstacles) in cases.items():
        f = barrier.safe_command(own, d, others, obstacles, safety=SAFETY, limits=LIMITS, dt_s=DT)
        assert type(f) is Decision and f.filter_code == code, code
        assert all(getattr(f, name) == getattr(d, name) for name in kept)
        assert f.barrier_min_mps < 1e300
    lied = dataclasses.replace(d, filter_code=barrier.CHANGED, barrier_min_mps=0.5)   # a law's own
    for on in (False, True):
        book = ReportBook(1, [2], realtime=False, every_ticks=10)
        book.decided(0, lied, [2], [50.0], [0.0], filtered=on)
        assert book.filter_rows == ([float(barrier.CHANGED), 0.5] if on else []), on
