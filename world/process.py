"""The world process's shell: the Zenoh hub of a run, its clock, physics and the recording.
Started as ``python -m zswarm.world.process ...`` (arguments and session set-up in
zswarm.world.entry)."""
from __future__ import annotations

import collections
import logging
import os
import queue
import time
from collections.abc import Callable, Iterable, Mapping
from typing import TYPE_CHECKING, Any

import zenoh

from zswarm.protocol.config import world_config
from zswarm.protocol.keys import Keys
from zswarm.protocol.messages import Command, Status, encode
from zswarm.world import record
from zswarm.world.clock import clock_for
from zswarm.world.core import WorldCore, event_text
from zswarm.world.events import EventLog
from zswarm.world.goals import GOAL_BOUND_M, Goal, GoalBook, check_goal
from zswarm.world.intake import Intake, LostCause
from zswarm.world.lies import LieWatch
from zswarm.world.meter import Meter
from zswarm.world.pauses import Pauses
from zswarm.world.poses import PoseWatch
from zswarm.world.reports import ReportsByTick, diag_block

if TYPE_CHECKING:
    from zswarm.world.ros2 import Ros2Options

log = logging.getLogger("zswarm.world")      # the world's process shows it as "[world] ..."


class Stop(Exception):
    """SIGINT/SIGTERM arrived."""


