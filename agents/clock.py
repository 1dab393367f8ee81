"""The robot's clock, chosen once per run: how it takes in states and poses and when it
decides. The process shell (zswarm.agents.process) holds what both share (validation, reports,
the scenario check); a clock is the loop.

Both take their state from a Zenoh FIFO channel that the main thread blocks on (one
wake-up per tick, no Python thread in between); a signal (SIGTERM, SIGINT, or the
world's token gone, see ``AgentShell.wake``) breaks the wait.

- ``Lockstep``: by the time the state of tick k arrives, every neighbour's pose of tick
  k-1 is in this robot's session already (the neighbour put it before its command, the
  router forwarded it before the world had that command, and the world sends state k only
  after every command of tick k-1, on the same link): the poses wait in FIFO channels and
  are drained at the tick, with no wake-up of their own. Should one still be missing (it
  never is in a healthy run), the robot polls that neighbour's channel for at most
  ``POSE_WAIT_S``, then counts it as silent (a host withholding its pose takes no one down
  with it). Each neighbour's channel is a ring: a flood overwrites the flooder's own poses,
  never blocks the receiving thread, and what is over ``POSES_PER_TICK`` a tick is counted.
- ``Realtime``: poses are taken as they arrive, on Zenoh's receiving thread (their arrival
  time is what the emulated delay counts from), and the robot answers at once with what is
  usable.
"""
from __future__ import annotations

import logging
import threading
import time
from contextlib import AbstractContextManager
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import zenoh

from zswarm.protocol.config import RobotConfig
from zswarm.protocol.messages import ProtocolError, RobotState, encode

if TYPE_CHECKING:
    from zswarm.agents.core import AgentCore
    from zswarm.agents.world_watch import WorldWatch
    from zswarm.protocol.keys import Keys

BLOCK = zenoh.CongestionControl.BLOCK
log = logging.getLogger("zswarm.robot")


class Publishers(NamedTuple):
    """A robot's three publishers (zenoh.Publisher)."""
    pose: Any
    cmd: Any
    report: Any


class ClockShell(Protocol):
    """All a clock uses of its process shell (``zswarm.agents.process.AgentShell``): the
    robot's logic, its keys, the world's watch, and the shell's intake and reports."""
    robot_id: int
    core: AgentCore
    keys: Keys
    world: WorldWatch
    lock: threading.RLock
    tracing: bool
    state_ns: int

    def blocking(self, on: str = "state") -> AbstractContextManager[None]: ...
    def check_stop(self) -> None: ...
    def on_pose(self, sample: zenoh.Sample, sender: int | None = None) -> None: ...
    def accept_state(self, msg: RobotState) -> RobotState | None: ...
    def reject(self, key: str, why: str, count: int = 1) -> None: ...
    def begin(self, state: RobotState) -> None: ...
    def answered(self, tick: int) -> None: ...
    def send_report(self, tick: int, final: bool = False) -> bytes: ...
    def finish(self, state: RobotState) -> None: ...


