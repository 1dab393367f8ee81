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

import math
import multiprocessing
import os
import queue
import signal
import threading

import numpy as np


class TickBuffer:
    """What the world keeps of each tick for the replay: arrays only (cheap on the tick
    loop); ``take()`` hands over the ticks since the last call as one batch."""

    def __init__(self, ids: list) -> None:
        self.ids = ids
        self.ticks: list[int] = []
        self.times: list[float] = []
        self.states: list[np.ndarray] = []
        self.diags: list[np.ndarray] = []
        self.links: dict[str, list] = {}

    def add(self, tick: int, t_s: float, state: np.ndarray, cmds: dict) -> None:
        """``state`` is the state at ``tick`` (not modified later); ``cmds`` its commands."""
        diag = np.full((len(self.ids), 6), np.nan)
        for k, rid in enumerate(self.ids):
            cmd = cmds.get(rid)
            if cmd is not None:
                diag[k] = (cmd.force_x, cmd.force_y, cmd.phi_rad,
                           cmd.e_rad if cmd.active else np.nan, cmd.lyapunov_share, 1.0)
                for n, j in enumerate(cmd.link_from[:len(cmd.link_age_ms)]):
                    dropped = float(cmd.link_dropped[n]) if n < len(cmd.link_dropped) else math.nan
                    self.links.setdefault(f"{j}->{rid}", []).extend(
                        (float(tick), t_s, cmd.link_age_ms[n], dropped))
        self.ticks.append(tick)
        self.times.append(t_s)
        self.states.append(state)
        self.diags.append(diag)

    def take(self) -> tuple:
        """The ticks since the last call, as kept (a swap: nothing to copy on the tick loop)."""
        raw = (self.ticks, self.times, self.states, self.diags, self.links)
        self.ticks, self.times, self.states, self.diags, self.links = [], [], [], [], {}
        return raw

    @staticmethod
    def pack(raw: tuple, robots: int) -> tuple:
        """(ticks, times_s, states ticks x robots x 5, diagnostics ticks x robots x 6,
        {"j->i": rows x (tick, t_s, age_ms, dropped or NaN)}): a few arrays, cheap to pickle."""
        ticks, times, states, diags, links = raw
        return (np.array(ticks, dtype=np.int64), np.array(times, dtype=np.float64),
                np.stack(states) if states else np.empty((0, robots, 5)),
                np.stack(diags) if diags else np.empty((0, robots, 6)),
                {k: np.array(flat, dtype=np.float64).reshape(-1, 4) for k, flat in links.items()})


def _record(sc: dict, path: str, recording_id: str, conn) -> None:
    for sig in (signal.SIGINT, signal.SIGTERM):     # the world decides when it ends:
        signal.signal(sig, signal.SIG_IGN)          # its close, or its death (the pipe)
    os.nice(10)                                     # it yields the CPU to the control loop
    from world.replay import Replay
    try:
        rep = Replay(sc, path, recording_id)
    except Exception as exc:                          # told to the world in one line
        conn.send(f"{type(exc).__name__}: {exc}")
        return
    conn.send("ready")
    try:
        while True:
            try:
                kind, item = conn.recv()
            except (EOFError, OSError):               # the world is gone: keep what came
                return
            if kind == "batch":
                rep.write(item)
            elif kind == "event":
                rep.log_event(item)
            elif kind == "close":
                return
    finally:
        rep.close()


class Recorder:
    """The world's handle on its replay: ``log_tick``, ``log_event``, ``close``."""

    def __init__(self, sc: dict, path: str, recording_id: str, *, ready_timeout_s: float = 60.0) -> None:
        self.recording_id = recording_id
        self.flush_every = sc["runtime"]["flush_every_ticks"]
        self.buffer = TickBuffer([r["id"] for r in sc["robots"]])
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
        self.outbox: queue.SimpleQueue = queue.SimpleQueue()
        self.sender = threading.Thread(target=self._sender, name="recorder-sender", daemon=True)
        self.sender.start()

    def _sender(self) -> None:
        robots = len(self.buffer.ids)
        while True:
            kind, item = self.outbox.get()
            try:
                self.conn.send((kind, TickBuffer.pack(item, robots) if kind == "batch" else item))
            except (BrokenPipeError, OSError):
                pass                                  # a dead recorder never stops the run
            if kind == "close":
                return

    def log_tick(self, tick: int, t_s: float, state, cmds: dict) -> None:
        self.buffer.add(tick, t_s, state, cmds)
        if (tick + 1) % self.flush_every == 0:
            self.outbox.put(("batch", self.buffer.take()))

    def log_event(self, ev: dict) -> None:
        self.outbox.put(("event", ev))

    def close(self, timeout_s: float = 60.0) -> None:
        self.outbox.put(("batch", self.buffer.take()))
        self.outbox.put(("close", None))
        self.sender.join(timeout_s)
        self.proc.join(timeout_s)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(5)
        self.conn.close()
