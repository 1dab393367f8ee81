"""The desired formation: slot positions and the desired-distance graph.

Shared by the world (formation error) and the agents (pair forces), so it is part of
the contract. Slots are in a formation frame; only their relative geometry matters.

Shapes (``formation.shape``, spacing ``formation.side_m``): ``polygon`` (regular, side
``side_m``), ``line``, ``wedge`` (a V opening backwards from the first robot), ``grid``
(``formation.columns`` wide), ``offsets`` (``robots.N.offset_m``), ``lphi``.

The desired-distance graph: every pair for up to ``COMPLETE_UP_TO`` robots (or when
``formation.neighbours = 0`` is not set otherwise); for larger formations each robot is
bound to its ``formation.neighbours`` nearest slots (default 6), and edges are added,
shortest first, until the graph is rigid (rank of the rigidity matrix 2N - 3). The rank is
taken at the slots slightly perturbed by a fixed pattern (generic rigidity): collinear
shapes such as a line are never infinitesimally rigid at their exact positions, so there
the 2-step edges (i, i+2) that the nearest-neighbour rule already adds do the work — the
triangle equality |r_i - r_i+2| = |r_i - r_i+1| + |r_i+1 - r_i+2| forces each triple
straight. Mirror images pass any distance test; every robot gets at least 3 neighbours
(so no single robot can fold across the line through two others), and the world reports,
beside the edge error, a whole-shape error (the largest slot error after the best
rotation and translation, reflection excluded) that shows a flipped shape.
"""
from __future__ import annotations

import math
from collections.abc import Collection, Iterable, Mapping, Sequence
from functools import lru_cache
from typing import Any

import numpy as np

from zswarm.protocol import graphs, laws

COMPLETE_UP_TO = 4


def leader_follower_law(form: dict[str, Any]) -> bool:
    """A leader-follower law (``formation.law``): followers track l-phi slots (what the
    law's own module declares, zswarm.protocol.laws)."""
    return laws.leader_follower(form["law"])


def leader_follower_shape(form: dict[str, Any]) -> bool:
    """Slots given as l-phi from a leader: the shape "lphi" or a leader-follower law."""
    return form["shape"] == "lphi" or leader_follower_law(form)


def law_neighbours(sc: Mapping[str, Any], robot_id: int) -> list[int]:
    """Whose poses a robot's law reads: its formation neighbours, or every other robot
    under a leader-follower law (whose leader may change)."""
    if leader_follower_law(sc["formation"]):
        return [r["id"] for r in sc["robots"] if r["id"] != robot_id]
    return sorted(neighbours(sc, robot_id))


def filter_on(sc: Mapping[str, Any]) -> bool:
    """The safety filter runs on every command (``safety.filter = "barrier"``, the default;
    the record's ``Safety.on``)."""
    return bool((sc.get("safety") or {}).get("filter", "barrier") == "barrier")


def hears_everyone(sc: Mapping[str, Any]) -> bool:
    """The safety filter on without a range sensor: it can keep a robot away from another
    only if it knows where that one is, so every robot takes every robot's pose."""
    return filter_on(sc) and (sc.get("robot") or {}).get("sensing_radius_m", 1.0) == 0


def watched_by(sc: Mapping[str, Any], robot_id: int) -> list[int]:
    """Whose poses a robot subscribes to: its law's (``law_neighbours``), and every other
    robot's when its filter has no range sensor to find them (``hears_everyone``)."""
    if hears_everyone(sc):
        return [r["id"] for r in sc["robots"] if r["id"] != robot_id]
    return law_neighbours(sc, robot_id)


def slots(sc: Mapping[str, Any]) -> dict[int, tuple[float, float]]:
    """Slot of each robot id in the formation frame."""
    form = sc["formation"]
    robots = sc["robots"]
    if form["shape"] == "offsets" and not assigns_optimally(form):
        return {r["id"]: tuple(r["offset_m"]) for r in robots}
    if leader_follower_shape(form):
        return lphi_slots(sc)
    pts = slot_points(sc)
    order = assignment(sc)
    return {r["id"]: pts[order[r["id"]]] for r in robots}


def slot_points(sc: Mapping[str, Any]) -> list[Any]:
    """The slots to assign: a named shape's points, or the ``offsets`` given (in the
    order of the robots' ids)."""
    form = sc["formation"]
    if form["shape"] == "offsets":
        return [tuple(r["offset_m"]) for r in sorted(sc["robots"], key=lambda r: r["id"])]
    return shape_points(form["shape"], len(sc["robots"]), form["side_m"], form.get("columns"))