class WorldShell:
    def __init__(self, sc: Mapping[str, Any], keys: Keys, out_dir: str, *, replay: bool = True,
                 closed: bool = False, view_url: str | None = None, ros2: Ros2Options | None = None,
                 goals: tuple[Goal, ...] = ()) -> None:
        """``sc``, the validated scenario, is parsed here into the world's slice
        (``self.config``); only the recorder's process is handed the whole of it. ``ros2``:
        the run live on ROS 2 (zswarm.world.ros2); ``goals``: targets to move to at their
        ticks (zswarm.world.goals)."""
        self.config = config = world_config(sc)
        self.keys, self.out = keys, out_dir
        self.core = WorldCore(config)
        self.clock = clock_for(config)(self)
        self.meter = Meter(config)
        self.stop_requested = False
        self.reports = ReportsByTick(self.core.ids, realtime=self.clock.realtime)
        # (tick, t_s, state)
        self.pending_ticks: collections.deque[tuple[int, float, Any]] = collections.deque()
        self.started_wall = time.monotonic()
        self.pauses = Pauses()
        self.state_pubs: dict[int, zenoh.Publisher] = {}
        self.recorder = None
        if replay:
            from zswarm.world.recorder import Recorder
            self.recorder = Recorder(sc, os.path.join(out_dir, "replay.rrd"), keys.run_id,
                                   view_url=view_url)
            self.meter.recorder_pid = self.recorder.proc.pid
        self.event_log = EventLog(self.core, self.recorder)
        self.intake = Intake(keys=keys, core=self.core, reports=self.reports, meter=self.meter,
                             pauses=self.pauses, event_log=self.event_log, closed=closed,
                             take=self.clock.take)
        self.goal_book = GoalBook(goals)
        self.lies = (LieWatch(config.attacks, self.core.ids, config.limits.radius_m)
                     if config.attacks else None)
        self.pose_watch = PoseWatch(keys, self.core.ids, config.dt_s,
                                    liars=frozenset(self.lies.liars) if self.lies else frozenset(),
                                    on_claim=self.lies.on_claim if self.lies else None)
        self.ros2 = None
        if ros2 is not None:            # a process of its own, up before the robots join
            from zswarm.world.ros2 import BridgeSlice, Ros2Bridge
            self.ros2 = self.event_log.ros2 = Ros2Bridge(BridgeSlice.of(config, self.core.edges), ros2)

    # what a clock and the parts reach the intake and the event log by (ClockShell)
    def reject(self, key: str, why: str, *, robot: int | None = None, strike: bool = True) -> None:
        self.intake.reject(key, why, robot=robot, strike=strike)

    def mark_lost(self, rid: int, why: str, *, cause: LostCause) -> None:
        self.intake.mark_lost(rid, why, cause=cause)

    def event(self, kind: str, robots: Iterable[int], text: str, obstacle: int | None = None,
              quiet: bool = False, at: tuple[int, float] | None = None) -> None:
        self.event_log.add(kind, robots, text, obstacle, quiet, at)

    # before the start, a robot whose token went is waited for this long to come back
    GONE_BEFORE_START_S = 0.25

    def pump(self, cmds: dict[int, Command] | None, timeout_s: float) -> float:
        """Take what waits in the intake's queue (for up to ``timeout_s``). Returns how long the
        world itself was stopped before or during this call (0.0: it was not; said when it
        was). Robots away since a stop and not back in time are lost here; those back are
        sent this tick's state again (lockstep, when their command is not in)."""
        tick, t_s = self.core.tick, self.core.t_s
        waiting = self.intake.waiting
        paused = self.pauses.beat_after(0.0, tick=tick, t_s=t_s)
        try:
            item = waiting.get(timeout=timeout_s) if timeout_s > 0 else waiting.get_nowait()
        except queue.Empty:
            item = None
        paused += self.pauses.beat_after(timeout_s if item is None else 0.0, tick=tick, t_s=t_s)
        if paused:
            self.paused(paused)
        while item is not None:
            self.intake.handle(item, cmds)
            try:
                item = waiting.get_nowait()
            except queue.Empty:
                item = None
        self.after_stops(cmds)
        return paused

    def after_stops(self, cmds: dict[int, Command] | None) -> None:
        """Robots away since the world's stop (zswarm.world.pauses): lost when not back in
        time; those back are sent the tick's state again (lockstep, while their command of
        it is not in: their old sessions may have carried their answers)."""
        for rid in self.pauses.overdue():
            self.mark_lost(rid, f"its session closed as the world resumed from a stop and it did "
                                f"not come back within {self.pauses.REJOIN_S:g} s",
                           cause=LostCause.TOKEN_GONE)
        if not self.pauses.rejoined or cmds is None or self.clock.realtime:
            return
        again = self.pauses.send_again(self.core.tick, cmds, self.intake.lost)
        if again:
            log.info("tick %d's state sent again to robots %s", self.core.tick, again)
            self.meter.publish(self.core.tick, [st for st in self.core.states()
                                                if st.robot_id in again], self.state_pubs)

    def check_stop(self) -> None:
        if self.stop_requested:
            raise Stop()

    # --- the run -----------------------------------------------------------------------
    def wait_ready(self) -> None:
        """Every robot's liveliness token, or its loss: a robot whose token came and went
        before the start (its process died after it was ready) and did not come back
        within ``GONE_BEFORE_START_S`` is lost at once, and the run starts without it (every
        law allows a loss: the rest close the formation); if every robot went, the run
        fails in one line."""
        deadline = time.monotonic() + self.config.runtime.ready_timeout_s
        want = set(self.core.ids)
        gone_since: dict[int, float] = {}
        alive, lost, ever_alive = self.intake.alive, self.intake.lost, self.intake.ever_alive
        while not want <= alive | set(lost):
            self.check_stop()
            now = time.monotonic()
            for rid in sorted(ever_alive - alive - set(lost)):
                if now - gone_since.setdefault(rid, now) >= self.GONE_BEFORE_START_S:
                    self.mark_lost(rid, "its liveliness token went before the run started (its "
                                        "process died or its link failed after it was ready)",
                                   cause=LostCause.TOKEN_GONE)
            for rid in [r for r in gone_since if r in alive]:
                del gone_since[rid]
            if want <= set(lost):
                raise RuntimeError(f"every robot left before the run started (robots {sorted(want)})")
            if now > deadline:
                missing = sorted(want - alive - set(lost))
                raise RuntimeError(f"robots {missing} never joined within "
                                   f"{self.config.runtime.ready_timeout_s:g} s")
            self.pump(None, 0.05)

    def run(self, session: zenoh.Session) -> str:
        """The run: wait for every robot, step to the end, write the files whatever
        happened. Returns the status."""
        self.state_pubs = pubs = {rid: session.declare_publisher(
            self.keys.state(rid), congestion_control=zenoh.CongestionControl.BLOCK)
            for rid in self.core.ids}
        self.event_log.publisher = session.declare_publisher(self.keys.events)
        pub_status = session.declare_publisher(self.keys.status)
        files = record.RunFiles(self.out, self.config.runtime.flush_every_ticks, self.lies)
        status = "failed"
        self.reason = ""
        try:
            self.put_status(pub_status, "waiting")
            self.wait_ready()
            gone = sorted(self.intake.lost)
            self.event("start", [], f"all {len(self.core.ids)} robots joined" if not gone else
                       f"{len(self.core.ids) - len(gone)} of {len(self.core.ids)} robots joined "
                       f"(lost before the start: {gone})")
            self.intake.started = True
            self.pauses.start()
            self.loop_started = time.monotonic()
            self.loop(pubs, pub_status, files)
            status = self.core.status
            if self.core.stalled:
                self.reason = self.core.progress.reason
            self.final_reports(pubs)
        except Stop:
            status = "interrupted"
            self.reason = "interrupted by a signal"
        except RuntimeError as exc:
            status = "failed"
            self.reason = str(exc)
            log.error("run failed: %s", exc)
        except Exception as exc:          # a bug: the files are still written, then it shows
            self.reason = f"internal error: {type(exc).__name__}: {exc}"
            raise
        finally:
            status = self.finish_files(files, status)
            self.put_status(pub_status, "done", result=status, reason=self.reason)
        return status

    def loop(self, pubs: dict[int, zenoh.Publisher], pub_status: zenoh.Publisher,
             files: record.RunFiles) -> None:
        """Tick after tick until the run is finished (arrival, time, a stall)."""
        liveness_s = self.config.runtime.liveness_timeout_s
        every = self.config.runtime.status_every_ticks
        held: dict[int, Command] = {}
        self.clock.start()
        self.meter.loop_started()
        published = -1
        while not self.core.finished:
            self.check_stop()
            if not self.core.live:
                self.all_lost()
            if published != self.core.tick:
                self.publish_states(pubs)
            cmds = held = self.clock.collect(held, liveness_s)
            if not self.core.live:       # all lost while it waited: no tick without robots
                continue
            published = self.step(cmds, pubs, files)
            if self.core.tick % every == 0 or self.core.finished:
                self.put_status(pub_status, "running")

    def step(self, cmds: dict[int, Command], pubs: dict[int, zenoh.Publisher], files: record.RunFiles) -> int:
        """One tick: the physics on this tick's commands, the next tick's states out, then
        the recording (which overlaps the robots' work instead of delaying it; in realtime
        a tick's deadline is the next one's start: the same moment). Returns the tick whose
        states went out (-1: none)."""
        tick, t_s = self.core.tick, self.core.t_s
        self.take_goals(tick)
        state_before = self.core.state.copy()
        self.pose_watch.drain()          # the poses of this tick (a liar's claims among them)
        if self.lies:
            self.lies.observe(tick, t_s, state_before, self.core.live)
        self.meter.stamp(tick, "step_start")
        a, b, events = self.core.step(cmds)
        for rid, cause, why in self.pose_watch.check(self.core.live, set(cmds)):
            self.mark_lost(rid, why, cause=LostCause(cause))
        self.meter.stamp(tick, "step_end")
        published = -1
        if not self.core.finished and self.core.live:
            self.publish_states(pubs)
            published = self.core.tick
        self.meter.stamp(tick, "record_start")
        files.trajectory.write_tick(tick, t_s, self.core.ids, state_before, a, b)
        if self.ros2 is not None:
            self.ros2.tick(tick, state_before)
        self.pending_ticks.append((tick, t_s, state_before))
        for ev in events:
            self.record_core_event(ev)
        self.release(files.diagnostics)
        self.meter.stamp(tick, "record_end")
        self.meter.tick_done(tick, self.core.tick)
        return published

    def take_goals(self, tick: int) -> None:
        """The goals due at this tick boundary (a file's, and those ROS 2 sent since the
        last tick) move the target, each recorded as an event; a goal the target cannot
        be is refused and said."""
        if self.ros2 is not None and self.ros2.opts.goals:
            for x, y in self.ros2.goals():
                why = check_goal(x, y, self.config.obstacles, GOAL_BOUND_M)
                if why is None:
                    self.goal_book.offer(x, y)
                else:
                    self.ros2.refused_goals += 1
                    log.warning("a goal on /swarm/goal was refused: %s", why)
        for x, y in self.goal_book.due(tick):
            self.record_core_event(self.core.set_target(x, y))
            if self.ros2 is not None:
                self.ros2.target(x, y)

    def paused(self, gap_s: float) -> None:
        """The world's own process was stopped for ``gap_s`` (``zswarm.world.pauses``): said,
        with the limit a stop must stay under for the robots to keep the world."""
        self.event("paused", [], self.pauses.said(gap_s, self.config.runtime.world_lease_ms))

    def all_lost(self) -> None:
        """Every robot is lost: take what they sent before they went, then fail."""
        end = time.monotonic() + 0.2
        while time.monotonic() < end:
            self.pump(None, 0.02)
        raise RuntimeError("every robot was lost" + (
            f" (commands on the keys of robots {sorted(self.intake.other_scenario)} carried "
            f"another scenario's fingerprint, the world's is {self.core.fingerprint})"
            if self.intake.other_scenario else ""))

    def put_status(self, pub: zenoh.Publisher, state: str, *, result: str = "", reason: str = "") -> None:
        pub.put(encode(Status(state=state, tick=self.core.tick, t_s=self.core.t_s,
                              distance_to_target_m=self.core.distance_to_target_m(),
                              result=result, reason=reason[:1000])))

    def finish_files(self, files: record.RunFiles, status: str) -> str:
        """Whatever ended the run: every released tick, the CSVs closed, the parquet copy,
        the replay and the summary. A file that cannot be written fails the run (said in
        one line, its reason in the summary where that can still be written); the rest
        are still tried. Returns the status."""
        failed: list[str] = []

        def attempt(step: Callable[[], object]) -> None:
            try:
                step()
            except (record.WriteFailed, OSError) as exc:
                failed.append(str(exc))
        attempt(lambda: self.release(files.diagnostics, everything=True))
        self.meter.loop_ended(self.core.tick)
        attempt(files.trajectory.close)
        attempt(files.diagnostics.close)
        if not failed and status != "failed":
            try:
                record.write_parquet(files.trajectory.path)
            except Exception as exc:     # the CSV is whole; the parquet copy is a convenience
                log.warning("trajectory.parquet not written: %s", exc)
        attempt(lambda: self.goal_book.write(self.out))
        if self.ros2 is not None:
            self.ros2.close()
        if self.recorder:
            self.recorder.close()
            rs = self.recorder.status()
            if not rs["complete"]:
                held = "no tick" if rs["last_tick"] is None else f"ticks up to {rs['last_tick']}"
                log.warning("replay.rrd is incomplete: %s (it holds %s); the run went on",
                            rs["reason"], held)
        if failed and status != "failed":
            status, self.reason = "failed", failed[0]
            log.error("run failed: %s", failed[0])
        try:
            self.write_summary(status)
        except (record.WriteFailed, OSError) as exc:
            log.error("summary.json not written: %s", exc)
        return status

    def publish_states(self, pubs: dict[int, zenoh.Publisher], *, final: bool = False) -> None:
        self.meter.publish(self.core.tick, self.core.each_state(final=final), pubs)

    def release(self, diag: record.DiagnosticsWriter, *, everything: bool = False) -> None:
        """Hand on the ticks every live robot has reported, in order: diagnostics.csv, the
        orientation monitor, the replay (``everything``: all stepped ticks, at the end)."""
        upto = (self.core.tick if everything else
                self.reports.complete_through(self.core.live, self.core.tick))
        if not everything and self.clock.release_per_tick:     # a backlog drains over ticks
            upto = min(upto, self.reports.released + self.clock.release_per_tick)
        if upto <= self.reports.released:
            return
        rel = self.reports.release(upto)
        if self.recorder:
            for rid, link_rows in rel.series.items():
                self.recorder.log_links(rid, link_rows, self.core.dt_s)
        diag.write_block(rel)
        for ev in self.core.observe_diagnostics(rel):
            self.record_core_event(ev)
        stepped = [self.pending_ticks.popleft() for _ in range(len(rel))]
        if self.recorder:
            block = diag_block(rel)
            for (tick, t_s, state), diag_of_tick in zip(stepped, block, strict=True):
                self.recorder.log_tick(tick, t_s, state, diag_of_tick)

    FINAL_REPORT_TIMEOUT_S = 5.0

    def final_reports(self, pubs: dict[int, zenoh.Publisher]) -> None:
        """The run ended: every live robot gets a final state and answers with its final
        report (its counters over every pose of the run), waited for a few seconds."""
        self.publish_states(pubs, final=True)
        deadline = time.monotonic() + min(self.FINAL_REPORT_TIMEOUT_S,
                                          self.config.runtime.liveness_timeout_s)
        while not (self.core.live <= self.reports.final) and time.monotonic() < deadline:
            self.check_stop()
            self.pump(None, 0.02)
        missing = sorted(self.core.live - self.reports.final)
        if missing:
            log.warning("no final report from robots %s: their counters end at their last "
                        "report", missing)

    def record_core_event(self, ev: dict[str, Any]) -> None:
        kind, robots, text, obstacle = event_text(ev)
        self.event(kind, robots, text, obstacle, at=(ev["tick"], ev["t_s"]))

    def write_summary(self, status: str) -> None:
        self.intake.refused_totals()
        from zswarm.world.summary import summary_of
        summary = summary_of(self, status)
        from zswarm.world.ledger import write_links_csv
        write_links_csv(self.out, summary["links"], self.core.ledger)
        record.write_json_atomic(os.path.join(self.out, "summary.json"), summary)


EXIT = {"arrived": 0, "timeout": 0, "stalled": 0, "interrupted": 130, "failed": 1}

