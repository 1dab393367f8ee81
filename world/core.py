"""The world's tick without I/O: states out, commands in, one physics step, checks.

The process shell (zswarm.world.process) moves the messages; the in-process reference
(zswarm.centralized) calls it directly.
"""
from __future__ import annotations

import math
from collections.abc import Iterator
from itertools import chain
from typing import Any

import numpy as np

from zswarm.protocol import formation
from zswarm.protocol.config import WorldConfig
from zswarm.protocol.kinematics import Kin
from zswarm.protocol.messages import Command, RobotState
from zswarm.world import checks, physics, reports
from zswarm.world.ledger import Ledger
from zswarm.world.motion import Motion
from zswarm.world.progress import FilterBook, Progress


def event_text(ev: dict[str, Any]) -> tuple[str, list[Any], str, int | None]:
    """(kind, robots, text, obstacle) of an event of ``WorldCore.step``, as a run records it."""
    if ev["kind"] == "collision":
        kind = ev["collision"]
        what = (f"robots {ev['robots'][0]} and {ev['robots'][1]}" if kind == "robot-robot"
                else f"robot {ev['robots'][0]} hit obstacle {ev['obstacle']}")
        return "collision", list(ev["robots"]), f"{kind}: {what}", ev["obstacle"]
    if ev["kind"] == "filter-infeasible":
        return ev["kind"], list(ev["robots"]), (
            f"robot {ev['robots'][0]} at t={ev['t_s']:.2f} s: no command keeps every safety "
            "barrier; it brakes at its limits"), None
    if ev["kind"] in ("stalled", "goal"):
        return ev["kind"], list(ev["robots"]), ev["text"], None
    return ev["kind"], list(ev["robots"]), f"{ev['kind']} at t={ev['t_s']:.2f} s", None


NEAR_MAX = 100          # robots a state names as seen by the range sensor, at most


def sensed_arrays(state: np.ndarray, sense_m: float) -> list[list[int]]:
    """For each robot row, the rows within ``sense_m`` of it (itself excluded, in row order,
    at most NEAR_MAX): every pair at once."""
    pos = state[:, :2]
    within = np.hypot(pos[:, None, 0] - pos[None, :, 0], pos[:, None, 1] - pos[None, :, 1]) <= sense_m
    np.fill_diagonal(within, False)
    return [np.flatnonzero(row)[:NEAR_MAX].tolist() for row in within]


def sensed_floats(rows: list[list[float]], sense_m: float) -> list[list[int]]:
    """``sensed_arrays`` on Python floats (the C library's hypot, as numpy's): the same lists.
    Each pair is measured once (|a - b| is |b - a| to the bit), and each row's list comes
    out in row order: the rows before it as they are reached, then those after."""
    out: list[list[int]] = [[] for _ in rows]
    for a, (x, y, *_) in enumerate(rows):
        seen = out[a]
        for b in range(a + 1, len(rows)):
            u, w = rows[b][0], rows[b][1]
            if abs(complex(x - u, y - w)) <= sense_m:
                seen.append(b)
                out[b].append(a)
    return [seen[:NEAR_MAX] for seen in out]


