"""The link faults' draws and sequential state: a uniform number that is a pure function of
(seed, link, sequence number, stream), and a history that keeps only its newest entries."""
from __future__ import annotations

from typing import Generic, TypeVar

M64 = (1 << 64) - 1
STREAM_LOSS, STREAM_GE, STREAM_DELAY, STREAM_DUP, STREAM_NOISE = range(1, 6)


def _mix(x: int) -> int:
    """splitmix64's finaliser: a bijective 64-bit mixer."""
    x = (x + 0x9E3779B97F4A7C15) & M64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & M64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & M64
    return x ^ (x >> 31)


def uniform(seed: int, src: int, dst: int, seq: int, stream: int) -> float:
    """A uniform number in [0, 1) that depends only on its arguments."""
    h = _mix(seed & M64)
    for v in (src, dst, seq, stream):
        h = _mix(h ^ (v & M64))
    return (h >> 11) * (1.0 / (1 << 53))


HISTORY_TICKS = 8192      # per link, the newest 8192 to 16384 ticks of its sequential state


V = TypeVar("V")


class History(Generic[V]):
    """A list filled in sequence-number order that keeps only its newest entries: from
    ``2 * HISTORY_TICKS`` entries on, the oldest ``HISTORY_TICKS`` are dropped (a long run's
    link state stays bounded). ``start``: the sequence number of the first entry kept."""

    __slots__ = ("items", "start")

    def __init__(self) -> None:
        self.items: list[V] = []
        self.start = 0

    @property
    def end(self) -> int:
        """The next sequence number to fill."""
        return self.start + len(self.items)

    def last(self, default: V) -> V:
        return self.items[-1] if self.items else default

    def append(self, value: V) -> None:
        self.items.append(value)
        if len(self.items) >= 2 * HISTORY_TICKS:
            del self.items[:HISTORY_TICKS]
            self.start += HISTORY_TICKS

    def __getitem__(self, seq: int) -> V:
        return self.items[seq - self.start]
