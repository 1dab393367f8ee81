"""Potential functions and forces (paper eqs. 6-9, plus target and obstacles). Pure numpy.

All forces are minus the gradient of a potential, so the Lyapunov candidate of eq. (12)
is well defined:

- pair (eq. 6, shifted so the minimum is 0 for every K):
  ``V = K (q asinh q - sqrt(q^2 + 1) + 1)``, ``q = |r_ij| - d_ij``; force (eq. 7)
  ``f_ij = K asinh(q) (r_j - r_i) / |r_ij|``.
- target, applied at the formation centroid c and equally to every robot (pseudo-Huber):
  ``V_t = K_t (sqrt(|c - T|^2 + s^2) - s)``, force ``-K_t (c - T) / sqrt(|c - T|^2 + s^2)``:
  bounded by K_t everywhere, linear (a spring of stiffness K_t / s) near the target.
- obstacle, with rho the surface-to-surface gap (robot radius counted) and rho0 the
  influence distance: ``V_o = K_o rho0 / 3 ((rho0 - rho) / rho0)^3`` for rho < rho0, else 0;
  the force ``K_o ((rho0 - rho) / rho0)^2`` points away from the centre, is zero with zero
  slope at rho0 (no jump when a robot enters the region) and is K_o at contact.
- safety repulsion between any two robots closer than a safety distance d_s (centre to
  centre), the same cubic shape with gain K_s.
- area (``formation.reflection = "forbid"``), on each triangle (i, j, k) of the
  desired-distance graph with signed area A and desired A* at the slots (Anderson, Sun,
  Sugie, Azuma, Sakurama 2017, distance and area constraints):
  ``V_a = K_a S log cosh((A - A*) / S)`` with S the area scale (the formation's side
  squared); the force on i, ``-K_a tanh((A - A*) / S) grad_i A``, is bounded in the area
  error, linear in it for small errors and zero at A = A*.
  Distances alone admit the mirror image of the slots (A = -A*); this term does not.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from zswarm.protocol.config import Gains, Obstacle

Vec = npt.NDArray[np.float64]                  # a 2-vector
Point = Vec | Sequence[float]                    # a position: an array or (x, y)
FloatOrArray = float | Vec


def pair_potential(q: FloatOrArray, k: float = 1.0) -> FloatOrArray:
    q = np.asarray(q, dtype=np.float64)
    return k * (q * np.arcsinh(q) - np.sqrt(q * q + 1.0) + 1.0)


def pair_potential_printed(q: FloatOrArray, k: float = 1.0) -> FloatOrArray:
    """Eq. (6) exactly as printed: its minimum is 1 - K, not 0."""
    q = np.asarray(q, dtype=np.float64)
    return k * (q * np.log(q + np.sqrt(q * q + 1.0)) - np.sqrt(q * q + 1.0)) + 1.0


def pair_force(r_i: Point, r_j: Point, d_ij: float, k: float = 1.0) -> Vec:
    """Force on robot i from robot j (eq. 7): attractive beyond d_ij, repulsive inside."""
    diff = np.asarray(r_j, dtype=np.float64) - np.asarray(r_i, dtype=np.float64)
    dist = math.hypot(diff[0], diff[1])
    if dist < 1e-9:
        return np.zeros(2)
    return k * math.asinh(dist - d_ij) * diff / dist


def log_cosh(x: float) -> float:
    """log(cosh x) without overflow."""
    ax = abs(x)
    return ax + math.log1p(math.exp(-2.0 * ax)) - math.log(2.0)


def area_potential(area: float, area_star: float, scale: float, k: float) -> float:
    """V_a of one triangle (module text); 0 at the desired signed area."""
    return k * scale * log_cosh((area - area_star) / scale)


def target_potential(c: Point, target: Point, k: float, soft_m: float) -> float:
    diff = np.asarray(c, dtype=np.float64) - np.asarray(target, dtype=np.float64)
    return k * (math.sqrt(diff @ diff + soft_m * soft_m) - soft_m)


def target_force(c: Point, target: Point, k: float, soft_m: float) -> Vec:
    diff = np.asarray(c, dtype=np.float64) - np.asarray(target, dtype=np.float64)
    return -k * diff / math.sqrt(diff @ diff + soft_m * soft_m)


def cubic_repulsion(gap: float, reach: float, k: float) -> tuple[float, float]:
    """(potential, force magnitude) of the cubic repulsion for one gap."""
    if gap >= reach:
        return 0.0, 0.0
    u = (reach - gap) / reach
    return k * reach / 3.0 * u ** 3, k * u * u


def obstacle_potential(r: Point, center: Point, radius_m: float, robot_radius_m: float, k: float,
                       influence_m: float) -> float:
    diff = np.asarray(r, dtype=np.float64) - np.asarray(center, dtype=np.float64)
    gap = math.hypot(diff[0], diff[1]) - radius_m - robot_radius_m
    return cubic_repulsion(gap, influence_m, k)[0]


def obstacle_force(r: Point, center: Point, radius_m: float, robot_radius_m: float, k: float,
                   influence_m: float) -> Vec:
    diff = np.asarray(r, dtype=np.float64) - np.asarray(center, dtype=np.float64)
    dist = math.hypot(diff[0], diff[1])
    _, mag = cubic_repulsion(dist - radius_m - robot_radius_m, influence_m, k)
    if mag == 0.0 or dist < 1e-9:
        return np.zeros(2)
    return mag * diff / dist


def safety_potential(r_i: Point, r_j: Point, k: float, distance_m: float) -> float:
    dist = math.dist(r_i, r_j)
    return cubic_repulsion(dist, distance_m, k)[0]


def safety_force(r_i: Point, r_j: Point, k: float, distance_m: float) -> Vec:
    diff = np.asarray(r_i, dtype=np.float64) - np.asarray(r_j, dtype=np.float64)
    dist = math.hypot(diff[0], diff[1])
    _, mag = cubic_repulsion(dist, distance_m, k)
    if mag == 0.0 or dist < 1e-9:
        return np.zeros(2)
    return mag * diff / dist


def obstacle_gap(r: Point, obstacles: Sequence[Obstacle], robot_radius_m: float) -> float:
    """Smallest surface-to-surface gap from a robot at r to any obstacle (inf if none)."""
    best = math.inf
    for o in obstacles:
        best = min(best, math.dist(r, o.center_m) - o.radius_m - robot_radius_m)
    return best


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


def swirl_centres(obstacles: Sequence[Obstacle], passage_m: float) -> tuple[tuple[float, float], ...]:
    """The point each obstacle's swirl turns about (``total_force``): its own centre, or
    for obstacles whose surfaces are closer than ``passage_m`` (a robot cannot pass
    between them), the mean centre of their cluster. Without it a robot in the pocket
    between two such discs is turned toward the other by each, and holds still there."""
    n = len(obstacles)
    parent = list(range(n))

    def root(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a
    for a in range(n):
        for b in range(a + 1, n):
            oa, ob = obstacles[a], obstacles[b]
            if math.dist(oa.center_m, ob.center_m) - oa.radius_m - ob.radius_m < passage_m:
                parent[root(b)] = root(a)
    members: dict[int, list[int]] = {}
    for a in range(n):
        members.setdefault(root(a), []).append(a)
    out: list[tuple[float, float]] = [(0.0, 0.0)] * n
    for group in members.values():
        cx = sum(obstacles[a].center_m[0] for a in group) / len(group)
        cy = sum(obstacles[a].center_m[1] for a in group) / len(group)
        for a in group:
            out[a] = (cx, cy)
    return tuple(out)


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


def potential_energy(positions: Mapping[int, Point], edges: Sequence[tuple[int, int, float]], *,
                     target: Point, obstacles: Sequence[Obstacle], gains: Gains, robot_radius_m: float,
                     triangles: Sequence[tuple[int, int, int, float, float]] = ()) -> float:
    """Sum of all potentials of a configuration, each pair counted once: the potential part
    of eq. (12). The target term is N V_t(c), whose gradient for each robot is the full
    target force applied to it."""
    ids = sorted(positions)
    pos = {i: np.asarray(positions[i], dtype=np.float64) for i in ids}
    total = 0.0
    for i, j, d in edges:
        if i in pos and j in pos:
            q = float(np.linalg.norm(pos[i] - pos[j])) - d
            total += float(pair_potential(q, gains.pair_k))
    for i, j, k, a_star, scale in triangles:     # (i, j, k, A*, S): each triangle once
        if i in pos and j in pos and k in pos and gains.area_k > 0:
            area = 0.5 * float((pos[j][0] - pos[i][0]) * (pos[k][1] - pos[i][1])
                               - (pos[k][0] - pos[i][0]) * (pos[j][1] - pos[i][1]))
            total += area_potential(area, a_star, scale, gains.area_k)
    if gains.safety_k > 0:
        for a, i in enumerate(ids):
            for j in ids[a + 1:]:
                total += safety_potential(pos[i], pos[j], gains.safety_k, gains.safety_distance_m)
    if gains.target_k > 0 and ids:
        centroid = np.mean([pos[i] for i in ids], axis=0)
        total += len(ids) * target_potential(centroid, target, gains.target_k,
                                             gains.target_soft_m)
    for i in ids:
        for o in obstacles:
            total += obstacle_potential(pos[i], o.center_m, o.radius_m, robot_radius_m,
                                        gains.obstacle_k, gains.obstacle_influence_m)
    return total
