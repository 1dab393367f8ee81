"""The world's intake: its Zenoh callbacks (decode, check, queue a typed record, nothing
else), the main thread's one dispatch on the record's type, the bounds a robot's messages
must keep, the rejections (counted by key, and by robot and reason) and the robots it
loses. ``Intake`` is a part with its own state: the shell (``zswarm.world.process``) hands
it the parts it reads (the keys, the tick's logic, the reports, the meter, the pauses, the
event log) and the clock's ``take``, and reads its counts back for the summary."""
from __future__ import annotations

import enum
import logging
import queue
import re
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import zenoh

from zswarm.protocol.attacks import CHECKS
from zswarm.protocol.config import mismatch
from zswarm.protocol.keys import KeyError_
from zswarm.protocol.messages import Command, ProtocolError, R, Report

if TYPE_CHECKING:
    from zswarm.protocol.keys import Keys
    from zswarm.world.core import WorldCore
    from zswarm.world.events import EventLog
    from zswarm.world.meter import Meter
    from zswarm.world.pauses import Pauses
    from zswarm.world.reports import ReportsByTick

log = logging.getLogger("zswarm.world")


# what the callbacks queue for the main thread besides Command and Report records
@dataclass(frozen=True, slots=True, kw_only=True)
class Bad:
    """A message that failed its checks, on ``key`` (of ``robot``, when it is known)."""
    key: str
    why: str
    robot: int | None = None
    early: bool = False          # refused on Zenoh's thread, where it is counted already


@dataclass(frozen=True, slots=True, kw_only=True)
class Alive:
    """A robot's liveliness token came (up) or went."""
    robot_id: int
    up: bool


class LostCause(enum.Enum):
    TOKEN_GONE = "token-gone"            # its process or its link died
    SILENT = "silent"                    # no command for the liveness timeout
    OTHER_SCENARIO = "other-scenario"    # (closed run) its command carried another fingerprint
    BROKE_BOUNDS = "broke-bounds"        # (closed run) too many of its messages broke the bounds
    WITHHELD_POSES = "withheld-poses"    # it answered states but put no pose (zswarm.world.poses)
    POSE_FLOOD = "pose-flood"            # its pose key carried far more than one pose a tick


@dataclass(frozen=True, slots=True, kw_only=True)
class Lost:
    """A robot the world gave up on: when, why (typed), and what its key carried."""
    robot: int
    t_s: float
    tick: int
    cause: LostCause
    why: str
    other_fingerprint: str | None = None   # a command on its key carried this scenario's
    detected_unix_s: float = 0.0

    @property
    def reason(self) -> str:
        if self.other_fingerprint is None:
            return self.why
        return (f"{self.why} (a command on its key carried another scenario's fingerprint, "
                f"{self.other_fingerprint})")

    def as_dict(self) -> dict[str, Any]:
        return {"robot": self.robot, "t_s": self.t_s, "tick": self.tick, "reason": self.reason,
                "cause": self.cause.value, "detected_unix_s": self.detected_unix_s}


