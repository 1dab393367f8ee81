"""Collision episodes, arrival and run metrics. Pure: no I/O, no Zenoh.

A collision is counted once per contact episode: it starts when two robots come closer
than two radii (or a robot's surface touches an obstacle's) and ends when they part;
it is recorded, never raised. Distances: ``min_pair_distance_m`` is centre to centre;
``min_obstacle_clearance_m`` is surface to surface with the robot radius counted
(negative means overlap).
"""
from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from zswarm.protocol import geometry
from zswarm.protocol.config import Obstacle
from zswarm.world.physics import SCALAR_UP_TO

Contact = tuple[str, int, int | None, int | None]


@dataclass
class Monitor:
    ids: list[int]                      # robot ids, in state-row order
    obstacles: Sequence[Obstacle]
    edges: list[tuple[int, int, float]]  # [(i, j, d_ij)]
    robot_radius_m: float
    target: tuple[float, float]
    contacts: set[Contact] = field(default_factory=set)
    collisions: list[dict[str, Any]] = field(default_factory=list)
    min_clearance_m: float = math.inf
    min_clearance_by_robot: dict[int, float] = field(default_factory=dict)
    min_pair_m: float = math.inf
    sq_err_sum: float = 0.0
    sq_err_count: int = 0
    last_formation_error_m: float = 0.0
    last_orientation_error_rad: float | None = None

    def _geometry(self) -> tuple[Any, ...]:
        """Index arrays, cached: pairs of the upper triangle, obstacle centres and radii,
        edge endpoints (rebuilt when ``edges`` is replaced, e.g. after a robot loss)."""
        if getattr(self, "_geo_edges", None) is not self.edges:
            n = len(self.ids)
            index = {rid: k for k, rid in enumerate(self.ids)}
            self._iu: tuple[Any, ...] = np.triu_indices(n, 1)
            self._oc = np.array([o.center_m for o in self.obstacles], dtype=float).reshape(-1, 2)
            self._orad = np.array([o.radius_m for o in self.obstacles], dtype=float)
            known = [(i, j, d) for i, j, d in self.edges if i in index and j in index]
            self._e_ids = known
            self._ei = np.array([index[i] for i, _, _ in known], dtype=np.int64)
            self._ej = np.array([index[j] for _, j, _ in known], dtype=np.int64)
            self._ed = np.array([d for _, _, d in known], dtype=float)
            self._edges_k = [(index[i], index[j], float(d)) for i, j, d in known]
            self._obstacles = [(float(o.center_m[0]), float(o.center_m[1]), float(o.radius_m))
                               for o in self.obstacles]
            self._geo_edges = self.edges
        return self._iu

    def observe(self, tick: int, t_s: float, state: np.ndarray, live: Collection[int] | None = None
                ) -> list[dict[str, Any]]:
        """Update metrics with the state of one tick; return the collisions that began.
        Up to SCALAR_UP_TO robots on Python floats (``observe_floats``), else on arrays:
        the same result bit for bit (tests/test_checks.py). Compiled (zswarm.protocol.compiled),
        the floats took 8 us against the arrays' 43 at 3 robots (2 obstacles, 3n edges), 32
        against 52 at 10 and 40 against 54 at 12; from source 14, 60 and 77 us."""
        if len(self.ids) <= SCALAR_UP_TO:
            return self.observe_floats(tick, t_s, state, live)
        return self.observe_arrays(tick, t_s, state, live)

    def _began(self, tick: int, t_s: float, now: set[Contact]) -> list[dict[str, Any]]:
        began = []
        for contact in sorted(now - self.contacts, key=str):
            kind, i, j, o_idx = contact
            began.append({"kind": kind, "t_s": t_s, "tick": tick,
                          "robots": [i] if j is None else [i, j], "obstacle": o_idx})
        self.collisions.extend(began)
        self.contacts = now
        return began

    def _edge_errors(self, errs: list[float]) -> None:
        if errs:
            self.last_formation_error_m = max(errs)
            self.sq_err_sum += float(np.dot(errs, errs))      # numpy's summation, as ever
            self.sq_err_count += len(errs)

    def observe_floats(self, tick: int, t_s: float, state: np.ndarray,
                       live: Collection[int] | None = None) -> list[dict[str, Any]]:
        """``observe_arrays``' operations robot by robot on Python floats; a distance is
        ``abs(complex(dx, dy))``, the C library's hypot as numpy's (math.hypot rounds
        otherwise, in about 2 of 1,000 cases)."""
        self._geometry()
        rows: list[list[float]] = state.tolist()
        xs: list[float] = [row[0] for row in rows]
        ys: list[float] = [row[1] for row in rows]
        n, ids = len(self.ids), self.ids
        contact_m: float = 2 * self.robot_radius_m
        now: set[Contact] = set()
        least: float
        if n > 1:
            least = math.inf
            for a in range(n):
                ax, ay = xs[a], ys[a]
                for b in range(a + 1, n):
                    d: float = abs(complex(ax - xs[b], ay - ys[b]))
                    least = min(least, d)
                    if d < contact_m:
                        now.add(("robot-robot", ids[a], ids[b], None))
            self.min_pair_m = min(self.min_pair_m, least)
        if self._obstacles:
            r: float = self.robot_radius_m
            least = math.inf
            by_robot = self.min_clearance_by_robot
            for a in range(n):
                x, y = xs[a], ys[a]
                closest: float = math.inf
                for o_idx, (cx, cy, radius) in enumerate(self._obstacles):
                    g: float = abs(complex(x - cx, y - cy)) - radius - r
                    closest = min(closest, g)
                    if g < 0:
                        now.add(("robot-obstacle", ids[a], None, o_idx))
                least = min(least, closest)
                if closest < by_robot.get(ids[a], math.inf):
                    by_robot[ids[a]] = closest
            self.min_clearance_m = min(self.min_clearance_m, least)
        began = self._began(tick, t_s, now)
        if self._edges_k:
            keep_all = live is None or len(live) >= n
            errs: list[float] = []
            for (a, b, d_m), (i, j, _) in zip(self._edges_k, self._e_ids, strict=True):
                if keep_all or (live is not None and i in live and j in live):
                    errs.append(abs(abs(complex(xs[a] - xs[b], ys[a] - ys[b])) - d_m))
            self._edge_errors(errs)
        return began

    def observe_arrays(self, tick: int, t_s: float, state: np.ndarray,
                       live: Collection[int] | None = None) -> list[dict[str, Any]]:
        """``observe`` on numpy arrays, every pair at once."""
        iu = self._geometry()
        pos = state[:, :2]
        n = len(self.ids)
        now: set[Contact] = set()
        if n > 1:
            dx = pos[iu[0], 0] - pos[iu[1], 0]
            dy = pos[iu[0], 1] - pos[iu[1], 1]
            pair = np.hypot(dx, dy)
            self.min_pair_m = min(self.min_pair_m, float(pair.min()))
            for k in np.flatnonzero(pair < 2 * self.robot_radius_m):
                now.add(("robot-robot", self.ids[int(iu[0][k])], self.ids[int(iu[1][k])], None))
        if len(self._orad):
            gaps = (np.hypot(pos[:, None, 0] - self._oc[None, :, 0], pos[:, None, 1] - self._oc[None, :, 1])
                    - self._orad[None, :] - self.robot_radius_m)          # robots x obstacles
            self.min_clearance_m = min(self.min_clearance_m, float(gaps.min()))
            closest = gaps.min(axis=1)
            for a, rid in enumerate(self.ids):
                g = float(closest[a])
                if g < self.min_clearance_by_robot.get(rid, math.inf):
                    self.min_clearance_by_robot[rid] = g
            for row, o_idx in zip(*np.nonzero(gaps < 0), strict=False):
                now.add(("robot-obstacle", self.ids[int(row)], None, int(o_idx)))
        began = self._began(tick, t_s, now)
        if len(self._ed):
            errs = np.abs(np.hypot(pos[self._ei, 0] - pos[self._ej, 0],
                                   pos[self._ei, 1] - pos[self._ej, 1]) - self._ed)
            if live is not None and len(live) < n:
                keep = [k for k, (i, j, _) in enumerate(self._e_ids) if i in live and j in live]
                errs = errs[keep]
            self._edge_errors(errs.tolist())
        return began

    def observe_orientation(self, errors_rad: list[Any]) -> None:
        """Orientation errors |e_i| of the robots whose |F_i| is above the dead band."""
        if errors_rad:
            self.last_orientation_error_rad = max(abs(e) for e in errors_rad)

    @property
    def formation_error_rms_m(self) -> float:
        return math.sqrt(self.sq_err_sum / self.sq_err_count) if self.sq_err_count else 0.0


