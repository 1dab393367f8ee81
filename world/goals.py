"""Goals: the target moved during a run, at a tick boundary, and recorded so that the run
can be given them again.

A goal comes live from ROS 2 (``zswarm run --ros2 --ros2-goals``: a
``geometry_msgs/msg/PoseStamped`` on ``/swarm/goal``, zswarm.world.ros2) or from a file
(``zswarm run --goals FILE``). The world applies every goal at the start of a tick, before
that tick's physics (the robots learn it with their next state), records it as a ``goal``
event and, when the run had any, writes them to the run directory's ``goals.csv``
(``tick,x_m,y_m``): given back with ``--goals``, a lockstep run gives the same bytes.
"""
from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from zswarm.protocol.config import Obstacle

GOALS_FILE = "goals.csv"
GOAL_BOUND_M = 1e6         # a goal farther from the origin is refused (a typo, not a place)
HEADER = ("tick", "x_m", "y_m")


@dataclass(frozen=True, kw_only=True)
class Goal:
    tick: int
    x_m: float
    y_m: float


class GoalsError(ValueError):
    """A goals file that cannot be read (named with the line in the message)."""


def read_goals(path: str) -> tuple[Goal, ...]:
    """A goals file's goals in tick order; GoalsError in one line on anything else."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        raise GoalsError(f"--goals {path}: {exc.strerror if isinstance(exc, OSError) else exc}") from None
    if not rows or tuple(c.strip() for c in rows[0]) != HEADER:
        raise GoalsError(f"--goals {path}: the first line must be {','.join(HEADER)}")
    out = []
    for n, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        try:
            tick, x, y = int(row[0]), float(row[1]), float(row[2])
        except (ValueError, IndexError):
            raise GoalsError(f"--goals {path}: line {n}: expected tick,x_m,y_m, "
                             f"got {','.join(row)!r}") from None
        if len(row) != 3 or tick < 0 or not (math.isfinite(x) and math.isfinite(y)):
            raise GoalsError(f"--goals {path}: line {n}: expected a tick >= 0 and finite x_m, y_m")
        out.append(Goal(tick=tick, x_m=x, y_m=y))
    if [g.tick for g in out] != sorted(g.tick for g in out):
        raise GoalsError(f"--goals {path}: ticks must not decrease")
    return tuple(out)


def check_goal(x_m: float, y_m: float, obstacles: Sequence[Obstacle], bound_m: float) -> str | None:
    """Why a goal at (x_m, y_m) cannot be the target (None: it can): not finite, inside an
    obstacle, or farther than ``bound_m`` from the origin."""
    if not (math.isfinite(x_m) and math.isfinite(y_m)):
        return f"goal ({x_m}, {y_m}) is not finite"
    if math.hypot(x_m, y_m) > bound_m:
        return f"goal ({x_m:.3f}, {y_m:.3f}) is more than {bound_m:g} m from the origin"
    for k, o in enumerate(obstacles):
        if math.hypot(x_m - o.center_m[0], y_m - o.center_m[1]) <= o.radius_m:
            return f"goal ({x_m:.3f}, {y_m:.3f}) is inside obstacle {k}"
    return None


class GoalBook:
    """The goals of a run: a file's, due at their ticks, and live ones (``offer``), due at
    the next tick boundary; ``applied`` what was applied, for goals.csv."""

    def __init__(self, schedule: tuple[Goal, ...] = ()) -> None:
        self.schedule = list(schedule)
        self.live: list[tuple[float, float]] = []
        self.applied: list[Goal] = []

    def offer(self, x_m: float, y_m: float) -> None:
        self.live.append((x_m, y_m))

    def due(self, tick: int) -> list[tuple[float, float]]:
        """The goals to apply at the start of ``tick``, in order (the last one wins)."""
        out = []
        while self.schedule and self.schedule[0].tick <= tick:
            g = self.schedule.pop(0)
            out.append((g.x_m, g.y_m))
        out += self.live
        self.live = []
        self.applied += [Goal(tick=tick, x_m=x, y_m=y) for x, y in out]
        return out

    def write(self, run_dir: str) -> str | None:
        """goals.csv when any goal was applied (its path), else nothing (None)."""
        if not self.applied:
            return None
        from zswarm.world.record import write_atomic
        path = os.path.join(run_dir, GOALS_FILE)
        write_atomic(path, ",".join(HEADER) + "\n" + "".join(
            f"{g.tick},{g.x_m!r},{g.y_m!r}\n" for g in self.applied))
        return path