class Intake:
    """What the world takes in: its callbacks, the main thread's dispatch, and what came
    (the robots alive and lost, the rejections, the sessions)."""

    def __init__(self, *, keys: Keys, core: WorldCore, reports: ReportsByTick, meter: Meter,
                 pauses: Pauses, event_log: EventLog, closed: bool,
                 take: Callable[[Command, dict[int, Command] | None], None]) -> None:
        """``take``: the clock's, for a command that passed (``zswarm.world.clock``);
        ``closed``: commands are authenticated (per-robot credentials)."""
        self.keys, self.core, self.reports, self.meter = keys, core, reports, meter
        self.pauses, self.event_log, self.closed, self.take = pauses, event_log, closed, take
        self.waiting: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self.started = False                  # the run's first tick has begun
        self.alive: set[int] = set()
        self.ever_alive: set[int] = set()
        self.lost: dict[int, Lost] = {}
        self.other_scenario: dict[int, str] = {}   # robot -> the fingerprint it sent
        self.rejected: dict[str, int] = {}
        self.rejected_by_robot: dict[int, dict[str, int]] = {}
        # {(record type, robot): messages} waiting in its queue, and dropped for want of room
        self.queued_lock = threading.Lock()
        self.queued: dict[tuple[Any, ...], int] = {}
        self.dropped: dict[tuple[Any, ...], int] = {}
        self.early_refused: dict[tuple[Any, ...], int] = {}   # {(key, robot): refusals after the first}
        self.early_by_robot: dict[int, int] = {}   # every early refusal, by robot
        self.strikes: dict[int, int] = {}          # the main thread's rejections, by robot
        # sessions opened on the router (Zenoh's transport events); known_zids: the run's
        # identities (a closed run's session ids), None when open
        self.sessions: dict[str, Any] = {"opened": 0, "closed": 0, "unknown_identity": []}
        self.known_zids: set[Any] | None = None

    # --- callbacks: decode, check, queue a typed record; nothing else ------------------
    def _robot_message(self, sample: zenoh.Sample, cls: type[R]) -> R | None:
        """A robot's message checked against its key, or None (a ``Bad`` is queued)."""
        key = str(sample.key_expr)
        try:
            return self.keys.decode_robot_message(sample.payload.to_bytes(), cls, key=key)
        except ProtocolError as exc:
            robot = None
            if self.closed:                  # authenticated: the key's robot sent it
                try:
                    robot = self.keys.robot_id_of(key)
                except KeyError_:
                    pass
            self.waiting.put(Bad(key=key, why=str(exc), robot=robot))
            return None

    # per robot and kind, what may wait in the queue: a flood on a robot's key waits in no
    # queue (a robot sends one command a tick, a report every flush)
    QUEUED_MAX: dict[type, int] = {Command: 64, Report: 8}
    # closed runs: a robot whose keys carried this many messages the world rejected is lost
    # (authenticated, so they are that robot's: no healthy robot sends one). Open runs only
    # count them: anyone may send on any key there, and a stranger must not end a robot
    REJECTED_LOST_AFTER = 100

    def on_cmd(self, sample: zenoh.Sample) -> None:
        msg = self._robot_message(sample, Command)
        if msg is not None and self._room(msg):
            if self.meter.trace:
                self.meter.trace.command_in(msg.tick, msg.robot_id, time.monotonic_ns())
            self.waiting.put(msg)

    def on_report(self, sample: zenoh.Sample) -> None:
        msg = self._robot_message(sample, Report)
        if msg is None:
            return
        if msg.tick > self.core.tick:        # from the future: refused here, never queued
            self._refuse_early(str(sample.key_expr), msg.robot_id,
                               f"report tick {msg.tick} beyond the world's tick {self.core.tick}")
        elif self._room(msg):
            self.waiting.put(msg)

    def _refuse_early(self, key: str, rid: int, why: str) -> None:
        """A refusal on Zenoh's thread: the first of a key goes to the main thread as a Bad
        (its event), and so does the one that reaches ``REJECTED_LOST_AFTER`` for its robot
        in a closed run; the rest are counted here, and summed in at the end."""
        with self.queued_lock:
            first = (key, rid) not in self.early_refused
            n = self.early_by_robot[rid] = self.early_by_robot.get(rid, 0) + 1
            limit = self.closed and n == self.REJECTED_LOST_AFTER
            self.early_refused[(key, rid)] = (self.early_refused.get((key, rid), 0)
                                              + (not first and not limit))
        if first or limit:
            self.waiting.put(Bad(key=key, why=why, robot=rid, early=True))

    def refused_totals(self) -> None:
        """Sum the refusals counted on Zenoh's threads into the run's counts (at the end)."""
        with self.queued_lock:
            counted, self.early_refused = self.early_refused, {}
        for (key, rid), n in counted.items():
            if n:
                self.rejected[key] = self.rejected.get(key, 0) + n
                by = self.rejected_by_robot.setdefault(rid, {})
                reason = "report tick N beyond the world's tick N"
                by[reason] = by.get(reason, 0) + n

    def on_transport(self, event: Any) -> None:            # a zenoh TransportEvent
        """A session opened (or closed) on the world's router (Zenoh's transport events;
        a session the router refused, a bad password or a session id already taken, never
        opens, and Zenoh says nothing of it). Counted; one whose session id is none of the
        run's identities (closed runs: the password of one, another id) is named: the ACL
        lets it do nothing, and the summary says it came."""
        opened = event.kind == zenoh.SampleKind.PUT
        zid = str(event.transport.zid)
        with self.queued_lock:
            audit = self.sessions
            audit["opened" if opened else "closed"] += 1
            if (opened and self.known_zids is not None and zid not in self.known_zids
                    and len(audit["unknown_identity"]) < 32):
                audit["unknown_identity"].append(zid)

    def _room(self, msg: Command | Report) -> bool:
        """Whether ``msg`` may wait in the queue (else it is dropped and counted)."""
        key = (type(msg), msg.robot_id)
        with self.queued_lock:
            queued = self.queued.get(key, 0)
            if queued >= self.QUEUED_MAX[type(msg)]:
                self.dropped[key] = self.dropped.get(key, 0) + 1
                return False
            self.queued[key] = queued + 1
        return True

    def _taken(self, msg: Command | Report) -> None:
        key = (type(msg), msg.robot_id)
        with self.queued_lock:
            self.queued[key] = self.queued.get(key, 1) - 1

    def on_alive(self, sample: zenoh.Sample) -> None:
        try:
            rid = self.keys.robot_id_of(str(sample.key_expr))
        except KeyError_:
            return
        self.waiting.put(Alive(robot_id=rid, up=sample.kind == zenoh.SampleKind.PUT))

    # --- main-thread handling: one dispatch on the record's type -----------------------
    def handle(self, item: Command | Report | Alive | Bad, cmds: dict[int, Command] | None) -> None:
        match item:
            case Command():
                self.take_command(item, cmds)
            case Report():
                self.take_report(item)
            case Alive():
                self.take_alive(item)
            case Bad():
                self.reject(item.key, item.why, robot=item.robot, strike=not item.early)

    def take_report(self, rep: Report) -> None:
        rid = rep.robot_id
        self._taken(rep)
        if rid not in self.core.ids or rid in self.lost or self.reports.repeated(rep):
            return                   # a repeat: its state was sent again after a stop
        why = self.reports.problem(rep, self.core.tick)
        if why is not None:
            self.reject(self.keys.report(rid), why, robot=rid)
            return
        self.reports.take(rep)
        for _, suspect, tick, check in self.reports.new_suspicions:   # bounded, once a pair
            self.event_log.add("pose-lie-suspected", [rid, suspect],
                       f"robot {rid} caught robot {suspect} lying at tick {tick} "
                       f"({CHECKS.get(check, check)} check); it drops it from its formation",
                       at=(tick, tick * self.core.dt_s))
        if self.meter.trace and rep.trace:
            self.meter.trace.robot_rows(rid, rep.trace_rows())

    def take_alive(self, item: Alive) -> None:
        rid = item.robot_id
        if rid not in self.core.ids:
            return
        if item.up:
            if rid not in self.lost and self.pauses.back(rid, self.core.tick):
                log.info("robot %d is back after the world's stop", rid)
                self.alive.add(rid)
            elif rid in self.lost:        # counted; said once (a token declared again and
                self.reject(self.keys.alive_robot(rid), f"robot {rid} came back after it was "   # again
                            "lost; not re-admitted in this run", robot=rid, strike=False)
            else:
                if not self.started and rid not in self.alive:
                    log.info("robot %d is up (%d of %d)", rid, len(self.alive) + 1, len(self.core.ids))
                self.alive.add(rid)
                self.ever_alive.add(rid)
        elif rid in self.alive:
            self.alive.discard(rid)
            if not self.started:          # before the start a robot may still come back
                pass
            elif self.pauses.went(rid):   # its session closed as the world resumed
                log.info("robot %d is away after the world's stop (its session is reopening)", rid)
            else:
                self.mark_lost(rid, "liveliness token gone", cause=LostCause.TOKEN_GONE)

    def take_command(self, msg: Command, cmds: dict[int, Command] | None) -> None:
        rid = msg.robot_id
        self._taken(msg)
        if msg.scenario_fp and msg.scenario_fp != self.core.fingerprint and rid in self.core.ids:
            why = f"robot {rid} runs {mismatch(self.core.fingerprint, msg.scenario_fp)}"
            lost = self.lost.get(rid)
            if self.closed and lost is None:
                # authenticated: that robot runs other maths. It is refused (lost, with the
                # reason), not the run: the others go on without it
                self.reject(self.keys.cmd(rid), why, robot=rid)
                self.mark_lost(rid, why, cause=LostCause.OTHER_SCENARIO)
                self.other_scenario[rid] = msg.scenario_fp[:25]
                return
            fp = self.other_scenario[rid] = msg.scenario_fp[:25]   # open: maybe a stranger
            if self.closed and lost is not None and msg.tick >= lost.tick:
                # its token went before its command was handled (two callback threads): the
                # command answers a state it had before, so that robot is why it was lost
                self.lost[rid] = replace(lost, cause=LostCause.OTHER_SCENARIO, why=why)
            elif lost is not None and lost.other_fingerprint is None:
                self.lost[rid] = replace(lost, other_fingerprint=fp)
            self.reject(self.keys.cmd(rid), why, robot=rid)
        elif rid not in self.core.ids:
            self.reject(self.keys.cmd(rid), f"no robot {rid} in this run")
        elif rid in self.lost:
            self.reject(self.keys.cmd(rid), f"command from lost robot {rid}", robot=rid)
        else:
            self.take(msg, cmds)

    def reject(self, key: str, why: str, *, robot: int | None = None, strike: bool = True) -> None:
        """Count a message refused on ``key`` (an event for the first of each key); of a
        robot of the run, by robot and reason too (the reason without its numbers), and
        against that robot (``strike``; an early refusal is counted where it was made)."""
        first = key not in self.rejected
        self.rejected[key] = self.rejected.get(key, 0) + 1
        if robot is not None:
            by = self.rejected_by_robot.setdefault(robot, {})
            reason = re.sub(r"-?\d+(\.\d+)?", "N", why)[:120]
            if reason in by or len(by) < 32:
                by[reason] = by.get(reason, 0) + 1
            if strike:
                self.strikes[robot] = self.strikes.get(robot, 0) + 1
            self._police(robot, why)
        if first:
            self.event_log.add("rejected", [], f"{key}: {why}", quiet=True)

    def _police(self, rid: int, why: str) -> None:
        """Closed runs: a live robot of the run past ``REJECTED_LOST_AFTER`` rejected
        messages is lost, with the count and the last reason; the run goes on."""
        if not self.closed or rid in self.lost or rid not in self.core.live:
            return
        with self.queued_lock:
            n = self.strikes.get(rid, 0) + self.early_by_robot.get(rid, 0)
        if n >= self.REJECTED_LOST_AFTER:
            self.mark_lost(rid, f"{n} of the messages on its keys broke the world's bounds "
                                f"(the last: {why})", cause=LostCause.BROKE_BOUNDS)

    def mark_lost(self, rid: int, why: str, *, cause: LostCause) -> None:
        if rid in self.lost:
            return
        caused = self.core.lose(rid)
        self.lost[rid] = lost = Lost(robot=rid, t_s=self.core.t_s, tick=self.core.tick,
                                     cause=cause, why=why,
                                     other_fingerprint=self.other_scenario.get(rid),
                                     detected_unix_s=time.time())
        self.event_log.add("robot-lost", [rid], f"robot {rid} lost: {lost.reason}; it brakes to rest "
                                        "and is an obstacle now; the rest close the formation; "
                                        "it is not re-admitted in this run (its commands are "
                                        "rejected)")
        for ev in caused:
            self.event_log.add(ev["kind"], ev["robots"], ev["text"])
