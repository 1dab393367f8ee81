"""The replay is written by a recorder process of its own, so that building rerun columns
(tens of ms per flush for 10 robots) never holds up the world's tick loop.

The world keeps each tick's arrays in a ``TickBuffer`` and sends them down a pipe every
``flush_every_ticks`` ticks, with the events in between, in order: the file is then a
function of the ticks and events only (equal runs give equal files). The recorder is
started with ``spawn`` before the world opens its Zenoh session (never fork after one).
If the world dies, the pipe closes and the recorder still finishes the file with what it
was sent.
"""
from __future__ import annotations

import logging
import multiprocessing
import os
import queue
import signal
import threading
from collections.abc import Mapping
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from zswarm.world.reports import DIAG_ARRAY_COLUMNS

log = logging.getLogger("zswarm.world.recorder")


class TickBuffer:
    """What the world keeps of each tick for the replay: arrays only (cheap on the tick
    loop); ``take()`` hands over the ticks since the last call as one batch."""

    def __init__(self, ids: list[Any]) -> None:
        self.ids = ids
        self.ticks: list[int] = []
        self.times: list[float] = []
        self.states: list[np.ndarray] = []
        self.diags: list[np.ndarray] = []
        self.links: list[tuple[Any, ...]] = []            # (key "j->i", rows x (tick, t_s, age, dropped))

    def add(self, tick: int, t_s: float, state: np.ndarray, diag: np.ndarray) -> None:
        """``state`` is the state at ``tick`` (not modified later); ``diag`` its robots'
        diagnostics (zswarm.world.reports.diag_array)."""
        self.ticks.append(tick)
        self.times.append(t_s)
        self.states.append(state)
        self.diags.append(diag)

    def add_links(self, rid: int, rows: np.ndarray, dt_s: float) -> None:
        """A robot's link series rows (tick, sender, mean age ms, dropped so far)."""
        for j in np.unique(rows[:, 1]).tolist():
            r = rows[rows[:, 1] == j]
            self.links.append((f"{int(j)}->{rid}", np.column_stack(
                [r[:, 0], r[:, 0] * dt_s, r[:, 2], r[:, 3]])))

    def take(self, upto: int | None = None) -> tuple[Any, ...]:
        """The ticks since the last call and the link rows of ticks < ``upto`` (all:
        None), as kept (a swap: nothing to copy on the tick loop)."""
        links, keep = [], []
        for key, rows in self.links:
            mask = rows[:, 0] < upto if upto is not None else np.ones(len(rows), dtype=bool)
            if mask.any():
                links.append((key, rows[mask]))
            if not mask.all():
                keep.append((key, rows[~mask]))
        raw = (self.ticks, self.times, self.states, self.diags, links)
        self.ticks, self.times, self.states, self.diags, self.links = [], [], [], [], keep
        return raw

    @staticmethod
    def pack(raw: tuple[Any, ...], robots: int) -> tuple[Any, ...]:
        """(ticks, times_s, states ticks x robots x 5, diagnostics ticks x robots x 8,
        {"j->i": rows x (tick, t_s, age_ms, dropped)}): a few arrays, cheap to pickle."""
        ticks, times, states, diags, links = raw
        by_key: dict[str, list[Any]] = {}
        for key, rows in links:
            by_key.setdefault(key, []).append(rows)
        return (np.array(ticks, dtype=np.int64), np.array(times, dtype=np.float64),
                np.stack(states) if states else np.empty((0, robots, 5)),
                np.stack(diags) if diags else np.empty((0, robots, DIAG_ARRAY_COLUMNS)),
                {k: np.concatenate(v) for k, v in sorted(by_key.items())})


class _Stop(Exception):
    """SIGTERM: finish what was sent and go."""


def _stop(signum: int, frame: object) -> None:
    raise _Stop()


