"""The world's clock, chosen once per run: when a tick's commands are complete, which
command a tick applies, and what the summary says of timing. The shell (zswarm.world.process)
owns the intake, the physics and the files; a clock decides only these.

- ``Lockstep``: tick k advances when every live robot has sent its command for tick k. No
  wall-clock deadline ever replaces a command; a robot silent for the liveness timeout is
  lost. The next tick's states go out before this tick is recorded.
- ``Realtime``: the world steps at wall rate 1/dt; each robot's newest command (of this
  tick, or late from an earlier one) is applied, a robot with none new holds its last one;
  late commands and overruns are counted. Tick 0 is the start-up round: the world waits
  for every robot's first command, as lockstep does, and the wall clock starts when the
  last is in. (A robot's first answer carries its one-time costs, and 100 robots ready at
  once answer their first state together on 2 cores: counted against the wall clock, 13
  of them came late, the run's only late commands.)
"""
from __future__ import annotations

import sys
import time
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any, Protocol

from zswarm.protocol.config import WorldConfig
from zswarm.protocol.messages import Command
from zswarm.world.intake import LostCause

if TYPE_CHECKING:
    from zswarm.protocol.keys import Keys
    from zswarm.world.core import WorldCore
    from zswarm.world.poses import PoseWatch


class ClockShell(Protocol):
    """All a world clock uses of its process shell (``zswarm.world.process.WorldShell``):
    the tick's logic, the keys, the pose count, and the shell's intake and its verdicts."""
    core: WorldCore
    keys: Keys
    pose_watch: PoseWatch

    def pump(self, cmds: dict[int, Command] | None, timeout_s: float) -> float: ...
    def check_stop(self) -> None: ...
    def reject(self, key: str, why: str, *, robot: int | None = None, strike: bool = True) -> None: ...
    def mark_lost(self, rid: int, why: str, *, cause: LostCause) -> None: ...
    def event(self, kind: str, robots: Iterable[int], text: str, obstacle: int | None = None,
              quiet: bool = False, at: tuple[int, float] | None = None) -> None: ...


def every_command(sh: ClockShell, liveness_s: float) -> dict[int, Command]:
    """Every live robot's command for the current tick (the clock's ``take`` files them); a
    robot silent for ``liveness_s`` is lost."""
    cmds: dict[int, Command] = {}
    last_progress = time.monotonic()
    while not sh.core.live <= set(cmds):
        sh.check_stop()
        before = len(cmds)
        last_progress += sh.pump(cmds, 0.05)      # the world's own pause is not their silence
        for rid, cause, why in sh.pose_watch.flooding(sh.core.live - set(cmds)):
            sh.mark_lost(rid, why, cause=LostCause(cause))
        now = time.monotonic()
        if len(cmds) > before:
            last_progress = now
        elif now - last_progress > liveness_s:
            for rid in sorted(sh.core.live - set(cmds)):
                sh.mark_lost(rid, f"no command for {liveness_s:g} s", cause=LostCause.SILENT)
    return cmds


class Lockstep:
    realtime = False
    release_per_tick: int | None = None  # hand on every reported tick at once

    def __init__(self, shell: ClockShell) -> None:
        self.shell = shell

    @staticmethod
    def prepare() -> None:
        pass

    def start(self) -> None:
        """The tick loop begins (the shell calls it once)."""

    def collect(self, held: dict[int, Command], liveness_s: float) -> dict[int, Command]:
        """Every live robot's command for this tick."""
        return every_command(self.shell, liveness_s)

    def take(self, msg: Command, cmds: dict[int, Command] | None) -> None:
        sh = self.shell
        if cmds is None or msg.tick != sh.core.tick:
            sh.reject(sh.keys.cmd(msg.robot_id), f"command for tick {msg.tick} at tick {sh.core.tick}",
                      robot=msg.robot_id)
        elif cmds.get(msg.robot_id) == msg:
            pass                     # the same answer again (a state sent again after a stop)
        elif msg.robot_id in cmds:
            sh.reject(sh.keys.cmd(msg.robot_id), f"second command for tick {msg.tick}",
                      robot=msg.robot_id)
        else:
            cmds[msg.robot_id] = msg

    def summary(self) -> dict[str, Any] | None:
        return None


