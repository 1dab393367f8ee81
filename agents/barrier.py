"""The safety filter: decentralised safety barrier certificates (Wang, Ames & Egerstedt,
"Safety Barrier Certificates for Collisions-Free Multirobot Systems", IEEE T-RO 33(3),
2017) on the paper's own I/O linearisation, made robust to the poses a robot actually
holds. Pure maths; the QP is DAQP's. The theorem, its assumptions and the test of each:
docs/design.md section 7.

The point ``p = (x + d cos theta, y + d sin theta)`` a distance d ahead of the axle is a
double integrator of the second-order unicycle (eq. 1):
``p'' = R(theta) (alpha - d omega^2, d beta + v omega)``, an affine map of the command
(alpha, beta) with determinant d, so every point acceleration u has one command.

For two points a distance D_s apart at the least, with ``dp = p_i - p_j``,
``dv = p_i' - p_j'`` and A = 2a the braking both give along dp, the barrier
``h = sqrt(2 A (|dp| - D_s)) + dp . dv / |dp|`` is >= 0 exactly when braking at A stops
the pair before D_s, and ``h' >= -gamma h`` is ``-dp . (u_i - u_j) <= b`` with
``b = gamma h |dp| + A (dp . dv) / sqrt(2 A (|dp| - D_s)) + |dv|^2 - (dp . dv)^2 / |dp|^2``.
Robot i keeps its half, ``-dp . u_i <= b / 2``, of the pair's *true* row: it knows its own
state, and the other's point only within ``E`` (position) and ``W`` (velocity) of its
estimate (``pose_error``: the error bounds of the dead-reckoned pose it holds, 0 for a
robot the range sensor sees now). So it asks ``-dp_est . u_i + E |u_i|max <= b_lo / 2``
with ``b_lo`` the least b over every true (dp, dv) within those bounds. Each robot's half
holds for the true pair whatever age the other robot's view has, so the two halves add
up to the true row. An obstacle is a still robot that takes no share (E = W = 0).

Each robot solves ``min |u - u_law|^2`` over these rows and a box: the actuator limits,
the speed limits one tick ahead (the clip the world applies), and the admitted states
(zswarm.protocol.envelope) in which the box still holds the braking disc of radius a.
When no command keeps every row (several neighbours, a start inside D_s, h < 0, poses
too old for the distance), the relaxed QP takes the command of least violation (each row
a slack of its own, the rows on exact knowledge, obstacles and robots sensed now,
weighted above those on stale poses, each read per metre of |dp| and asking no more than
the box can push) and says so (code RELAXED).
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from zswarm.agents.law_io import Decision
from zswarm.protocol import envelope
from zswarm.protocol.config import Limits, Obstacle, Safety
from zswarm.protocol.kinematics import Kin

XY = tuple[float, float]

GAP_FLOOR_M = 1e-3          # the slope of h in |dp| is taken at |gap| >= this
SLACK_WEIGHT = 1e6          # the relaxed QP: violation^2 weighs this much more than the change
IMPLIED_SLACK = 1e-9        # a row's bound from below must clear the box's top by this share
URGENT_H_MPS = 0.05         # ... times (1 + h-)^2 / (h+ + this)^2: the row nearest to breaking weighs most
UNCHANGED = 0
CHANGED = 1
RELAXED = 2                 # no command keeps every row: the least violation


def brake_mps2(safety: Safety, limits: Limits) -> float:
    """a: the braking a robot's point keeps in any direction (zswarm.protocol.envelope)."""
    return envelope.brake_mps2(safety.brake_share, limits.max_accel_mps2,
                               limits.max_angular_accel_radps2, safety.point_m)


