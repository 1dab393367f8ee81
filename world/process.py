"""The world process's shell: the Zenoh hub of a run, its clock, physics and the recording.
Started as ``python -m zswarm.world.process ...`` (arguments and session set-up in
zswarm.world.entry)."""
from __future__ import annotations

import collections
import os
import queue
import sys
import time
from dataclasses import replace

import zenoh

from zswarm.protocol.config import world_config
from zswarm.protocol.keys import Keys, KeyError_
from zswarm.protocol.messages import Command, Event, ProtocolError, Report, Status, encode
from zswarm.world import record
from zswarm.world.clock import clock_for
from zswarm.world.core import WorldCore, event_text
from zswarm.world.intake import Alive, Bad, Lost, LostCause
from zswarm.world.reports import ReportsByTick, diag_array
from zswarm.world.meter import Meter


class Stop(Exception):
    """SIGINT/SIGTERM arrived."""


class RunFiles:
    """The run's two CSV files, open while it runs."""

    def __init__(self, out_dir: str, flush_every: int) -> None:
        self.trajectory = record.TrajectoryWriter(os.path.join(out_dir, "trajectory.csv"),
                                                  flush_every)
        self.diagnostics = record.DiagnosticsWriter(os.path.join(out_dir, "diagnostics.csv"),
                                                    flush_every)

    def close(self) -> None:
        self.trajectory.close()
        self.diagnostics.close()