class Realtime:
    realtime = True
    # reports come every flush: handing 100 ticks on at once (diagnostics, replay buffer)
    # held the tick loop for longer than a tick, and every robot's next command came late
    release_per_tick: int | None = 5
    LATE_EVENTS_MAX = 200

    def __init__(self, shell: ClockShell) -> None:
        self.shell = shell
        self.late: dict[int, int] = {}       # {ticks late: commands}
        self.on_time = 0
        self.late_events = 0
        self.missed = 0                      # ticks a robot had no new command for
        self.robot_ticks = 0                 # live robots' ticks after tick 0
        self.stepped_without_own = 0         # of them, stepped without the tick's own command
        self.overruns = 0
        self.t0 = 0.0                        # the loop's start: tick k is due at t0 + k dt

    @staticmethod
    def prepare() -> None:
        sys.setswitchinterval(0.001)   # the recorder's sender thread holds the GIL at most 1 ms

    def start(self) -> None:
        """The tick loop begins (the wall clock's origin is set again at the end of tick 0)."""
        self.t0 = time.monotonic()

    def collect(self, held: dict[int, Command], liveness_s: float) -> dict[int, Command]:
        """Commands until this tick's wall deadline; at tick 0, every robot's first command,
        and the wall clock starts when the last is in (tick 0 ends then)."""
        sh = self.shell
        if sh.core.tick == 0:
            cmds = every_command(sh, liveness_s)
            self.t0 = time.monotonic() - sh.core.dt_s
            return cmds
        deadline = self.t0 + (sh.core.tick + 1) * sh.core.dt_s
        cmds = dict(held)
        fresh_before = {rid: c.tick for rid, c in cmds.items()}
        while True:
            sh.check_stop()
            left = deadline - time.monotonic()
            stopped = sh.pump(cmds, min(max(left, 0.0), 0.05))    # drain at least once per tick
            if stopped:                  # the world's own stop: its time stood still too
                self.t0 += stopped
                deadline += stopped
                left += stopped
            if left <= 0:
                break
        if time.monotonic() - deadline > sh.core.dt_s:
            self.overruns += 1
        for rid in sh.core.live:
            self.robot_ticks += 1
            if rid not in cmds or cmds[rid].tick == fresh_before.get(rid):
                self.missed += 1
            if rid not in cmds or cmds[rid].tick < sh.core.tick:
                self.stepped_without_own += 1
        return cmds

    def take(self, msg: Command, cmds: dict[int, Command] | None) -> None:
        sh = self.shell
        if cmds is None or not 0 <= msg.tick <= sh.core.tick:
            sh.reject(sh.keys.cmd(msg.robot_id), f"command for tick {msg.tick} at tick {sh.core.tick}",
                      robot=msg.robot_id)
            return
        held = cmds.get(msg.robot_id)
        if held is None or msg.tick > held.tick:
            cmds[msg.robot_id] = msg
            late_by = sh.core.tick - msg.tick
            if late_by:
                self.late[late_by] = self.late.get(late_by, 0) + 1
                self.note_late(msg.robot_id, msg.tick, late_by)
            else:
                self.on_time += 1

    def note_late(self, rid: int, tick: int, late_by: int) -> None:
        """A late command: an event for the first ones, counts for all."""
        self.late_events += 1
        if self.late_events <= self.LATE_EVENTS_MAX:
            more = " (later ones only counted)" if self.late_events == self.LATE_EVENTS_MAX else ""
            self.shell.event("late-command", [rid], f"command of robot {rid} for tick {tick} came "
                                                    f"{late_by} tick(s) late{more}", quiet=True)

    def summary(self) -> dict[str, Any]:
        """``late_command_share``: the share of live robots' ticks (after tick 0) the world
        stepped without the robot's command for that tick, however late it came or if it
        never did: each robot-tick counted once, as the plain loop's bench counts."""
        n = self.robot_ticks
        return {"commands_on_time": self.on_time,
                "commands_late_by_ticks": {str(k): v for k, v in sorted(self.late.items())},
                "ticks_without_new_command": self.missed,
                "ticks_without_own_command": self.stepped_without_own,
                "robot_ticks": n,
                "late_command_share": self.stepped_without_own / n if n else 0.0,
                "tick_overruns": self.overruns}


def clock_for(config: WorldConfig) -> type[Lockstep] | type[Realtime]:
    """The world's clock part, chosen once from its configuration."""
    return Realtime if config.realtime else Lockstep