def assigns_optimally(form: dict[str, Any]) -> bool:
    """Slots by assignment (``formation.assign = "optimal"``): a named shape's or the
    ``offsets`` given, under a potential law; leader-follower slots keep their ids, and
    so do offsets under ``assign = "ids"``."""
    return form.get("assign", "ids") == "optimal" and not leader_follower_shape(form)


def assignment(sc: Mapping[str, Any]) -> dict[int, int]:
    """{robot id: slot index} of the shape's slots (``shape_points`` order). With
    ``formation.assign = "optimal"``: the slots placed at the starts' centroid, their
    frame's +x facing the target, and each robot given the slot of the assignment that
    minimises the sum of squared start-to-slot distances (CAPT, Turpin, Michael & Kumar
    2014: with it, straight paths from the starts to the slots do not cross), by
    scipy's linear_sum_assignment on costs rounded to 1e-9 m^2, so every process finds
    the same one from the scenario alone. Otherwise the k-th robot takes slot k."""
    form = sc["formation"]
    robots = sorted(sc["robots"], key=lambda r: r["id"])    # the file's order never matters
    if not assigns_optimally(form) or len(robots) < 2:
        return {r["id"]: k for k, r in enumerate(sc["robots"])}
    starts = tuple((float(r["start_m"][0]), float(r["start_m"][1])) for r in robots)
    target = sc.get("target", {}).get("position_m")
    pts = tuple((float(p[0]), float(p[1])) for p in slot_points(sc))
    order = _assign(pts, starts, None if target is None else (float(target[0]), float(target[1])))
    return {r["id"]: order[k] for k, r in enumerate(robots)}


def slots_digest(sc: Mapping[str, Any]) -> str:
    """8 hex digits of the slot map every process computed (robot id -> slot, to 1e-9 m):
    equal scenarios on two hosts whose libraries assign differently give other digests,
    and the world refuses the robot whose map is not its own."""
    import hashlib
    text = ";".join(f"{rid}:{x:.9f},{y:.9f}" for rid, (x, y) in sorted(slots(sc).items()))
    return hashlib.sha256(text.encode()).hexdigest()[:8]


def frame_heading(sc: Mapping[str, Any]) -> float | None:
    """The heading of the slots' frame (+x) in the world under ``assign = "optimal"``:
    from the starts' centroid toward the target (None: no fixed frame, ``assign = "ids"``,
    pinned or leader-follower slots)."""
    form = sc["formation"]
    if not assigns_optimally(form) or len(sc["robots"]) < 2:
        return None
    starts = tuple((float(r["start_m"][0]), float(r["start_m"][1]))
                   for r in sorted(sc["robots"], key=lambda r: r["id"]))
    return _heading(starts, tuple(float(v) for v in sc["target"]["position_m"]))


def _heading(starts: tuple[Any, ...], target: tuple[Any, ...] | None) -> float:
    cx = sum(p[0] for p in starts) / len(starts)
    cy = sum(p[1] for p in starts) / len(starts)
    if target is None or math.hypot(target[0] - cx, target[1] - cy) < 1e-9:
        return 0.0
    return math.atan2(target[1] - cy, target[0] - cx)


@lru_cache(maxsize=64)
def _assign(points: tuple[tuple[float, float], ...], starts: tuple[tuple[float, float], ...],
            target: tuple[float, float] | None) -> tuple[int, ...]:
    from scipy.optimize import linear_sum_assignment
    n = len(points)
    pts = np.array(points, dtype=float)
    p = np.array(starts, dtype=float)
    centre = p.mean(axis=0)
    heading = _heading(starts, target)
    c, s = math.cos(heading), math.sin(heading)
    q = pts - pts.mean(axis=0)
    placed = centre + q @ np.array([[c, s], [-s, c]])
    cost = np.round(((p[:, None, :] - placed[None, :, :]) ** 2).sum(axis=2), 9)
    rows, cols = linear_sum_assignment(cost)
    out = [0] * n
    for r, k in zip(rows.tolist(), cols.tolist(), strict=False):
        out[r] = k
    return tuple(out)