class WorldShell:
    def __init__(self, sc: dict, keys: Keys, out_dir: str, *, replay: bool = True,
                 closed: bool = False, view_url: str | None = None) -> None:
        """``sc``, the validated scenario, is parsed here into the world's slice
        (``self.config``); only the recorder's process is handed the whole of it."""
        self.config = config = world_config(sc)
        self.keys, self.out = keys, out_dir
        self.closed = closed                 # commands authenticated (per-robot credentials)
        self.other_scenario: dict[int, str] = {}   # robot -> the fingerprint it sent
        self.core = WorldCore(config)
        self.clock = clock_for(config)(self)
        self.meter = Meter(config)
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.alive: set[int] = set()
        self.ever_alive: set[int] = set()
        self.lost: dict[int, Lost] = {}
        self.events: list[dict] = []
        self.rejected: dict[str, int] = {}
        self.stop_requested = False
        self.started = False
        self.reports = ReportsByTick(self.core.ids, realtime=self.clock.realtime)
        self.pending_ticks: collections.deque = collections.deque()   # (tick, t_s, state)
        self.started_wall = time.monotonic()
        self.replay = None
        if replay:
            from zswarm.world.recorder import Recorder
            self.replay = Recorder(sc, os.path.join(out_dir, "replay.rrd"), keys.run_id,
                                   view_url=view_url)
            self.meter.recorder_pid = self.replay.proc.pid

    # --- callbacks: decode, check, queue a typed record; nothing else ------------------
    def _robot_message(self, sample, cls):
        """A robot's message checked against its key, or None (a ``Bad`` is queued)."""
        key = str(sample.key_expr)
        try:
            return self.keys.decode_robot_message(sample.payload.to_bytes(), cls, key=key)
        except ProtocolError as exc:
            self.inbox.put(Bad(key=key, why=str(exc)))
            return None

    def on_cmd(self, sample) -> None:
        msg = self._robot_message(sample, Command)
        if msg is not None:
            if self.meter.trace:
                self.meter.trace.command_in(msg.tick, msg.robot_id, time.monotonic_ns())
            self.inbox.put(msg)

    def on_report(self, sample) -> None:
        msg = self._robot_message(sample, Report)
        if msg is not None:
            self.inbox.put(msg)

    def on_alive(self, sample) -> None:
        try:
            rid = self.keys.robot_id_of(str(sample.key_expr))
        except KeyError_:
            return
        self.inbox.put(Alive(robot_id=rid, up=sample.kind == zenoh.SampleKind.PUT))

    # --- main-thread handling: one dispatch on the record's type -----------------------
    def handle(self, item, cmds: dict | None) -> None:
        match item:
            case Command():
                self.take_command(item, cmds)
            case Report():
                if item.robot_id in self.core.ids and item.robot_id not in self.lost:
                    self.reports.take(item)
                    if self.meter.trace and item.trace:
                        self.meter.trace.robot_rows(item.robot_id, item.trace_rows())
            case Alive():
                self.take_alive(item)
            case Bad():
                self.reject(item.key, item.why)

    def take_alive(self, item: Alive) -> None:
        rid = item.robot_id
        if rid not in self.core.ids:
            return
        if item.up:
            if rid in self.lost:
                self.event("rejected", [rid], f"robot {rid} came back after it was lost; "
                                               "not re-admitted in this run")
            else:
                self.alive.add(rid)
                self.ever_alive.add(rid)
        elif rid in self.alive:
            self.alive.discard(rid)
            if self.started:              # before the start a robot may still come back
                self.mark_lost(rid, "liveliness token gone", cause=LostCause.TOKEN_GONE)

    def take_command(self, msg: Command, cmds: dict | None) -> None:
        rid = msg.robot_id
        if msg.scenario_fp and msg.scenario_fp != self.core.fingerprint and rid in self.core.ids:
            why = (f"robot {rid} runs another scenario (fingerprint {msg.scenario_fp:.16}, the "
                   f"world's is {self.core.fingerprint}): start every process with the same "
                   "scenario file, --set and --seed")
            # authenticated: that robot, for sure. Its token may have gone before its
            # command was handled (two callback threads): a command for the tick it was
            # lost at or later answers a state it had before, so it still counts
            lost = self.lost.get(rid)
            if self.closed and (lost is None or msg.tick >= lost.tick):
                raise RuntimeError(why)
            fp = self.other_scenario[rid] = msg.scenario_fp[:16]   # open: maybe a stranger
            if lost is not None and lost.other_fingerprint is None:
                self.lost[rid] = replace(lost, other_fingerprint=fp)
            self.reject(self.keys.cmd(rid), why)
        elif rid not in self.core.ids:
            self.reject(self.keys.cmd(rid), f"no robot {rid} in this run")
        elif rid in self.lost:
            self.reject(self.keys.cmd(rid), f"command from lost robot {rid}")
        else:
            self.clock.take(msg, cmds)

    def reject(self, key: str, why: str) -> None:
        first = key not in self.rejected
        self.rejected[key] = self.rejected.get(key, 0) + 1
        if first:
            self.event("rejected", [], f"{key}: {why}", quiet=True)

    def mark_lost(self, rid: int, why: str, *, cause: LostCause) -> None:
        if rid in self.lost:
            return
        caused = self.core.lose(rid)
        self.lost[rid] = lost = Lost(robot=rid, t_s=self.core.t_s, tick=self.core.tick,
                                     cause=cause, why=why,
                                     other_fingerprint=self.other_scenario.get(rid),
                                     detected_unix_s=time.time())
        self.event("robot-lost", [rid], f"robot {rid} lost: {lost.reason}; it brakes to rest "
                                        "and is an obstacle now; the rest close the formation; "
                                        "it is not re-admitted in this run (its commands are "
                                        "rejected)")
        for ev in caused:
            self.event(ev["kind"], ev["robots"], ev["text"])

    def event(self, kind: str, robots, text: str, obstacle=None, quiet=False, at=None) -> None:
        tick, t_s = at or (self.core.tick, self.core.t_s)
        ev = {"kind": kind, "t_s": t_s, "tick": tick,
              "robots": list(robots), "obstacle": obstacle, "text": text}
        self.events.append(ev)
        if self.replay:
            self.replay.log_event(ev)
        if not quiet:
            print(f"[world] t={ev['t_s']:.2f}s {kind}: {text}", flush=True)
        self.publish_event(ev)

    def publish_event(self, ev: dict) -> None:
        if getattr(self, "pub_events", None) is not None:
            self.pub_events.put(encode(Event(
                kind=ev["kind"], tick=ev["tick"], t_s=ev["t_s"], robots=tuple(ev["robots"]),
                obstacle=-1 if ev["obstacle"] is None else ev["obstacle"], text=ev["text"][:1000])))

    def pump(self, cmds: dict | None, timeout_s: float) -> None:
        try:
            item = self.inbox.get(timeout=timeout_s) if timeout_s > 0 else self.inbox.get_nowait()
        except queue.Empty:
            return
        self.handle(item, cmds)
        while True:
            try:
                self.handle(self.inbox.get_nowait(), cmds)
            except queue.Empty:
                return

    def check_stop(self) -> None:
        if self.stop_requested:
            raise Stop()

    # --- the run -----------------------------------------------------------------------
    def wait_ready(self) -> None:
        deadline = time.monotonic() + self.config.runtime.ready_timeout_s
        want = set(self.core.ids)
        while not want <= self.alive:
            self.check_stop()
            if time.monotonic() > deadline:
                missing = sorted(want - self.alive)
                raise RuntimeError(f"robots {missing} never joined within "
                                   f"{self.config.runtime.ready_timeout_s:g} s")
            self.pump(None, 0.05)

    def run(self, session: zenoh.Session) -> str:
        """The run: wait for every robot, step to the end, write the files whatever
        happened. Returns the status."""
        pubs = {rid: session.declare_publisher(self.keys.state(rid),
                                               congestion_control=zenoh.CongestionControl.BLOCK)
                for rid in self.core.ids}
        self.pub_events = session.declare_publisher(self.keys.events)
        pub_status = session.declare_publisher(self.keys.status)
        files = RunFiles(self.out, self.config.runtime.flush_every_ticks)
        status = "failed"
        self.reason = ""
        try:
            self.put_status(pub_status, "waiting")
            self.wait_ready()
            self.event("start", [], f"all {len(self.core.ids)} robots joined")
            self.started = True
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
            print(f"[world] run failed: {exc}", flush=True)
        except Exception as exc:          # a bug: the files are still written, then it shows
            self.reason = f"internal error: {type(exc).__name__}: {exc}"
            raise
        finally:
            self.finish_files(files, status)
            self.put_status(pub_status, "done", result=status)
        return status

    def loop(self, pubs: dict, pub_status, files: "RunFiles") -> None:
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

    def step(self, cmds: dict, pubs: dict, files: "RunFiles") -> int:
        """One tick: the physics on this tick's commands, the next tick's states out, then
        the recording (which overlaps the robots' work instead of delaying it; in realtime
        a tick's deadline is the next one's start: the same moment). Returns the tick whose
        states went out (-1: none)."""
        tick, t_s = self.core.tick, self.core.t_s
        state_before = self.core.state.copy()
        self.meter.stamp(tick, "step_start")
        a, b, events = self.core.step(cmds)
        self.meter.stamp(tick, "step_end")
        published = -1
        if not self.core.finished and self.core.live:
            self.publish_states(pubs)
            published = self.core.tick
        self.meter.stamp(tick, "record_start")
        files.trajectory.write_tick(tick, t_s, self.core.ids, state_before, a, b)
        self.pending_ticks.append((tick, t_s, state_before))
        for ev in events:
            self.record_core_event(ev)
        self.release(files.diagnostics)
        self.meter.stamp(tick, "record_end")
        self.meter.tick_done(tick, self.core.tick)
        return published

    def all_lost(self) -> None:
        """Every robot is lost: take what they sent before they went, then fail."""
        end = time.monotonic() + 0.2
        while time.monotonic() < end:
            self.pump(None, 0.02)
        raise RuntimeError("every robot was lost" + (
            f" (commands on the keys of robots {sorted(self.other_scenario)} carried "
            f"another scenario's fingerprint, the world's is {self.core.fingerprint})"
            if self.other_scenario else ""))

    def put_status(self, pub, state: str, *, result: str = "") -> None:
        pub.put(encode(Status(state=state, tick=self.core.tick, t_s=self.core.t_s,
                              distance_to_target_m=self.core.distance_to_target_m(),
                              result=result)))

    def finish_files(self, files: "RunFiles", status: str) -> None:
        """Whatever ended the run: every released tick, the CSVs closed, the parquet copy,
        the replay and the summary."""
        self.release(files.diagnostics, everything=True)
        self.meter.loop_ended(self.core.tick)
        files.close()
        try:
            record.write_parquet(files.trajectory.path)
        except Exception as exc:     # the CSV is whole; the parquet copy is a convenience
            print(f"[world] trajectory.parquet not written: {exc}", flush=True)
        if self.replay:
            self.replay.close()
        self.write_summary(status)

    def publish_states(self, pubs: dict, *, final: bool = False) -> None:
        self.meter.publish(self.core.tick, self.core.states(final=final), pubs)

    def release(self, diag, *, everything: bool = False) -> None:
        """Hand on the ticks every live robot has reported, in order: diagnostics.csv, the
        orientation monitor, the replay (``everything``: all stepped ticks, at the end)."""
        upto = (self.core.tick if everything else
                self.reports.complete_through(self.core.live, self.core.tick))
        if not everything and self.clock.release_per_tick:     # a backlog drains over ticks
            upto = min(upto, self.reports.released + self.clock.release_per_tick)
        if upto <= self.reports.released:
            return
        ticks, series = self.reports.release(upto)
        if self.replay:
            for rid, rows in series.items():
                self.replay.log_links(rid, rows, self.core.dt_s)
        for t, rows in ticks:
            diag.write_rows(t, self.core.ids, rows, self.reports.mode_of)
            for ev in self.core.observe_diagnostics(rows, t):
                self.record_core_event(ev)
            tick, t_s, state = self.pending_ticks.popleft()
            if self.replay:
                self.replay.log_tick(tick, t_s, state, diag_array(self.core.ids, rows))

    FINAL_REPORT_TIMEOUT_S = 5.0

    def final_reports(self, pubs: dict) -> None:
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
            print(f"[world] no final report from robots {missing}: their counters end at "
                  "their last report", flush=True)

    def record_core_event(self, ev: dict) -> None:
        kind, robots, text, obstacle = event_text(ev)
        self.event(kind, robots, text, obstacle, at=(ev["tick"], ev["t_s"]))

    def write_summary(self, status: str) -> None:
        from zswarm.world.summary import summary_of
        record.write_json_atomic(os.path.join(self.out, "summary.json"), summary_of(self, status))


EXIT = {"arrived": 0, "timeout": 0, "stalled": 0, "interrupted": 130, "failed": 1}


if __name__ == "__main__":
    # the entry point lives in zswarm.world.entry (this module stays the world's shell)
    from zswarm.world.entry import main
    sys.exit(main())
