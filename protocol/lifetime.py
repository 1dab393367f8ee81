"""A child process's lifetime bound to its parent's (Linux): when the parent dies, even by
SIGKILL, the kernel sends the child SIGTERM (prctl PR_SET_PDEATHSIG), which every zswarm
process answers by ending. Elsewhere it does nothing."""
from __future__ import annotations

import os
import signal
import sys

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