def pose_error(age_s: float, v_mps: float, omega_radps: float, *, safety: Safety,
               limits: Limits, dt_s: float = 0.0, admitted: bool = True) -> XY:
    """(E, W): how far the true point of a robot can be from the point of its pose
    dead-reckoned by ``age_s`` (zswarm.agents.laws.dead_reckon: along the arc of the pose's
    v and omega, the velocity read at the reckoned heading), in position and velocity.

    The truth leaves the pose's tangent line by at most ``a_p t^2 / 2`` and moves at most
    ``s_p t`` (a_p, s_p: the point's acceleration and speed bounds: in the admitted states,
    where every robot's filter keeps it in lockstep, with ``admitted``; else the actuator
    limits'); the reckoned point leaves it by at most ``|omega| t^2 (|v| + d |omega|) / 2``
    and moves at most ``|v| t + d min(|omega| t, 2)``. Velocities: the truth's changes by at
    most ``min(a_p t, s_p + s)``, the reckoned one turns by ``min(|omega| t, 2)`` of its
    speed s."""
    if age_s <= 0.0:
        return 0.0, 0.0
    d = safety.point_m
    t, v, w = age_s, abs(v_mps), abs(omega_radps)
    if admitted:
        a = brake_mps2(safety, limits)
        s_p = envelope.admitted_point_speed_bound_mps(
            max_speed_mps=limits.max_speed_mps, max_omega_radps=limits.max_omega_radps,
            max_accel_mps2=limits.max_accel_mps2, point_m=d, brake_mps2=a)
        a_p = envelope.admitted_point_accel_bound_mps2(
            max_speed_mps=limits.max_speed_mps, max_omega_radps=limits.max_omega_radps,
            max_accel_mps2=limits.max_accel_mps2,
            max_angular_accel_radps2=limits.max_angular_accel_radps2, point_m=d, brake_mps2=a,
            dt_s=dt_s)
    else:
        s_p = envelope.point_speed_bound_mps(limits.max_speed_mps, limits.max_omega_radps, d)
        a_p = envelope.point_accel_bound_mps2(limits.max_speed_mps, limits.max_omega_radps,
                                              limits.max_accel_mps2, limits.max_angular_accel_radps2, d)
    s = math.hypot(v, d * w)
    turn = min(w * t, 2.0)
    e = min(0.5 * a_p * t * t + 0.5 * w * t * t * (v + d * w), s_p * t + v * t + d * turn)
    return e, min(a_p * t, s_p + s) + turn * s


def _root(gap: float, brake_total: float) -> float:
    return math.copysign(math.sqrt(2.0 * brake_total * abs(gap)), gap)


def _slope(gap: float, brake_total: float) -> float:
    return brake_total / math.sqrt(2.0 * brake_total * max(abs(gap), GAP_FLOOR_M))


def pair_bound(dist: float, pv: float, dv2: float, reach: float, brake_total: float,
               gamma: float, e_m: float, w_mps: float) -> XY:
    """(b_lo, h_lo): the least ``b = gamma root |dp| + (gamma + slope) (dp . dv) + |dv_t|^2``
    (the module text's b, ``gamma h |dp|`` split) and the least h over every true (dp, dv)
    within ``e_m`` and ``w_mps`` of the estimate (|dp_est| = dist, dp_est . dv_est = pv,
    |dv_est|^2 = dv2). Exact when both are 0. Inside D_s the root is taken signed (h < 0:
    the row pushes out) and the slope floored at GAP_FLOOR_M."""
    gap = dist - reach
    g_lo, g_hi = gap - e_m, gap + e_m
    r_lo = _root(g_lo, brake_total)
    t_root = gamma * r_lo * (dist - e_m if r_lo >= 0.0 else dist + e_m)
    if e_m == 0.0:
        slope_lo = slope_hi = _slope(gap, brake_total)
    else:
        near_gap = 0.0 if g_lo <= 0.0 <= g_hi else min(abs(g_lo), abs(g_hi))
        slope_hi = _slope(near_gap, brake_total)
        slope_lo = _slope(max(abs(g_lo), abs(g_hi)), brake_total)
    dvn = math.sqrt(dv2)
    spread = e_m * dvn + dist * w_mps + e_m * w_mps
    pv_lo = pv - spread
    t_pv = (gamma + (slope_lo if pv_lo >= 0.0 else slope_hi)) * pv_lo
    tang = math.sqrt(max(0.0, dv2 - pv * pv / (dist * dist)))
    if e_m or w_mps:
        tang = max(0.0, tang - w_mps - dvn * min(2.0, 2.0 * e_m / dist))
    far = dist + e_m if pv_lo >= 0.0 else max(dist - e_m, GAP_FLOOR_M)
    # h's second term is dp . dv / |dp| >= -|dv| >= -(|dv_est| + W) as well
    return t_root + t_pv + tang * tang, r_lo + max(pv_lo / far, -(dvn + w_mps))