class Clock:
    POSE_HORIZON_TICKS = 1

    def __init__(self, shell: ClockShell) -> None:
        self.shell = shell

    def state_problem(self, tick: int, last_tick: int, floor: int) -> str | None:
        raise NotImplementedError

    def drain_poses(self) -> None:
        """Take in the poses waiting in their channels (none wait in realtime)."""

    def answer_again(self, tick: int) -> bool:
        """The state of ``tick``, answered already, came again: whether the answer was put
        again (lockstep keeps its last; realtime's world sends every tick anyway)."""
        return False

    def poses_again(self) -> None:
        """A neighbour's session reopened: put again what it may have missed (lockstep: the
        last two poses; realtime puts a pose every tick anyway). On Zenoh's thread."""

    def subscribe(self, session: zenoh.Session) -> list[Any]:
        sh = self.shell
        self.state_sub = session.declare_subscriber(sh.keys.state(sh.robot_id),
                                                    zenoh.handlers.FifoChannel(64))
        return [self.state_sub]

    def next_state(self, deadline: float) -> RobotState | None:
        """The next valid state (None: a bad or stale one was rejected). Before the world
        is seen, poll so that the ready deadline holds; after, block on the channel."""
        sh = self.shell
        if not sh.world.seen:
            sample = self.state_sub.try_recv()
            if sample is None:
                if time.monotonic() > deadline:
                    raise RuntimeError("the world never showed up")
                time.sleep(0.005)
                return None
        else:
            with sh.blocking():
                sample = self.state_sub.recv()
        return self.state_of(sample)

    def state_of(self, sample: zenoh.Sample) -> RobotState | None:
        """A state sample decoded and checked (None: rejected, and counted)."""
        sh = self.shell
        try:
            msg = sh.keys.decode_robot_message(sample.payload.to_bytes(), RobotState,
                                               robot_id=sh.robot_id)
        except ProtocolError as exc:
            sh.reject(str(sample.key_expr), str(exc))
            return None
        return sh.accept_state(msg)

    def answer(self, state: RobotState, pubs: Publishers, now_ns: int = 0) -> list[tuple[Any, bytes]]:
        """The law on this state; the report when one is due (before the command); the
        command. Traced, with when the law began and ended and the command went. Returns
        what it put, on which publisher."""
        sh, core = self.shell, self.shell.core
        with sh.lock:
            law_start = time.monotonic_ns()
            cmd = core.decide(state, now_ns)
            law_end = time.monotonic_ns()
            data = encode(cmd)
            if sh.tracing:
                core.book.traced(state.tick, sh.state_ns, law_start, law_end, time.monotonic_ns())
        sent = [(pubs.report, sh.send_report(state.tick))] if core.report_due(state.tick) else []
        pubs.cmd.put(data)
        sh.answered(state.tick)
        sent.append((pubs.cmd, data))
        return sent

    def tick(self, session: zenoh.Session, state: RobotState, pubs: Publishers) -> None:
        """This clock's part of one tick: the pose out, the neighbours' poses in, the answer."""
        raise NotImplementedError