def _record(sc: Mapping[str, Any], path: str, recording_id: str, conn: Connection) -> None:
    # the world decides when it ends: its close, its death (the pipe, or the SIGTERM the
    # kernel sends when it dies), or a SIGTERM of its own: then it writes what it was
    # sent and goes. Ctrl-C goes to the whole process group: the world handles that
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stop)
    from zswarm.protocol import lifetime
    lifetime.die_with_parent()
    lifetime.logs_never_raise()
    lifetime.log_lines("zswarm.world.recorder", "[recorder] ")
    os.nice(10)                                     # it yields the CPU to the control loop
    import setproctitle
    setproctitle.setproctitle(f"zswarm recorder {recording_id} (zswarm.world.recorder {path})")
    from zswarm.world.replay import Replay
    try:
        rep = Replay(sc, path, recording_id)
    except Exception as exc:                          # told to the world in one line
        conn.send(f"{type(exc).__name__}: {exc}")
        return
    conn.send("ready")
    events: list[dict[str, Any]] = []
    batches: list[tuple[Any, ...]] = []

    def write() -> None:
        for ev in events:
            rep.log_event(ev)
        last = None
        if batches:
            rep.write(merged(batches))
            last = int(batches[-1][0][-1]) if len(batches[-1][0]) else None
        events.clear()
        batches.clear()
        if last is not None:
            try:
                conn.send(("written", last))          # the world knows what the file holds
            except OSError:
                pass
    try:
        while True:
            try:
                kind, item = conn.recv()
            except (EOFError, OSError):               # the world is gone: keep what came
                return
            if kind == "batch":
                batches.append(item)
                if sum(len(b[0]) for b in batches) >= WRITE_EVERY_TICKS:
                    write()
            elif kind == "event":
                events.append(item)
            elif kind == "close":
                return
    except _Stop:
        pass
    except Exception as exc:                          # a full disk under the file: said
        log.error("%s: %s: %s", path, type(exc).__name__, exc)
        os._exit(1)
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)     # finishing: once is enough
        try:
            write()
            rep.close()
        except Exception as exc:
            log.error("%s: %s: %s", path, type(exc).__name__, exc)
            os._exit(1)


# rerun keeps an index entry for every chunk a recording has (the footer's), and each
# write makes a chunk per entity, so the recorder's memory grows with the writes, not the
# ticks. Written every 100 ticks a 30-robot run's recorder grew 2-5 MB per 1,000 ticks;
# every 1,000, about 0.6 (100,000 ticks of 30 robots' columns written alone); every 2,000,
# about 0.2. The world's batches still reach this process every flush, so a world that
# dies loses nothing the pipe had carried: what is held here (at most this many ticks,
# about 6 MB for 30 robots) is written at the end.
WRITE_EVERY_TICKS = 2000
# what the world holds for a recorder that is behind: two of its writes' worth of ticks
# (about 40 MB for 100 robots), in batches of runtime.flush_every_ticks ticks
QUEUE_TICKS = 2 * WRITE_EVERY_TICKS


def merged(batches: list[tuple[Any, ...]]) -> tuple[Any, ...]:
    """Consecutive packed batches (TickBuffer.pack) as one."""
    if len(batches) == 1:
        return batches[0]
    ticks, times, states, diags = (np.concatenate([b[k] for b in batches]) for k in range(4))
    links: dict[str, list[Any]] = {}
    for b in batches:
        for key, rows in b[4].items():
            links.setdefault(key, []).append(rows)
    return ticks, times, states, diags, {k: np.concatenate(v) for k, v in sorted(links.items())}


