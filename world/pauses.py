"""The world's own stops (SIGSTOP, a debugger, a frozen VM) and the robots whose sessions
closed as it resumed: a part of the world's shell with its own state and no I/O.

What a stop does, measured on this machine (docs/design.md, section 11): while the world is
stopped its router sends nothing, so the robots' sessions keep it for the world's Zenoh
lease (``runtime.world_lease_ms``, 40 s); the robots keep sending keep-alives into their
sockets. When the world resumes, its router may read those in time, or may first find a
robot's own lease (``runtime.robot_lease_ms``, 1 s) run out and close that robot's session:
the robot's client then opens a new one within milliseconds and declares its token again.
So a robot whose token goes within ``REJOIN_S`` of a resume is *away*, not lost: it is
re-admitted when its token comes back (the shell sends it the tick's state again, since what
its old session carried may be gone), and lost only if it does not come back in time.
"""
from __future__ import annotations

import time
from collections.abc import Container
from dataclasses import dataclass


@dataclass(frozen=True, slots=True, kw_only=True)
class Stop:
    """One stop of the world's process, as the summary records it."""
    tick: int
    t_s: float
    stopped_s: float

    def as_dict(self) -> dict[str, float | int]:
        return {"tick": self.tick, "t_s": self.t_s, "stopped_s": round(self.stopped_s, 3)}


class Pauses:
    # the world's loop pumps its intake's queue several times a tick: a gap this much longer than the
    # wait it asked for means its own process was not running
    PAUSE_S = 1.0
    # a robot whose token goes this soon after a resume is away (its session is reopening)
    REJOIN_S = 5.0
    # lockstep sends a robot back after a stop its tick's state again this often
    RESEND_S = 0.5

    def __init__(self) -> None:
        self.watching = False                # from the run's start on
        self.beat = time.monotonic()
        self.resumed_at = float("-inf")
        self.stops: list[Stop] = []
        self.away: dict[int, float] = {}     # robot -> by when its token must come back
        # back after a stop: robot -> (the tick it came back at, the tick and the time its
        # state goes again at)
        self.rejoined: dict[int, tuple[int, int, float]] = {}

    def start(self) -> None:
        """The run started: stops count from now on."""
        self.watching, self.beat = True, time.monotonic()

    def beat_after(self, waited_s: float, *, tick: int, t_s: float) -> float:
        """A beat of the world's loop after a wait of ``waited_s`` it asked for (0: none):
        how long the process was stopped since the last beat (0.0: it was not, or the run
        has not started)."""
        now = time.monotonic()
        gap, self.beat = now - self.beat - waited_s, now
        if gap <= self.PAUSE_S or not self.watching:
            return 0.0
        self.resumed_at = now
        self.stops.append(Stop(tick=tick, t_s=t_s, stopped_s=gap))
        return gap

    def went(self, robot: int) -> bool:
        """A robot's token went: whether it counts as away (it went just after a resume)."""
        now = time.monotonic()
        if now - self.resumed_at > self.REJOIN_S:
            return False
        self.away[robot] = now + self.REJOIN_S
        return True

    def back(self, robot: int, tick: int) -> bool:
        """A robot's token came at ``tick``: whether it was away (and is now back, to be sent
        its state again: ``send_again``)."""
        if self.away.pop(robot, None) is None:
            return False
        self.rejoined[robot] = (tick, tick, 0.0)
        return True

    def send_again(self, tick: int, answered: Container[int], lost: Container[int]) -> list[int]:
        """The robots back after a stop that lockstep sends the state of ``tick`` again now:
        those whose command of this tick is not in (``answered``), at once on the tick they
        came back at and every ``RESEND_S`` after (their old session may have carried their
        answer or their state when it closed; the new one may not carry their state yet), on
        a later tick only after ``RESEND_S`` (its state went as usual), until a command of a
        later tick than their return comes."""
        now, out = time.monotonic(), []
        for rid, (since, at_tick, due) in list(self.rejoined.items()):
            if rid in lost or (rid in answered and tick > since):
                del self.rejoined[rid]
                continue
            if at_tick != tick:
                at_tick, due = tick, now + self.RESEND_S
            if rid not in answered and now >= due:
                due = now + self.RESEND_S
                out.append(rid)
            self.rejoined[rid] = (since, at_tick, due)
        return out

    def overdue(self) -> list[int]:
        """The away robots whose time to come back has passed (no longer away)."""
        now = time.monotonic()
        late = sorted(r for r, by in self.away.items() if now > by)
        for r in late:
            del self.away[r]
        return late

    def said(self, gap_s: float, world_lease_ms: int) -> str:
        """The ``paused`` event's text: the stop, and the limit it stayed within or crossed."""
        lease_s = world_lease_ms / 1000.0
        kept = (f"within the robots' hold on the world (runtime.world_lease_ms = {lease_s:g} s)"
                if gap_s < lease_s else
                f"longer than the robots' hold on the world (runtime.world_lease_ms = {lease_s:g} s): "
                "robots whose sessions lapsed wait as long again while its endpoint takes "
                "connections, then exit")
        return (f"the world was stopped for {gap_s:.1f} s, {kept}; robots whose sessions closed "
                f"as it resumed are away until they come back (within {self.REJOIN_S:g} s)")

    @property
    def stopped_s(self) -> float:
        return sum(s.stopped_s for s in self.stops)