class Rows(NamedTuple):
    """The filter's rows ``G @ (alpha, beta) <= g``, the (least) barrier value h of each,
    which rows rest on a stale pose (the relaxed QP gives those up first), and the least h
    over every pair, the rows left out as implied by the box among them (``constraints``)."""
    G: list[XY]
    g: list[float]
    h: list[float]
    stale: list[bool]
    h_min: float = math.inf


def box_top(ga: float, gb: float, lo: XY, hi: XY) -> float:
    """The largest ``ga alpha + gb beta`` over the command box (lo, hi): a row whose right
    side is at least this is kept by every command in the box."""
    return max(ga * lo[0], ga * hi[0]) + max(gb * lo[1], gb * hi[1])


def least_push(q1: float, q2: float, v: float, w: float, lo: XY, hi: XY, d: float) -> float:
    """The least ``q . u`` over the command box (lo, hi), with ``q = (q1, q2)`` in the
    robot's frame and ``u = (alpha - d w^2, d beta + v w)``: how far a robot can push the
    pair's row its way."""
    alpha = lo[0] if q1 > 0.0 else hi[0]
    beta = lo[1] if q2 > 0.0 else hi[1]
    return q1 * alpha - q1 * d * w * w + q2 * d * beta + q2 * v * w


def constraints(own: Kin, others: Iterable[Kin], obstacles: Iterable[Obstacle], *,
                safety: Safety, limits: Limits, accel_bound_mps2: float = 0.0,
                own_error: XY = (0.0, 0.0), box: tuple[XY, XY] | None = None,
                dt_s: float = 0.0, lag_s: float = 0.0, keep_implied: bool = False) -> Rows:
    """Rows: one for each other robot and each obstacle. ``accel_bound_mps2``: the largest
    |u| the command box allows, which the own term ``E |u|`` of a stale pose takes.
    ``own_error``: (E, W) of the robot's own state where the command applies (realtime:
    a command that applies a tick after its state), added to every row's.

    A robot's row (module text) is its share of ``-dp . du <= b_lo``, less ``E |u|max``,
    written in the command's coordinates ``u_i = R(theta) (alpha - d w^2, d beta + v w)``.
    With ``box`` (this robot's command box) and ``dt_s``, a pair both robots know exactly
    (the other sensed now, no lag) is split by capability: each robot takes the most it
    can push (``least_push`` over its box, the other's box computed as the other computes
    it, ``admitted_bounds``) plus half of what is left, so the two rows add up to the
    pair's and both hold whenever the pair's row can (one robot at its limits leaves the
    other to brake).

    With ``box``, a row that every command in it keeps (``box_top`` at most its right
    side) is left out: the QP's feasible set is the same without it. Its h still counts
    in ``h_min``. A split row is first bounded from below with the other's push at its
    stopping command (``brake``: always in its admitted box, so its least push is at
    most that), so a far pair's row is left out without computing the other's box.
    ``keep_implied``: keep them all."""
    x, y, th, v, w = own.x_m, own.y_m, own.theta_rad, own.v_mps, own.omega_radps
    d = safety.point_m
    c, s = math.cos(th), math.sin(th)
    px, py = x + d * c, y + d * s                            # the point ahead, and its velocity
    pvx, pvy = v * c - d * w * s, v * s + d * w * c
    a_i = brake_mps2(safety, limits)
    gamma = safety.gamma_per_s
    rows: list[XY] = []
    rhs: list[float] = []
    hs: list[float] = []
    stale: list[bool] = []
    pair_reach = envelope.pair_distance_m(limits.radius_m, d, safety.margin_m)
    # (dp, dv, D_s, A of the pair, this robot's share, E, W, the other when exact): other
    # robots, then obstacles
    pairs: list[tuple[float, float, float, float, float, float, float, float, float, Kin | None]] = []
    split = box is not None and own_error == (0.0, 0.0)
    for o in others:
        oc, osin = math.cos(o.theta_rad), math.sin(o.theta_rad)
        # a lagged command (realtime) may leave the admitted states by a tick: the limits' bounds
        admitted = not lag_s
        e_m, w_mps = pose_error(o.age_s, o.v_mps, o.omega_radps, safety=safety, limits=limits,
                                dt_s=dt_s, admitted=admitted)
        if lag_s:                      # position where the command applies; velocity: 6. (design)
            e_m = pose_error(o.age_s + lag_s, o.v_mps, o.omega_radps, safety=safety,
                             limits=limits, dt_s=dt_s, admitted=admitted)[0]
        pairs.append((px - (o.x_m + d * oc), py - (o.y_m + d * osin),
                      pvx - (o.v_mps * oc - d * o.omega_radps * osin),
                      pvy - (o.v_mps * osin + d * o.omega_radps * oc),
                      pair_reach, 2.0 * a_i, 0.5, e_m + own_error[0], w_mps + own_error[1],
                      o if split and not o.age_s and not lag_s else None))
    for ob in obstacles:
        cx, cy = ob.center_m
        pairs.append((px - cx, py - cy, pvx, pvy, ob.radius_m + limits.radius_m + d + safety.margin_m,
                      a_i, 1.0, own_error[0], own_error[1], None))
    h_min = math.inf
    for dpx, dpy, dvx, dvy, reach, brake_total, share, e_m, w_mps, other in pairs:
        dist = math.hypot(dpx, dpy)
        if dist < 1e-9:
            continue
        b, h = pair_bound(dist, dpx * dvx + dpy * dvy, dvx * dvx + dvy * dvy, reach, brake_total,
                          gamma, e_m, w_mps)
        n1 = dpx * c + dpy * s              # R(theta)^T dp
        n2 = -dpx * s + dpy * c
        h_min = min(h_min, h)
        ga, gb = -n1, -n2 * d
        top = math.inf if box is None or keep_implied else box_top(ga, gb, box[0], box[1])
        if other is not None and box is not None:         # split by capability
            oc, osin = math.cos(other.theta_rad), math.sin(other.theta_rad)
            m_i = least_push(-n1, -n2, v, w, box[0], box[1], d)
            q1, q2 = dpx * oc + dpy * osin, -dpx * osin + dpy * oc
            vj, wj = other.v_mps, other.omega_radps
            if dt_s > 0.0:          # the other's push is at most its stopping command's
                stop = brake(vj, wj, dt_s, limits)
                m_j_most = least_push(q1, q2, vj, wj, stop, stop, d)      # its push at that one command
                g_least = 0.5 * (b + m_i - m_j_most) - n1 * d * w * w + n2 * v * w
                if top <= g_least - IMPLIED_SLACK * (1.0 + abs(g_least)):
                    continue                              # implied by the box
            lo_j, hi_j = admitted_bounds(vj, wj, dt_s, safety, limits)
            g = 0.5 * (b + m_i - least_push(q1, q2, vj, wj, lo_j, hi_j, d)) - n1 * d * w * w + n2 * v * w
        else:
            g = share * b - e_m * accel_bound_mps2 - n1 * d * w * w + n2 * v * w
        if top <= g:
            continue                                      # implied by the box
        rows.append((ga, gb))
        rhs.append(g)
        hs.append(h)
        stale.append(e_m > 0.0 or w_mps > 0.0)
    return Rows(G=rows, g=rhs, h=hs, stale=stale, h_min=h_min)