def shape_points(shape: str, n: int, spacing: float, columns: int | None = None) -> list[Any]:
    """Slot coordinates of a named shape for n robots, spacing apart."""
    s = spacing
    if n == 1:
        return [(0.0, 0.0)]
    if shape == "line":
        return [(0.0, -k * s) for k in range(n)]          # abreast, perpendicular to +x
    if shape == "wedge":
        out = [(0.0, 0.0)]
        for k in range(1, n):
            j = (k + 1) // 2
            side = 1 if k % 2 else -1
            out.append((-j * s * math.cos(math.pi / 6), side * j * s * math.sin(math.pi / 6)))
        return out
    if shape == "grid":
        cols = columns or int(math.ceil(math.sqrt(n)))
        return [(-(k // cols) * s, -(k % cols) * s) for k in range(n)]
    if n == 2:
        return [(0.0, 0.0), (s, 0.0)]
    radius = s / (2.0 * math.sin(math.pi / n))
    return [(radius * math.cos(math.pi / 2 + 2 * math.pi * k / n),
             radius * math.sin(math.pi / 2 + 2 * math.pi * k / n)) for k in range(n)]


def lphi_slots(sc: Mapping[str, Any]) -> dict[int, tuple[float, float]]:
    """Axle-centre slots in the leader's frame (leader at the origin heading along +x), with
    every robot heading along +x as in steady straight motion: a follower's reference
    point, d ahead of its axle, sits at distance l and bearing phi (counter-clockwise)
    from its own leader's axle centre."""
    form = sc["formation"]
    d = sc["gains"]["lphi_d_m"]
    followers = {f["id"]: f for f in form["followers"]}
    out = {form["leader"]: (0.0, 0.0)}

    def place(rid: int) -> tuple[float, float]:
        if rid in out:
            return out[rid]
        f = followers[rid]
        lx, ly = place(f["leader"])
        out[rid] = (lx + f["l_m"] * math.cos(f["phi_rad"]) - d, ly + f["l_m"] * math.sin(f["phi_rad"]))
        return out[rid]

    for rid in followers:
        place(rid)
    return out


def edges(sc: Mapping[str, Any]) -> list[tuple[int, int, float]]:
    """Desired-distance edges (i, j, d_ij) with i < j (see the module text)."""
    if "_edges" in sc["formation"]:            # a reformed formation keeps its graph
        return list(sc["formation"]["_edges"])
    s = slots(sc)
    ids = tuple(sorted(s))
    k = sc["formation"].get("neighbours", 6)
    return list(_edges(ids, tuple(s[i] for i in ids), k, robust_r(sc)))


def trims(sc: Mapping[str, Any]) -> int:
    """How many extreme neighbour contributions a robot's law trims on each side
    (``safety.trust = "resilient"``: ``safety.trust_f``; otherwise none)."""
    safety = sc.get("safety") or {}
    return int(safety.get("trust_f", 1)) if safety.get("trust") == "resilient" else 0


def robust_r(sc: Mapping[str, Any]) -> int:
    """The r for which the desired-distance graph is built r-robust: 2F + 1 when the law
    trims F (``trims``), 0 (no such bound) otherwise."""
    f = trims(sc)
    return 2 * f + 1 if f > 0 else 0


@lru_cache(maxsize=64)
def _edges(ids: tuple[Any, ...], pts: tuple[Any, ...], k: int, robust: int) -> tuple[Any, ...]:
    n = len(ids)
    if n <= COMPLETE_UP_TO or k == 0 or k >= n - 1:
        pairs: Iterable[tuple[int, int]] = [(a, b) for a in range(n) for b in range(a + 1, n)]
    else:
        pairs = graphs.rigid_pairs(np.array(pts, dtype=float), k)
    if robust:
        pairs = set(pairs) | graphs.robust_pairs(pts, robust)
    return tuple((ids[a], ids[b], math.dist(pts[a], pts[b])) for a, b in sorted(pairs))


def area_triangles(sc: Mapping[str, Any]) -> tuple[Any, ...]:
    """The triangles whose signed areas tell the shape from its mirror image
    (``zswarm.protocol.graphs.area_triangles``, on this formation's slots and graph), as
    (a, b, c, A*, S). Empty with ``formation.reflection = "allow"`` and for leader-follower
    shapes. Every process computes the same set from the same formation."""
    form = sc["formation"]
    if form.get("reflection", "forbid") == "allow" or leader_follower_shape(form):
        return ()
    slot = slots(sc)
    linked = {(i, j) for i, j, _ in edges(sc) if i in slot and j in slot}
    return graphs.area_triangles(slot, linked, form.get("side_m", 1.0) ** 2)


def triangles(sc: Mapping[str, Any], robot_id: int) -> tuple[Any, ...]:
    """Robot ``robot_id``'s area terms, ((j, k, A*, S), ...) with A* the signed area of
    (robot, j, k): its triangles of ``area_triangles``, turned so that it comes first."""
    out = []
    for a, b, c, area, scale in area_triangles(sc):
        if robot_id == a:
            out.append((b, c, area, scale))
        elif robot_id == b:
            out.append((c, a, area, scale))          # a cyclic turn keeps the signed area
        elif robot_id == c:
            out.append((a, b, area, scale))
    return tuple(out)


def shape_error(positions: Mapping[int, Sequence[float]], target_slots: Mapping[int, Sequence[float]], *,
                mirrored: bool = False) -> float:
    """Largest slot error (m) after the best rotation and translation of the slots onto the
    positions (2-D Kabsch, reflection excluded): a flipped or distorted shape shows here.
    ``mirrored``: of the slots' mirror image instead (it fits better when the formation
    came out as the mirror image of its slots)."""
    ids = [i for i in positions if i in target_slots]
    if len(ids) < 2:
        return 0.0
    p = np.array([positions[i] for i in ids], dtype=float)
    q = np.array([target_slots[i] for i in ids], dtype=float)
    if mirrored:
        q[:, 1] = -q[:, 1]
    pc, qc = p - p.mean(axis=0), q - q.mean(axis=0)
    angle = math.atan2(float(np.sum(qc[:, 0] * pc[:, 1] - qc[:, 1] * pc[:, 0])),
                       float(np.sum(qc[:, 0] * pc[:, 0] + qc[:, 1] * pc[:, 1])))
    c, s = math.cos(angle), math.sin(angle)
    rot = qc @ np.array([[c, s], [-s, c]])
    return float(np.max(np.linalg.norm(pc - rot, axis=1)))


def neighbours(sc: Mapping[str, Any], robot_id: int) -> dict[int, float]:
    """The robots robot_id is bound to, with the desired distance to each."""
    out = {}
    for i, j, d in edges(sc):
        if i == robot_id:
            out[j] = d
        elif j == robot_id:
            out[i] = d
    return out


def reformed(sc: Mapping[str, Any], live: Collection[int]) -> dict[str, Any]:
    """The scenario as the robots still alive fly it, a rule every process computes the
    same way from the same live set:

    - the lost robots leave ``robots`` and their edges are dropped; the others keep their
      slots and the edges among themselves (for the paper's triangle: the two left keep
      their side of 3 m); with at least 3 neighbours per robot the rest stays rigid;
    - leader-follower: if the formation leader is lost, the lowest live id leads; every
      follower whose chain to the leader passes through a lost robot (or whose leader
      changed) re-targets its slot to the new leader directly: its reference point's slot
      in the old formation frame, seen from the new leader's slot, gives the new (l, phi).
    """
    live = set(live)
    ids = [r["id"] for r in sc["robots"]]
    if live >= set(ids):
        return dict(sc)
    out = dict(sc)
    out["robots"] = [r for r in sc["robots"] if r["id"] in live]
    form = sc["formation"]
    if not leader_follower_shape(form) or not out["robots"]:
        # the rest keep their slots and their edges among themselves (the hole stays)
        old = slots(sc)
        kept = [e for e in edges(sc) if e[0] in live and e[1] in live]
        out["robots"] = [dict(r, offset_m=list(old[r["id"]])) for r in out["robots"]]
        out["formation"] = dict(form, shape="offsets", assign="ids", _edges=kept)   # kept, not re-assigned
        return out
    d = sc["gains"]["lphi_d_m"]
    old = lphi_slots(sc)
    leader = form["leader"] if form["leader"] in live else min(live)
    by_id = {f["id"]: f for f in form["followers"]}

    def chain_ok(rid: int) -> bool:
        cur = rid
        while cur != form["leader"]:
            cur = by_id[cur]["leader"]
            if cur not in live:
                return False
        return True
    followers = []
    for f in form["followers"]:
        if f["id"] not in live or f["id"] == leader:
            continue
        if leader == form["leader"] and chain_ok(f["id"]):
            followers.append(f)
            continue
        ref = (old[f["id"]][0] + d, old[f["id"]][1])
        lx, ly = old[leader]
        followers.append({"id": f["id"], "leader": leader, "l_m": math.dist(ref, (lx, ly)),
                          "phi_rad": math.atan2(ref[1] - ly, ref[0] - lx)})
    out["formation"] = dict(form, leader=leader, followers=followers)
    return out
