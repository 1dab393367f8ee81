"""The desired-distance graph's two constructions, pure maths on slot positions (indices
into the slots in id order): rigid (``rigid_pairs``, what ``zswarm.protocol.formation``
builds for every formation larger than a few robots) and r-robust (``robust_pairs``, added
under ``safety.trust = "resilient"``).

It also picks the triangles whose signed areas hold the shape against its mirror image
(``area_triangles``).

r-robust (LeBlanc, Zhang, Koutsoukos & Sundaram 2013): of any two disjoint nonempty sets
of robots, at least one holds a robot with r or more neighbours outside its own set. It is
what W-MSR trimming of F values needs to reach agreement with up to F liars: r = 2F + 1
(their Theorem 2, F-total). Two facts of that paper give the construction: the complete
graph on 2r - 1 robots is r-robust, and adding to an r-robust graph a robot bound to r of
its robots keeps it r-robust (as does adding edges). ``is_robust`` checks the definition
itself, by enumeration, for the sizes a test can afford.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


def robust_robots_min(r: int) -> int:
    """The fewest robots an r-robust graph can have: 2r - 1 (a complete graph of n robots
    is ceil(n / 2)-robust and no more)."""
    return 2 * r - 1


def robust_pairs(pts: Sequence[Sequence[float]], r: int) -> set[tuple[int, int]]:
    """Pairs (a, b), a < b, of an r-robust graph on ``pts``: the 2r - 1 slots nearest the
    slots' centroid bound to each other, then each further slot, nearest the centroid first,
    bound to the r slots already placed nearest it (ties by index)."""
    n = len(pts)
    if r <= 0:
        return set()
    if n < robust_robots_min(r):
        raise ValueError(f"an {r}-robust graph needs at least {robust_robots_min(r)} robots, not {n}")
    cx = sum(p[0] for p in pts) / n
    cy = sum(p[1] for p in pts) / n
    order = sorted(range(n), key=lambda a: (math.dist(pts[a], (cx, cy)), a))
    core = order[:robust_robots_min(r)]
    pairs = {(min(a, b), max(a, b)) for i, a in enumerate(core) for b in core[i + 1:]}
    placed = list(core)
    for a in order[len(core):]:
        nearest = sorted(placed, key=lambda b: (math.dist(pts[a], pts[b]), b))[:r]
        pairs |= {(min(a, b), max(a, b)) for b in nearest}
        placed.append(a)
    return pairs


def is_robust(n: int, pairs: Sequence[tuple[int, int]], r: int) -> bool:
    """Whether the graph of ``n`` nodes and ``pairs`` is r-robust, by the definition (every
    two disjoint nonempty sets; 3^n of them: for tests, n up to about 12)."""
    adj = [0] * n
    for a, b in pairs:
        adj[a] |= 1 << b
        adj[b] |= 1 << a
    full = (1 << n) - 1
    # reaches[s]: some node of s has r or more neighbours outside s
    reaches = [False] * (1 << n)
    for s in range(1, 1 << n):
        reaches[s] = any(s >> v & 1 and (adj[v] & ~s & full).bit_count() >= r for v in range(n))
    for s1 in range(1, 1 << n):
        if reaches[s1]:
            continue
        rest = full & ~s1
        s2 = rest
        while s2:
            if not reaches[s2]:
                return False
            s2 = (s2 - 1) & rest
    return True


def rigidity_rank(p: np.ndarray, pairs: Sequence[tuple[int, int]]) -> int:
    """Rank of the rigidity matrix of the framework (p, pairs)."""
    n = len(p)
    rows = np.zeros((len(pairs), 2 * n))
    for r, (a, b) in enumerate(pairs):
        d = p[a] - p[b]
        rows[r, 2 * a:2 * a + 2] = d
        rows[r, 2 * b:2 * b + 2] = -d
    return int(np.linalg.matrix_rank(rows, tol=1e-9)) if len(pairs) else 0


def generic(p: np.ndarray) -> np.ndarray:
    """The slots moved by a fixed small pattern, for the generic rank test."""
    scale = max(1e-9, float(np.ptp(p, axis=0).max()))
    k = np.arange(len(p), dtype=float)
    return p + 1e-3 * scale * np.stack([np.sin(1.7 * k + 0.3), np.cos(2.3 * k + 1.1)], axis=1)


def rigid_pairs(p: np.ndarray, k: int) -> set[tuple[int, int]]:
    n = len(p)
    dist = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
    pairs = set()
    for a in range(n):
        order = [b for b in np.lexsort((np.arange(n), dist[a])) if b != a]
        for b in order[:max(3, k)]:
            pairs.add((min(a, b), max(a, b)))
    q = generic(p)
    need = 2 * n - 3
    rank = rigidity_rank(q, sorted(pairs))
    if rank < need:
        candidates = sorted((dist[a, b], a, b) for a in range(n) for b in range(a + 1, n)
                             if (a, b) not in pairs)
        for _, a, b in candidates:
            trial = sorted(pairs | {(a, b)})
            r = rigidity_rank(q, trial)
            if r > rank:
                pairs.add((a, b))
                rank = r
                if rank >= need:
                    break
    return pairs


def signed_area(a: Sequence[float], b: Sequence[float], c: Sequence[float]) -> float:
    """Signed area of the triangle (a, b, c): positive when counter-clockwise."""
    return 0.5 * float((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]))


TRIANGLES_PER_ROBOT = 3


def area_triangles(slot: Mapping[int, Sequence[float]], linked: set[tuple[int, int]],
                   scale: float) -> tuple[Any, ...]:
    """The triangles whose signed areas tell the shape from its mirror image (Anderson et
    al. 2017), as (a, b, c, A*, S): A* the signed area of (a, b, c) at the slots, S the area
    scale (the side squared). Triangles of the graph ``linked`` (pairs i < j), smallest
    perimeter first, each taken while every robot in it has fewer than TRIANGLES_PER_ROBOT,
    then the smallest one of each robot left without (one whose others have room, if any):
    every robot is held against folding over by one or two small triangles, not stiffened
    by all of them. Collinear ones (A* = 0: three slots on a line) are kept: their mirror
    image is themselves, but they hold a line straight (a bent line has an area); nearly
    collinear ones (0 < |A*| < 5 % of S), whose mirror image is nearly themselves (a term
    that tells almost nothing apart), are left out."""
    ids = sorted({i for e in linked for i in e})
    near: dict[int, set[int]] = {i: set() for i in ids}
    for a, b in linked:              # one pass over the pairs (not one per robot)
        near[a].add(b)
        near[b].add(a)
    nb = {i: sorted(near[i]) for i in ids}
    found = []
    for a in ids:
        for x, b in enumerate(nb[a]):
            for c in nb[a][x + 1:]:
                if a < b and (b, c) in linked:
                    area = signed_area(slot[a], slot[b], slot[c])
                    if abs(area) >= 0.05 * scale or abs(area) < 1e-9 * scale:
                        perimeter = (math.dist(slot[a], slot[b]) + math.dist(slot[b], slot[c])
                                     + math.dist(slot[a], slot[c]))
                        found.append((perimeter, a, b, c, area))
    count = dict.fromkeys(ids, 0)
    out = []
    found.sort()
    for _, a, b, c, area in found:
        if max(count[a], count[b], count[c]) < TRIANGLES_PER_ROBOT:
            out.append((a, b, c, area, scale))
            for r in (a, b, c):
                count[r] += 1
    for r in ids:          # a robot the greedy pass left out gets its smallest triangle
        if count[r]:
            continue
        mine = [t for t in found if r in t[1:4]]
        if not mine:
            continue
        def full(t: tuple[Any, ...]) -> bool:
            return max(count[x] for x in t[1:4]) >= TRIANGLES_PER_ROBOT
        _, a, b, c, area = min(mine, key=lambda t: (full(t), t))
        out.append((a, b, c, area, scale))
        for x in (a, b, c):
            count[x] += 1
    return tuple(out)
