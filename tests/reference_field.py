"""The formation field as the laws computed it before the force pass, kept as the tests'
reference for ``zswarm.agents.force_rate`` (the package's one implementation of every
term): F term by term in plain floats (``total_force``) and each term's force as minus the
gradient of its potential in ``zswarm.agents.potential`` (checked there by central
differences, tests/test_potential.py)."""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from zswarm.agents.potential import Point, Vec, cubic_repulsion, log_cosh  # noqa: F401
from zswarm.protocol.config import Gains, Obstacle


def pair_force(r_i: Point, r_j: Point, d_ij: float, k: float = 1.0) -> Vec:
    """Force on robot i from robot j (eq. 7): attractive beyond d_ij, repulsive inside."""
    diff = np.asarray(r_j, dtype=np.float64) - np.asarray(r_i, dtype=np.float64)
    dist = math.hypot(diff[0], diff[1])
    if dist < 1e-9:
        return np.zeros(2)
    return k * math.asinh(dist - d_ij) * diff / dist


def target_force(c: Point, target: Point, k: float, soft_m: float) -> Vec:
    diff = np.asarray(c, dtype=np.float64) - np.asarray(target, dtype=np.float64)
    return -k * diff / math.sqrt(diff @ diff + soft_m * soft_m)


def obstacle_force(r: Point, center: Point, radius_m: float, robot_radius_m: float, k: float,
                   influence_m: float) -> Vec:
    diff = np.asarray(r, dtype=np.float64) - np.asarray(center, dtype=np.float64)
    dist = math.hypot(diff[0], diff[1])
    _, mag = cubic_repulsion(dist - radius_m - robot_radius_m, influence_m, k)
    if mag == 0.0 or dist < 1e-9:
        return np.zeros(2)
    return mag * diff / dist


def safety_force(r_i: Point, r_j: Point, k: float, distance_m: float) -> Vec:
    diff = np.asarray(r_i, dtype=np.float64) - np.asarray(r_j, dtype=np.float64)
    dist = math.hypot(diff[0], diff[1])
    _, mag = cubic_repulsion(dist, distance_m, k)
    if mag == 0.0 or dist < 1e-9:
        return np.zeros(2)
    return mag * diff / dist


def sight_weight(ax: float, ay: float, bx: float, by: float, obstacles: Sequence[Obstacle],
                 robot_radius_m: float,
                 occlusion_m: float) -> float:
    """How much of an edge a..b is kept when obstacles stand in its line of sight: 1 while
    the segment clears every obstacle's surface (inflated by a robot's radius) by
    ``occlusion_m`` or more, falling smoothly (3s^2 - 2s^3 of the clearance's share s) to
    0 where it cuts an obstacle. Symmetric in a and b: both ends weaken an edge alike."""
    w = 1.0
    ex, ey = bx - ax, by - ay
    ee = ex * ex + ey * ey
    for o in obstacles:
        cx, cy = o.center_m
        t = 0.0 if ee < 1e-18 else min(1.0, max(0.0, ((cx - ax) * ex + (cy - ay) * ey) / ee))
        px, py = ax + t * ex - cx, ay + t * ey - cy
        s = (math.sqrt(px * px + py * py) - o.radius_m - robot_radius_m) / occlusion_m
        if s <= 0.0:
            return 0.0
        if s < 1.0:
            w *= s * s * (3.0 - 2.0 * s)
    return w


def total_force(own: Point, others: Mapping[int, Point], desired: Mapping[int, float], *,
                target: Point, obstacles: Sequence[Obstacle], gains: Gains, robot_radius_m: float,
                formation: bool = True, use_target: bool = True,
                near: Mapping[int, Point] | None = None,
                centroid_of: Callable[[Point, Mapping[int, Point]], Point] | None = None,
                triangles: Sequence[tuple[int, int, float, float]] = (),
                swirl_about: Sequence[tuple[float, float]] = ()) -> Vec:
    """Resultant force F_i on the robot at ``own`` (eqs. 8-9 plus target and obstacles).

    others: {id: (x, y)} of the robots this robot knows; desired: {id: d_ij} of its
    formation neighbours among them; near: {id: (x, y)} of other robots its range sensor
    sees (safety repulsion only); triangles: ((j, k, A*), ...) the area terms of the
    triangles (own, j, k); swirl_about: ``swirl_centres`` of the obstacles (default: each
    its own centre). The target pulls at ``centroid_of(own, others)``, by
    default the centroid of own + others. Plain floats: this runs several times per tick
    per robot, where numpy's per-call cost on 2-vectors dominates. The terms add into one
    (Fx, Fy) in this order (each term's function takes it and returns it added to).
    """
    ox, oy = float(own[0]), float(own[1])
    f = (0.0, 0.0)
    occ = gains.occlusion_m if obstacles else 0.0
    if formation:
        f = _pair_forces(ox, oy, others, desired, gains.pair_k, obstacles, robot_radius_m, occ, f)
        if gains.area_k > 0:
            f = _area_forces(ox, oy, others, triangles, gains.area_k, obstacles, robot_radius_m, occ, f)
    if gains.safety_k > 0:
        f = _safety_forces(ox, oy, others, near, gains, f)
    if use_target and gains.target_k > 0:
        if centroid_of is not None:
            cx, cy = centroid_of(own, others)
        else:
            n = 1 + len(others)
            cx = (ox + sum(r[0] for r in others.values())) / n
            cy = (oy + sum(r[1] for r in others.values())) / n
        dx, dy = cx - target[0], cy - target[1]
        soft = gains.target_soft_m
        m = -gains.target_k / math.sqrt(dx * dx + dy * dy + soft * soft)
        f = (f[0] + m * dx, f[1] + m * dy)
    f = _obstacle_forces(ox, oy, target, obstacles, gains, robot_radius_m, swirl_about, f)
    return np.array(f)