def command_bounds(v: float, w: float, dt_s: float, limits: Limits) -> tuple[XY, XY]:
    """(lo, hi) of (alpha, beta): the actuator limits and the speed limits one tick on."""
    a_lo, a_hi = _within(v, limits.max_speed_mps, limits.max_accel_mps2, dt_s)
    b_lo, b_hi = _within(w, limits.max_omega_radps, limits.max_angular_accel_radps2, dt_s)
    return (a_lo, b_lo), (a_hi, b_hi)


def _within(now: float, bound: float, rate: float, dt_s: float) -> XY:
    """The rates in [-rate, rate] that bring ``now`` within ``[-bound, bound]`` one tick on;
    from outside, the rates toward it (the whole ±rate range if it is out of reach)."""
    lo, hi = max(-rate, (-bound - now) / dt_s), min(rate, (bound - now) / dt_s)
    if lo <= hi:
        return lo, hi
    return (-rate, max(-rate, hi)) if now > bound else (min(rate, lo), rate)


def admitted_bounds(v: float, w: float, dt_s: float, safety: Safety, limits: Limits
                    ) -> tuple[XY, XY]:
    """(lo, hi) of (alpha, beta) as the filter allows: within the actuator limits, and
    bringing (v, omega) one tick on into the admitted states, where the world's box holds
    the braking disc of radius a (zswarm.protocol.envelope). Read as (alpha lo, beta lo),
    (alpha hi, beta hi)."""
    amax, bmax = limits.max_accel_mps2, limits.max_angular_accel_radps2
    a, d = brake_mps2(safety, limits), safety.point_m
    v_next = min(limits.max_speed_mps, abs(v) + amax * dt_s)
    omega_ok = envelope.admitted_omega_radps(
        v_next, max_omega_radps=limits.max_omega_radps, max_accel_mps2=amax,
        max_angular_accel_radps2=bmax, point_m=d, brake_mps2=a, dt_s=dt_s)
    b_lo, b_hi = _within(w, omega_ok, bmax, dt_s)
    w_lo, w_hi = w + b_lo * dt_s, w + b_hi * dt_s         # omega one tick on, at either end
    w_reach = min(omega_ok, max(abs(w_lo), abs(w_hi)))
    speed_ok = envelope.admitted_speed_mps(w_reach, max_speed_mps=limits.max_speed_mps,
                                           point_m=d, brake_mps2=a, dt_s=dt_s)
    w_low = 0.0 if w_lo <= 0.0 <= w_hi else min(abs(w_lo), abs(w_hi))
    if w_low > 0.0:              # the lateral room at the slowest turn one tick on
        speed_ok = min(speed_ok, (d * bmax - a) / w_low)
    a_lo, a_hi = _within(v, speed_ok, amax, dt_s)
    return (a_lo, b_lo), (a_hi, b_hi)


