"""Potential functions (paper eqs. 6-9, plus target and obstacles) and the geometry the
force pass shares (``obstacle_gap``, ``swirl_centres``). Pure maths. The forces have one
implementation, ``zswarm.agents.force_rate`` (F and F' in one pass); each is minus the
gradient of its potential here, so the Lyapunov candidate of eq. (12) is well defined
(tests/reference_field.py writes them term by term for the tests):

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
from collections.abc import Mapping, Sequence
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


def safety_potential(r_i: Point, r_j: Point, k: float, distance_m: float) -> float:
    dist = math.dist(r_i, r_j)
    return cubic_repulsion(dist, distance_m, k)[0]


def obstacle_gap(r: Point, obstacles: Sequence[Obstacle], robot_radius_m: float) -> float:
    """Smallest surface-to-surface gap from a robot at r to any obstacle (inf if none)."""
    best = math.inf
    for o in obstacles:
        best = min(best, math.dist(r, o.center_m) - o.radius_m - robot_radius_m)
    return best


def swirl_centres(obstacles: Sequence[Obstacle], passage_m: float) -> tuple[tuple[float, float], ...]:
    """The point each obstacle's swirl turns about (the force pass): its own centre, or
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
