"""What this host's kernel says of a process: CPU seconds and resident memory, its
children, whether it still runs (Linux /proc; 0, empty or false where it cannot be read)."""
from __future__ import annotations

import os
from collections.abc import Iterator

_CLK = os.sysconf("SC_CLK_TCK")
_PAGE_MB = os.sysconf("SC_PAGE_SIZE") / 2**20


def cpu_s(pid: int | str = "self") -> float:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            f = fh.read().rsplit(")", 1)[1].split()
        return (int(f[11]) + int(f[12])) / _CLK
    except (OSError, ValueError, IndexError):
        return 0.0


def rss_mb(pid: int | str = "self") -> float:
    try:
        with open(f"/proc/{pid}/statm") as fh:
            return int(fh.read().split()[1]) * _PAGE_MB
    except (OSError, ValueError, IndexError):
        return 0.0


def _stats() -> Iterator[tuple[int, list[str]]]:
    """(pid, the fields of /proc/PID/stat after the command name) of every process."""
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    yield int(entry), fh.read().rsplit(")", 1)[1].split()
            except (OSError, IndexError):
                pass


def children(pid: int) -> list[int]:
    """The processes whose parent is ``pid``."""
    return [p for p, f in _stats() if int(f[1]) == pid]


def descendants(pid: int) -> list[int]:
    """Every process under ``pid`` (robots are children of the launcher's fork server)."""
    out, todo = [], [pid]
    while todo:
        kids = children(todo.pop())
        out += kids
        todo += kids
    return out


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, exited but not reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def group_members(pgid: int) -> list[int]:
    """The live processes (not zombies) of process group ``pgid``."""
    return [p for p, f in _stats() if int(f[2]) == pgid and f[0] != "Z"]