def edge_errors(state: np.ndarray, ids: list[Any], edges: list[Any]) -> list[float]:
    """Signed |r_ij| - d_ij of every desired edge, in edge order."""
    index = {rid: k for k, rid in enumerate(ids)}
    return [float(np.hypot(*(state[index[i], :2] - state[index[j], :2]))) - d for i, j, d in edges]


def centroid_distance(state: np.ndarray, target: Sequence[float]) -> float:
    """The distance from the robots' centroid to the target (up to SCALAR_UP_TO robots on
    Python floats: numpy's sum along rows, one by one, and its hypot, bit for bit)."""
    if len(state) <= SCALAR_UP_TO:
        sx = sy = 0.0
        for row in state.tolist():
            sx += row[0]
            sy += row[1]
        n = len(state)
        return abs(complex(sx / n - float(target[0]), sy / n - float(target[1])))
    c = state[:, :2].mean(axis=0)
    return float(np.hypot(*(c - np.asarray(target, dtype=float))))


def arrived_potential(state: np.ndarray, target: Sequence[float], tolerance_m: float, speed_tol_mps: float,
                      formation_error_m: float, formation_tol_m: float) -> bool:
    """Potential law: the formation centroid within tolerance of the target, every robot
    nearly at rest, and the formation settled (docs/design.md section 7, 'Arrival')."""
    return bool(centroid_distance(state, target) <= tolerance_m
                and float(np.max(np.abs(state[:, 3]))) <= speed_tol_mps
                and formation_error_m <= formation_tol_m)


