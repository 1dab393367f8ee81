"""The live view: the run streamed to a rerun viewer (or gRPC server) while it goes.

The world's recorder handle (zswarm.world.recorder.Recorder) hands each batch of ticks and
each event to a ``LiveFeed`` from its sender thread, as it sends them to the recorder
process, never from the tick loop. A feeder process of its own turns them into the replay's entities (the
same ``Replay`` writer as the file, on a gRPC sink) and sends them on. Nothing waits on
the viewer: the feed's queue is bounded and drops batches when the feeder is behind
(a slow viewer misses frames, never holds up the world or the recorder), the feeder never flushes on
the way, and at the end it gets a few seconds to hand over what it holds before it is
stopped. rerun's gRPC client blocks for seconds on an address where nothing listens;
that happens in the feeder only. The file, ``replay.rrd``, is written by the recorder
exactly as without a view: the run's files are the same bytes either way.
"""
from __future__ import annotations

import multiprocessing
import os
import queue
import signal
import threading
from collections.abc import Mapping
from multiprocessing.connection import Connection
from typing import Any

QUEUE_BATCHES = 8          # batches held for a feeder that is behind; newer ones are dropped
CLOSE_GRACE_S = 3.0        # how long the feeder may take to send what it holds at the end


def check_url(url: str) -> str:
    """A rerun gRPC URL as the SDK takes it (rerun+http://HOST:PORT/proxy); a bare
    HOST:PORT or port is filled in. ValueError on anything else."""
    text = url.strip()
    if text.isdigit():
        text = f"127.0.0.1:{text}"
    if "://" not in text:
        text = f"rerun+http://{text}/proxy"
    scheme, _, rest = text.partition("://")
    if scheme not in ("rerun", "rerun+http", "rerun+https") or not rest.rstrip("/").endswith("/proxy") \
            or not rest.split("/")[0]:
        raise ValueError(f"not a rerun viewer URL: {url!r} (expected rerun+http://HOST:PORT/proxy)")
    return text


def _feed(sc: Mapping[str, Any], url: str, recording_id: str, conn: Connection) -> None:
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)        # the world decides when it ends
    os.nice(5)
    # rerun's client logs an error every second while it cannot reach the viewer: the
    # world's log gets our one line instead (see LiveFeed)
    os.environ.setdefault("RUST_LOG", "off")
    import setproctitle
    setproctitle.setproctitle(f"zswarm live view {recording_id} -> {url}")
    from zswarm.world.replay import Replay
    rep = Replay(sc, None, recording_id, url=url)
    try:
        while True:
            try:
                kind, item = conn.recv()
            except (EOFError, OSError):
                return
            if kind == "batch":
                rep.write(item, flush=False)
            elif kind == "event":
                rep.log_event(item)
            elif kind == "close":
                return
    finally:
        try:
            rep.close()
        except Exception:                        # the viewer is gone: nothing to hand over
            pass


class LiveFeed:
    """The world's handle on the feeder: ``send`` never blocks; ``close`` is bounded."""

    def __init__(self, sc: Mapping[str, Any], url: str, recording_id: str) -> None:
        self.url = url
        self.dropped_batches = 0
        ctx = multiprocessing.get_context("spawn")
        self.conn, child = ctx.Pipe(duplex=False)[::-1]
        self.proc = ctx.Process(target=_feed, args=(sc, url, recording_id, child),
                                name="zswarm-live-view", daemon=True)
        self.proc.start()
        child.close()
        self.outbox: queue.Queue[Any] = queue.Queue(maxsize=QUEUE_BATCHES)
        self.sender = threading.Thread(target=self._sender, name="live-view-sender", daemon=True)
        self.sender.start()

    def _sender(self) -> None:
        while True:
            kind, item = self.outbox.get()
            try:
                self.conn.send((kind, item))
            except (BrokenPipeError, OSError):     # the feeder is gone: the run goes on
                pass
            if kind == "close":
                return

    def send(self, kind: str, item: Any) -> None:
        try:
            self.outbox.put_nowait((kind, item))
        except queue.Full:
            if kind == "batch":
                self.dropped_batches += 1

    def close(self) -> None:
        close_feed(self.outbox, self.sender, self.proc, self.conn, CLOSE_GRACE_S)


def close_feed(outbox: queue.Queue[Any], sender: threading.Thread, proc: Any, conn: Connection,
               grace_s: float) -> None:
    """End a feeder process that is fed by a bounded outbox and a sender thread (the live
    view's, the ROS 2 bridge's): the close always gets through (the oldest item makes room
    for it), each part gets ``grace_s``, then the process is killed."""
    while True:
        try:
            outbox.put(("close", None), timeout=0.1)
            break
        except queue.Full:
            try:
                outbox.get_nowait()
            except queue.Empty:
                pass
    sender.join(grace_s)
    proc.join(grace_s)
    if proc.is_alive():
        proc.kill()
        proc.join(2)
    conn.close()


def viewer_command(port: int) -> list[str]:
    """The viewer ``--view`` starts: rerun's own, its server on loopback only (rerun's
    default is every interface, which would let any host that reaches the port read the run)."""
    import sys
    return [sys.executable, "-m", "rerun_cli", "--bind", "127.0.0.1", "--port", str(port)]


def spawn_viewer(*, wait_s: float = 15.0) -> tuple[str, object]:
    """Start a rerun viewer of its own (the binary rerun-sdk ships) on a free port, left
    running when the run ends: (its URL, its Popen). RuntimeError in one line if there is
    no display for it or it does not come up."""
    import socket
    import subprocess
    import sys
    import time
    display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if sys.platform.startswith("linux") and not display:
        raise RuntimeError("no display here for a viewer (DISPLAY and WAYLAND_DISPLAY are unset): "
                           "start `rerun` where you can see it and pass --view-url rerun+http://HOST:9876/proxy")
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    proc = subprocess.Popen(viewer_command(port),
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            break
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                time.sleep(1.0)                    # a viewer with no window listens, then exits
                if proc.poll() is None:
                    return f"rerun+http://127.0.0.1:{port}/proxy", proc
                break
        time.sleep(0.1)
    if proc.poll() is None:
        proc.kill()
        raise RuntimeError(f"the rerun viewer did not come up within {wait_s:.0f} s")
    raise RuntimeError(f"the rerun viewer exited at start (exit code {proc.returncode}): "
                       "run `rerun` by hand to see why, then pass --view-url")
