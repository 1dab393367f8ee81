"""The safety filter: decentralised safety barrier certificates (Wang, Ames & Egerstedt,
"Safety Barrier Certificates for Collisions-Free Multirobot Systems", IEEE T-RO 33(3),
2017) on the paper's own I/O linearisation. Pure maths; the QP is DAQP's.

The point ``p = (x + d cos theta, y + d sin theta)`` a distance d ahead of the axle is a
double integrator of the second-order unicycle (eq. 1):
``p'' = R(theta) (alpha - d omega^2, d beta + v omega)``, an affine map of the command
(alpha, beta) with determinant d, so every point acceleration u has one command.

For two points a distance D_s apart at the least (the discs' contact distance, with the
offsets d of both points and a margin), with ``dp = p_i - p_j``, ``dv = p_i' - p_j'`` and
A the braking both can give along dp, the barrier
``h = sqrt(2 A (|dp| - D_s)) + dp . dv / |dp|`` is >= 0 exactly when braking at A stops
the pair before D_s. Asking ``h' >= -gamma h`` gives one linear constraint on the pair's
accelerations, ``-dp . (u_i - u_j) <= b`` with
``b = gamma h |dp| + A (dp . dv) / sqrt(2 A (|dp| - D_s)) + |dv|^2 - (dp . dv)^2 / |dp|^2``;
each robot takes its share, ``-dp . u_i <= b A_i / A`` (half, robots being alike), so the
two together satisfy the pair's. An obstacle is a still robot that takes no share.

Each robot solves ``min |u - u_law|^2`` over these constraints and its actuator limits
(|alpha|, |beta| and the speed limits one tick ahead, the clip the world applies), in the
command's coordinates. A pose that is ``age`` old widens D_s by ``speed bound x age``.
An infeasible QP brakes at the limits (the command a lost robot gets) and says so.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from zswarm.protocol.config import Limits, Obstacle, Safety

XY = tuple[float, float]

GAP_FLOOR_M = 1e-3          # the slope of h in |dp| is taken at |gap| >= this
UNCHANGED = 0
CHANGED = 1
INFEASIBLE = 2


class Other(NamedTuple):
    """Another robot as the filter sees it: its kinematics and the age of what it knows
    (a named tuple: several are built every tick; build it by keyword)."""
    x_m: float
    y_m: float
    theta_rad: float
    v_mps: float
    omega_radps: float
    age_s: float = 0.0


@dataclass(frozen=True, slots=True, kw_only=True)
class Filtered:
    alpha_mps2: float
    beta_radps2: float
    code: int                      # UNCHANGED, CHANGED or INFEASIBLE
    barrier_min_mps: float         # the smallest h over the constraints (inf: none)


def brake_mps2(safety: Safety, limits: Limits) -> float:
    """A_i: the braking a robot's point can give in any direction, as the barrier assumes:
    a share of the smaller of its linear and its lateral (d x angular) acceleration."""
    return safety.brake_share * min(limits.max_accel_mps2,
                                    safety.point_m * limits.max_angular_accel_radps2)


def constraints(own: Sequence[float], others: Iterable[Other], obstacles: Iterable[Obstacle], *,
                safety: Safety, limits: Limits) -> tuple[list[XY], list[float], list[float]]:
    """Rows (G, g, h): ``G @ (alpha, beta) <= g``, one for each other robot and each
    obstacle, and the barrier value h of each.

    A pair's row (module text): with ``dist = |dp|`` and ``gap = dist - D_s``, h is the
    root ``sqrt(2 A gap)`` plus ``dp . dv / dist``; inside D_s the root is taken signed, so
    h < 0 there and the row pushes out, and the root's slope ``A / sqrt(2 A |gap|)`` is
    floored at GAP_FLOOR_M (no infinity at the boundary). The robot's share of
    ``-dp . du <= b`` is written in the command's coordinates,
    ``u_i = R(theta) (alpha - d w^2, d beta + v w)``. One loop of plain floats: it runs for
    every robot and obstacle every tick."""
    x, y, th, v, w = own
    d = safety.point_m
    c, s = math.cos(th), math.sin(th)
    px, py = x + d * c, y + d * s                            # the point ahead, and its velocity
    pvx, pvy = v * c - d * w * s, v * s + d * w * c
    a_i = brake_mps2(safety, limits)
    gamma = safety.gamma_per_s
    sqrt, hypot, copysign = math.sqrt, math.hypot, math.copysign
    rows: list[XY] = []
    rhs: list[float] = []
    hs: list[float] = []
    pair_reach = 2.0 * limits.radius_m + 2.0 * d + safety.margin_m
    vmax = limits.max_speed_mps
    # (dp, dv, D_s, A of the pair, this robot's share): other robots, then obstacles
    pairs: list[tuple[float, float, float, float, float, float, float]] = []
    for o in others:
        oc, osin = math.cos(o.theta_rad), math.sin(o.theta_rad)
        pairs.append((px - (o.x_m + d * oc), py - (o.y_m + d * osin),
                      pvx - (o.v_mps * oc - d * o.omega_radps * osin),
                      pvy - (o.v_mps * osin + d * o.omega_radps * oc),
                      pair_reach + vmax * o.age_s, 2.0 * a_i, 0.5))
    for ob in obstacles:
        cx, cy = ob.center_m
        pairs.append((px - cx, py - cy, pvx, pvy, ob.radius_m + limits.radius_m + d + safety.margin_m,
                      a_i, 1.0))
    for dpx, dpy, dvx, dvy, reach, brake_total, share in pairs:
        dist = hypot(dpx, dpy)
        if dist < 1e-9:
            continue
        gap = dist - reach
        root = copysign(sqrt(2.0 * brake_total * abs(gap)), gap)
        slope = brake_total / sqrt(2.0 * brake_total * max(abs(gap), GAP_FLOOR_M))
        pv = dpx * dvx + dpy * dvy
        h = root + pv / dist
        b = gamma * h * dist + slope * pv + dvx * dvx + dvy * dvy - pv * pv / (dist * dist)
        n1 = dpx * c + dpy * s              # R(theta)^T dp
        n2 = -dpx * s + dpy * c
        rows.append((-n1, -n2 * d))
        rhs.append(share * b - n1 * d * w * w + n2 * v * w)
        hs.append(h)
    return rows, rhs, hs


def command_bounds(v: float, w: float, dt_s: float, limits: Limits) -> tuple[XY, XY]:
    """(lo, hi) of (alpha, beta): the actuator limits and the speed limits one tick on."""
    amax, bmax = limits.max_accel_mps2, limits.max_angular_accel_radps2
    vmax, wmax = limits.max_speed_mps, limits.max_omega_radps
    lo = (max(-amax, (-vmax - v) / dt_s), max(-bmax, (-wmax - w) / dt_s))
    hi = (min(amax, (vmax - v) / dt_s), min(bmax, (wmax - w) / dt_s))
    return (min(lo[0], hi[0]), min(lo[1], hi[1])), (max(lo[0], hi[0]), max(lo[1], hi[1]))


def brake(v: float, w: float, dt_s: float, limits: Limits) -> tuple[float, float]:
    """To rest at the limits (what the world gives a lost robot)."""
    amax, bmax = limits.max_accel_mps2, limits.max_angular_accel_radps2
    return (max(-amax, min(amax, -v / dt_s)), max(-bmax, min(bmax, -w / dt_s)))


def safe_command(own: Sequence[float], alpha_mps2: float, beta_radps2: float, others: Iterable[Other],
                 obstacles: Iterable[Obstacle], *,
                 safety: Safety, limits: Limits, dt_s: float) -> Filtered:
    """The command nearest the law's ``(alpha, beta)`` that keeps every barrier (module
    text). ``own``: (x, y, theta, v, omega); ``others``: ``Other`` records; ``obstacles``:
    discs with ``center_m`` and ``radius_m``."""
    rows, rhs, hs = constraints(own, others, obstacles, safety=safety, limits=limits)
    v, w = own[3], own[4]
    lo, hi = command_bounds(v, w, dt_s, limits)
    a0 = min(hi[0], max(lo[0], alpha_mps2))
    b0 = min(hi[1], max(lo[1], beta_radps2))
    h_min = min(hs) if hs else math.inf
    if all(ga * a0 + gb * b0 <= g + 1e-9 for (ga, gb), g in zip(rows, rhs, strict=False)):
        return Filtered(alpha_mps2=alpha_mps2, beta_radps2=beta_radps2, code=UNCHANGED,
                        barrier_min_mps=h_min)
    x = _solve(alpha_mps2, beta_radps2, rows, rhs, lo, hi, safety.point_m)
    if x is None:
        a, b = brake(v, w, dt_s, limits)
        return Filtered(alpha_mps2=a, beta_radps2=b, code=INFEASIBLE, barrier_min_mps=h_min)
    return Filtered(alpha_mps2=x[0], beta_radps2=x[1], code=CHANGED, barrier_min_mps=h_min)


def _solve(alpha: float, beta: float, rows: Sequence[XY], rhs: Sequence[float], lo: XY, hi: XY,
           d: float) -> XY | None:
    """min (da)^2 + d^2 (db)^2 (the point acceleration's change) within the bounds and
    rows, by DAQP (a dual active-set solver: exact on these small problems, and it says
    infeasibility as an exit flag rather than an exception). None when infeasible."""
    import daqp
    m = len(rows)
    wb = max(d * d, 1e-6)
    H = np.array([[1.0, 0.0], [0.0, wb]])
    f = np.array([-alpha, -wb * beta])
    A = np.array(rows, dtype=float)
    upper = np.array([hi[0], hi[1], *rhs], dtype=float)
    lower = np.array([lo[0], lo[1], *([-1e30] * m)], dtype=float)
    sense = np.zeros(m + 2, dtype=np.intc)     # DAQP writes the active set into it
    x, _, exitflag, _ = daqp.solve(H, f, A, upper, lower, sense)
    if exitflag < 1:
        return None
    return float(x[0]), float(x[1])