class Recorder:
    """The world's handle on its replay: ``log_tick``, ``log_event``, ``close``; after
    it, ``status()`` (whether the file is whole, and if not why and how far it goes)."""

    def __init__(self, sc: Mapping[str, Any], path: str, recording_id: str, *, ready_timeout_s: float = 60.0,
                 view_url: str | None = None) -> None:
        """``view_url``: also stream the run live to a rerun viewer there (zswarm.world.live)."""
        self.recording_id = recording_id
        self.flush_every = sc["runtime"]["flush_every_ticks"]
        self.buffer = TickBuffer([r["id"] for r in sc["robots"]])
        self.events: list[dict[str, Any]] = []            # sent with the batch of their tick
        ctx = multiprocessing.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_record, args=(sc, path, recording_id, child),
                                name="zswarm-recorder", daemon=True)
        self.proc.start()
        child.close()
        try:
            answer = self.conn.recv() if self.conn.poll(ready_timeout_s) else "no answer"
        except (EOFError, OSError):
            answer = "it exited"
        if answer != "ready":
            self.proc.kill()
            raise RuntimeError(f"the replay recorder could not write {path}: {answer}")

        # a sender thread packs and writes: a batch is a few hundred kB, more than the
        # pipe holds, and the tick loop must not wait for the recorder to read it
        # bounded: a recorder that stops reading (SIGSTOP, a stalled disk) must not grow
        # the world; past this many batches waiting the replay is given up (said)
        self.queue_batches = max(8, -(-QUEUE_TICKS // self.flush_every))
        self.outbox: queue.Queue[Any] = queue.Queue(maxsize=self.queue_batches)
        self.failed: str | None = None          # why the replay is incomplete
        self.behind = False                     # the outbox overflowed: the replay given up
        self.written_tick: int | None = None    # the last tick the recorder says it wrote
        self.sender = threading.Thread(target=self._sender, name="recorder-sender", daemon=True)
        self.live = None
        if view_url:            # a process of its own; each batch goes to it as it goes out
            from zswarm.world.live import LiveFeed
            self.live = LiveFeed(sc, view_url, recording_id)
        self.sender.start()

    def _sender(self) -> None:
        robots = len(self.buffer.ids)
        while True:
            kind, item = self.outbox.get()
            packed = TickBuffer.pack(item, robots) if kind == "batch" else item
            if self.failed is None:
                try:
                    self.conn.send((kind, packed))
                    self._acks(0.0)
                except (BrokenPipeError, EOFError, OSError):
                    self._lost()                      # a dead recorder never stops the run
            if self.live is not None and kind != "close":
                self.live.send(kind, packed)          # never waits on the viewer
            if kind == "close":
                if self.failed is None:
                    self._acks(None)
                return

    def _acks(self, timeout_s: float | None) -> None:
        """Take the recorder's word on what it wrote: what is waiting (timeout 0), or all
        of it until it closes the pipe (None: at the end)."""
        while True:
            if timeout_s is not None and not self.conn.poll(timeout_s):
                return
            try:
                kind, tick = self.conn.recv()
            except (EOFError, OSError):
                return
            if kind == "written":
                self.written_tick = tick

    def _lost(self) -> None:
        self.proc.join(1.0)
        code = self.proc.exitcode
        # its last word: a recorder told to go (SIGTERM) writes what it holds and says so
        # before it exits; read to the end of the pipe once it has (only what waits, if not)
        self._acks(None if code is not None else 0.0)
        how = ("is still running" if code is None else f"was killed by signal {-code}"
               if code < 0 else f"exited with code {code}")
        self.failed = self.failed or f"the recorder process {how} before the run ended"

    def log_tick(self, tick: int, t_s: float, state: np.ndarray, diag: np.ndarray) -> None:
        """A tick whose robots have all reported (zswarm.world.reports), in tick order. Every
        ``flush_every`` ticks the events of the ticks so far go out, then the batch: the
        file is a function of the run only, not of when reports came."""
        self.buffer.add(tick, t_s, state, diag)
        if (tick + 1) % self.flush_every == 0:
            self._send_events(tick + 1)
            self._put(("batch", self.buffer.take(tick + 1)))

    def _put(self, item: tuple[str, Any]) -> None:
        """Into the bounded outbox without waiting; full, the replay is given up: the rest
        of the run's batches and events are dropped, and the recorder is not waited for."""
        if self.behind:
            return
        try:
            self.outbox.put_nowait(item)
        except queue.Full:
            self.behind = True
            self.failed = self.failed or (f"the recorder fell {self.queue_batches} batches behind (it "
                                          "stopped reading): the rest of the replay was dropped")
            log.warning("replay.rrd: %s; the run goes on", self.failed)

    def status(self) -> dict[str, Any]:
        """summary.json's ``replay``: complete, or why not and the last tick it holds."""
        return {"complete": self.failed is None, "reason": self.failed,
                "last_tick": self.written_tick}

    def log_links(self, rid: int, rows: np.ndarray, dt_s: float) -> None:
        self.buffer.add_links(rid, rows, dt_s)

    def log_event(self, ev: dict[str, Any]) -> None:
        self.events.append(ev)

    def _send_events(self, upto: int | None) -> None:
        keep = []
        for ev in self.events:
            if upto is None or ev["tick"] < upto:
                self._put(("event", ev))
            else:
                keep.append(ev)
        self.events = keep

    def close(self, timeout_s: float = 60.0) -> None:
        self._send_events(None)
        self._put(("batch", self.buffer.take()))
        if self.behind:           # it stopped reading: not waited for, and ended
            self.proc.kill()
            self.proc.join(5)
            self.conn.close()
            if self.live is not None:
                self.live.close()
            return
        self.outbox.put(("close", None))
        self.sender.join(timeout_s)
        self.proc.join(timeout_s)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(5)
            self.failed = self.failed or f"the recorder did not finish within {timeout_s:g} s"
        elif self.proc.exitcode != 0 and self.failed is None:
            self.failed = f"the recorder process ended with code {self.proc.exitcode}"
        self.conn.close()
        if self.live is not None:
            self.live.close()
