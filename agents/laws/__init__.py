"""The control laws: what every law takes and gives, and ours, one module each.

A law is a function ``law(obs: Observation, setup: Setup, memory: dict) -> Decision``.
Ours are the modules of this package, found by name (``formation.law = "<name>"``:
``zswarm.agents.laws.<name>.law``; ``zswarm.agents.registry``). Each declares beside its
function what the rest of zswarm reads of it without importing it
(``zswarm.protocol.laws``): ``LEADER_FOLLOWER`` (whether it flies l-phi slots behind a
leader) and ``MEANING`` (its line in the scenario reference). A scenario may instead name a
user's own function as ``package.module:function`` with the same signature.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from zswarm.agents import force_rate
from zswarm.agents import potential as pot
from zswarm.agents.control import HeadingMemory, law11
from zswarm.agents.law_io import Decision as Decision  # the law's output, re-exported for laws
from zswarm.agents.law_io import Observation as Observation  # the law's input
from zswarm.protocol import formation
from zswarm.protocol.config import Follower, Gains, Limits, Obstacle, RobotConfig, follower_of
from zswarm.protocol.kinematics import Kin as Kin  # the law's input type, re-exported for laws

# (slot xs, slot ys, their mean x, mean y) of some robots: centroid_estimate's fixed part
Frame = tuple[list[float], list[float], float, float]


@dataclass
class Setup:
    """Everything a law needs that does not change from tick to tick, computed once per
    robot from its slice of the scenario (``zswarm.protocol.config.RobotConfig``) and again
    when robots are lost (the target also moves when a goal moves it). What it sees each
    tick is in its ``Observation``."""
    robot_id: int
    desired: dict[int, float]             # {neighbour id: d_ij}
    gains: Gains
    target: tuple[float, float]           # (x, y) m
    obstacles: tuple[Obstacle, ...]       # (Obstacle, ...): the scenario's, then lost robots' discs
    robot_radius_m: float
    limits: Limits
    params: Mapping[str, Any] = field(default_factory=dict)   # the scenario's [params], for user laws
    slots: dict[int, tuple[float, float]] = field(default_factory=dict)   # {id: slot (x, y)}: live formation
    slot_centroid: tuple[float, float] = (0.0, 0.0)
    n_robots: int = 0
    follower: Follower | None = None             # its l-phi slot (leader-follower laws)
    triangles: tuple[tuple[int, int, float, float], ...] = ()   # ((j, k, A*, S), ...): area terms
    # {ids known: (slot xs, slot ys, their mean x, mean y)}: centroid_estimate's fixed part
    frames: dict[tuple[int, ...], Frame] = field(default_factory=dict, repr=False, compare=False)
    # the formation frame's fixed heading (formation.assign = "optimal": from the starts'
    # centroid to the target), None: the patch's own alignment
    frame_heading_rad: float | None = None
    swirl_about: tuple[tuple[float, float], ...] = ()     # potential.swirl_centres of the obstacles
    passage_m: float = 0.0                       # the narrowest gap a robot passes through
    # safety.trust = "resilient": the neighbour contributions trimmed on each side of each
    # axis (zswarm.agents.wmsr; the centroid then comes from the robot's own slot), 0: none
    trim_f: int = 0

    def set_obstacles(self, obstacles: tuple[Obstacle, ...]) -> None:
        """The obstacles it knows (the scenario's, then lost robots' discs too) and the
        centres their swirl turns about."""
        if obstacles != self.obstacles or len(self.swirl_about) != len(obstacles):
            self.obstacles = obstacles
            self.swirl_about = pot.swirl_centres(obstacles, self.passage_m)

    def frame(self, ids: tuple[int, ...]) -> Frame | None:
        """(slot xs, slot ys, their mean x, mean y) of the robots ``ids`` (this robot
        first), kept; None if one of them has no slot."""
        found = self.frames.get(ids)
        if found is None:
            if not all(i in self.slots for i in ids):
                return None
            qx = [self.slots[i][0] for i in ids]
            qy = [self.slots[i][1] for i in ids]
            found = self.frames[ids] = (qx, qy, sum(qx) / len(ids), sum(qy) / len(ids))
        return found

    @classmethod
    def of(cls, config: RobotConfig, team: Mapping[str, Any] | None = None) -> Setup:
        """The setup of ``config``'s robot in ``team`` (default: the scenario's formation;
        after a loss, ``zswarm.protocol.formation.reformed`` of it)."""
        heading = formation.frame_heading(config.team)
        team = config.team if team is None else team
        slots = formation.slots(team)
        # the filter keeps r + d + margin off a surface; the law alone, a robot's radius
        keep = config.limits.radius_m + (config.safety.point_m + config.safety.margin_m
                                         if config.safety.on else 0.0)
        setup = cls(robot_id=config.robot_id, desired=formation.neighbours(team, config.robot_id),
                   gains=config.gains, target=config.target_m, obstacles=config.obstacles,
                   robot_radius_m=config.limits.radius_m, limits=config.limits,
                   params=config.params, slots=slots,
                   slot_centroid=(sum(p[0] for p in slots.values()) / max(1, len(slots)),
                                  sum(p[1] for p in slots.values()) / max(1, len(slots))),
                   n_robots=len(slots),
                   follower=follower_of(team["formation"], config.robot_id),
                   triangles=formation.triangles(team, config.robot_id),
                   frame_heading_rad=heading, passage_m=2.0 * keep, trim_f=formation.trims(config.team))
        setup.set_obstacles(config.obstacles)
        return setup


def centroid_estimate(setup: Setup, own_xy: Sequence[float],
                      others: Mapping[int, Sequence[float]]) -> tuple[float, float]:
    """The formation centroid as this robot estimates it from the poses it holds. Knowing
    every robot: their centroid. Knowing a patch (a sparse graph) under a fixed slot frame
    (``formation.assign = "optimal"``: the frame faces the target from the starts): its own
    position less its slot's offset from the slot centroid, turned into that frame (the
    same point for every robot in formation; while out of shape each robot is pulled
    toward its own slot at the target, never by a neighbour's bent patch). Otherwise the
    patch is aligned to its slots (best rotation, 2-D Kabsch) and the whole formation's
    slot centroid is carried over, which a bent patch (a curved line) misplaces."""
    cx, cy, _, _ = force_rate.centroid_and_rate(setup, own_xy, (0.0, 0.0), others,
                                                dict.fromkeys(others, (0.0, 0.0)))
    return cx, cy      # the one implementation, the force pass's (its rate left out)


def advance(k: Kin, h_s: float) -> Kin:
    """A robot moved h_s seconds along its current arc (negative h goes back)."""
    th = k.theta_rad + k.omega_radps * h_s
    mid = k.theta_rad + 0.5 * k.omega_radps * h_s
    return Kin(x_m=k.x_m + k.v_mps * h_s * math.cos(mid), y_m=k.y_m + k.v_mps * h_s * math.sin(mid),
               theta_rad=th, v_mps=k.v_mps, omega_radps=k.omega_radps, tick=k.tick)


def dead_reckon(k: Kin, age_s: float) -> Kin:
    """A neighbour's pose carried forward by age_s along its heading at its speed (the
    best guess of where it is now from a pose that is age_s old)."""
    return k if age_s <= 0 else advance(k, age_s)


def force_and_rate(obs: Observation, setup: Setup, *, centroids: dict[str, Any] | None = None
                   ) -> tuple[tuple[float, float], tuple[float, float]]:
    """(F, F') at this robot: F' is the directional derivative of F along the current
    velocities of this robot and its neighbours, by the chain rule in the same pass as F
    (zswarm.agents.force_rate). ``centroids``: gets the centroid estimate ("centroid") and
    the potential part of this robot's share of W ("potential")."""
    own, nb = obs.own, obs.neighbours
    others = {j: (k.x_m, k.y_m) for j, k in nb.items()}
    vel = {j: k.velocity for j, k in nb.items()}
    return force_rate.force_and_rate(setup, (own.x_m, own.y_m), own.velocity, others, vel,
                                     near=obs.near, found=centroids)


def law11_decision(obs: Observation, setup: Setup, memory: dict[str, Any], force: pot.Point,
                   force_dot: pot.Point, mode: str, weight: float = 1.0, *,
                   potential: float | None = None) -> Decision:
    """Law (11) on a force F (and its rate F'), as a Decision with its diagnostics
    (``potential``: the potential part of this robot's share of W, eq. 12, when the law is
    the potential law; the share is then reported)."""
    heading = memory.setdefault("heading", HeadingMemory())
    return law11(theta_rad=obs.own.theta_rad, v_mps=obs.own.v_mps, omega_radps=obs.own.omega_radps,
                 force=force, force_dot=force_dot, gains=setup.gains, dt_s=obs.dt_s,
                 memory=heading, phi_dot_max_radps=setup.limits.max_omega_radps, mode=mode,
                 weight=weight, potential=potential)


# a control law: (what it sees, its setup, its own memory) -> its command
Law = Callable[[Observation, Setup, dict[str, Any]], Decision]


class LawError(ValueError):
    """A law name that resolves to nothing callable."""