def lphi_errors(state: np.ndarray, ids: Sequence[int], followers: Sequence[Mapping[str, Any]],
                d_m: float) -> dict[int, dict[str, float]]:
    """|l - l_d| and |phi - phi_d| of each follower, from the state (eqs. 2-5 geometry)."""
    index = {rid: k for k, rid in enumerate(ids)}
    out: dict[int, dict[str, float]] = {}
    for f in followers:
        lead = state[index[f["leader"]]]
        fol = state[index[f["id"]]]
        l_m, phi = geometry.l_phi(lead[0], lead[1], lead[2], fol[0], fol[1], fol[2], d_m)
        out[f["id"]] = {"l_m": l_m, "phi_rad": phi, "l_error_m": abs(l_m - f["l_m"]),
                        "phi_error_rad": abs(geometry.wrap_rad(phi - f["phi_rad"]))}
    return out


def arrived_leader_follower(state: np.ndarray, ids: list[int], leader: int, target: Sequence[float],
                            tolerance_m: float, followers: Sequence[Mapping[str, Any]], d_m: float,
                            l_tol_m: float, phi_tol_rad: float, speed_tol_mps: float) -> bool:
    """Leader-follower laws: the leader within tolerance of the target and at rest, every
    follower settled in its slot."""
    lead = state[ids.index(leader)]
    if math.hypot(lead[0] - target[0], lead[1] - target[1]) > tolerance_m:
        return False
    if float(np.max(np.abs(state[:, 3]))) > speed_tol_mps:
        return False
    errs = lphi_errors(state, ids, followers, d_m)
    return all(e["l_error_m"] <= l_tol_m and e["phi_error_rad"] <= phi_tol_rad for e in errs.values())