def accel_bound_mps2(v: float, w: float, lo: XY, hi: XY, d: float) -> float:
    """The largest |u| = |(alpha - d w^2, d beta + v w)| over the box (lo, hi)."""
    ux = max(abs(lo[0] - d * w * w), abs(hi[0] - d * w * w))
    uy = max(abs(d * lo[1] + v * w), abs(d * hi[1] + v * w))
    return math.hypot(ux, uy)


def brake(v: float, w: float, dt_s: float, limits: Limits) -> XY:
    """To rest at the limits (what the world gives a lost robot): the command that brings
    (v, omega) to rest in one tick as far as the actuator limits allow. It is always in
    ``admitted_bounds`` (each of its ranges is the actuator's cut by a speed bound >= 0
    one tick on, which holds rest)."""
    amax, bmax = limits.max_accel_mps2, limits.max_angular_accel_radps2
    return (max(-amax, min(amax, -v / dt_s)), max(-bmax, min(bmax, -w / dt_s)))


def safe_command(own: Kin, law: Decision, others: Iterable[Kin], obstacles: Iterable[Obstacle],
                 *, safety: Safety, limits: Limits, dt_s: float, own_error: XY = (0.0, 0.0),
                 lag_s: float = 0.0) -> Decision:
    """The law's ``Decision`` with the command nearest its ``(alpha, beta)`` that keeps every
    row within the admitted box (module text), what the filter did (``filter_code``) and
    the smallest barrier value (``barrier_min_mps``). ``own``: its ``Kin``;
    ``others``: the other robots' ``Kin``, each with the age of the pose it was reckoned
    from (``age_s``), every one reckoned ``lag_s`` further, to when the command applies;
    ``obstacles``: discs with ``center_m`` and ``radius_m``; ``own_error``: as in
    ``constraints``."""
    alpha_mps2, beta_radps2 = float(law.alpha_mps2), float(law.beta_radps2)
    v, w = own.v_mps, own.omega_radps
    lo, hi = admitted_bounds(v, w, dt_s, safety, limits)
    found = constraints(own, others, obstacles, safety=safety, limits=limits,
                        accel_bound_mps2=accel_bound_mps2(v, w, lo, hi, safety.point_m),
                        own_error=own_error, box=(lo, hi), dt_s=dt_s, lag_s=lag_s)
    rows, rhs, hs = found.G, found.g, found.h
    a0 = min(hi[0], max(lo[0], alpha_mps2))
    b0 = min(hi[1], max(lo[1], beta_radps2))
    (wa_lo, wb_lo), (wa_hi, wb_hi) = command_bounds(v, w, dt_s, limits)
    h_min = found.h_min
    # unchanged: the world's own clip of the law's command is in the admitted box and
    # keeps every row (the world applies the same command either way)
    if a0 == min(wa_hi, max(wa_lo, alpha_mps2)) and b0 == min(wb_hi, max(wb_lo, beta_radps2)) and all(
            ga * a0 + gb * b0 <= g + 1e-9 for (ga, gb), g in zip(rows, rhs, strict=False)):
        return replace(law, alpha_mps2=alpha_mps2, beta_radps2=beta_radps2, filter_code=UNCHANGED,
                       barrier_min_mps=h_min)
    if not rows:
        return replace(law, alpha_mps2=a0, beta_radps2=b0, filter_code=CHANGED, barrier_min_mps=h_min)
    x = _solve(alpha_mps2, beta_radps2, rows, rhs, lo, hi, safety.point_m)
    if x is None:
        # each row per metre of |dp| (its violation an acceleration along dp, whatever the
        # distance), and a row no command in the box keeps asks for the most the box can push
        d = safety.point_m
        unit: list[XY] = []
        reachable: list[float] = []
        for (ga, gb), g in zip(rows, rhs, strict=True):
            scale = 1.0 / max(math.hypot(ga, gb / d), 1e-9)
            least = ga * (lo[0] if ga > 0.0 else hi[0]) + gb * (lo[1] if gb > 0.0 else hi[1])
            unit.append((ga * scale, gb * scale))
            reachable.append(max(g, least) * scale)
        x = _solve(alpha_mps2, beta_radps2, unit, reachable, lo, hi, d, stale=found.stale, hs=hs)
        if x is None:                      # not reached: the relaxed QP is always feasible
            x = brake(v, w, dt_s, limits)
        return replace(law, alpha_mps2=x[0], beta_radps2=x[1], filter_code=RELAXED, barrier_min_mps=h_min)
    return replace(law, alpha_mps2=x[0], beta_radps2=x[1], filter_code=CHANGED, barrier_min_mps=h_min)