class WorldCore:
    def __init__(self, config: WorldConfig) -> None:
        self.config = config
        self.ids = list(config.robot_ids)
        self.dt_s = config.dt_s
        self.max_ticks = int(math.ceil(config.max_time_s / self.dt_s - 1e-9))
        self.state = np.array([[x, y, th, 0.0, 0.0] for x, y, th in config.starts], dtype=float)
        self.tick = 0
        self.live = set(self.ids)
        self.formation_now = config.team
        self.edges = formation.edges(config.team)
        self.target = config.target_m
        self.moved_target: tuple[float, ...] = ()     # the target once a goal has moved it
        self.monitor = checks.Monitor(self.ids, config.obstacles, self.edges,
                                      config.limits.radius_m, self.target)
        self.leader_follower = config.leader_follower
        self.fingerprint = config.fingerprint
        self.motion = Motion(self.ids, self.dt_s)
        self.arrived = False
        self.arrival_tick: int | None = None
        self.progress = Progress(config.arrival.stall_s, self.dt_s)
        self.stalled = False
        self.filters = FilterBook(self.ids)
        self.monitor.observe(0, 0.0, self.state)
        self.ledger = Ledger(config)

    @property
    def t_s(self) -> float:
        return self.tick * self.dt_s

    def states(self, *, final: bool = False) -> list[RobotState]:
        """The state message of every live robot for the current tick (``final``: the run
        ended here; robots answer with their final report, no command)."""
        return list(self.each_state(final=final))

    def each_state(self, *, final: bool = False) -> Iterator[RobotState]:
        """``states`` one robot at a time, in the same order, each as soon as it is built
        (the world puts each before it builds the next: the first robots start sooner)."""
        lost = tuple(rid for rid in self.ids if rid not in self.live)
        lost_xy = tuple(float(v) for k, rid in enumerate(self.ids) if rid not in self.live
                        for v in self.state[k, :2])
        sense = self.config.limits.sensing_radius_m
        rows = self.state.tolist()
        sensed = None
        if sense > 0 and len(self.ids) > 1:        # every robot's range sensor
            sensed = (sensed_floats(rows, sense) if len(rows) <= physics.SCALAR_UP_TO
                      else sensed_arrays(self.state, sense))
        t_s = self.t_s
        # each row's position and motion once, chained per robot (not a generator per value)
        xys = [(r[0], r[1]) for r in rows] if sensed is not None else []
        motions = [(r[2], r[3], r[4]) for r in rows] if sensed is not None else []
        for k, rid in enumerate(self.ids):
            if rid not in self.live:
                continue
            near: tuple[int, ...] = ()
            near_xy: tuple[float, ...] = ()
            near_motion: tuple[float, ...] = ()
            if sensed is not None:
                idx = sensed[k]
                near = tuple(map(self.ids.__getitem__, idx))
                near_xy = tuple(chain.from_iterable(map(xys.__getitem__, idx)))
                near_motion = tuple(chain.from_iterable(map(motions.__getitem__, idx)))
            x, y, th, v, w = rows[k]
            told = self.ledger.told.get(rid, ((), (), ()))
            kin = Kin(x_m=x, y_m=y, theta_rad=th, v_mps=v, omega_radps=w, tick=self.tick)
            yield RobotState(robot_id=rid, t_s=t_s, kin=kin, lost=lost, lost_xy_m=lost_xy, near=near,
                             near_xy_m=near_xy, near_motion=near_motion,
                             scenario_fp=self.fingerprint, final=final,
                             radio_from=told[0], radio_seq=told[1], radio_delay_us=told[2],
                             target_m=self.moved_target)

    def set_target(self, x_m: float, y_m: float) -> dict[str, Any]:
        """A goal: the target moves to (x_m, y_m) from this tick on (the robots learn it
        with their next state); the stall window starts again. Returns its event."""
        self.target = (float(x_m), float(y_m))
        self.moved_target = self.target
        self.monitor.target = self.target
        self.progress = Progress(self.config.arrival.stall_s, self.dt_s)
        return {"kind": "goal", "t_s": self.t_s, "tick": self.tick, "robots": [], "obstacle": None,
                "text": f"target moved to ({self.target[0]:.3f}, {self.target[1]:.3f}) m"}

    def lose(self, rid: int) -> list[dict[str, Any]]:
        """A robot is lost: it brakes to rest from now on, leaves the formation (the rest
        close it, zswarm.protocol.formation.reformed) and is an obstacle to the others. Returns the
        events it causes (a leader change)."""
        if rid not in self.live:
            return []
        old_leader = self.formation_now["formation"].get("leader")
        self.live.discard(rid)
        self.formation_now = formation.reformed(self.config.team, self.live)
        self.edges = formation.edges(self.formation_now)
        self.monitor.edges = self.edges
        new_leader = self.formation_now["formation"].get("leader")
        if self.leader_follower and self.live and new_leader != old_leader:
            return [{"kind": "leader-change", "t_s": self.t_s, "tick": self.tick,
                     "robots": [new_leader], "obstacle": None,
                     "text": f"robot {old_leader} lost: robot {new_leader} leads; followers re-target to it"}]
        return []

    def step(self, commands: dict[int, Command]) -> tuple[np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Apply the commands of the current tick (a lost robot brakes: alpha = -v/dt
        within limits, beta likewise), advance one tick. Returns (applied alpha, applied
        beta, events that began)."""
        alpha = np.zeros(len(self.ids))
        beta = np.zeros(len(self.ids))
        for k, rid in enumerate(self.ids):
            cmd = commands.get(rid)
            if cmd is not None and rid in self.live:
                alpha[k], beta[k] = cmd.alpha_mps2, cmd.beta_radps2
            else:
                alpha[k] = -self.state[k, physics.V] / self.dt_s
                beta[k] = -self.state[k, physics.W] / self.dt_s
        before = self.state
        self.ledger.sent(self.tick, before, self.live)
        self.state, a, b = physics.step(self.state, alpha, beta, self.dt_s, self.config.limits)
        self.motion.observe(before, self.state, a)
        self.tick += 1
        events = [dict(c, kind="collision", collision=c["kind"]) for c in
                  self.monitor.observe(self.tick, self.t_s, self.state, self.live)]
        if not self.arrived and self.check_arrival():
            self.arrived = True
            self.arrival_tick = self.tick
            events.append({"kind": "arrival", "t_s": self.t_s, "tick": self.tick,
                           "robots": [], "obstacle": None})
        elif not self.arrived and self.live and self.progress.observe(
                self.tick, self.distance_to_target_m(), self.monitor.last_formation_error_m,
                self.live_positions):
            self.stalled = True
            events.append({"kind": "stalled", "t_s": self.t_s, "tick": self.tick, "robots": [],
                           "obstacle": None, "text": self.progress.reason})
        return a, b, events

    def live_positions(self) -> dict[int, tuple[float, float]]:
        """{robot: (x_m, y_m)} of the live robots now."""
        rows = self.state[:, :2].tolist()
        return {rid: (rows[k][0], rows[k][1]) for k, rid in enumerate(self.ids) if rid in self.live}

    def observe_diagnostics(self, rel: reports.Released) -> list[dict[str, Any]]:
        """Released ticks of the robots' diagnostics (``reports.Released``), in tick order;
        the events they bring (filter-infeasible)."""
        self.monitor.observe_orientation(reports.last_active_errors(rel))
        return self.filters.observe(rel, self.dt_s)

    def check_arrival(self) -> bool:
        arr = self.config.arrival
        tol = self.config.target_tolerance_m
        live = [k for k, rid in enumerate(self.ids) if rid in self.live]
        if not live:
            return False
        if self.leader_follower:
            form = self.formation_now["formation"]
            return checks.arrived_leader_follower(
                self.state[live], [self.ids[k] for k in live], form["leader"], self.target, tol,
                form["followers"],
                self.config.team["gains"]["lphi_d_m"], arr.lphi_l_tolerance_m,
                arr.lphi_phi_tolerance_rad, arr.speed_tolerance_mps)
        return checks.arrived_potential(self.state[live], self.target, tol, arr.speed_tolerance_mps,
                                        self.monitor.last_formation_error_m,
                                        arr.formation_tolerance_m)

    @property
    def finished(self) -> bool:
        return self.arrived or self.stalled or self.tick >= self.max_ticks

    @property
    def status(self) -> str:
        """The run's outcome so far: arrived, stalled or timeout."""
        return "arrived" if self.arrived else "stalled" if self.stalled else "timeout"

    def distance_to_target_m(self) -> float:
        if self.leader_follower:
            lead = self.state[self.ids.index(self.formation_now["formation"]["leader"])]
            return float(math.hypot(lead[0] - self.target[0], lead[1] - self.target[1]))
        live = [k for k, rid in enumerate(self.ids) if rid in self.live] or list(range(len(self.ids)))
        return checks.centroid_distance(self.state[live], self.target)

    def final_states(self) -> dict[str, Any]:
        return {str(rid): dict(zip(("x_m", "y_m", "theta_rad", "v_mps", "omega_radps"),
                                   map(float, self.state[k]), strict=False))
                for k, rid in enumerate(self.ids)}

    def metrics(self) -> dict[str, Any]:
        m = self.monitor
        live_xy = {rid: tuple(self.state[k, :2]) for k, rid in enumerate(self.ids) if rid in self.live}
        slots = formation.slots(self.formation_now)
        out = {
            "arrived": self.arrived,
            "arrival_time_s": None if self.arrival_tick is None else self.arrival_tick * self.dt_s,
            "ticks": self.tick,
            "sim_time_s": self.t_s,
            "collisions": m.collisions,
            "min_obstacle_clearance_m": None if m.min_clearance_m == math.inf else m.min_clearance_m,
            "min_obstacle_clearance_by_robot_m": {str(k): v for k, v in m.min_clearance_by_robot.items()},
            "min_pair_distance_m": None if m.min_pair_m == math.inf else m.min_pair_m,
            "formation_error_final_m": m.last_formation_error_m,
            "formation_error_rms_m": m.formation_error_rms_m,
            "orientation_error_final_rad": m.last_orientation_error_rad,
            "shape_error_final_m": formation.shape_error(live_xy, slots),
            # the same of the slots' mirror image: below the shape error, the formation
            # came out as the mirror image of its slots (distances alone cannot tell)
            "mirror_shape_error_final_m": formation.shape_error(live_xy, slots, mirrored=True),
            "edge_lengths_final_m": {f"{i}-{j}": d + e for (i, j, d), e in
                                     zip(self.edges, checks.edge_errors(self.state, self.ids, self.edges),
                                         strict=True)},
            "final_states": self.final_states(),
            "motion": self.motion.summary(),
            "reflection": self.config.team["formation"].get("reflection", "forbid"),
            # robot id -> slot index of the formation's shape (formation.assign)
            "slots": {str(r): k for r, k in formation.assignment(self.config.team).items()},
            "safety_filter": self.filters.summary(),
            "network": self.ledger.summary(),
            "stall_reason": self.progress.reason,
        }
        if self.leader_follower and self.live:
            form = self.formation_now["formation"]
            out["lphi_error_final"] = {
                str(k): v for k, v in checks.lphi_errors(self.state, self.ids, form["followers"],
                                                         self.config.team["gains"]["lphi_d_m"]).items()}
        return out
