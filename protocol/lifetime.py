"""A child process's lifetime bound to its parent's (Linux): when the parent dies, even by
SIGKILL, the kernel sends the child SIGTERM (prctl PR_SET_PDEATHSIG), which every zswarm
process answers by ending. Elsewhere it does nothing."""
from __future__ import annotations

import os
import signal
import sys
from typing import Any, TextIO

PR_SET_PDEATHSIG = 1


def die_with_parent(sig: int = signal.SIGTERM) -> bool:
    """Ask for ``sig`` when the parent dies; True if the kernel took the request. A parent
    already gone (this process reparented to init) is answered at once with ``sig``.
    The signal comes when the parent *thread* that started this process ends, so only
    processes started from their parent's main thread ask for it."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) != 0:
            return False
    except (OSError, AttributeError):
        return False
    if os.getppid() == 1:
        os.kill(os.getpid(), sig)
    return True


def batch_scheduling() -> bool:
    """Run this process as Linux's ``SCHED_BATCH``: its threads so far, and those it starts
    later (Zenoh's among them), which inherit it; True if the kernel took it.

    A batch process is not favoured when it wakes: it does not preempt the process that
    woke it. In a swarm every robot wakes when the world puts its state, and each would
    otherwise preempt the world in the middle of putting the next robot's, so the world's
    tick drew out by every robot's wake-up. Paired lockstep runs on 2 cores: N = 30 0.72x
    the tick (4 pairs), N = 3 0.92x, N = 10 0.98x; a 10 Hz 100-robot realtime run's late
    commands 0, 0.4 and 0 % against 9.4, 0.9 and 0.3 % (docs/performance.md). No
    privilege is needed. ``ZSWARM_ROBOT_SCHED=normal`` keeps the ordinary policy."""
    if os.environ.get("ZSWARM_ROBOT_SCHED", "batch") == "normal" or not hasattr(os, "SCHED_BATCH"):
        return False
    try:           # its threads so far (a library's at import), then the ones to come
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        tids = [0]
    took = False
    for tid in tids:
        try:
            os.sched_setscheduler(tid, os.SCHED_BATCH, os.sched_param(0))
            took = True
        except OSError:            # a thread that ended meanwhile
            pass
    return took


class _LogStream:
    """A process's stdout or stderr that never raises: its log's disk may fill up (or its
    reader go away) mid-run, and a line that cannot be written must not end the process."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream
        self.lost_writes = 0

    def write(self, text: str) -> int:
        try:
            return int(self._stream.write(text))
        except (OSError, ValueError):
            self.lost_writes += 1
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except (OSError, ValueError):
            self.lost_writes += 1

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def logs_never_raise() -> None:
    """Make this process's prints survive a full disk or a closed log (our process entry
    points call it; library code never does)."""
    if not isinstance(sys.stdout, _LogStream):
        sys.stdout = _LogStream(sys.stdout)
    if not isinstance(sys.stderr, _LogStream):
        sys.stderr = _LogStream(sys.stderr)


def log_lines(logger: str, prefix: str) -> None:
    """Show ``logger``'s records (INFO and up) on this process's stdout as ``prefix`` +
    message, one flushed line each: our process entry points call it for the library's
    loggers (zswarm.world, zswarm.robot); a user's process configures its own."""
    import logging
    handler = logging.StreamHandler(sys.stdout)
    handler.setFormatter(logging.Formatter(prefix + "%(message)s"))
    log = logging.getLogger(logger)
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    log.propagate = False