def _solve(alpha: float, beta: float, rows: Sequence[XY], rhs: Sequence[float], lo: XY, hi: XY,
           d: float, *, stale: Sequence[bool] | None = None, hs: Sequence[float] = ()) -> XY | None:
    """min (da)^2 + d^2 (db)^2 (the point acceleration's change) within the bounds and
    rows, by DAQP (a dual active-set solver: exact on these small problems, and it says
    infeasibility as an exit flag rather than an exception). None when infeasible.
    ``stale`` given: the relaxed QP. Each row may be exceeded by a slack of its own, >= 0
    and costing its weight x slack^2: SLACK_WEIGHT for rows on exact knowledge (obstacles,
    robots sensed now), that / 1e3 for rows on stale poses, each times
    ``(1 + max(-h, 0))^2 / (max(h, 0) + URGENT_H_MPS)^2`` (``hs``): every row's violation
    is kept small, the pair nearest to breaking its barrier (or deepest past it) most (a
    robot between two closing neighbours gives way toward the one with time left), then
    the nearest command. The caller reads the rows per metre of |dp| for it."""
    import daqp
    m = len(rows)
    wb = max(d * d, 1e-6)
    if stale is not None:
        weights = [SLACK_WEIGHT * (1e-3 if is_stale else 1.0) * (1.0 + max(-h, 0.0)) ** 2
                   / (max(h, 0.0) + URGENT_H_MPS) ** 2 for is_stale, h in zip(stale, hs, strict=True)]
        H = np.diag([1.0, wb, *weights])
        f = np.zeros(m + 2)
        f[0], f[1] = -alpha, -wb * beta
        A = np.zeros((m, m + 2))
        A[:, :2] = np.array(rows, dtype=float)
        A[:, 2:] = -np.eye(m)
        upper = np.array([hi[0], hi[1], *([1e30] * m), *rhs], dtype=float)
        lower = np.array([lo[0], lo[1], *([0.0] * m), *([-1e30] * m)], dtype=float)
        bounds = m + 2
    else:
        H = np.array([[1.0, 0.0], [0.0, wb]])
        f = np.array([-alpha, -wb * beta])
        A = np.array(rows, dtype=float)
        upper = np.array([hi[0], hi[1], *rhs], dtype=float)
        lower = np.array([lo[0], lo[1], *([-1e30] * m)], dtype=float)
        bounds = 2
    sense = np.zeros(m + bounds, dtype=np.intc)     # DAQP writes the active set into it
    x, _, exitflag, _ = daqp.solve(H, f, A, upper, lower, sense)
    if exitflag < 1:
        return None
    return float(x[0]), float(x[1])