def _pair_forces(ox: float, oy: float, others: Mapping[int, Point], desired: Mapping[int, float],
                 k: float, obstacles: Sequence[Obstacle], robot_radius_m: float, occ: float,
                 f: tuple[float, float]) -> tuple[float, float]:
    """Eq. (8)'s pair forces k asinh(|r| - d) r / |r| (times the edge's sight weight)."""
    fx, fy = f
    for j, d in desired.items():
        r = others.get(j)
        if r is None:
            continue
        dx, dy = r[0] - ox, r[1] - oy
        dist = math.hypot(dx, dy)
        if dist > 1e-9:
            m = k * math.asinh(dist - d) / dist
            if occ > 0.0:
                m *= sight_weight(ox, oy, r[0], r[1], obstacles, robot_radius_m, occ)
            fx += m * dx
            fy += m * dy
    return fx, fy


def _area_forces(ox: float, oy: float, others: Mapping[int, Point],
                 triangles: Sequence[tuple[int, int, float, float]], ka: float,
                 obstacles: Sequence[Obstacle], robot_radius_m: float, occ: float,
                 f: tuple[float, float]) -> tuple[float, float]:
    """The area terms of the triangles (own, j, k); a triangle split by an obstacle lets go
    too (both edges' sight weights)."""
    fx, fy = f
    for j, k_, a_star, scale in triangles:
        rj, rk = others.get(j), others.get(k_)
        if rj is None or rk is None:
            continue
        area = 0.5 * ((rj[0] - ox) * (rk[1] - oy) - (rk[0] - ox) * (rj[1] - oy))
        m = -ka * math.tanh((area - a_star) / scale) * 0.5
        if occ > 0.0:
            m *= (sight_weight(ox, oy, rj[0], rj[1], obstacles, robot_radius_m, occ)
                  * sight_weight(ox, oy, rk[0], rk[1], obstacles, robot_radius_m, occ))
        fx += m * (rj[1] - rk[1])          # grad_own A = (y_j - y_k, x_k - x_j) / 2
        fy += m * (rk[0] - rj[0])
    return fx, fy


def _safety_forces(ox: float, oy: float, others: Mapping[int, Point], near: Mapping[int, Point] | None,
                   gains: Gains, f: tuple[float, float]) -> tuple[float, float]:
    """The safety repulsion from every robot it knows and every other one its sensor sees."""
    fx, fy = f
    ks, reach = gains.safety_k, gains.safety_distance_m
    pts = list(others.values())
    if near:
        pts += [r for j, r in near.items() if j not in others]
    for r in pts:
        dx, dy = ox - r[0], oy - r[1]
        dist = math.hypot(dx, dy)
        if 1e-9 < dist < reach:
            u = (reach - dist) / reach
            m = ks * u * u / dist
            fx += m * dx
            fy += m * dy
    return fx, fy


def _obstacle_forces(ox: float, oy: float, target: Point, obstacles: Sequence[Obstacle], gains: Gains,
                     robot_radius_m: float, swirl_about: Sequence[tuple[float, float]],
                     f: tuple[float, float]) -> tuple[float, float]:
    """Each obstacle's repulsion, and its swirl: around the obstacle on the side this robot
    is on, seen from the obstacle toward the target (on the line itself: the left); behind
    it, the same turn brings it back toward the line (of a cluster of obstacles too close
    to pass between: about its centre, so that every disc of it turns the robot the same
    way round)."""
    fx, fy = f
    ko, reach, swirl = gains.obstacle_k, gains.obstacle_influence_m, gains.obstacle_swirl
    for k, o in enumerate(obstacles):
        c = o.center_m
        dx, dy = ox - c[0], oy - c[1]
        dist = math.hypot(dx, dy)
        gap = dist - o.radius_m - robot_radius_m
        if gap < reach and dist > 1e-9:
            u = (reach - gap) / reach
            m = ko * u * u / dist
            fx += m * dx
            fy += m * dy
            if swirl > 0.0:
                sx, sy = swirl_about[k] if swirl_about else c
                tx, ty = target[0] - sx, target[1] - sy
                side = swirl * m if tx * (oy - sy) - ty * (ox - sx) >= 0.0 else -swirl * m
                fx += side * dy
                fy -= side * dx
    return fx, fy