class Lockstep(Clock):
    POSE_HORIZON_TICKS = 1
    # a healthy neighbour puts one pose a tick (before its command: it is in by the time the
    # state is); more samples than this in one tick are counted as a flood (``pose/<j>
    # (flood)`` in the report's rejected keys); its ring of 256 bounds what is read
    POSES_PER_TICK = 4
    # how long a robot waits for a pose that should be in already (it never is missing in
    # a healthy run); then the neighbour counts as silent, its last pose ages as under loss,
    # and no tick waits for it again until it sends one
    POSE_WAIT_S = 1.0

    def state_problem(self, tick: int, last_tick: int, floor: int) -> str | None:
        if tick != last_tick + 1:
            return f"tick {tick} out of order (expected {last_tick + 1})"
        return None

    def subscribe(self, session: zenoh.Session) -> list[Any]:
        sh = self.shell
        subs = super().subscribe(session)
        # ring channels: a flood on one neighbour's key overwrites its own oldest poses and
        # never blocks the session's receiving thread (a FIFO channel's full queue did: the
        # flooder's victims then never got their state)
        self.pose_subs = [(j, session.declare_subscriber(sh.keys.pose(j), zenoh.handlers.RingChannel(256)))
                          for j in sh.core.watch]
        self.pose_sub_of = dict(self.pose_subs)
        return subs + [sub for _, sub in self.pose_subs]

    def drain_poses(self) -> None:
        sh = self.shell
        take, lost, most = sh.on_pose, sh.core.lost, self.POSES_PER_TICK
        for j, sub in self.pose_subs:
            if j in lost:                 # its ring fills and overwrites itself: never read
                continue
            n = 0
            sample = sub.try_recv()
            while sample is not None:     # all of them (the ring bounds them): junk among
                n += 1                    # them must not push the real pose out
                take(sample, j)
                sample = sub.try_recv()
            if n > most:
                sh.reject(f"{sh.keys.pose(j)} (flood)", f"more than {most} samples in a tick", count=n - most)

    def tick(self, session: zenoh.Session, state: RobotState, pubs: Publishers) -> None:
        sh, core = self.shell, self.shell.core
        sh.begin(state)
        pose = encode(core.pose_of(state))
        pubs.pose.put(pose)
        self.last_poses = (self.last_poses[-1:] + ((pubs.pose, pose),))
        self.drain_poses()
        if core.missing(state.tick):          # not in a healthy run (see above)
            self.wait_for_poses(state.tick)
        self.last_answer = (state.tick, [(pubs.pose, pose), *self.answer(state, pubs)])

    last_answer: tuple[int, list[tuple[Any, bytes]]] = (-1, [])
    last_poses: tuple[tuple[Any, bytes], ...] = ()

    def poses_again(self) -> None:
        """A neighbour whose session reopened may lack the pose this robot put while it was
        away, and its tick may wait for it: the last two put again (the neighbour takes one
        it has as a repeat). Two: this robot may have begun its next tick meanwhile."""
        for pub, data in self.last_poses:      # a tuple, replaced whole: safe to read here
            pub.put(data)

    def answer_again(self, tick: int) -> bool:
        """The world sends a state again only when it did not get this robot's answer (its
        session closed as the world resumed from a stop): the same pose, report and command
        again, put as they were (a neighbour takes the repeated pose as a repeat)."""
        answered, sent = self.last_answer
        if answered != tick:
            return False
        for pub, data in sent:
            pub.put(data)
        log.info("tick %d's state came again: its answer put again", tick)
        return True

    def wait_for_poses(self, tick: int) -> None:
        """Poll a missing neighbour's channel until every pose tick ``tick`` needs is in or
        ``POSE_WAIT_S`` has passed: then the neighbours still missing count as silent."""
        sh, core = self.shell, self.shell.core
        deadline = time.monotonic() + self.POSE_WAIT_S
        while True:
            sh.check_stop()
            missing = core.missing(tick)
            if not missing:
                return
            if time.monotonic() > deadline:
                for j in missing:
                    log.warning("no pose from robot %d for tick %d within %g s: it counts as silent "
                                "(its last pose ages, as under loss) until it sends one", j, tick - 1,
                                self.POSE_WAIT_S)
                    core.silent.add(j)
                return
            sample = self.pose_sub_of[missing[0]].try_recv()
            if sample is None:            # the wait of a run that is not healthy: a poll
                time.sleep(0.001)
                continue
            sh.on_pose(sample, missing[0])
            self.drain_poses()


class Realtime(Clock):
    POSE_HORIZON_TICKS = 1000

    def state_problem(self, tick: int, last_tick: int, floor: int) -> str | None:
        if tick > floor + 1000:
            return f"tick {tick} from the far future"
        return None

    def subscribe(self, session: zenoh.Session) -> list[Any]:
        sh = self.shell
        subs = super().subscribe(session)
        # taken on Zenoh's receiving thread (indirect=False): the arrival time is the
        # pose's own, and no Python thread is woken per pose
        direct = zenoh.handlers.Callback
        return subs + [session.declare_subscriber(sh.keys.pose(j), direct(sh.on_pose, indirect=False))
                       for j in sh.core.watch]

    def tick(self, session: zenoh.Session, state: RobotState, pubs: Publishers) -> None:
        """Take in what has arrived (the newest state wins), stamp and broadcast the pose
        with the session's timestamp, and answer at once."""
        sh = self.shell
        sample = self.state_sub.try_recv()
        while sample is not None:                     # a newer state already waiting
            newer = self.state_of(sample)
            if newer is not None and newer.final:
                sh.finish(newer)
                return
            if newer is not None and newer.tick > state.tick:
                state = newer
            sample = self.state_sub.try_recv()
        sh.begin(state)
        ts = session.new_timestamp()
        stamp_ns = int(ts.get_time().timestamp() * 1e9)
        pubs.pose.put(encode(sh.core.pose_of(state, stamp_ns)), timestamp=ts)
        self.answer(state, pubs, time.time_ns())


def clock_for(config: RobotConfig) -> type[Lockstep] | type[Realtime]:
    """The robot's clock part, chosen once from its configuration."""
    return Realtime if config.realtime else Lockstep
